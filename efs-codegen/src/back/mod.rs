//! The backends, one module per language, each with its own `Options`, `Error` and
//! `write_string`. This module holds what they share: the protected helpers' names, the
//! names of locals, and the C-like spelling of expressions that C and Python have in common.

pub mod c;
pub mod python;
pub mod rust;

use efs_ir::infix::{literal, literal_f32};
use efs_ir::ops::{Op, Precision};

use crate::Lang;
use crate::lower::{Clip, Inst, Program, Score, Value};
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
}

impl Helper {
    pub(crate) const ALL: [Helper; 8] = [
        Helper::Div,
        Helper::Mod,
        Helper::Max,
        Helper::Min,
        Helper::Logistic,
        Helper::Ln,
        Helper::Log2,
        Helper::Log10,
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
        }
    }

    /// The protected helper implementing `op`, if it is not written inline or a portable
    /// function (`sin`, `cos`, `cbrt`).
    pub(crate) fn for_op(op: Op) -> Option<Helper> {
        Some(match op {
            Op::Div => Helper::Div,
            Op::Mod => Helper::Mod,
            Op::Max => Helper::Max,
            Op::Min => Helper::Min,
            Op::Logistic => Helper::Logistic,
            Op::Ln => Helper::Ln,
            Op::Log2 => Helper::Log2,
            Op::Log10 => Helper::Log10,
            _ => return None,
        })
    }

    /// The helpers a program needs, in a fixed order (the same in every language).
    pub(crate) fn used(program: &Program) -> Vec<Helper> {
        let mut used: Vec<Helper> = Op::ALL
            .into_iter()
            .filter(|&op| program.uses(op))
            .filter_map(Helper::for_op)
            .collect();
        used.sort_by_key(|h| Helper::ALL.iter().position(|x| x == h));
        used.dedup();
        used
    }
}

/// Which portable functions (`efs_ir::ops::portable64` / `portable32`, transcribed in each
/// language) a program needs: the template gates `has_sin`, ... of the portable fragments.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Portable {
    pub sin: bool,
    pub cos: bool,
    /// For `logistic`.
    pub exp: bool,
    pub ln: bool,
    pub log2: bool,
    pub log10: bool,
    pub cbrt: bool,
}

impl Portable {
    pub(crate) fn of(program: &Program) -> Portable {
        Portable {
            sin: program.uses(Op::Sin),
            cos: program.uses(Op::Cos),
            exp: program.uses(Op::Logistic),
            ln: program.uses(Op::Ln),
            log2: program.uses(Op::Log2),
            log10: program.uses(Op::Log10),
            cbrt: program.uses(Op::Cbrt),
        }
    }

