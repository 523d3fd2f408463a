//! The 19 protected operators: the single source of their names, arities, display symbols
//! and semantics.
//!
//! The evaluator calls [`Op::apply1`] / [`Op::apply2`] (or the slice versions), and every code
//! generator reads [`Op::info`] to emit the same computation. The semantics are algorithms in
//! plain IEEE-754 arithmetic (+, -, *, /, `sqrt`, comparisons, bit manipulation, and the exact
//! `fmod`), so generated Rust, C and Python reproduce them bit for bit on any IEEE-754 target
//! with any C library: the transcendental operators (`sin`, `cos`, `exp` in `logistic`, the
//! logarithms, `cbrt`) are [`portable64`]'s (binary64) and [`portable32`]'s (binary32)
//! transcriptions of fdlibm / FreeBSD msun, never the platform libm, whose results differ in
//! the last bit between glibc, musl, newlib, picolibc, MSVC and Apple.
//!
//! Every operator exists in two precisions: binary64 ([`Op::apply1`], the policy file's
//! precision) and binary32 ([`Op::apply1_f32`], for controllers on single-precision FPUs),
//! where every operation, constant and coefficient is binary32.

use std::fmt;
use std::str::FromStr;

mod lanes;
pub mod portable32;
pub mod portable64;

pub use portable64::cbrt;

/// The source text of [`portable64`]: the Rust backend pastes the functions a controller
/// needs from it, so generated Rust runs exactly the interpreter's code.
pub const PORTABLE64_SOURCE: &str = include_str!("portable64.rs");

/// The source text of [`portable32`] (see [`PORTABLE64_SOURCE`]).
pub const PORTABLE32_SOURCE: &str = include_str!("portable32.rs");

/// The arithmetic a policy is evaluated in. Policy files are always binary64; binary32 rounds
/// every constant and coefficient to the nearest `f32` once and computes every operation in
/// binary32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// IEEE-754 binary64 (`double`, `f64`).
    #[default]
    F64,
    /// IEEE-754 binary32 (`float`, `f32`).
    F32,
}

impl Precision {
    /// `f64` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a precision name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown precision `{0}` (known: f64, f32)")]
pub struct UnknownPrecision(pub String);

impl FromStr for Precision {
    type Err = UnknownPrecision;
    fn from_str(s: &str) -> Result<Precision, UnknownPrecision> {
        match s {
            "f64" => Ok(Precision::F64),
            "f32" => Ok(Precision::F32),
            _ => Err(UnknownPrecision(s.to_owned())),
        }
    }
}

/// Below this magnitude a divisor or a logarithm's argument is treated as zero.
pub const PROTECT_EPS: f64 = 1e-6;

/// [`PROTECT_EPS`] rounded to binary32 (`1e-6f32`, 0x358637bd), the threshold in binary32.
pub const PROTECT_EPS_F32: f32 = 1e-6;

/// How an operator is written in infix notation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Notation {
    /// A left-associative binary infix operator such as `a + b`, with its precedence.
    Infix(Precedence),
    /// A prefix operator such as `-a`.
    Prefix,
    /// A function call such as `sin(a)` or `max(a, b)`.
    Call,
}

/// Binding strength in the infix syntax, weakest first. Printers decide parentheses from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Precedence {
    /// `+` and `-`.
    Additive,
    /// `*`, `/` and `%`.
    Multiplicative,
    /// Prefix `-` (and negative literals).
    Prefix,
    /// Variables, literals, calls and parenthesised expressions.
    Atom,
}

/// Static description of an operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OpInfo {
    /// The operator's name in policy files, the parser and the CLI (`sqrt_abs`).
    pub name: &'static str,
    /// Number of arguments: 1 or 2.
    pub arity: usize,
    /// The symbol shown to people: `+` for infix/prefix operators, the name for calls.
    pub symbol: &'static str,
    /// How it is written in infix notation.
    pub notation: Notation,
    /// A one-line definition, for documentation and generated-code comments.
    pub doc: &'static str,
}

