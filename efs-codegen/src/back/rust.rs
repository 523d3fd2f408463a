//! The Rust backend: one module file, built as tokens with `quote`, parsed with `syn` (so the
//! output is checked to be Rust), and formatted with `prettyplease`.
//!
//! API: `pub const N_OBS: usize`, `pub const N_ACTIONS: usize`,
//! `pub fn scores(obs: &[f64; N_OBS]) -> [f64; N_ACTIONS]` and
//! `pub fn act(obs: &[f64; N_OBS]) -> usize` (`f32` throughout in binary32). A continuous
//! policy has `pub const N_ACT: usize` instead of `N_ACTIONS`, and
//! `pub fn act(obs: &[f64; N_OBS]) -> [f64; N_ACT]` returns the commands: each score clipped
//! to its bounds by a private `clip`, a NaN score giving the bounds' midpoint. Helpers are
//! private functions, emitted only when used. The file has no inner attributes, so it works
//! both as `mod policy;` and through `include!`, and it compiles cleanly under
//! `#![deny(warnings)]` and clippy's defaults.
//!
//! The transcendental functions and `sqrt` are pasted from the interpreter's own source,
//! `efs_ir::ops::portable64` / `portable32` (parsed with `syn`, with every function they
//! call), so the controller runs the interpreter's code and needs only `core`: it compiles
//! in a `#![no_std]` crate.
//!
//! Token streams cannot carry ordinary comments, so the header and the formula comments are
//! added to the formatted text afterwards, anchored on the `let` lines they describe.

use std::collections::BTreeSet;
use std::str::FromStr;

use efs_ir::infix::{literal, literal_f32};
use efs_ir::ops::{Op, PORTABLE32_SOURCE, PORTABLE64_SOURCE, PROTECT_EPS, Precision};
use efs_ir::policy::ValidPolicy;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use super::{Helper, input_names, is_negative_literal, temp_name};
use crate::Lang;
use crate::lower::{Inst, Program, Value};
use crate::namer::{self, Namer};
use crate::text;

/// Options of the Rust backend.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The controller name shown in the header; default: the environment id made an
    /// identifier.
    pub name: Option<String>,
    /// The arithmetic: `f64` (default) or `f32` throughout.
    pub precision: Precision,
}

