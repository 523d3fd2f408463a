//! The Rust backend: one module file, built as tokens with `quote`, parsed with `syn` (so the
//! output is checked to be Rust), and formatted with `prettyplease`.
//!
//! API: `pub const N_OBS: usize`, `pub const N_ACTIONS: usize`,
//! `pub fn scores(obs: &[f64; N_OBS]) -> [f64; N_ACTIONS]` and
//! `pub fn act(obs: &[f64; N_OBS]) -> usize`; helpers are private functions, emitted only when
//! used. The file has no inner attributes, so it works both as `mod policy;` and through
//! `include!`, and it compiles cleanly under `#![deny(warnings)]` and clippy's defaults.
//!
//! Token streams cannot carry ordinary comments, so the header and the formula comments are
//! added to the formatted text afterwards, anchored on the `let` lines they describe.
//!
//! There is no `no_std` variant: the `libm` crate's `sin`, `cos`, `exp` and logarithms are
//! ports of musl's, which differ in the last bit from the glibc functions the interpreter,
//! C and Python use, so the controller would no longer be bit-identical.

use std::str::FromStr;

use efs_core::infix::literal;
use efs_core::ops::{Op, PROTECT_EPS};
use efs_core::policy::ValidPolicy;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use super::{Helper, input_names, is_negative_literal, temp_name};
use crate::Lang;
use crate::lower::{Inst, Program, Value};
use crate::namer::{self, Namer};
use crate::text::{self, Flavor};

/// Options of the Rust backend.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The controller name shown in the header; default: the environment id made an
    /// identifier.
    pub name: Option<String>,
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
fn float(x: f64) -> Result<TokenStream, Error> {
    if x.is_nan() {
        return Ok(quote!(f64::NAN));
    }
    if x.is_infinite() {
        return Ok(if x > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        });
    }
    let text = literal(x.abs());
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

fn helper_ident(h: Helper) -> Ident {
    ident(h.base_name())
}

struct Emitter<'a> {
    inputs: &'a [Option<String>],
}

