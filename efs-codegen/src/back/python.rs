//! The Python backend: one Python 3 module (standard library only), rendered from
//! `templates/python/policy.py`.
//!
//! API: `N_OBS`, `N_ACTIONS`, `scores(obs) -> list[float]`, `act(obs) -> int`; for a
//! continuous policy `N_ACT` and `act(obs) -> list[float]`, the commands (each score clipped
//! to its bounds, a NaN score giving the bounds' midpoint). Run as a program it reads CSV
//! observation rows from stdin and prints what `efs-codegen eval --exact` prints, so the file
//! can be checked against the interpreter with no glue.
//!
//! The transcendental operators are transcriptions of `efs_ir::ops::portable64` /
//! `portable32` in pure floats (templates `python/portable_f64.py`, `portable_f32.py`), not
//! `math`'s, so the module gives the interpreter's bits on any platform; `%` is already the
//! floored remainder the policy format specifies. Observations are converted with `float()`
//! so that integer inputs cannot switch the arithmetic to exact integers.
//!
//! In binary32 the module emulates `f32` exactly: values are Python floats holding binary32
//! values, and every rounded operation is wrapped in `_f32(...)`, which rounds the binary64
//! result to binary32. For `+ - * /` and `sqrt` of binary32 operands this equals the binary32
//! operation: binary64 has 53 ≥ 2·24 + 2 significand bits, so rounding first to binary64 and
//! then to binary32 never differs from rounding once (double rounding is innocuous).

use askama::Template;
use efs_ir::infix::literal;
use efs_ir::ops::{Op, PROTECT_EPS, PROTECT_EPS_F32, Precision};
use efs_ir::policy::ValidPolicy;

use super::c::ensure_newline;
use super::{Helper, Line, Portable, infix_expr, input_names, rounded, score_expr, temp_name};
use crate::Lang;
use crate::lower::Program;
use crate::namer::{self, Namer};
use crate::text;

/// Options of the Python backend.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The controller name shown in the header; default: the environment id made an
    /// identifier.
    pub name: Option<String>,
    /// The arithmetic: binary64 (default) or emulated binary32.
    pub precision: Precision,
}

/// What can go wrong generating Python.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The controller name is not a plain identifier.
    #[error(transparent)]
    BadName(#[from] namer::BadName),
    /// Rendering the template failed.
    #[error("rendering the Python template: {0}")]
    Template(#[from] askama::Error),
}

#[derive(Template)]
#[template(path = "python/policy.py")]
struct ModuleTemplate<'a> {
    header: &'a str,
    n_obs: usize,
    n_actions: usize,
    obs_names: String,
    action_names: String,
    eps: String,
    f32: bool,
    sfx: &'a str,
    has_portable: bool,
    has_exp: bool,
    has_div: bool,
    has_mod: bool,
    has_max: bool,
    has_min: bool,
    has_logistic: bool,
    has_ln: bool,
    has_log2: bool,
    has_log10: bool,
    has_sin: bool,
    has_cos: bool,
    has_cbrt: bool,
    inputs: Vec<(String, usize)>,
    temps: Vec<Line>,
    scores: Vec<Line>,
    score_list: String,
    continuous: bool,
    /// `_clip(s[j], low, high, mid)`, with the action's name and bounds.
    clips: Vec<Line>,
}

/// A tuple body of string literals. Policy names are ASCII identifiers, so they need no
/// escaping; anything else is replaced all the same, never escaped into the literal.
fn string_tuple(names: &[String]) -> String {
    let items: Vec<String> = names
        .iter()
        .map(|n| {
            let safe: String = n
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            format!("\"{safe}\"")
        })
        .collect();
    match items.len() {
        1 => format!("{},", items[0]),
        _ => items.join(", "),
    }
}