    /// Whether any portable function is needed: the fragment is included, with the
    /// `<stdint.h>`/`<string.h>` its bit manipulation uses.
    pub(crate) fn any(&self) -> bool {
        self.sin || self.cos || self.exp || self.ln || self.log2 || self.log10 || self.cbrt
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
/// infinity and NaN (which only folded constant subexpressions produce, or, in binary32, a
/// coefficient beyond the `f32` range). In binary32, C gets the shortest `f32` literal with an
/// `f` suffix; Python the shortest binary64 literal of the `f32` value, which is exact.
pub(crate) fn constant(c: f64, lang: Lang, precision: Precision) -> String {
    match (lang, c) {
        (Lang::C, c) if c.is_finite() && precision == Precision::F32 => {
            format!("{}f", literal_f32(c as f32))
        }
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
pub(crate) fn operand(
    v: Value,
    inputs: &[Option<String>],
    lang: Lang,
    precision: Precision,
) -> String {
    match v {
        Value::Input(k) => inputs[k].clone().expect("read inputs are named"),
        Value::Const(c) => constant(c, lang, precision),
        Value::Temp(i) => temp_name(i),
    }
}

/// True for a constant whose spelling starts with `-`.
pub(crate) fn is_negative_literal(v: Value) -> bool {
    matches!(v, Value::Const(c) if c.is_sign_negative() && !c.is_nan())
}

/// Rounds the text of an arithmetic result to binary32 where the language needs it spelled:
/// Python's binary32 emulation wraps every rounded operation in `_f32(...)`; C and Rust
/// compute in `float`/`f32` already.
pub(crate) fn rounded(expr: String, lang: Lang, precision: Precision) -> String {
    if lang == Lang::Python && precision == Precision::F32 {
        format!("_f32({expr})")
    } else {
        expr
    }
}

/// An instruction in the infix syntax C and Python share: `+ - *`, prefix `-`, `x * x` for
/// squares and cubes (the interpreter's own order), everything else through `call`.
pub(crate) fn infix_expr(
    inst: &Inst,
    inputs: &[Option<String>],
    lang: Lang,
    precision: Precision,
    call: &dyn Fn(Op, &[String]) -> String,
) -> String {
    let r = |e: String| rounded(e, lang, precision);
    match *inst {
        Inst::Folded(c) => constant(c, lang, precision),
        Inst::Binary(op, a, b) => {
            let (a, b) = (
                operand(a, inputs, lang, precision),
                operand(b, inputs, lang, precision),
            );
            match op {
                Op::Add => r(format!("{a} + {b}")),
                Op::Sub => r(format!("{a} - {b}")),
                Op::Mul => r(format!("{a} * {b}")),
                _ => call(op, &[a, b]),
            }
        }
        Inst::Unary(op, v) => {
            let a = operand(v, inputs, lang, precision);
            match op {
                // `--x` would be a decrement in C: a negative literal keeps its parentheses.
                Op::Neg if is_negative_literal(v) => format!("-({a})"),
                Op::Neg => format!("-{a}"),
                Op::Square => r(format!("{a} * {a}")),
                Op::Cube => r(format!("{} * {a}", r(format!("{a} * {a}")))),
                _ => call(op, &[a]),
            }
        }
    }
}

/// A score as `intercept + c0 * v0 - c1 * v1 ...`: the interpreter's left-to-right sum.
/// A negative coefficient is written as subtraction of its magnitude, which IEEE-754 defines
/// as the same operation (`s + (-c) * v` and `s - c * v` agree bit for bit, signed zeros
/// included).
pub(crate) fn score_expr(
    score: &Score,
    inputs: &[Option<String>],
    lang: Lang,
    precision: Precision,
) -> String {
    let mut s = constant(score.intercept, lang, precision);
    for t in &score.terms {
        let (sign, mag) = if t.coef.is_sign_negative() {
            ('-', -t.coef)
        } else {
            ('+', t.coef)
        };
        let product = format!(
            "{} * {}",
            constant(mag, lang, precision),
            operand(t.value, inputs, lang, precision)
        );
        // MISRA C:2012 rule 12.1: the precedence of `*` under `+` is made explicit.
        let product = if lang == Lang::C {
            format!("({product})")
        } else {
            product
        };
        let term = rounded(product, lang, precision);
        s = rounded(format!("{s} {sign} {term}"), lang, precision);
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

/// One command of a continuous program: its index, clip, and the line that documents it
/// (`0: torque in [-2, 2]; NaN gives 0`).
#[derive(Debug, Clone)]
pub(crate) struct ClipLine {
    pub index: usize,
    pub clip: Clip,
    pub doc: String,
}

/// The commands of a continuous program (none for an argmax program).
pub(crate) fn clip_lines(program: &Program) -> Vec<ClipLine> {
    let Some(clips) = &program.clips else {
        return Vec::new();
    };
    clips
        .iter()
        .zip(&program.scores)
        .enumerate()
        .map(|(index, (&clip, score))| ClipLine {
            index,
            clip,
            doc: format!(
                "{index}: {} in [{}, {}]; NaN gives {}",
                crate::text::comment_text(&score.action),
                literal(clip.low),
                literal(clip.high),
                literal(clip.mid)
            ),
        })
        .collect()
}