/// One of the 19 operators EFS composes features from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Op {
    /// `a + b`.
    Add,
    /// `a - b`.
    Sub,
    /// `a * b`.
    Mul,
    /// Protected division: `a` if `|b| < 1e-6`, else `a / b`.
    Div,
    /// Protected floored remainder (Python's `%`), divisor 1 if `|b| < 1e-6`.
    Mod,
    /// `b` if `b > a`, else `a`.
    Max,
    /// `b` if `b < a`, else `a`.
    Min,
    /// `-a`.
    Neg,
    /// `1 / (1 + exp(-a))`.
    Logistic,
    /// Protected base-2 logarithm of `|a|`.
    Log2,
    /// Protected natural logarithm of `|a|`.
    Ln,
    /// Protected base-10 logarithm of `|a|`.
    Log10,
    /// `sqrt(|a|)`.
    SqrtAbs,
    /// `a * a * a`.
    Cube,
    /// `a * a`.
    Square,
    /// Real cube root.
    Cbrt,
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// `|a|`.
    Abs,
}

use Notation::{Call, Infix, Prefix};
use Precedence::{Additive, Multiplicative};

impl Op {
    /// All 19 operators, binary first, in the canonical order used for operator-set
    /// chromosomes and files.
    pub const ALL: [Op; 19] = [
        Op::Add,
        Op::Sub,
        Op::Mul,
        Op::Div,
        Op::Mod,
        Op::Max,
        Op::Min,
        Op::Neg,
        Op::Logistic,
        Op::Log2,
        Op::Ln,
        Op::Log10,
        Op::SqrtAbs,
        Op::Cube,
        Op::Square,
        Op::Cbrt,
        Op::Sin,
        Op::Cos,
        Op::Abs,
    ];

    /// The operator's static description.
    pub const fn info(self) -> OpInfo {
        const fn i(
            name: &'static str,
            arity: usize,
            symbol: &'static str,
            notation: Notation,
            doc: &'static str,
        ) -> OpInfo {
            OpInfo {
                name,
                arity,
                symbol,
                notation,
                doc,
            }
        }
        match self {
            Op::Add => i("add", 2, "+", Infix(Additive), "a + b"),
            Op::Sub => i("sub", 2, "-", Infix(Additive), "a - b"),
            Op::Mul => i("mul", 2, "*", Infix(Multiplicative), "a * b"),
            Op::Div => i(
                "div",
                2,
                "/",
                Infix(Multiplicative),
                "a if |b| < 1e-6 else a / b",
            ),
            Op::Mod => i(
                "mod",
                2,
                "%",
                Infix(Multiplicative),
                "floored remainder of a by (1 if |b| < 1e-6 else b), as Python's %",
            ),
            Op::Max => i("max", 2, "max", Call, "b if b > a else a"),
            Op::Min => i("min", 2, "min", Call, "b if b < a else a"),
            Op::Neg => i("neg", 1, "-", Prefix, "-a"),
            Op::Logistic => i("logistic", 1, "logistic", Call, "1 / (1 + exp(-a))"),
            Op::Log2 => i("log2", 1, "log2", Call, "0 if |a| < 1e-6 else log2(|a|)"),
            Op::Ln => i("ln", 1, "ln", Call, "0 if |a| < 1e-6 else ln(|a|)"),
            Op::Log10 => i("log10", 1, "log10", Call, "0 if |a| < 1e-6 else log10(|a|)"),
            Op::SqrtAbs => i("sqrt_abs", 1, "sqrt_abs", Call, "sqrt(|a|)"),
            Op::Cube => i("cube", 1, "cube", Call, "a * a * a"),
            Op::Square => i("square", 1, "square", Call, "a * a"),
            Op::Cbrt => i("cbrt", 1, "cbrt", Call, "real cube root of a"),
            Op::Sin => i("sin", 1, "sin", Call, "sin(a)"),
            Op::Cos => i("cos", 1, "cos", Call, "cos(a)"),
            Op::Abs => i("abs", 1, "abs", Call, "|a|"),
        }
    }