/// Generates a Python controller module.
pub fn write_string(policy: &ValidPolicy, options: &Options) -> Result<String, Error> {
    let meta = policy.policy();
    let name = options
        .name
        .clone()
        .unwrap_or_else(|| namer::default_controller_name(&meta.env));
    namer::check_controller_name(&name)?;
    let precision = options.precision;
    let f32 = precision == Precision::F32;
    let sfx = if f32 { "f" } else { "" };
    let program = Program::lower_with(policy, precision);
    let header = text::render_comment(
        &text::header_lines(policy, &name, Lang::Python, precision),
        "#",
        "",
    );
    let mut namer = Namer::new(
        Lang::Python,
        &["obs", "scores", "act", "N_OBS", "N_ACTIONS"],
    );
    let inputs = input_names(&program, &meta.observations, &mut namer);
    let call = |op: Op, args: &[String]| -> String {
        match (op, args) {
            (Op::Abs, [a]) => format!("abs({a})"),
            (Op::SqrtAbs, [a]) => rounded(format!("math.sqrt(abs({a}))"), Lang::Python, precision),
            (Op::Sin, [a]) => format!("_sin{sfx}({a})"),
            (Op::Cos, [a]) => format!("_cos{sfx}({a})"),
            (Op::Cbrt, [a]) => format!("_cbrt{sfx}({a})"),
            _ => {
                let helper = Helper::for_op(op).expect("every other operator has a helper");
                format!("_{}({})", helper.base_name(), args.join(", "))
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
                infix_expr(&t.inst, &inputs, Lang::Python, precision, &call)
            ),
        })
        .collect();
    let scores: Vec<Line> = program
        .scores
        .iter()
        .enumerate()
        .map(|(a, s)| Line {
            blank: a == 0 && !(program.inputs.is_empty() && program.temps.is_empty()),
            comment: Some(format!("{a}: {}", text::comment_text(&s.action))),
            code: format!("s{a} = {}", score_expr(s, &inputs, Lang::Python, precision)),
        })
        .collect();
    let score_list = (0..scores.len())
        .map(|a| format!("s{a}"))
        .collect::<Vec<_>>()
        .join(", ");
    let helpers = Helper::used(&program);
    let has = |h: Helper| helpers.contains(&h);
    let portable = Portable::of(&program);
    let lit = |x: f64| super::constant(x, Lang::Python, precision);
    let clips = super::clip_lines(&program)
        .into_iter()
        .map(|c| Line {
            blank: false,
            comment: Some(c.doc),
            code: format!(
                "_clip(s[{}], {}, {}, {})",
                c.index,
                lit(c.clip.low),
                lit(c.clip.high),
                lit(c.clip.mid)
            ),
        })
        .collect();
    let module = ModuleTemplate {
        header: &header,
        n_obs: policy.n_obs(),
        n_actions: policy.n_actions(),
        obs_names: string_tuple(&meta.observations),
        action_names: string_tuple(&meta.actions),
        // In binary32 the threshold is the f32 nearest 1e-6, spelled exactly as a binary64.
        eps: if f32 {
            literal(f64::from(PROTECT_EPS_F32))
        } else {
            literal(PROTECT_EPS)
        },
        f32,
        sfx,
        has_portable: portable.any(),
        has_exp: portable.exp,
        has_div: has(Helper::Div),
        has_mod: has(Helper::Mod),
        has_max: has(Helper::Max),
        has_min: has(Helper::Min),
        has_logistic: has(Helper::Logistic),
        has_ln: has(Helper::Ln),
        has_log2: has(Helper::Log2),
        has_log10: has(Helper::Log10),
        has_sin: portable.sin,
        has_cos: portable.cos,
        has_cbrt: portable.cbrt,
        inputs: inputs
            .iter()
            .enumerate()
            .filter_map(|(k, n)| n.clone().map(|n| (n, k)))
            .collect(),
        temps,
        scores,
        score_list,
        continuous: program.clips.is_some(),
        clips,
    }
    .render()?;
    Ok(ensure_newline(module))
}
