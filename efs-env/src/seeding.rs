//! numpy-compatible seeding: `SeedSequence` → `PCG64` → the uniform draws of Gymnasium's resets.
//!
//! Gymnasium gives every environment a `numpy.random.Generator(PCG64(SeedSequence(seed)))`.
//! This module reproduces that chain bit for bit (SPEC §0.2), so that `reset(seed=s)` of a
//! native environment starts from exactly the state Gymnasium starts from.

/// The number of 32-bit words in numpy's `SeedSequence` entropy pool.
const POOL_SIZE: usize = 4;
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
/// The PCG64 128-bit LCG multiplier.
const PCG_MULT: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// The numpy `SeedSequence` hash: mutates the running hash constant `h`.
fn hashmix(value: u32, h: &mut u32) -> u32 {
    let mut v = value ^ *h;
    *h = h.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*h);
    v ^ (v >> 16)
}

/// The numpy `SeedSequence` mixing function.
fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> 16)
}

/// Splits a non-negative integer into 32-bit words, least significant first, the way numpy
/// coerces a seed to its entropy array (`0` gives `[0]`).
pub fn seed_words_u128(seed: u128) -> Vec<u32> {
    let mut words = Vec::with_capacity(4);
    let mut s = seed;
    loop {
        words.push(s as u32);
        s >>= 32;
        if s == 0 {
            break;
        }
    }
    words
}

/// Parses a non-negative decimal integer of any size into 32-bit words, least significant
/// first (numpy's entropy array for that seed). Returns `None` for anything that is not a
/// plain string of ASCII digits (signs, blanks and empty strings included).
pub fn seed_words_decimal(text: &str) -> Option<Vec<u32>> {
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let mut words: Vec<u32> = vec![0];
    for b in text.bytes() {
        let mut carry = u64::from(b - b'0');
        for w in words.iter_mut() {
            let t = u64::from(*w) * 10 + carry;
            *w = t as u32;
            carry = t >> 32;
        }
        if carry != 0 {
            words.push(carry as u32);
        }
    }
    while words.len() > 1 && words.last() == Some(&0) {
        words.pop();
    }
    Some(words)
}

/// numpy's `SeedSequence` (without spawn keys): the mixed 4-word entropy pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

impl SeedSequence {
    /// `SeedSequence(seed)` for an integer seed.
    pub fn new(seed: u128) -> Self {
        Self::from_words(&seed_words_u128(seed))
    }

    /// `SeedSequence` of an entropy array given as 32-bit words, least significant first.
    /// An empty slice is treated as the single word `[0]`.
    pub fn from_words(entropy: &[u32]) -> Self {
        let entropy: &[u32] = if entropy.is_empty() { &[0] } else { entropy };
        let mut h = INIT_A;
        let mut pool = [0u32; POOL_SIZE];
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut h);
        }
        for src in 0..POOL_SIZE {
            for dst in 0..POOL_SIZE {
                if src != dst {
                    let hashed = hashmix(pool[src], &mut h);
                    pool[dst] = mix(pool[dst], hashed);
                }
            }
        }
        for &extra in entropy.iter().skip(POOL_SIZE) {
            for slot in pool.iter_mut() {
                let hashed = hashmix(extra, &mut h);
                *slot = mix(*slot, hashed);
            }
        }
        Self { pool }
    }

    /// The mixed entropy pool.
    pub fn pool(&self) -> [u32; POOL_SIZE] {
        self.pool
    }

    /// `generate_state(n_words, uint32)`.
    pub fn generate_state_u32(&self, n_words: usize) -> Vec<u32> {
        let mut h = INIT_B;
        (0..n_words)
            .map(|j| {
                let mut v = self.pool[j % POOL_SIZE] ^ h;
                h = h.wrapping_mul(MULT_B);
                v = v.wrapping_mul(h);
                v ^ (v >> 16)
            })
            .collect()
    }

    /// `generate_state(n, uint64)`: pairs of 32-bit words, low word first.
    pub fn generate_state_u64(&self, n: usize) -> Vec<u64> {
        self.generate_state_u32(2 * n)
            .chunks_exact(2)
            .map(|w| u64::from(w[0]) | (u64::from(w[1]) << 32))
            .collect()
    }
}