impl Emitter<'_> {
    fn operand(&self, v: Value) -> Result<TokenStream, Error> {
        Ok(match v {
            Value::Input(k) => {
                let name = ident(self.inputs[k].as_deref().expect("read inputs are named"));
                quote!(#name)
            }
            Value::Const(c) => float(c)?,
            Value::Temp(i) => {
                let t = format_ident!("t{}", i);
                quote!(#t)
            }
        })
    }

    fn inst(&self, inst: &Inst) -> Result<TokenStream, Error> {
        Ok(match *inst {
            Inst::Folded(c) => float(c)?,
            Inst::Binary(op, a, b) => {
                let (x, y) = (self.operand(a)?, self.operand(b)?);
                match op {
                    Op::Add => quote!(#x + #y),
                    Op::Sub => quote!(#x - #y),
                    Op::Mul => quote!(#x * #y),
                    _ => {
                        let f = helper_ident(Helper::for_op(op, Lang::Rust).expect("helper"));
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
                    Op::Abs => quote!(f64::abs(#x)),
                    Op::SqrtAbs => quote!(f64::sqrt(f64::abs(#x))),
                    Op::Sin => quote!(f64::sin(#x)),
                    Op::Cos => quote!(f64::cos(#x)),
                    _ => {
                        let f = helper_ident(Helper::for_op(op, Lang::Rust).expect("helper"));
                        quote!(#f(#x))
                    }
                }
            }
        })
    }
}

fn helper_tokens(h: Helper) -> Result<TokenStream, Error> {
    let eps = float(PROTECT_EPS)?;
    Ok(match h {
        Helper::Div => quote! {
            /// `a` if `|b| < 1e-6`, else `a / b`.
            fn protected_div(a: f64, b: f64) -> f64 {
                if f64::abs(b) < #eps { a } else { a / b }
            }
        },
        Helper::Mod => quote! {
            /// The floored remainder of `a` by `d` (as Python's `%`), `d = 1` if `|b| < 1e-6`
            /// else `b`.
            fn protected_mod(a: f64, b: f64) -> f64 {
                let d = if f64::abs(b) < #eps { 1.0 } else { b };
                let r = a % d;
                if r != 0.0 {
                    if (r < 0.0) != (d < 0.0) { r + d } else { r }
                } else {
                    f64::copysign(0.0, d)
                }
            }
        },
        Helper::Max => quote! {
            /// `b` if `b > a`, else `a` (a NaN in `b` never wins).
            fn max(a: f64, b: f64) -> f64 {
                if b > a { b } else { a }
            }
        },
        Helper::Min => quote! {
            /// `b` if `b < a`, else `a` (a NaN in `b` never wins).
            fn min(a: f64, b: f64) -> f64 {
                if b < a { b } else { a }
            }
        },
        Helper::Logistic => quote! {
            /// `1 / (1 + exp(-a))`.
            fn logistic(a: f64) -> f64 {
                1.0 / (1.0 + f64::exp(-a))
            }
        },
        Helper::Ln => quote! {
            /// `0` if `|a| < 1e-6`, else `ln |a|`.
            fn protected_ln(a: f64) -> f64 {
                let m = f64::abs(a);
                if m < #eps { 0.0 } else { f64::ln(m) }
            }
        },
        Helper::Log2 => quote! {
            /// `0` if `|a| < 1e-6`, else `log2 |a|`.
            fn protected_log2(a: f64) -> f64 {
                let m = f64::abs(a);
                if m < #eps { 0.0 } else { f64::log2(m) }
            }
        },
        Helper::Log10 => quote! {
            /// `0` if `|a| < 1e-6`, else `log10 |a|`.
            fn protected_log10(a: f64) -> f64 {
                let m = f64::abs(a);
                if m < #eps { 0.0 } else { f64::log10(m) }
            }
        },
        Helper::Cbrt => {
            let [p0, p1, p2, p3, p4] = super::c::CBRT_COEFFICIENTS;
            let (p0, p1, p2) = (float(p0)?, float(p1)?, float(p2)?);
            let (p3, p4) = (float(p3)?, float(p4)?);
            let two54 = float(f64::from_bits(0x4350000000000000))?;
            quote! {
                /// The real cube root by the FreeBSD/musl algorithm, in plain IEEE-754
                /// arithmetic so that it gives the same bits everywhere (`f64::cbrt` and the C
                /// libraries' `cbrt` differ in the last bit).
                fn cbrt(x: f64) -> f64 {
                    const B1: u32 = 715_094_163;
                    const B2: u32 = 696_219_795;
                    const P0: f64 = #p0;
                    const P1: f64 = #p1;
                    const P2: f64 = #p2;
                    const P3: f64 = #p3;
                    const P4: f64 = #p4;
                    let mut bits = x.to_bits();
                    let mut hx = (bits >> 32) as u32 & 0x7fff_ffff;
                    if hx >= 0x7ff0_0000 {
                        return x + x;
                    }
                    if hx < 0x0010_0000 {
                        bits = (x * #two54).to_bits();
                        hx = (bits >> 32) as u32 & 0x7fff_ffff;
                        if hx == 0 {
                            return x;
                        }
                        hx = hx / 3 + B2;
                    } else {
                        hx = hx / 3 + B1;
                    }
                    let mut t = f64::from_bits((bits & (1 << 63)) | (u64::from(hx) << 32));
                    let r = (t * t) * (t / x);
                    t *= (P0 + r * (P1 + r * P2)) + ((r * r) * r) * (P3 + r * P4);
                    t = f64::from_bits(t.to_bits().wrapping_add(0x8000_0000) & 0xffff_ffff_c000_0000);
                    let s = t * t;
                    let r = x / s;
                    let w = t + t;
                    let r = (r - t) / (w + r);
                    t + t * r
                }
            }
        }
        Helper::Sin | Helper::Cos => TokenStream::new(),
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
    let program = Program::lower(policy);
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
    reserved.extend(Helper::ALL.iter().map(|h| h.base_name()));
    let mut namer = Namer::new(Lang::Rust, &reserved);
    let inputs = input_names(&program, &meta.observations, &mut namer);
    let em = Emitter { inputs: &inputs };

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
        let mut sum = float(s.intercept)?;
        for term in &s.terms {
            let c = float(term.coef.abs())?;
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
    let helpers = Helper::used(&program, Lang::Rust)
        .into_iter()
        .map(helper_tokens)
        .collect::<Result<Vec<_>, _>>()?;
    let n_obs = Literal::usize_unsuffixed(policy.n_obs());
    let n_actions = Literal::usize_unsuffixed(policy.n_actions());
    let tokens = quote! {
        /// The number of observation components.
        pub const N_OBS: usize = #n_obs;
        /// The number of actions.
        pub const N_ACTIONS: usize = #n_actions;

        /// Every action's score for the observation `obs`.
        #[allow(clippy::approx_constant, clippy::eq_op, clippy::neg_multiply)]
        pub fn scores(obs: &[f64; N_OBS]) -> [f64; N_ACTIONS] {
            #body
            [#(#score_names),*]
        }

        /// The chosen action for the observation `obs`: the first index with the greatest
        /// score (ties go to the lowest index, NaN never wins).
        pub fn act(obs: &[f64; N_OBS]) -> usize {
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
    };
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
    let code = separate_items(&attach_comments(&code, &comments)?);
    let header = text::render_comment(&text::header_lines(policy, &name, Flavor::Rust), "//", "");
    Ok(format!("{header}\n{code}"))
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
