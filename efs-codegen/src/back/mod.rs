//! The backends, one module per language, each with its own `Options`, `Error` and
//! `write_string`. This module holds what they share: the protected helpers' names, the
//! names of locals, and the C-like spelling of expressions that C and Python have in common.

pub mod c;
pub mod python;
pub mod rust;

use efs_core::infix::literal;
use efs_core::ops::Op;

use crate::Lang;
use crate::lower::{Inst, Program, Score, Value};
use crate::namer::Namer;

/// A protected operator implemented as a small private function in the generated code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Helper {
    Div,
    Mod,
    Max,
    Min,
    Logistic,
    Ln,
    Log2,
    Log10,
    Cbrt,
    /// Python only: `math.sin` raises where C returns NaN.
    Sin,
    /// Python only.
    Cos,
}

impl Helper {
    pub(crate) const ALL: [Helper; 11] = [
        Helper::Div,
        Helper::Mod,
        Helper::Max,
        Helper::Min,
        Helper::Logistic,
        Helper::Ln,
        Helper::Log2,
        Helper::Log10,
        Helper::Cbrt,
        Helper::Sin,
        Helper::Cos,
    ];

    /// The name before the language's prefix (`efs_` in C, `_` in Python).
    pub(crate) fn base_name(self) -> &'static str {
        match self {
            Helper::Div => "protected_div",
            Helper::Mod => "protected_mod",
            Helper::Max => "max",
            Helper::Min => "min",
            Helper::Logistic => "logistic",
            Helper::Ln => "protected_ln",
            Helper::Log2 => "protected_log2",
            Helper::Log10 => "protected_log10",
            Helper::Cbrt => "cbrt",
            Helper::Sin => "sin",
            Helper::Cos => "cos",
        }
    }

    /// The helper implementing `op` in `lang`, if it is not written inline.
    pub(crate) fn for_op(op: Op, lang: Lang) -> Option<Helper> {
        Some(match op {
            Op::Div => Helper::Div,
            Op::Mod => Helper::Mod,
            Op::Max => Helper::Max,
            Op::Min => Helper::Min,
            Op::Logistic => Helper::Logistic,
            Op::Ln => Helper::Ln,
            Op::Log2 => Helper::Log2,
            Op::Log10 => Helper::Log10,
            Op::Cbrt => Helper::Cbrt,
            Op::Sin if lang == Lang::Python => Helper::Sin,
            Op::Cos if lang == Lang::Python => Helper::Cos,
            _ => return None,
        })
    }

    /// The helpers a program needs in `lang`, in a fixed order.
    pub(crate) fn used(program: &Program, lang: Lang) -> Vec<Helper> {
        let mut used: Vec<Helper> = Op::ALL
            .into_iter()
            .filter(|&op| program.uses(op))
            .filter_map(|op| Helper::for_op(op, lang))
            .collect();
        used.sort_by_key(|h| Helper::ALL.iter().position(|x| x == h));
        used.dedup();
        used
    }
}

/// The name of temporary `i`.
pub(crate) fn temp_name(i: usize) -> String {
    format!("t{i}")
}

/// Names the locals that hold the observation components a program reads (by observation
/// index; `None` for components it does not read).
pub(crate) fn input_names(
    program: &Program,
    observations: &[String],
    namer: &mut Namer,
) -> Vec<Option<String>> {
    let mut names = vec![None; program.n_obs];
    for &k in &program.inputs {
        names[k] = Some(namer.name(&observations[k]));
    }
    names
}

/// A constant in C or Python: the shortest round-trip literal, or the language's name for
/// infinity and NaN (which only folded constant subexpressions produce).
pub(crate) fn constant(c: f64, lang: Lang) -> String {
    match (lang, c) {
        (_, c) if c.is_finite() => literal(c),
        (Lang::Python, c) if c.is_nan() => "math.nan".into(),
        (Lang::Python, c) if c > 0.0 => "math.inf".into(),
        (Lang::Python, _) => "-math.inf".into(),
        (_, c) if c.is_nan() => "NAN".into(),
        (_, c) if c > 0.0 => "INFINITY".into(),
        _ => "-INFINITY".into(),
    }
}

/// The spelling of an operand in C-like syntax (C, Python; Rust builds tokens the same way).
pub(crate) fn operand(v: Value, inputs: &[Option<String>], lang: Lang) -> String {
    match v {
        Value::Input(k) => inputs[k].clone().expect("read inputs are named"),
        Value::Const(c) => constant(c, lang),
        Value::Temp(i) => temp_name(i),
    }
}

/// True for a constant whose spelling starts with `-`.
pub(crate) fn is_negative_literal(v: Value) -> bool {
    matches!(v, Value::Const(c) if c.is_sign_negative() && !c.is_nan())
}

/// An instruction in the infix syntax C and Python share: `+ - *`, prefix `-`, `x * x` for
/// squares and cubes (the interpreter's own order), everything else through `call`.
pub(crate) fn infix_expr(
    inst: &Inst,
    inputs: &[Option<String>],
    lang: Lang,
    call: &dyn Fn(Op, &[String]) -> String,
) -> String {
    match *inst {
        Inst::Folded(c) => constant(c, lang),
        Inst::Binary(op, a, b) => {
            let (a, b) = (operand(a, inputs, lang), operand(b, inputs, lang));
            match op {
                Op::Add => format!("{a} + {b}"),
                Op::Sub => format!("{a} - {b}"),
                Op::Mul => format!("{a} * {b}"),
                _ => call(op, &[a, b]),
            }
        }
        Inst::Unary(op, v) => {
            let a = operand(v, inputs, lang);
            match op {
                // `--x` would be a decrement in C: a negative literal keeps its parentheses.
                Op::Neg if is_negative_literal(v) => format!("-({a})"),
                Op::Neg => format!("-{a}"),
                Op::Square => format!("{a} * {a}"),
                Op::Cube => format!("{a} * {a} * {a}"),
                _ => call(op, &[a]),
            }
        }
    }
}

/// A score as `intercept + c0 * v0 - c1 * v1 ...`: the interpreter's left-to-right sum.
/// A negative coefficient is written as subtraction of its magnitude, which IEEE-754 defines
/// as the same operation (`s + (-c) * v` and `s - c * v` agree bit for bit, signed zeros
/// included).
pub(crate) fn score_expr(score: &Score, inputs: &[Option<String>], lang: Lang) -> String {
    let mut s = literal(score.intercept);
    for t in &score.terms {
        let (sign, mag) = if t.coef.is_sign_negative() {
            ('-', -t.coef)
        } else {
            ('+', t.coef)
        };
        s.push_str(&format!(
            " {sign} {} * {}",
            literal(mag),
            operand(t.value, inputs, lang)
        ));
    }
    s
}

/// One line of a function body with an optional comment line above it.
#[derive(Debug, Clone)]
pub(crate) struct Line {
    /// Comment text (already safe for a line comment), without the marker.
    pub comment: Option<String>,
    /// The statement.
    pub code: String,
    /// Whether an empty line separates it from the line before.
    pub blank: bool,
}