/// numpy's `PCG64` bit generator (XSL-RR 128/64), with the `Generator` methods the
/// classic-control resets use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
}

impl Pcg64 {
    /// `PCG64(SeedSequence(seed))`, i.e. `numpy.random.default_rng(seed)`.
    pub fn from_seed(seed: u128) -> Self {
        Self::from_seed_sequence(&SeedSequence::new(seed))
    }

    /// `PCG64(SeedSequence(entropy))` for an entropy array of 32-bit words, least significant
    /// first (use [`seed_words_decimal`] for seeds of any size).
    pub fn from_seed_words(entropy: &[u32]) -> Self {
        Self::from_seed_sequence(&SeedSequence::from_words(entropy))
    }

    /// `PCG64(seed_sequence)`.
    pub fn from_seed_sequence(seq: &SeedSequence) -> Self {
        let u = seq.generate_state_u64(4);
        let initstate = (u128::from(u[0]) << 64) | u128::from(u[1]);
        let initseq = (u128::from(u[2]) << 64) | u128::from(u[3]);
        Self::from_state_and_sequence(initstate, initseq)
    }

    /// PCG's `srandom(initstate, initseq)`.
    pub fn from_state_and_sequence(initstate: u128, initseq: u128) -> Self {
        let mut rng = Self {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        rng.advance_one();
        rng.state = rng.state.wrapping_add(initstate);
        rng.advance_one();
        rng
    }

    fn advance_one(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next raw 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.advance_one();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        (hi ^ lo).rotate_right((self.state >> 122) as u32)
    }

    /// The next double in `[0, 1)`: `(next_u64 >> 11) · 2⁻⁵³` (numpy's `random()`).
    pub fn next_double(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// numpy's `Generator.uniform(low, high)`: `low + (high - low) · next_double`, with the
    /// range computed at run time.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let range = high - low;
        low + range * self.next_double()
    }
}

/// Checks reset bounds the way Gymnasium's `maybe_parse_reset_bounds` and numpy's `uniform`
/// do: `low > high` is an error, and so is a range that is not finite. Returns the bounds to
/// use, falling back to the defaults where an option is absent.
pub fn reset_bounds(
    low: Option<f64>,
    high: Option<f64>,
    default_low: f64,
    default_high: f64,
) -> Result<(f64, f64), super::EnvError> {
    let l = low.unwrap_or(default_low);
    let h = high.unwrap_or(default_high);
    if l > h {
        return Err(super::EnvError::BadOption(format!(
            "reset lower bound ({l}) must not exceed the upper bound ({h})"
        )));
    }
    if !(h - l).is_finite() {
        return Err(super::EnvError::BadOption(format!(
            "reset bounds [{l}, {h}] do not give a finite range"
        )));
    }
    Ok((l, h))
}

/// A fresh generator seeded from OS entropy, for `reset(None)` on a never-seeded environment
/// (Gymnasium does the same; the stream is not reproducible).
pub fn entropy_rng() -> Pcg64 {
    use std::collections::hash_map::RandomState;
    use std::hash::{BuildHasher, Hasher};
    let mut words = Vec::with_capacity(4);
    for i in 0..2u64 {
        let mut hasher = RandomState::new().build_hasher();
        hasher.write_u64(i);
        let v = hasher.finish();
        words.push(v as u32);
        words.push((v >> 32) as u32);
    }
    Pcg64::from_seed_words(&words)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_words() {
        assert_eq!(seed_words_decimal("0"), Some(vec![0]));
        assert_eq!(seed_words_decimal("4294967296"), Some(vec![0, 1]));
        assert_eq!(
            seed_words_decimal("18446744073709551616"),
            Some(vec![0, 0, 1])
        );
        assert_eq!(
            seed_words_decimal("1000000000000000000000000000000"),
            Some(seed_words_u128(1_000_000_000_000_000_000_000_000_000_000))
        );
        assert_eq!(seed_words_decimal("007"), Some(vec![7]));
        assert_eq!(seed_words_decimal(""), None);
        assert_eq!(seed_words_decimal("-1"), None);
        assert_eq!(seed_words_decimal("1.0"), None);
        assert_eq!(seed_words_u128(0), vec![0]);
        assert_eq!(seed_words_u128(u64::MAX as u128), vec![u32::MAX, u32::MAX]);
    }

    #[test]
    fn bounds_checks() {
        assert_eq!(reset_bounds(None, None, -0.05, 0.05), Ok((-0.05, 0.05)));
        assert_eq!(
            reset_bounds(Some(-0.2), None, -0.05, 0.05),
            Ok((-0.2, 0.05))
        );
        assert_eq!(
            reset_bounds(Some(0.3), Some(0.3), -0.05, 0.05),
            Ok((0.3, 0.3))
        );
        assert!(reset_bounds(Some(0.3), None, -0.05, 0.05).is_err());
        assert!(reset_bounds(Some(f64::NEG_INFINITY), None, -0.05, 0.05).is_err());
        assert!(reset_bounds(Some(f64::NAN), None, -0.05, 0.05).is_err());
    }

    #[test]
    fn entropy_rngs_differ() {
        assert_ne!(entropy_rng(), entropy_rng());
    }

    /// Every row of `vectors/rng_vectors.csv`: raw outputs, doubles and the three reset
    /// uniforms, bit for bit.
    #[test]
    fn rng_vectors() {
        let path = crate::reference::classic_reference_dir()
            .unwrap()
            .join("vectors/rng_vectors.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "seed,k,raw_u64_hex,next_double,cartpole_uniform,mountaincar_uniform,acrobot_uniform_f32"
        );
        // One generator per column and seed, each drawing in row order.
        let mut current: Option<(String, [Pcg64; 5])> = None;
        let mut rows = 0;
        let mut seeds = 0;
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), 7, "{line}");
            if current.as_ref().map(|c| c.0.as_str()) != Some(f[0]) {
                let words = seed_words_decimal(f[0]).unwrap();
                let rng = Pcg64::from_seed_words(&words);
                if let Ok(s) = f[0].parse::<u128>() {
                    assert_eq!(Pcg64::from_seed(s), rng);
                }
                current = Some((f[0].to_string(), [rng; 5]));
                seeds += 1;
            }
            let gens = &mut current.as_mut().unwrap().1;
            let raw = u64::from_str_radix(f[2], 16).unwrap();
            assert_eq!(gens[0].next_u64(), raw, "{line}");
            let d: f64 = f[3].parse().unwrap();
            assert_eq!(gens[1].next_double().to_bits(), d.to_bits(), "{line}");
            let cp: f64 = f[4].parse().unwrap();
            assert_eq!(
                gens[2].uniform(-0.05, 0.05).to_bits(),
                cp.to_bits(),
                "{line}"
            );
            let mc: f64 = f[5].parse().unwrap();
            assert_eq!(
                gens[3].uniform(-0.6, -0.4).to_bits(),
                mc.to_bits(),
                "{line}"
            );
            // The Acrobot column is f32(uniform(-0.1, 0.1)).
            let ac: f32 = f[6].parse().unwrap();
            let u = gens[4].uniform(-0.1, 0.1) as f32;
            assert_eq!(u.to_bits(), ac.to_bits(), "{line}");
            rows += 1;
        }
        assert_eq!(rows, 104);
        assert_eq!(seeds, 13);
    }
}
