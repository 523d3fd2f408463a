//! The C backend: a C99 header and source, rendered from `templates/c/policy.{h,c}`.
//!
//! API (with `NAME` the controller name and `UPPER` its upper-case form):
//! `#define UPPER_N_OBS`, `#define UPPER_N_ACTIONS`, `#define UPPER_PRECISION` (`"f64"` or
//! `"f32"`), `void NAME_scores(const double obs[UPPER_N_OBS], double scores[UPPER_N_ACTIONS])`
//! and `int NAME_act(const double obs[UPPER_N_OBS])` (`float` throughout in binary32). A
//! continuous policy has `#define UPPER_N_ACT` instead of `UPPER_N_ACTIONS`, and
//! `void NAME_act(const double obs[UPPER_N_OBS], double act[UPPER_N_ACT])` writes the
//! commands: each score clipped to its bounds by `efs_clip`, a NaN score giving the bounds'
//! midpoint, with ordered comparisons only (no `isnan`, no float equality). No heap,
//! no globals, re-entrant. Helpers are `static` functions prefixed `efs_`, emitted only when
//! used; the transcendental ones are transcriptions of `efs_ir::ops::portable64` /
//! `portable32` (templates `c/portable_f64.c`, `c/portable_f32.c`), so the only library calls
//! are `sqrt`, `fabs`, `fmod` (or their `f` forms) and `memcpy` (and `memset`, which some
//! compilers emit to zero scratch arrays). A binary32 controller has no double-precision
//! operation at all.

use askama::Template;
use efs_ir::infix::{literal, literal_f32};
use efs_ir::ops::{Op, PROTECT_EPS, PROTECT_EPS_F32, Precision};
use efs_ir::policy::ValidPolicy;

use super::{Helper, Line, Portable, infix_expr, input_names, score_expr, temp_name};
use crate::Lang;
use crate::lower::Program;
use crate::namer::{self, Namer};
use crate::text;

/// The gcc flags every generated C file is tested to compile cleanly with (the workspace's
/// tests use them, `-Werror` included): C99, every warning of `-Wall -Wextra -Wpedantic
/// -Wshadow -Wconversion`, and no contraction of `a * b + c` into a fused multiply-add, which
/// would change the bits.
pub const GCC_FLAGS: &[&str] = &[
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wshadow",
    "-Wconversion",
    "-Werror",
    "-ffp-contract=off",
];

/// Options of the C backend.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The controller name (`NAME_act`); default: the environment id made an identifier.
    pub name: Option<String>,
    /// The header's file name, as the source `#include`s it; default `<name>.h`.
    pub header_file: Option<String>,
    /// The arithmetic: `double` (default) or `float` throughout.
    pub precision: Precision,
}

/// The two files of a C controller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Files {
    /// The header (`.h`): the API.
    pub header: String,
    /// The source (`.c`): the implementation.
    pub source: String,
}

/// What can go wrong generating C.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The controller name is not a plain identifier.
    #[error(transparent)]
    BadName(#[from] namer::BadName),
    /// The header file name cannot be written in an `#include "..."` line.
    #[error(
        "header file name {0:?} is not a plain file name (ASCII letters, digits, `_`, `-` and \
         `.`, ending in `.h`)"
    )]
    BadHeaderFile(String),
    /// Rendering a template failed.
    #[error("rendering the C template: {0}")]
    Template(#[from] askama::Error),
}

#[derive(Template)]
#[template(path = "c/policy.h")]
struct HeaderTemplate<'a> {
    header: &'a str,
    real: &'a str,
    precision: &'a str,
    precision_doc: &'a str,
    guard: &'a str,
    upper: &'a str,
    name: &'a str,
    n_obs: usize,
    n_actions: usize,
    continuous: bool,
    clip_docs: Vec<String>,
}

#[derive(Template)]
#[template(path = "c/policy.c")]
struct SourceTemplate<'a> {
    header: &'a str,
    include: &'a str,
    upper: &'a str,
    name: &'a str,
    /// `double` or `float`.
    real: &'a str,
    /// The suffix of literals and library functions: `` or `f`.
    sfx: &'a str,
    f32: bool,
    has_portable: bool,
    has_sin: bool,
    has_cos: bool,
    has_exp: bool,
    eps: String,
    has_div: bool,
    has_mod: bool,
    has_max: bool,
    has_min: bool,
    has_logistic: bool,
    has_ln: bool,
    has_log2: bool,
    has_log10: bool,
    has_cbrt: bool,
    inputs: Vec<(String, usize)>,
    temps: Vec<Line>,
    scores: Vec<Line>,
    /// `N_ACT` (continuous) or `N_ACTIONS`.
    n_out: &'a str,
    continuous: bool,
    /// `act[j] = efs_clip(s[j], low, high, mid)`, with the action's name and bounds.
    clips: Vec<Line>,
}

fn check_header_file(file: &str) -> Result<(), Error> {
    let ok = file.len() <= 128
        && file.ends_with(".h")
        && file.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_')
        && file
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
    if ok {
        Ok(())
    } else {
        Err(Error::BadHeaderFile(file.to_owned()))
    }
}