    /// The operator's name (`sqrt_abs`).
    pub const fn name(self) -> &'static str {
        self.info().name
    }

    /// Number of arguments (1 or 2).
    pub const fn arity(self) -> usize {
        self.info().arity
    }

    /// Position in [`Op::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Looks an operator up by name.
    pub fn from_name(name: &str) -> Option<Op> {
        Op::ALL.into_iter().find(|op| op.name() == name)
    }

    /// Applies a unary operator. Binary operators get `a` for both arguments' absence:
    /// callers must respect [`Op::arity`]; this returns NaN for a binary operator.
    #[inline]
    pub fn apply1(self, a: f64) -> f64 {
        match self {
            Op::Neg => -a,
            Op::Logistic => logistic(a),
            Op::Log2 => protected_log2(a),
            Op::Ln => protected_ln(a),
            Op::Log10 => protected_log10(a),
            Op::SqrtAbs => a.abs().sqrt(),
            Op::Cube => a * a * a,
            Op::Square => a * a,
            Op::Cbrt => cbrt(a),
            Op::Sin => portable64::sin(a),
            Op::Cos => portable64::cos(a),
            Op::Abs => a.abs(),
            Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Mod | Op::Max | Op::Min => f64::NAN,
        }
    }

    /// [`Op::apply1`] in binary32: every operation rounds to `f32`, the transcendental
    /// operators are [`portable32`]'s.
    #[inline]
    pub fn apply1_f32(self, a: f32) -> f32 {
        match self {
            Op::Neg => -a,
            Op::Logistic => logistic_f32(a),
            Op::Log2 => protected_log2_f32(a),
            Op::Ln => protected_ln_f32(a),
            Op::Log10 => protected_log10_f32(a),
            Op::SqrtAbs => a.abs().sqrt(),
            Op::Cube => a * a * a,
            Op::Square => a * a,
            Op::Cbrt => portable32::cbrtf(a),
            Op::Sin => portable32::sinf(a),
            Op::Cos => portable32::cosf(a),
            Op::Abs => a.abs(),
            Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Mod | Op::Max | Op::Min => f32::NAN,
        }
    }

    /// [`Op::apply2`] in binary32.
    #[inline]
    pub fn apply2_f32(self, a: f32, b: f32) -> f32 {
        match self {
            Op::Add => a + b,
            Op::Sub => a - b,
            Op::Mul => a * b,
            Op::Div => protected_div_f32(a, b),
            Op::Mod => protected_mod_f32(a, b),
            Op::Max => max_f32(a, b),
            Op::Min => min_f32(a, b),
            _ => f32::NAN,
        }
    }

    /// Applies a binary operator. Returns NaN for a unary operator (see [`Op::apply1`]).
    #[inline]
    pub fn apply2(self, a: f64, b: f64) -> f64 {
        match self {
            Op::Add => a + b,
            Op::Sub => a - b,
            Op::Mul => a * b,
            Op::Div => protected_div(a, b),
            Op::Mod => protected_mod(a, b),
            Op::Max => max(a, b),
            Op::Min => min(a, b),
            _ => f64::NAN,
        }
    }

    /// Applies a unary operator element-wise: `out[i] = op(a[i])`.
    ///
    /// One `match` per call, then a tight loop the compiler can vectorise.
    #[track_caller]
    pub fn apply1_slice(self, a: &[f64], out: &mut [f64]) {
        assert_eq!(a.len(), out.len(), "apply1_slice: length mismatch");
        macro_rules! map {
            ($f:expr) => {
                for (o, &x) in out.iter_mut().zip(a) {
                    *o = $f(x);
                }
            };
        }
        match self {
            Op::Neg => map!(|x: f64| -x),
            Op::Logistic => map!(logistic),
            Op::Log2 => lanes::protected_log_slice(lanes::Log::Log2, a, out),
            Op::Ln => lanes::protected_log_slice(lanes::Log::Ln, a, out),
            Op::Log10 => lanes::protected_log_slice(lanes::Log::Log10, a, out),
            Op::SqrtAbs => map!(|x: f64| x.abs().sqrt()),
            Op::Cube => map!(|x: f64| x * x * x),
            Op::Square => map!(|x: f64| x * x),
            Op::Cbrt => map!(cbrt),
            Op::Sin => map!(portable64::sin),
            Op::Cos => map!(portable64::cos),
            Op::Abs => map!(f64::abs),
            _ => out.fill(f64::NAN),
        }
    }

    /// Applies a unary operator element-wise into a new vector (no zero-filling first).
    pub fn apply1_vec(self, a: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(a.len());
        // Extending from an exact-size iterator writes each element once (no zero-fill).
        macro_rules! map {
            ($f:expr) => {
                out.extend(a.iter().map(|&x| $f(x)))
            };
        }
        let log = |log: lanes::Log| {
            let mut out = vec![0.0; a.len()];
            lanes::protected_log_slice(log, a, &mut out);
            out
        };
        match self {
            Op::Neg => map!(|x: f64| -x),
            Op::Logistic => map!(logistic),
            Op::Log2 => return log(lanes::Log::Log2),
            Op::Ln => return log(lanes::Log::Ln),
            Op::Log10 => return log(lanes::Log::Log10),
            Op::SqrtAbs => map!(|x: f64| x.abs().sqrt()),
            Op::Cube => map!(|x: f64| x * x * x),
            Op::Square => map!(|x: f64| x * x),
            Op::Cbrt => map!(cbrt),
            Op::Sin => map!(portable64::sin),
            Op::Cos => map!(portable64::cos),
            Op::Abs => map!(f64::abs),
            _ => out.resize(a.len(), f64::NAN),
        }
        out
    }

    /// Applies a binary operator element-wise into a new vector.
    ///
    /// # Panics
    /// If the inputs differ in length.
    #[track_caller]
    pub fn apply2_vec(self, a: &[f64], b: &[f64]) -> Vec<f64> {
        assert_eq!(a.len(), b.len(), "apply2_vec: length mismatch");
        let mut out = Vec::with_capacity(a.len());
        macro_rules! zip {
            ($f:expr) => {
                out.extend(a.iter().zip(b).map(|(&x, &y)| $f(x, y)))
            };
        }
        match self {
            Op::Add => zip!(|x: f64, y: f64| x + y),
            Op::Sub => zip!(|x: f64, y: f64| x - y),
            Op::Mul => zip!(|x: f64, y: f64| x * y),
            Op::Div => zip!(protected_div),
            Op::Mod => zip!(protected_mod),
            Op::Max => zip!(max),
            Op::Min => zip!(min),
            _ => out.resize(a.len(), f64::NAN),
        }
        out
    }

    /// Applies a binary operator element-wise: `out[i] = op(a[i], b[i])`.
    #[track_caller]
    pub fn apply2_slice(self, a: &[f64], b: &[f64], out: &mut [f64]) {
        assert!(
            a.len() == out.len() && b.len() == out.len(),
            "apply2_slice: length mismatch"
        );
        macro_rules! zip {
            ($f:expr) => {
                for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
                    *o = $f(x, y);
                }
            };
        }
        match self {
            Op::Add => zip!(|x: f64, y: f64| x + y),
            Op::Sub => zip!(|x: f64, y: f64| x - y),
            Op::Mul => zip!(|x: f64, y: f64| x * y),
            Op::Div => zip!(protected_div),
            Op::Mod => zip!(protected_mod),
            Op::Max => zip!(max),
            Op::Min => zip!(min),
            _ => out.fill(f64::NAN),
        }
    }
}

