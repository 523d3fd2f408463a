//! The Industrial Benchmark dynamics (SPEC §2–§5, §7, §10), independent of any random
//! number source.
//!
//! [`IbSim`] is the simulator proper: one call of [`IbSim::step`] is one step of the
//! original `IDS` class. Every random number comes from an [`IbDraws`] implementation,
//! requested in exactly the order of SPEC §6.1, so the same code runs live (with
//! [`IbRng`](super::IbRng)) and in replay (with
//! [`IbRecordedDraws`](super::IbRecordedDraws)).
//!
//! All formulas keep the grouping of the specification (one rounding per operation, no
//! fused multiply-add), so on `x86_64-unknown-linux-gnu` (glibc `exp`/`pow`) the results
//! are bit-identical to the original Python simulator.

use std::hint::black_box;

use super::draws::{IbDraw, IbDraws};

/// M, the maximal required step of the mis-calibration: `sin((15/180)·π)`.
pub const MAX_REQUIRED_STEP: f64 = 0.25881904510252074;
/// z, the safe zone of the mis-calibration: `M/2`.
pub const SAFE_ZONE: f64 = 0.12940952255126037;
/// H, the shift change per unit of action: `((M/0.9)·100)/5.0`.
pub const SHIFT_STEP: f64 = f64::from_bits(0x4017_0192_3785_1756);
/// The change of the gain per unit of action.
pub const GAIN_STEP: f64 = 10.0;
/// The change of the velocity per unit of action.
pub const VELOCITY_STEP: f64 = 1.0;
/// The default setpoint (load) p.
pub const DEFAULT_SETPOINT: f64 = 50.0;

/// Goldstone bound B_gs (the effective shift lies in `[-B_gs, B_gs]`).
const GS_BOUND: f64 = 1.5;
/// Setpoint dependency of the effective shift.
const SETPOINT_SHIFT: f64 = 0.02;
/// Shift scale S_gs = 2·1.5 + 100·0.02.
const SHIFT_SCALE: f64 = 5.0;
/// K: the number of mis-calibration direction steps to the bound.
const GS_K: i32 = 6;
/// Convolution weights of the operational-cost history (index 0 = oldest).
const CONV_WEIGHTS: [f64; 10] = [
    0.11111, 0.22222, 0.33333, 0.22222, 0.11111, 0.0, 0.0, 0.0, 0.0, 0.0,
];
/// Weight of the fatigue in the cost.
const FATIGUE_WEIGHT: f64 = 3.0;
/// Weight of the consumption in the cost.
const CONSUMPTION_WEIGHT: f64 = 1.0;
/// Weight of the mis-calibration in the consumption.
const MISCAL_WEIGHT: f64 = 25.0;

/// NLGP constant a (SPEC §7).
const NLGP_A: f64 = 0.5849066324029353;
/// NLGP constant b (SPEC §7).
const NLGP_B: f64 = 0.29245331620146764;
/// NLGP constant κ (SPEC §7).
const NLGP_KAPPA: f64 = -0.636765687358596;

/// One row of the Goldstone penalty table (SPEC §7).
#[derive(Debug, Clone, Copy)]
struct GsRow {
    /// s_j, the linear bias (sine of the angle).
    s: f64,
    /// o_j, the optimum radius (signed).
    o: f64,
    /// m_j, the NLGP minimum radius (signed).
    m: f64,
    /// e_j, the exponent of the radius transform.
    e: f64,
    /// k_j, the scaling of the radius transform.
    k: f64,
}

const fn gs(s: f64, o: f64, m: f64, e: f64, k: f64) -> GsRow {
    GsRow { s, o, m, e, k }
}