/// Generates the header and the source of a C controller.
pub fn write_string(policy: &ValidPolicy, options: &Options) -> Result<Files, Error> {
    let name = options
        .name
        .clone()
        .unwrap_or_else(|| namer::default_controller_name(&policy.policy().env));
    namer::check_controller_name(&name)?;
    let include = options
        .header_file
        .clone()
        .unwrap_or_else(|| format!("{name}.h"));
    check_header_file(&include)?;
    let upper = name.to_ascii_uppercase();
    let guard = format!("EFS_GENERATED_{upper}_H");
    let precision = options.precision;
    let f32 = precision == Precision::F32;
    let sfx = if f32 { "f" } else { "" };
    let program = Program::lower_with(policy, precision);
    let header = text::render_comment(
        &text::header_lines(policy, &name, Lang::C, precision),
        "//",
        "",
    );

    let reserved = reserved_names(&name, &upper, &guard, policy.is_continuous());
    let reserved: Vec<&str> = reserved.iter().map(String::as_str).collect();
    let mut namer = Namer::new(Lang::C, &reserved);
    let inputs = input_names(&program, &policy.policy().observations, &mut namer);

    let call = |op: Op, args: &[String]| -> String {
        match (op, args) {
            (Op::Abs, [a]) => format!("fabs{sfx}({a})"),
            (Op::SqrtAbs, [a]) => format!("sqrt{sfx}(fabs{sfx}({a}))"),
            (Op::Sin, [a]) => format!("efs_sin{sfx}({a})"),
            (Op::Cos, [a]) => format!("efs_cos{sfx}({a})"),
            (Op::Cbrt, [a]) => format!("efs_cbrt{sfx}({a})"),
            _ => {
                let helper = Helper::for_op(op).expect("every other operator has a helper");
                format!("efs_{}({})", helper.base_name(), args.join(", "))
            }
        }
    };
    let temps = program
        .temps
        .iter()
        .enumerate()
        .map(|(i, t)| Line {
            blank: i == 0 && !program.inputs.is_empty(),
            comment: t.feature.as_deref().map(text::formula_comment),
            code: format!(
                "{} = {}",
                temp_name(i),
                infix_expr(&t.inst, &inputs, Lang::C, precision, &call)
            ),
        })
        .collect();
    let scores = program
        .scores
        .iter()
        .enumerate()
        .map(|(a, s)| Line {
            blank: a == 0 && !(program.inputs.is_empty() && program.temps.is_empty()),
            comment: Some(format!("{a}: {}", text::comment_text(&s.action))),
            code: format!(
                "scores[{a}] = {}",
                score_expr(s, &inputs, Lang::C, precision)
            ),
        })
        .collect();
    let helpers = Helper::used(&program);
    let has = |h: Helper| helpers.contains(&h);
    let portable = Portable::of(&program);
    let clip_lines = super::clip_lines(&program);
    let clips = clip_calls(&clip_lines, precision);
    let continuous = program.clips.is_some();
    let n_out = if continuous { "N_ACT" } else { "N_ACTIONS" };
    let source = SourceTemplate {
        header: &header,
        include: &include,
        upper: &upper,
        name: &name,
        real: if f32 { "float" } else { "double" },
        sfx,
        f32,
        has_portable: portable.any(),
        has_sin: portable.sin,
        has_cos: portable.cos,
        has_exp: portable.exp,
        eps: if f32 {
            format!("{}f", literal_f32(PROTECT_EPS_F32))
        } else {
            literal(PROTECT_EPS)
        },
        has_div: has(Helper::Div),
        has_mod: has(Helper::Mod),
        has_max: has(Helper::Max),
        has_min: has(Helper::Min),
        has_logistic: has(Helper::Logistic),
        has_ln: has(Helper::Ln),
        has_log2: has(Helper::Log2),
        has_log10: has(Helper::Log10),
        has_cbrt: portable.cbrt,
        inputs: inputs
            .iter()
            .enumerate()
            .filter_map(|(k, n)| n.clone().map(|n| (n, k)))
            .collect(),
        temps,
        scores,
        n_out,
        continuous,
        clips,
    }
    .render()?;
    let header_file = HeaderTemplate {
        header: &header,
        real: if f32 { "float" } else { "double" },
        precision: precision.name(),
        precision_doc: if f32 {
            "IEEE-754 binary32 (float) throughout"
        } else {
            "IEEE-754 binary64 (double)"
        },
        guard: &guard,
        upper: &upper,
        name: &name,
        n_obs: policy.n_obs(),
        n_actions: policy.n_actions(),
        continuous,
        clip_docs: clip_lines.iter().map(|c| c.doc.clone()).collect(),
    }
    .render()?;
    Ok(Files {
        header: ensure_newline(header_file),
        source: ensure_newline(source),
    })
}

/// `act[j] = efs_clip(s[j], low, high, mid);` per command, documented.
fn clip_calls(clip_lines: &[super::ClipLine], precision: Precision) -> Vec<Line> {
    let lit = |x: f64| super::constant(x, Lang::C, precision);
    clip_lines
        .iter()
        .map(|c| Line {
            blank: false,
            comment: Some(c.doc.clone()),
            code: format!(
                "act[{}] = efs_clip(s[{}], {}, {}, {})",
                c.index,
                c.index,
                lit(c.clip.low),
                lit(c.clip.high),
                lit(c.clip.mid)
            ),
        })
        .collect()
}

/// The names the generated code uses itself, which no observation local may take.
fn reserved_names(name: &str, upper: &str, guard: &str, continuous: bool) -> Vec<String> {
    let mut reserved: Vec<String> = vec![
        "obs".into(),
        "scores".into(),
        "s".into(),
        "best".into(),
        "i".into(),
        format!("{name}_scores"),
        format!("{name}_act"),
        format!("{upper}_N_OBS"),
        format!("{upper}_N_ACTIONS"),
        format!("{upper}_PRECISION"),
        guard.to_owned(),
    ];
    if continuous {
        reserved.extend([format!("{upper}_N_ACT"), "efs_clip".into()]);
    }
    reserved
}

/// Templates end where their last line ends; files end with exactly one newline.
pub(crate) fn ensure_newline(mut s: String) -> String {
    while s.ends_with("\n\n") {
        s.pop();
    }
    if !s.ends_with('\n') {
        s.push('\n');
    }
    s
}