/// What can go wrong generating Rust.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The controller name is not a plain identifier.
    #[error(transparent)]
    BadName(#[from] namer::BadName),
    /// The generated tokens are not valid Rust (a bug in this backend).
    #[error("internal error: the generated Rust does not parse: {0}")]
    Parse(#[from] syn::Error),
    /// A literal could not be tokenised (a bug in this backend).
    #[error("internal error: {0:?} is not a Rust literal")]
    Literal(String),
    /// A comment's anchor line was not found in the formatted code (a bug in this backend).
    #[error("internal error: no line `{0}` to attach a comment to")]
    Anchor(String),
}

/// A float literal token for `|x|`, with a separate `-` for negative values: the text is
/// [`literal`]'s, the same as in C and Python. Infinities and NaN (from folded constant
/// subexpressions) are `f64::INFINITY`, `f64::NEG_INFINITY` and `f64::NAN`.
///
/// In binary32 it is the shortest `f32` literal (the value is already an `f32`), its type
/// inferred from the `f32` arithmetic around it.
fn float_in(x: f64, precision: Precision) -> Result<TokenStream, Error> {
    let real = real_type(precision);
    if x.is_nan() {
        return Ok(quote!(#real::NAN));
    }
    if x.is_infinite() {
        return Ok(if x > 0.0 {
            quote!(#real::INFINITY)
        } else {
            quote!(#real::NEG_INFINITY)
        });
    }
    let text = match precision {
        Precision::F64 => literal(x.abs()),
        Precision::F32 => literal_f32(x.abs() as f32),
    };
    let lit = Literal::from_str(&text).map_err(|_| Error::Literal(text.clone()))?;
    Ok(if x.is_sign_negative() {
        quote!(-#lit)
    } else {
        quote!(#lit)
    })
}

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

fn real_type(precision: Precision) -> Ident {
    ident(precision.name())
}

/// The portable function for `base` (`sin`, `exp`, `sqrt`, ...) in a precision: binary32's
/// carry an `f` suffix (`sinf`).
fn portable_ident(base: &str, precision: Precision) -> Ident {
    match precision {
        Precision::F64 => ident(base),
        Precision::F32 => format_ident!("{}f", base),
    }
}

/// The top-level functions of a portable library's source, by name.
fn portable_items(precision: Precision) -> Result<Vec<(String, syn::ItemFn)>, Error> {
    let source = match precision {
        Precision::F64 => PORTABLE64_SOURCE,
        Precision::F32 => PORTABLE32_SOURCE,
    };
    let file = syn::parse_file(source)?;
    Ok(file
        .items
        .into_iter()
        .filter_map(|item| match item {
            syn::Item::Fn(mut f) => {
                // Private in the controller: its API is `scores` and `act` only.
                f.vis = syn::Visibility::Inherited;
                Some((f.sig.ident.to_string(), f))
            }
            _ => None,
        })
        .collect())
}

/// The names of every portable function of both precisions, parsed once. They are all
/// reserved, whether or not a controller needs them, so that observation names never depend
/// on which operators a policy uses. (Only names are cached: syn's trees are not `Sync`.)
fn portable_names() -> Result<&'static [String], Error> {
    static NAMES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    if let Some(names) = NAMES.get() {
        return Ok(names);
    }
    let mut names = Vec::new();
    for precision in [Precision::F64, Precision::F32] {
        names.extend(portable_items(precision)?.into_iter().map(|(n, _)| n));
    }
    Ok(NAMES.get_or_init(|| names))
}

/// Every identifier in a token stream, recursively.
fn idents(tokens: TokenStream, out: &mut BTreeSet<String>) {
    for tt in tokens {
        match tt {
            proc_macro2::TokenTree::Ident(i) => {
                out.insert(i.to_string());
            }
            proc_macro2::TokenTree::Group(g) => idents(g.stream(), out),
            _ => {}
        }
    }
}

/// The portable functions `roots` need, with every function they call, in source order.
fn portable_closure(items: Vec<(String, syn::ItemFn)>, roots: &[String]) -> Vec<syn::ItemFn> {
    let mut need: BTreeSet<String> = roots.iter().cloned().collect();
    let mut todo: Vec<String> = roots.to_vec();
    while let Some(name) = todo.pop() {
        let Some((_, f)) = items.iter().find(|(n, _)| *n == name) else {
            continue;
        };
        let mut called = BTreeSet::new();
        idents(quote!(#f), &mut called);
        for c in called {
            if c != name && items.iter().any(|(n, _)| *n == c) && need.insert(c.clone()) {
                todo.push(c);
            }
        }
    }
    items
        .into_iter()
        .filter(|(n, _)| need.contains(n))
        .map(|(_, f)| f)
        .collect()
}

fn helper_ident(h: Helper) -> Ident {
    ident(h.base_name())
}

struct Emitter<'a> {
    inputs: &'a [Option<String>],
    precision: Precision,
}

impl Emitter<'_> {
    fn operand(&self, v: Value) -> Result<TokenStream, Error> {
        Ok(match v {
            Value::Input(k) => {
                let name = ident(self.inputs[k].as_deref().expect("read inputs are named"));
                quote!(#name)
            }
            Value::Const(c) => float_in(c, self.precision)?,
            Value::Temp(i) => {
                let t = format_ident!("t{}", i);
                quote!(#t)
            }
        })
    }

    fn inst(&self, inst: &Inst) -> Result<TokenStream, Error> {
        let real = real_type(self.precision);
        let p = |base: &str| portable_ident(base, self.precision);
        Ok(match *inst {
            Inst::Folded(c) => float_in(c, self.precision)?,
            Inst::Binary(op, a, b) => {
                let (x, y) = (self.operand(a)?, self.operand(b)?);
                match op {
                    Op::Add => quote!(#x + #y),
                    Op::Sub => quote!(#x - #y),
                    Op::Mul => quote!(#x * #y),
                    _ => {
                        let f = helper_ident(Helper::for_op(op).expect("helper"));
                        quote!(#f(#x, #y))
                    }
                }
            }
            Inst::Unary(op, v) => {
                let x = self.operand(v)?;
                match op {
                    Op::Neg if is_negative_literal(v) => quote!(-(#x)),
                    Op::Neg => quote!(-#x),
                    Op::Square => quote!(#x * #x),
                    Op::Cube => quote!(#x * #x * #x),
                    Op::Abs => quote!(#real::abs(#x)),
                    Op::SqrtAbs => {
                        let f = p("sqrt");
                        quote!(#f(#real::abs(#x)))
                    }
                    Op::Sin | Op::Cos | Op::Cbrt => {
                        let f = p(op.name());
                        quote!(#f(#x))
                    }
                    _ => {
                        let f = helper_ident(Helper::for_op(op).expect("helper"));
                        quote!(#f(#x))
                    }
                }
            }
        })
    }
}

fn helper_tokens(h: Helper, precision: Precision) -> Result<TokenStream, Error> {
    // In binary32 the literal `1e-6` is read as the f32 nearest 1e-6, `PROTECT_EPS_F32`.
    let eps = float_in(
        match precision {
            Precision::F64 => PROTECT_EPS,
            Precision::F32 => f64::from(efs_ir::ops::PROTECT_EPS_F32),
        },
        precision,
    )?;
    let real = real_type(precision);
    let exp = portable_ident("exp", precision);
    let ln = portable_ident("ln", precision);
    let log2 = portable_ident("log2", precision);
    let log10 = portable_ident("log10", precision);
    Ok(match h {
        Helper::Div => quote! {
            /// `a` if `|b| < 1e-6`, else `a / b`.
            fn protected_div(a: #real, b: #real) -> #real {
                if #real::abs(b) < #eps { a } else { a / b }
            }
        },
        Helper::Mod => quote! {
            /// The floored remainder of `a` by `d` (as Python's `%`), `d = 1` if `|b| < 1e-6`
            /// else `b`.
            fn protected_mod(a: #real, b: #real) -> #real {
                let d = if #real::abs(b) < #eps { 1.0 } else { b };
                let r = a % d;
                if r != 0.0 {
                    if (r < 0.0) != (d < 0.0) { r + d } else { r }
                } else {
                    #real::copysign(0.0, d)
                }
            }
        },
        Helper::Max => quote! {
            /// `b` if `b > a`, else `a` (a NaN in `b` never wins).
            fn max(a: #real, b: #real) -> #real {
                if b > a { b } else { a }
            }
        },
        Helper::Min => quote! {
            /// `b` if `b < a`, else `a` (a NaN in `b` never wins).
            fn min(a: #real, b: #real) -> #real {
                if b < a { b } else { a }
            }
        },
        Helper::Logistic => quote! {
            /// `1 / (1 + exp(-a))`.
            fn logistic(a: #real) -> #real {
                1.0 / (1.0 + #exp(-a))
            }
        },
        Helper::Ln => quote! {
            /// `0` if `|a| < 1e-6`, else `ln |a|`.
            fn protected_ln(a: #real) -> #real {
                let m = #real::abs(a);
                if m < #eps { 0.0 } else { #ln(m) }
            }
        },
        Helper::Log2 => quote! {
            /// `0` if `|a| < 1e-6`, else `log2 |a|`.
            fn protected_log2(a: #real) -> #real {
                let m = #real::abs(a);
                if m < #eps { 0.0 } else { #log2(m) }
            }
        },
        Helper::Log10 => quote! {
            /// `0` if `|a| < 1e-6`, else `log10 |a|`.
            fn protected_log10(a: #real) -> #real {
                let m = #real::abs(a);
                if m < #eps { 0.0 } else { #log10(m) }
            }
        },
    })
}

/// Generates a Rust controller module.
pub fn write_string(policy: &ValidPolicy, options: &Options) -> Result<String, Error> {
    let meta = policy.policy();
    let name = options
        .name
        .clone()
        .unwrap_or_else(|| namer::default_controller_name(&meta.env));
    namer::check_controller_name(&name)?;
    let precision = options.precision;
    let real = real_type(precision);
    let program = Program::lower_with(policy, precision);
    let items = portable_items(precision)?;
    let mut reserved = vec![
        "obs",
        "scores",
        "act",
        "best",
        "i",
        "v",
        "n_obs",
        "n_actions",
    ];
    let command_locals: Vec<String> = (0..policy.n_actions()).map(|j| format!("a{j}")).collect();
    if policy.is_continuous() {
        reserved.extend(command_locals.iter().map(String::as_str));
    }
    reserved.extend(Helper::ALL.iter().map(|h| h.base_name()));
    reserved.extend(portable_names()?.iter().map(String::as_str));
    let mut namer = Namer::new(Lang::Rust, &reserved);
    let inputs = input_names(&program, &meta.observations, &mut namer);
    let em = Emitter {
        inputs: &inputs,
        precision,
    };

    let mut body = TokenStream::new();
    if program.inputs.is_empty() {
        body.extend(quote!(let _ = obs;));
    }
    for &k in &program.inputs {
        let local = ident(inputs[k].as_deref().expect("read inputs are named"));
        let k = Literal::usize_unsuffixed(k);
        body.extend(quote!(let #local = obs[#k];));
    }
    for (i, t) in program.temps.iter().enumerate() {
        let name = format_ident!("t{}", i);
        let value = em.inst(&t.inst)?;
        body.extend(quote!(let #name = #value;));
    }
    let mut score_names = Vec::new();
    for (a, s) in program.scores.iter().enumerate() {
        let name = format_ident!("s{}", a);
        let mut sum = float_in(s.intercept, precision)?;
        for term in &s.terms {
            let c = float_in(term.coef.abs(), precision)?;
            let v = em.operand(term.value)?;
            sum.extend(if term.coef.is_sign_negative() {
                quote!(- #c * #v)
            } else {
                quote!(+ #c * #v)
            });
        }
        body.extend(quote!(let #name = #sum;));
        score_names.push(name);
    }
    let helpers = Helper::used(&program)
        .into_iter()
        .map(|h| helper_tokens(h, precision))
        .collect::<Result<Vec<_>, _>>()?;
    let portable = super::Portable::of(&program);
    let mut roots = Vec::new();
    for (used, base) in [
        (portable.sin, "sin"),
        (portable.cos, "cos"),
        (portable.exp, "exp"),
        (portable.ln, "ln"),
        (portable.log2, "log2"),
        (portable.log10, "log10"),
        (portable.cbrt, "cbrt"),
        (program.uses(Op::SqrtAbs), "sqrt"),
    ] {
        if used {
            roots.push(portable_ident(base, precision).to_string());
        }
    }
    let pasted = portable_closure(items, &roots);
    let tokens = api_tokens(
        policy,
        &program,
        &real,
        (body, score_names),
        (helpers, pasted),
    )?;
    let clip_lines = super::clip_lines(&program);
    let file: syn::File = syn::parse2(tokens)?;
    let code = prettyplease::unparse(&file);

    // Comments above the lines they describe.
    let mut comments: Vec<Annotation> = Vec::new();
    for (i, t) in program.temps.iter().enumerate() {
        let blank = i == 0 && !program.inputs.is_empty();
        if t.feature.is_some() || blank {
            comments.push(Annotation {
                local: temp_name(i),
                comment: t.feature.as_deref().map(text::formula_comment),
                blank,
            });
        }
    }
    for (a, s) in program.scores.iter().enumerate() {
        comments.push(Annotation {
            local: format!("s{a}"),
            comment: Some(format!("{a}: {}", text::comment_text(&s.action))),
            blank: a == 0 && !(program.inputs.is_empty() && program.temps.is_empty()),
        });
    }
    for c in &clip_lines {
        comments.push(Annotation {
            local: format!("a{}", c.index),
            comment: Some(c.doc.clone()),
            blank: false,
        });
    }
    let code = separate_items(&attach_comments(&code, &comments)?);
    let header = text::render_comment(
        &text::header_lines(policy, &name, Lang::Rust, precision),
        "//",
        "",
    );
    Ok(format!("{header}\n{code}"))
}

/// The module's items: the API (argmax or continuous), the helpers and the pasted portable
/// functions.
fn api_tokens(
    policy: &ValidPolicy,
    program: &Program,
    real: &Ident,
    (body, score_names): (TokenStream, Vec<Ident>),
    (helpers, pasted): (Vec<TokenStream>, Vec<syn::ItemFn>),
) -> Result<TokenStream, Error> {
    let precision = program.precision;
    let n_obs = Literal::usize_unsuffixed(policy.n_obs());
    let n_actions = Literal::usize_unsuffixed(policy.n_actions());
    let clip_lines = super::clip_lines(program);
    Ok(if program.clips.is_some() {
        let mut act = TokenStream::new();
        let mut locals = Vec::new();
        for c in &clip_lines {
            let local = format_ident!("a{}", c.index);
            let j = Literal::usize_unsuffixed(c.index);
            let (low, high, mid) = (
                float_in(c.clip.low, precision)?,
                float_in(c.clip.high, precision)?,
                float_in(c.clip.mid, precision)?,
            );
            act.extend(quote!(let #local = clip(s[#j], #low, #high, #mid);));
            locals.push(local);
        }
        quote! {
            /// The number of observation components.
            pub const N_OBS: usize = #n_obs;
            /// The number of actuator commands.
            pub const N_ACT: usize = #n_actions;

            /// Every command's score (before its clip) for the observation `obs`.
            #[allow(clippy::approx_constant, clippy::eq_op, clippy::neg_multiply)]
            pub fn scores(obs: &[#real; N_OBS]) -> [#real; N_ACT] {
                #body
                [#(#score_names),*]
            }

            /// The commands for the observation `obs`: each score clipped to its bounds, and
            /// a NaN score gives the midpoint of its bounds.
            pub fn act(obs: &[#real; N_OBS]) -> [#real; N_ACT] {
                let s = scores(obs);
                #act
                [#(#locals),*]
            }

            /// `x` clipped to `[low, high]`, and `mid` for a NaN `x` (every comparison with a
            /// NaN is false).
            fn clip(x: #real, low: #real, high: #real, mid: #real) -> #real {
                if x < low {
                    low
                } else if x > high {
                    high
                } else if x >= low {
                    x
                } else {
                    mid
                }
            }

            #(#helpers)*

            #(#pasted)*
        }
    } else {
        quote! {
        /// The number of observation components.
        pub const N_OBS: usize = #n_obs;
        /// The number of actions.
        pub const N_ACTIONS: usize = #n_actions;

        /// Every action's score for the observation `obs`.
        #[allow(clippy::approx_constant, clippy::eq_op, clippy::neg_multiply)]
        pub fn scores(obs: &[#real; N_OBS]) -> [#real; N_ACTIONS] {
            #body
            [#(#score_names),*]
        }

        /// The chosen action for the observation `obs`: the first index with the greatest
        /// score (ties go to the lowest index, NaN never wins).
        pub fn act(obs: &[#real; N_OBS]) -> usize {
            let s = scores(obs);
            let mut best = 0;
            for (i, &v) in s.iter().enumerate().skip(1) {
                if v > s[best] {
                    best = i;
                }
            }
            best
        }

        #(#helpers)*

        #(#pasted)*
        }
    })
}

/// What to put above the line that defines a local.
struct Annotation {
    local: String,
    comment: Option<String>,
    blank: bool,
}

/// Inserts an empty line and/or `// comment` above the `let NAME` line of each annotation.
fn attach_comments(code: &str, notes: &[Annotation]) -> Result<String, Error> {
    let mut pending: std::collections::HashMap<&str, &Annotation> =
        notes.iter().map(|n| (n.local.as_str(), n)).collect();
    let mut out = String::with_capacity(code.len() + notes.len() * 40);
    for line in code.lines() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix("let ") {
            let name = rest.split([' ', ':', '=', ';']).next().unwrap_or("");
            if let Some(note) = pending.remove(name) {
                if note.blank {
                    out.push('\n');
                }
                if let Some(c) = &note.comment {
                    out.push_str(&line[..line.len() - trimmed.len()]);
                    out.push_str("// ");
                    out.push_str(c);
                    out.push('\n');
                }
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    match notes
        .iter()
        .find(|n| pending.contains_key(n.local.as_str()))
    {
        Some(n) => Err(Error::Anchor(format!("let {}", n.local))),
        None => Ok(out),
    }
}

/// An empty line between top-level items (prettyplease prints them back to back).
fn separate_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len() + 256);
    let mut prev_ends_item = false;
    for line in code.lines() {
        let starts_item = ["///", "#[", "pub ", "fn ", "const "]
            .iter()
            .any(|p| line.starts_with(p));
        if starts_item && prev_ends_item {
            out.push('\n');
        }
        prev_ends_item = line == "}" || (line.ends_with(';') && !line.starts_with(' '));
        out.push_str(line);
        out.push('\n');
    }
    out
}