/// The Goldstone penalty table for φ = −6..=6 (index φ + 6), copied from SPEC §7.
/// These values must not be recomputed (SPEC §10.3).
#[rustfmt::skip]
const GS_TABLE: [GsRow; 13] = [
    gs(-1.0, -1.0, -1.204892996301348, 1.257692355051878, 0.7951070036986521),
    gs(-0.9659258262890684, -0.9659258262890684, -1.1993318723919444, 1.2915140968582843, 0.7667589004081868),
    gs(-0.8660254037844386, -0.8660254037844386, -1.1826274907236072, 1.3873412469174569, 0.686541163046787),
    gs(-0.7071067811865477, -0.7071067811865477, -1.1547005383792515, 1.5295091000466303, 0.5706561372521622),
    gs(-0.5000000000000004, -0.5000000000000004, -1.1153550716504106, 1.69559554565969, 0.4448252562083106),
    gs(-0.2588190451025207, -0.25881904510252074, -1.064138980767423, 1.8605123187257862, 0.3335172492668005),
    gs(0.0, 0.25881904510252074, 1.0, 1.7411809548974793, 0.3807563666829262),
    gs(0.25881904510252074, 0.25881904510252074, 1.064138980767423, 1.8605123187257862, 0.3335172492668005),
    gs(0.49999999999999994, 0.49999999999999994, 1.1153550716504106, 1.6955955456596907, 0.44482525620831026),
    gs(0.7071067811865475, 0.7071067811865475, 1.1547005383792515, 1.5295091000466308, 0.5706561372521619),
    gs(0.8660254037844386, 0.8660254037844386, 1.1826274907236072, 1.3873412469174569, 0.686541163046787),
    gs(0.9659258262890683, 0.9659258262890683, 1.1993318723919442, 1.2915140968582843, 0.7667589004081867),
    gs(1.0, 1.0, 1.204892996301348, 1.257692355051878, 0.7951070036986521),
];

/// Names of the state components, in the order of [`IbState::to_array`] (the state
/// columns of the golden CSV files).
pub const STATE_NAMES: [&str; 33] = [
    "p",
    "v",
    "g",
    "h",
    "f",
    "c",
    "cost",
    "reward",
    "he",
    "ve",
    "ge",
    "hv",
    "hg",
    "fb",
    "coc",
    "oc",
    "o0",
    "o1",
    "o2",
    "o3",
    "o4",
    "o5",
    "o6",
    "o7",
    "o8",
    "o9",
    "gs_domain",
    "gs_sys_response",
    "gs_phi_idx",
    "mc",
    "sp_rate",
    "sp_step",
    "sp_len",
];

/// The number of state components ([`STATE_NAMES`]).
pub const STATE_DIM: usize = STATE_NAMES.len();

/// `clip(x, lo, hi) = min(max(x, lo), hi)` with plain comparisons (a NaN stays NaN).
#[inline]
fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    let y = if x < lo { lo } else { x };
    if y > hi { hi } else { y }
}