impl fmt::Display for Op {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing an operator name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown operator `{0}` (known: {names})", names = all_names())]
pub struct UnknownOp(pub String);

/// The 19 names, comma-separated, for error messages.
pub fn all_names() -> String {
    Op::ALL.map(Op::name).join(", ")
}

impl FromStr for Op {
    type Err = UnknownOp;
    fn from_str(s: &str) -> Result<Op, UnknownOp> {
        Op::from_name(s).ok_or_else(|| UnknownOp(s.to_owned()))
    }
}

/// `a` if `|b| < 1e-6`, else `a / b`.
#[inline]
pub fn protected_div(a: f64, b: f64) -> f64 {
    if b.abs() < PROTECT_EPS { a } else { a / b }
}

/// Floored remainder with a protected divisor, exactly as CPython computes `a % d`
/// (`float_rem` in `Objects/floatobject.c`), with `d = 1` when `|b| < 1e-6`.
#[inline]
pub fn protected_mod(a: f64, b: f64) -> f64 {
    let d = if b.abs() < PROTECT_EPS { 1.0 } else { b };
    // Rust's `%` on f64 is C's fmod (truncated remainder, exact).
    let mut r = a % d;
    if r != 0.0 {
        if (r < 0.0) != (d < 0.0) {
            r += d;
        }
    } else {
        r = 0.0f64.copysign(d);
    }
    r
}

/// `0` if `|a| < 1e-6`, else `ln |a|`.
#[inline]
pub fn protected_ln(a: f64) -> f64 {
    let m = a.abs();
    if m < PROTECT_EPS {
        0.0
    } else {
        portable64::ln(m)
    }
}

/// `0` if `|a| < 1e-6`, else `log2 |a|`.
#[inline]
pub fn protected_log2(a: f64) -> f64 {
    let m = a.abs();
    if m < PROTECT_EPS {
        0.0
    } else {
        portable64::log2(m)
    }
}

/// `0` if `|a| < 1e-6`, else `log10 |a|`.
#[inline]
pub fn protected_log10(a: f64) -> f64 {
    let m = a.abs();
    if m < PROTECT_EPS {
        0.0
    } else {
        portable64::log10(m)
    }
}

/// `1 / (1 + exp(-a))`.
#[inline]
pub fn logistic(a: f64) -> f64 {
    1.0 / (1.0 + portable64::exp(-a))
}

/// `b` if `b > a`, else `a` (NaN in `b` never wins; NaN in `a` is kept).
#[inline]
pub fn max(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// `b` if `b < a`, else `a` (NaN in `b` never wins; NaN in `a` is kept).
#[inline]
pub fn min(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// [`protected_div`] in binary32 (threshold [`PROTECT_EPS_F32`]).
#[inline]
pub fn protected_div_f32(a: f32, b: f32) -> f32 {
    if b.abs() < PROTECT_EPS_F32 { a } else { a / b }
}

/// [`protected_mod`] in binary32: `fmodf` is exact, the correction `r + d` rounds to `f32`.
#[inline]
pub fn protected_mod_f32(a: f32, b: f32) -> f32 {
    let d = if b.abs() < PROTECT_EPS_F32 { 1.0 } else { b };
    let mut r = a % d;
    if r != 0.0 {
        if (r < 0.0) != (d < 0.0) {
            r += d;
        }
    } else {
        r = 0.0f32.copysign(d);
    }
    r
}

/// [`protected_ln`] in binary32.
#[inline]
pub fn protected_ln_f32(a: f32) -> f32 {
    let m = a.abs();
    if m < PROTECT_EPS_F32 {
        0.0
    } else {
        portable32::lnf(m)
    }
}

/// [`protected_log2`] in binary32.
#[inline]
pub fn protected_log2_f32(a: f32) -> f32 {
    let m = a.abs();
    if m < PROTECT_EPS_F32 {
        0.0
    } else {
        portable32::log2f(m)
    }
}

/// [`protected_log10`] in binary32.
#[inline]
pub fn protected_log10_f32(a: f32) -> f32 {
    let m = a.abs();
    if m < PROTECT_EPS_F32 {
        0.0
    } else {
        portable32::log10f(m)
    }
}

/// [`logistic`] in binary32: `1 / (1 + expf(-a))`.
#[inline]
pub fn logistic_f32(a: f32) -> f32 {
    1.0 / (1.0 + portable32::expf(-a))
}

/// [`max`] in binary32.
#[inline]
pub fn max_f32(a: f32, b: f32) -> f32 {
    if b > a { b } else { a }
}

/// [`min`] in binary32.
#[inline]
pub fn min_f32(a: f32, b: f32) -> f32 {
    if b < a { b } else { a }
}

/// [`argmax`] over binary32 scores (the same rule).
#[inline]
pub fn argmax_f32(scores: &[f32]) -> usize {
    let mut best = 0;
    for i in 1..scores.len() {
        if scores[i] > scores[best] {
            best = i;
        }
    }
    best
}

/// The action choice from per-action scores: the first index with the greatest score,
/// compared with `>` so that ties go to the lowest index and NaN never wins over an
/// earlier action. Returns 0 for an empty slice.
#[inline]
pub fn argmax(scores: &[f64]) -> usize {
    let mut best = 0;
    for i in 1..scores.len() {
        if scores[i] > scores[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAN: f64 = f64::NAN;
    const INF: f64 = f64::INFINITY;
    /// The largest double below 1e-6 and the smallest above.
    fn below_eps() -> f64 {
        f64::from_bits(PROTECT_EPS.to_bits() - 1)
    }
    fn above_eps() -> f64 {
        f64::from_bits(PROTECT_EPS.to_bits() + 1)
    }

    /// Bit-for-bit comparison that also accepts any NaN for an expected NaN.
    #[track_caller]
    fn same(got: f64, want: f64) {
        if want.is_nan() {
            assert!(got.is_nan(), "expected NaN, got {got:?}");
        } else {
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "got {got:?}, expected {want:?}"
            );
        }
    }

    #[track_caller]
    fn check_unary(op: Op, a: f64, want: f64) {
        same(op.apply1(a), want);
        // The slice kernel must agree with the scalar one.
        let mut out = [0.0];
        op.apply1_slice(&[a], &mut out);
        same(out[0], want);
        same(op.apply1_vec(&[a])[0], want);
    }

    #[track_caller]
    fn check_binary(op: Op, a: f64, b: f64, want: f64) {
        same(op.apply2(a, b), want);
        let mut out = [0.0];
        op.apply2_slice(&[a], &[b], &mut out);
        same(out[0], want);
        same(op.apply2_vec(&[a], &[b])[0], want);
    }

    /// `Op(args) => expected;` lines, compared bit for bit.
    macro_rules! check {
        () => {};
        ($op:ident($a:expr, $b:expr) => $want:expr; $($rest:tt)*) => {
            check_binary(Op::$op, $a as f64, $b as f64, $want);
            check!($($rest)*);
        };
        ($op:ident($a:expr) => $want:expr; $($rest:tt)*) => {
            check_unary(Op::$op, $a as f64, $want);
            check!($($rest)*);
        };
    }

    #[test]
    fn table_is_consistent() {
        assert_eq!(Op::ALL.len(), 19);
        for (i, op) in Op::ALL.into_iter().enumerate() {
            assert_eq!(op.index(), i);
            assert_eq!(Op::from_name(op.name()), Some(op));
            assert_eq!(op.name().parse::<Op>(), Ok(op));
        }
        let binary: Vec<_> = Op::ALL
            .into_iter()
            .filter(|o| o.arity() == 2)
            .map(Op::name)
            .collect();
        assert_eq!(binary, ["add", "sub", "mul", "div", "mod", "max", "min"]);
        assert!(
            "pow"
                .parse::<Op>()
                .unwrap_err()
                .to_string()
                .contains("sqrt_abs")
        );
    }

    #[test]
    fn arithmetic() {
        check! {
            Add(1.5, 2.25) => 3.75;
            Add(0.1, 0.2) => 0.30000000000000004;
            Add(-0.0, -0.0) => -0.0;
            Add(-0.0, 0.0) => 0.0;
            Add(INF, -INF) => NAN;
            Sub(0.0, 0.0) => 0.0;
            Sub(-0.0, 0.0) => -0.0;
            Sub(1.0, INF) => -INF;
            Mul(-0.0, 3.0) => -0.0;
            Mul(0.0, INF) => NAN;
            Mul(1e200, 1e200) => INF;
            Neg(0.0) => -0.0;
            Neg(-0.0) => 0.0;
            Neg(INF) => -INF;
            Neg(NAN) => NAN;
            Square(-3.0) => 9.0;
            Square(-0.0) => 0.0;
            Square(1e200) => INF;
            Square(-INF) => INF;
            Cube(-2.0) => -8.0;
            Cube(-0.0) => -0.0;
            Cube(-INF) => -INF;
            Cube(NAN) => NAN;
            Abs(-0.0) => 0.0;
            Abs(-INF) => INF;
            Abs(-2.5) => 2.5;
        }
    }

    #[test]
    fn division_boundary() {
        check! {
            Div(3.0, 2.0) => 1.5;
            Div(3.0, -2.0) => -1.5;
            Div(3.0, 0.0) => 3.0;
            Div(3.0, -0.0) => 3.0;
            Div(3.0, below_eps()) => 3.0;
            Div(3.0, -below_eps()) => 3.0;
            Div(3.0, PROTECT_EPS) => 3.0 / PROTECT_EPS;
            Div(3.0, -PROTECT_EPS) => -3.0 / PROTECT_EPS;
            Div(3.0, above_eps()) => 3.0 / above_eps();
            Div(-0.0, 5.0) => -0.0;
            Div(1.0, INF) => 0.0;
            Div(1.0, -INF) => -0.0;
            Div(INF, 2.0) => INF;
            Div(INF, 0.0) => INF;
            Div(NAN, 0.0) => NAN;
            Div(1.0, NAN) => NAN;
        }
    }

    #[test]
    fn floored_remainder() {
        check! {
            Mod(7.0, 3.0) => 1.0;
            Mod(-7.0, 3.0) => 2.0;
            Mod(7.0, -3.0) => -2.0;
            Mod(-7.0, -3.0) => -1.0;
            Mod(6.0, 3.0) => 0.0;
            Mod(-6.0, 3.0) => 0.0;
            Mod(6.0, -3.0) => -0.0;
            Mod(-0.0, 3.0) => 0.0;
            Mod(0.0, -3.0) => -0.0;
            Mod(5.5, 0.0) => 0.5;
            Mod(-5.5, 0.0) => 0.5;
            Mod(-5.5, -0.0) => 0.5;
            Mod(2.75, below_eps()) => 0.75;
            Mod(2.75, -below_eps()) => 0.75;
            Mod(-1e-20, 1.0) => 1.0;
            Mod(1.0, INF) => 1.0;
            Mod(-1.0, INF) => INF;
            Mod(1.0, -INF) => -INF;
            Mod(INF, 3.0) => NAN;
            Mod(NAN, 3.0) => NAN;
            Mod(3.0, NAN) => NAN;
            Mod(-0.25, 0.5) => 0.25;
        }
        // At exactly 1e-6 the divisor is used as is.
        same(Op::Mod.apply2(2.5e-6, PROTECT_EPS), 2.5e-6 % PROTECT_EPS);
        same(Op::Mod.apply2(-2.5e-6, -PROTECT_EPS), -2.5e-6 % PROTECT_EPS);
        same(Op::Mod.apply2(1.0, above_eps()), {
            let r = 1.0 % above_eps();
            if r == 0.0 { 0.0 } else { r }
        });
    }

    #[test]
    fn logarithms_boundary() {
        check! {
            Ln(0.0) => 0.0;
            Ln(-0.0) => 0.0;
            Ln(below_eps()) => 0.0;
            Ln(-below_eps()) => 0.0;
            Ln(PROTECT_EPS) => portable64::ln(PROTECT_EPS);
            Ln(-PROTECT_EPS) => portable64::ln(PROTECT_EPS);
            Ln(above_eps()) => portable64::ln(above_eps());
            Ln(-std::f64::consts::E) => 1.0;
            Ln(1.0) => 0.0;
            Ln(INF) => INF;
            Ln(-INF) => INF;
            Ln(NAN) => NAN;
            Log2(8.0) => 3.0;
            Log2(-8.0) => 3.0;
            Log2(0.5) => -1.0;
            Log2(below_eps()) => 0.0;
            Log2(PROTECT_EPS) => portable64::log2(PROTECT_EPS);
            Log2(-INF) => INF;
            Log2(NAN) => NAN;
            Log10(1000.0) => 3.0;
            Log10(-0.001) => -3.0;
            Log10(below_eps()) => 0.0;
            Log10(-below_eps()) => 0.0;
            Log10(-PROTECT_EPS) => -6.0;
            Log10(INF) => INF;
            Log10(NAN) => NAN;
        }
    }

    #[test]
    fn roots() {
        check! {
            SqrtAbs(4.0) => 2.0;
            SqrtAbs(-4.0) => 2.0;
            SqrtAbs(-0.0) => 0.0;
            SqrtAbs(-INF) => INF;
            SqrtAbs(NAN) => NAN;
            Cbrt(-8.0) => -2.0;
            Cbrt(27.0) => 3.0;
            Cbrt(-0.0) => -0.0;
            Cbrt(-INF) => -INF;
            Cbrt(NAN) => NAN;
        }
        // Perfect cubes come out exact, and the result stays within one ulp of the correctly
        // rounded root (which Rust's own `f64::cbrt` computes).
        for k in 1..=1000 {
            let k = f64::from(k);
            same(cbrt(k * k * k), k);
            same(cbrt(-(k * k * k)), -k);
        }
        for x in [5e-324, 1e-320, 2.2250738585072014e-308, 1e-300, 0.3, 2.5] {
            for x in [x, -x] {
                let ulps = (cbrt(x).to_bits() as i64 - x.cbrt().to_bits() as i64).abs();
                assert!(ulps <= 1, "cbrt({x:e}) is {ulps} ulps off");
            }
        }
        let mut x = 1e-310;
        while x < 1e300 {
            let ulps = (cbrt(x).to_bits() as i64 - x.cbrt().to_bits() as i64).abs();
            assert!(ulps <= 1, "cbrt({x:e}) is {ulps} ulps off");
            x *= 1.37;
        }
    }

    #[test]
    fn logistic_and_trig() {
        check! {
            Logistic(0.0) => 0.5;
            Logistic(-0.0) => 0.5;
            Logistic(INF) => 1.0;
            Logistic(-INF) => 0.0;
            Logistic(-1000.0) => 0.0;
            Logistic(40.0) => 1.0 / (1.0 + portable64::exp(-40.0));
            Logistic(NAN) => NAN;
            Sin(0.0) => 0.0;
            Sin(-0.0) => -0.0;
            Sin(INF) => NAN;
            Sin(NAN) => NAN;
            Cos(0.0) => 1.0;
            Cos(-0.0) => 1.0;
            Cos(-INF) => NAN;
            Cos(NAN) => NAN;
        }
        same(Op::Sin.apply1(-1.0), -portable64::sin(1.0));
        same(Op::Cos.apply1(-1.0), portable64::cos(1.0));
    }

    #[test]
    fn max_min_nan_rules() {
        check! {
            Max(1.0, 2.0) => 2.0;
            Max(2.0, 1.0) => 2.0;
            Max(-1.0, -2.0) => -1.0;
            Max(NAN, 1.0) => NAN;
            Max(1.0, NAN) => 1.0;
            Max(-INF, INF) => INF;
            Min(1.0, 2.0) => 1.0;
            Min(2.0, 1.0) => 1.0;
            Min(NAN, 1.0) => NAN;
            Min(1.0, NAN) => 1.0;
            Min(INF, -INF) => -INF;
        }
        // Equal operands: the first is kept, which tells the zeros apart.
        same(Op::Max.apply2(0.0, -0.0), 0.0);
        same(Op::Max.apply2(-0.0, 0.0), -0.0);
        same(Op::Min.apply2(0.0, -0.0), 0.0);
        same(Op::Min.apply2(-0.0, 0.0), -0.0);
    }

    #[test]
    fn argmax_rule() {
        assert_eq!(argmax(&[]), 0);
        assert_eq!(argmax(&[3.0]), 0);
        assert_eq!(argmax(&[1.0, 3.0, 2.0]), 1);
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1, "ties go to the lowest index");
        assert_eq!(argmax(&[0.0, -0.0]), 0);
        assert_eq!(argmax(&[-0.0, 0.0]), 0, "-0 and +0 tie");
        assert_eq!(argmax(&[NAN, 5.0]), 0, "nothing beats an earlier NaN best");
        assert_eq!(argmax(&[1.0, NAN, 2.0]), 2, "NaN never wins");
        assert_eq!(argmax(&[-INF, -INF, -1e308]), 2);
        assert_eq!(argmax(&[INF, INF]), 0);
    }

    #[test]
    fn arity_mismatch_is_nan_not_panic() {
        assert!(Op::Add.apply1(1.0).is_nan());
        assert!(Op::Sin.apply2(1.0, 2.0).is_nan());
    }
}