/// Python's `max(a, b)`: `a` unless `b > a`.
#[inline]
fn py_max(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Python's `min(a, b)`: `a` unless `b < a`.
#[inline]
fn py_min(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// sgn as an integer: −1, 0 or +1 (0 for ±0.0).
#[inline]
fn sgn_i(x: f64) -> i32 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// The full state of the simulator after a step: the observation, the hidden Markov
/// state and the per-step derived values (SPEC §2). Field names follow the CSV columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IbState {
    /// Setpoint (load) p.
    pub p: f64,
    /// Velocity steering v.
    pub v: f64,
    /// Gain steering g.
    pub g: f64,
    /// Shift steering h.
    pub h: f64,
    /// Fatigue f (reward component).
    pub f: f64,
    /// Consumption c (reward component).
    pub c: f64,
    /// Cost of the last step: `3·f + c`.
    pub cost: f64,
    /// Unscaled reward of the last step: `−cost`.
    pub reward: f64,
    /// Effective shift.
    pub he: f64,
    /// Effective velocity.
    pub ve: f64,
    /// Effective gain.
    pub ge: f64,
    /// Fatigue latent μ_v (velocity).
    pub hv: f64,
    /// Fatigue latent μ_g (gain).
    pub hg: f64,
    /// Basic fatigue.
    pub fb: f64,
    /// This step's operational cost θ (= `o[9]`).
    pub coc: f64,
    /// Convolved operational cost.
    pub oc: f64,
    /// Operational-cost history, `o[9]` newest.
    pub o: [f64; 10],
    /// Mis-calibration domain δ, ±1.
    pub gs_domain: i32,
    /// System response ψ: +1 advantageous, −1 disadvantageous.
    pub gs_sys_response: i32,
    /// Mis-calibration direction index φ ∈ [−6, 6].
    pub gs_phi_idx: i32,
    /// Mis-calibration (= −Goldstone penalty).
    pub mc: f64,
    /// Setpoint change per step r (non-stationary mode).
    pub sp_rate: f64,
    /// Setpoint sequence step counter k (non-stationary mode).
    pub sp_step: u32,
    /// Setpoint sequence length L (non-stationary mode).
    pub sp_len: u32,
}

impl IbState {
    /// The state before the constructor's setpoint sequence and zero-action step
    /// (SPEC §4 item 2).
    fn initial(setpoint: f64) -> Self {
        IbState {
            p: setpoint,
            v: 50.0,
            g: 50.0,
            h: 50.0,
            f: 0.0,
            c: 0.0,
            cost: 0.0,
            reward: 0.0,
            he: 0.0,
            ve: 0.0,
            ge: 0.0,
            hv: 0.0,
            hg: 0.0,
            fb: 0.0,
            coc: 0.0,
            oc: 0.0,
            o: [0.0; 10],
            gs_domain: 1,
            gs_sys_response: 1,
            gs_phi_idx: 0,
            mc: 0.0,
            sp_rate: 0.0,
            sp_step: 0,
            sp_len: 0,
        }
    }

    /// The observation (p, v, g, h, f, c).
    pub fn observation(&self) -> [f64; 6] {
        [self.p, self.v, self.g, self.h, self.f, self.c]
    }

    /// The state as numbers in the order of [`STATE_NAMES`].
    pub fn to_array(&self) -> [f64; STATE_DIM] {
        let o = &self.o;
        [
            self.p,
            self.v,
            self.g,
            self.h,
            self.f,
            self.c,
            self.cost,
            self.reward,
            self.he,
            self.ve,
            self.ge,
            self.hv,
            self.hg,
            self.fb,
            self.coc,
            self.oc,
            o[0],
            o[1],
            o[2],
            o[3],
            o[4],
            o[5],
            o[6],
            o[7],
            o[8],
            o[9],
            f64::from(self.gs_domain),
            f64::from(self.gs_sys_response),
            f64::from(self.gs_phi_idx),
            self.mc,
            self.sp_rate,
            f64::from(self.sp_step),
            f64::from(self.sp_len),
        ]
    }

    /// Builds a state from numbers in the order of [`STATE_NAMES`], checked as
    /// [`IbState::validate`] does (integer components must be exact integers).
    pub fn from_slice(values: &[f64]) -> Result<Self, String> {
        if values.len() != STATE_DIM {
            return Err(format!(
                "expected {STATE_DIM} values ({}), got {}",
                STATE_NAMES.join(", "),
                values.len()
            ));
        }
        // The integer components, range-checked before the conversion.
        let int_in = |i: usize, lo: f64, hi: f64| -> Result<f64, String> {
            let x = values[i];
            if x.fract() == 0.0 && x >= lo && x <= hi {
                Ok(x)
            } else {
                Err(format!(
                    "`{}` = {x} is not an integer in {lo}..={hi}",
                    STATE_NAMES[i]
                ))
            }
        };
        let mut o = [0.0; 10];
        o.copy_from_slice(&values[16..26]);
        let state = IbState {
            p: values[0],
            v: values[1],
            g: values[2],
            h: values[3],
            f: values[4],
            c: values[5],
            cost: values[6],
            reward: values[7],
            he: values[8],
            ve: values[9],
            ge: values[10],
            hv: values[11],
            hg: values[12],
            fb: values[13],
            coc: values[14],
            oc: values[15],
            o,
            gs_domain: int_in(26, -1.0, 1.0)? as i32,
            gs_sys_response: int_in(27, -1.0, 1.0)? as i32,
            gs_phi_idx: int_in(28, -6.0, 6.0)? as i32,
            mc: values[29],
            sp_rate: values[30],
            sp_step: int_in(31, 0.0, 99.0)? as u32,
            sp_len: int_in(32, 1.0, 99.0)? as u32,
        };
        state.validate()?;
        Ok(state)
    }

    /// Checks that the state is one the simulator can continue from: every value finite,
    /// p, v, g, h in [0, 100], δ and ψ equal to ±1, φ in [−6, 6], L in 1..=99 and k in
    /// 0..=L.
    pub fn validate(&self) -> Result<(), String> {
        for (name, x) in STATE_NAMES.iter().zip(self.to_array()) {
            if !x.is_finite() {
                return Err(format!("`{name}` = {x} is not finite"));
            }
        }
        for (name, x) in STATE_NAMES.iter().zip([self.p, self.v, self.g, self.h]) {
            if !(0.0..=100.0).contains(&x) {
                return Err(format!("`{name}` = {x} is outside [0, 100]"));
            }
        }
        for (name, x) in [
            ("gs_domain", self.gs_domain),
            ("gs_sys_response", self.gs_sys_response),
        ] {
            if x != 1 && x != -1 {
                return Err(format!("`{name}` = {x} is not ±1"));
            }
        }
        if !(-GS_K..=GS_K).contains(&self.gs_phi_idx) {
            return Err(format!(
                "`gs_phi_idx` = {} is outside −6..=6",
                self.gs_phi_idx
            ));
        }
        if !(1..=99).contains(&self.sp_len) {
            return Err(format!("`sp_len` = {} is outside 1..=99", self.sp_len));
        }
        if self.sp_step > self.sp_len {
            return Err(format!(
                "`sp_step` = {} exceeds `sp_len` = {}",
                self.sp_step, self.sp_len
            ));
        }
        Ok(())
    }
}

/// The Industrial Benchmark simulator (the original `IDS` class), driven by an explicit
/// source of random draws.
#[derive(Debug, Clone, PartialEq)]
pub struct IbSim {
    state: IbState,
    stationary: bool,
    /// True until the first step has filled the whole cost history (SPEC §5.7).
    first_fill: bool,
}

impl IbSim {
    /// Constructs the simulator as the original constructor does (SPEC §4): state
    /// p = `setpoint`, v = g = h = 50, a setpoint sequence (three draws, also in
    /// stationary mode) and one full step with action (0, 0, 0).
    ///
    /// `setpoint` is not checked here; the original's range is [0, 100].
    pub fn new<D: IbDraws>(
        setpoint: f64,
        stationary: bool,
        draws: &mut D,
    ) -> Result<Self, D::Error> {
        let mut sim = IbSim {
            state: IbState::initial(setpoint),
            stationary,
            first_fill: true,
        };
        sim.new_setpoint_sequence(draws)?;
        sim.step([0.0; 3], draws)?;
        Ok(sim)
    }

    /// A simulator continuing from `state` (as after at least one step, so the cost
    /// history is taken as filled), if the state passes [`IbState::validate`].
    pub fn from_state(state: IbState, stationary: bool) -> Result<Self, String> {
        state.validate()?;
        Ok(IbSim {
            state,
            stationary,
            first_fill: false,
        })
    }

    /// The current state.
    pub fn state(&self) -> &IbState {
        &self.state
    }

    /// Whether the setpoint is stationary (constant).
    pub fn stationary(&self) -> bool {
        self.stationary
    }

    /// The observation (p, v, g, h, f, c).
    pub fn observation(&self) -> [f64; 6] {
        self.state.observation()
    }

    /// Starts a new setpoint sequence: draws L ∈ 1..=99, u₁, u₂ (SPEC §5.1).
    fn new_setpoint_sequence<D: IbDraws>(&mut self, d: &mut D) -> Result<(), D::Error> {
        let len = d.integer(IbDraw::SpLen, 1, 99)?;
        let u_rate = d.uniform(IbDraw::SpRate)?;
        let u_zero = d.uniform(IbDraw::SpZero)?;
        let s = &mut self.state;
        s.sp_len = len;
        s.sp_step = 0;
        s.sp_rate = 2.0 * u_rate - 1.0;
        if u_zero < 0.1 {
            s.sp_rate *= 0.0;
        }
        Ok(())
    }

    /// One step with the continuous action `a = (a_v, a_g, a_h)`; each component is
    /// clipped to [−1, 1] first (SPEC §5). The draws are requested in the order of
    /// SPEC §6.1; an error of the draw source aborts the step (the state is then partly
    /// updated and should be discarded).
    pub fn step<D: IbDraws>(&mut self, a: [f64; 3], d: &mut D) -> Result<(), D::Error> {
        // 5.1 Setpoint.
        if !self.stationary {
            if self.state.sp_step == self.state.sp_len {
                self.new_setpoint_sequence(d)?;
            }
            let s = &mut self.state;
            let p_new = s.p + s.sp_rate;
            // The flip test of SPEC §5.1, on the unclipped p̃, written as specified.
            #[allow(clippy::manual_range_contains)]
            let outside = p_new > 100.0 || p_new < 0.0;
            if outside {
                let u = d.uniform(IbDraw::SpFlip)?;
                let s = &mut self.state;
                if u > 0.5 {
                    s.sp_rate = -s.sp_rate;
                }
            }
            let s = &mut self.state;
            s.p = clip(p_new, 0.0, 100.0);
            s.sp_step = s.sp_step.wrapping_add(1);
        }

        // 5.2 Action.
        let s = &mut self.state;
        let a_v = clip(a[0], -1.0, 1.0);
        let a_g = clip(a[1], -1.0, 1.0);
        let a_h = clip(a[2], -1.0, 1.0);
        s.v = clip(s.v + VELOCITY_STEP * a_v, 0.0, 100.0);
        s.g = clip(s.g + GAIN_STEP * a_g, 0.0, 100.0);
        s.h = clip(s.h + SHIFT_STEP * a_h, 0.0, 100.0);
        s.he = clip(
            ((SHIFT_SCALE * s.h) / 100.0 - SETPOINT_SHIFT * s.p) - GS_BOUND,
            -GS_BOUND,
            GS_BOUND,
        );

        // 5.3 Effective action.
        let p = s.p;
        let big_a = |x: f64| (x + 101.0) - p;
        let big_b = |x: f64| (x + 1.0) + p;
        let alpha_hat = |x: f64, y: f64| (big_b(y) + 1.0) / big_a(x);
        let beta_hat = |y: f64| 1.0 / big_b(y);
        let (v, g) = (s.v, s.g);
        s.ve = (alpha_hat(v, g) - alpha_hat(100.0, 0.0))
            / (alpha_hat(0.0, 100.0) - alpha_hat(100.0, 0.0));
        s.ge = (beta_hat(g) - beta_hat(100.0)) / (beta_hat(0.0) - beta_hat(100.0));
        let (ve, ge) = (s.ve, s.ge);

        // 5.4 Fatigue noise.
        let x_g = d.exponential(IbDraw::ExpG, 0.1)?;
        let x_v = d.exponential(IbDraw::ExpV, 0.1)?;
        let u_g = d.uniform(IbDraw::UnifG)?;
        let u_v = d.uniform(IbDraw::UnifV)?;
        let b_g = d.bernoulli(IbDraw::BernG, clip(ge, 0.001, 0.999))?;
        let b_v = d.bernoulli(IbDraw::BernV, clip(ve, 0.001, 0.999))?;
        let b_g = if b_g { 1.0 } else { 0.0 };
        let b_v = if b_v { 1.0 } else { 0.0 };
        let mut n_g = 2.0 * (1.0 / (1.0 + (-x_g).exp()) - 0.5);
        n_g += (((1.0 - n_g) * u_g) * b_g) * ge;
        let mut n_v = 2.0 * (1.0 / (1.0 + (-x_v).exp()) - 0.5);
        n_v += (((1.0 - n_v) * u_v) * b_v) * ve;

        // 5.5 Fatigue latents.
        let latent = |e: f64, mu: f64, n: f64| -> f64 {
            if e <= 0.05 {
                e
            } else if mu >= 1.2 {
                py_min(5.0, 1.1 * mu)
            } else {
                0.9 * mu + n / 3.0
            }
        };
        let s = &mut self.state;
        s.hg = latent(ge, s.hg, n_g);
        s.hv = latent(ve, s.hv, n_v);

        // 5.6 Fatigue.
        let alpha = if py_max(s.hv, s.hg) == 5.0 {
            let y = d.normal(IbDraw::AlphaNormal, 2.4, 0.4)?;
            1.0 / (1.0 + (-y).exp())
        } else {
            py_max(n_v, n_g)
        };
        let s = &mut self.state;
        // pow(g, 2.0) must stay a libm call (SPEC §10.4): LLVM folds powf(x, 2.0) to x*x.
        let g2 = s.g.powf(black_box(2.0));
        s.fb = py_max(0.0, 30000.0 / ((5.0 * s.v) + 100.0) - 0.01 * g2);
        s.f = (s.fb * (1.0 + 2.0 * alpha)) / 3.0;

        // 5.7 Operational cost and its convolution.
        let theta = ((((2.0 * s.p) + (2.5 * s.g)) + (4.0 * s.v)) / 100.0).exp();
        s.coc = theta;
        if self.first_fill {
            s.o = [theta; 10];
            self.first_fill = false;
        } else {
            s.o.copy_within(1.., 0);
            s.o[9] = theta;
        }
        let mut acc = 0.0;
        for (o, w) in s.o.iter().zip(CONV_WEIGHTS.iter()) {
            acc += o * w;
        }
        s.oc = acc;

        // 5.8 Mis-calibration transition and 5.9 penalty.
        let x = s.he;
        goldstone_transition(s, x);
        s.mc = -goldstone_penalty(s.gs_phi_idx, x);

        // 5.10 Consumption, cost, reward.
        let n = d.std_normal(IbDraw::ConsNormal)?;
        let s = &mut self.state;
        let c_hat = s.oc - MISCAL_WEIGHT * (s.mc - 1.0);
        s.c = c_hat - n * (1.0 + 0.005 * c_hat);
        s.cost = (FATIGUE_WEIGHT * s.f) + (CONSUMPTION_WEIGHT * s.c);
        s.reward = -s.cost;
        Ok(())
    }
}

/// The mis-calibration (δ, φ, ψ) transition for the effective shift `x` (SPEC §5.8).
fn goldstone_transition(s: &mut IbState, x: f64) {
    let inside = x.abs() <= SAFE_ZONE;
    let mut domain = if inside { s.gs_domain } else { sgn_i(x) };
    if domain != s.gs_domain {
        s.gs_sys_response = 1;
    }
    let phi = s.gs_phi_idx;
    let step = if inside {
        -phi.signum()
    } else if phi == -domain * GS_K {
        0
    } else {
        s.gs_sys_response * sgn_i(x)
    };
    let mut phi = phi + step;
    if phi.abs() >= GS_K {
        s.gs_sys_response = -1;
        phi = 2 * GS_K - (phi + 4 * GS_K).rem_euclid(4 * GS_K);
    }
    if phi == 0 && inside {
        domain = 1;
        phi = 0;
        s.gs_sys_response = 1;
    }
    s.gs_domain = domain;
    s.gs_phi_idx = phi;
}

/// The Goldstone penalty P for direction index `phi` at position `x` (SPEC §5.9).
fn goldstone_penalty(phi: i32, x: f64) -> f64 {
    let row = &GS_TABLE[(phi + GS_K) as usize];
    let o = row.o.abs();
    let m = row.m.abs();
    let t = if x.abs() <= o {
        (x * m) / o
    } else {
        let sign = if x > 0.0 { 1.0 } else { -1.0 };
        sign * (m + row.k * (x.abs() - o).powf(row.e))
    };
    let q = t * t;
    ((-NLGP_A) * q + NLGP_B * (q * q)) + (NLGP_KAPPA * row.s) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_have_the_spec_bits() {
        let m = ((15.0_f64 / 180.0) * std::f64::consts::PI).sin();
        assert_eq!(m.to_bits(), MAX_REQUIRED_STEP.to_bits());
        assert_eq!((MAX_REQUIRED_STEP / 2.0).to_bits(), SAFE_ZONE.to_bits());
        let h = ((MAX_REQUIRED_STEP / 0.9) * 100.0) / SHIFT_SCALE;
        assert_eq!(h.to_bits(), SHIFT_STEP.to_bits());
        assert_eq!(SHIFT_STEP, 5.751534335611572);
        assert_eq!(2.0 * 1.5 + 100.0 * 0.02, SHIFT_SCALE);
        assert_eq!(NLGP_A.to_bits(), 0x3fe2_b78e_1d2c_4a8e);
        assert_eq!(NLGP_B.to_bits(), 0x3fd2_b78e_1d2c_4a8e);
        assert_eq!(NLGP_KAPPA.to_bits(), 0xbfe4_6062_6f4d_71b5);
    }

    #[test]
    fn goldstone_phi_wraps_as_specified() {
        let mut s = IbState::initial(50.0);
        // Outside the safe zone with ψ = +1 and x > 0, φ counts up to 6 and then folds.
        for expected in [1, 2, 3, 4, 5, 6] {
            goldstone_transition(&mut s, 1.0);
            assert_eq!(s.gs_phi_idx, expected);
        }
        assert_eq!(s.gs_sys_response, -1);
        goldstone_transition(&mut s, 1.0);
        assert_eq!(s.gs_phi_idx, 5);
        // Inside the safe zone φ returns to 0 and then resets the domain and response.
        for _ in 0..5 {
            goldstone_transition(&mut s, 0.0);
        }
        assert_eq!((s.gs_phi_idx, s.gs_domain, s.gs_sys_response), (0, 1, 1));
    }

    #[test]
    fn penalty_at_zero_is_positive_zero() {
        for phi in -6..=6 {
            let p = goldstone_penalty(phi, 0.0);
            assert_eq!(p.to_bits(), 0.0_f64.to_bits(), "phi {phi}");
        }
        // Minimum of the j = 6 row at its optimum radius is about −1.
        assert!((goldstone_penalty(6, 1.0) + 1.0).abs() < 1e-9);
    }

    #[test]
    fn state_round_trips_and_is_checked() {
        let mut s = IbState::initial(30.0);
        s.sp_len = 7;
        s.sp_step = 3;
        s.gs_phi_idx = -4;
        let back = IbState::from_slice(&s.to_array()).unwrap();
        assert_eq!(back, s);
        let mut bad = s.to_array();
        bad[28] = 7.0;
        assert!(IbState::from_slice(&bad).is_err());
        bad[28] = 0.5;
        assert!(IbState::from_slice(&bad).is_err());
        let mut bad = s.to_array();
        bad[1] = f64::NAN;
        assert!(IbState::from_slice(&bad).is_err());
        assert!(IbState::from_slice(&s.to_array()[..5]).is_err());
        let mut bad = s;
        bad.sp_step = 8;
        assert!(IbSim::from_state(bad, false).is_err());
        bad.sp_step = 7;
        bad.gs_sys_response = 0;
        assert!(IbSim::from_state(bad, false).is_err());
        assert!(IbSim::from_state(s, false).is_ok());
    }
}
