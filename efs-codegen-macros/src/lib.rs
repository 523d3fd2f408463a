//! `include_policy!`: a policy file compiled into its Rust controller when the crate builds.
//!
//! ```ignore
//! mod cartpole {
//!     efs_codegen_macros::include_policy!("policies/cartpole.json");
//! }
//! let action = cartpole::act(&[0.0, 0.1, -0.02, 0.3]);
//! ```
//!
//! The macro expands to the items of the module `efs-codegen emit --lang rust` writes for
//! the same policy (token for token: the generator is the same function), plus one private
//! `const` holding the file's bytes through `include_bytes!`, which makes rustc record the
//! JSON as an input of the crate: cargo rebuilds, and the macro re-runs, when it changes.
//!
//! - The path is relative to the invoking crate's `CARGO_MANIFEST_DIR` (as `build.rs`
//!   paths are), or absolute.
//! - Options after the path: `name = "..."` (the controller name in the header comment;
//!   default: the environment id with `-` made `_`) and `precision = "f64" | "f32"`.
//! - A file that cannot be read, is not a valid policy or cannot be compiled becomes a
//!   compile error at the path literal, naming the file and the problem.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use efs_codegen::Lang;
use efs_ir::ops::Precision;
use proc_macro2::{Span, TokenStream};
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::{Ident, LitStr, Token};

/// Expands to the Rust controller of the policy file at the given path (see the crate docs).
#[proc_macro]
pub fn include_policy(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    let args = syn::parse_macro_input!(input as Args);
    let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
    match expand(&args, manifest_dir.as_deref()) {
        Ok(tokens) => tokens.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// The macro's arguments: `"path" (, key = "value")*`.
struct Args {
    path: LitStr,
    name: Option<String>,
    precision: Precision,
}

impl Parse for Args {
    fn parse(input: ParseStream<'_>) -> syn::Result<Args> {
        let path: LitStr = input.parse()?;
        let mut args = Args {
            path,
            name: None,
            precision: Precision::F64,
        };
        while !input.is_empty() {
            input.parse::<Token![,]>()?;
            if input.is_empty() {
                break;
            }
            let key: Ident = input.parse()?;
            input.parse::<Token![=]>()?;
            let value: LitStr = input.parse()?;
            match key.to_string().as_str() {
                "name" => args.name = Some(value.value()),
                "precision" => {
                    args.precision = value
                        .value()
                        .parse()
                        .map_err(|e| syn::Error::new(value.span(), format!("{e}")))?
                }
                other => {
                    return Err(syn::Error::new(
                        key.span(),
                        format!("unknown option `{other}` (known: name, precision)"),
                    ));
                }
            }
        }
        Ok(args)
    }
}

/// The expansion, with errors at the path literal.
fn expand(args: &Args, manifest_dir: Option<&Path>) -> syn::Result<TokenStream> {
    let span = args.path.span();
    let written = args.path.value();
    let path = match manifest_dir {
        Some(dir) => dir.join(&written),
        None => PathBuf::from(&written),
    };
    let fail = |message: String| syn::Error::new(span, message);
    let code = controller_source(&path, args.name.as_deref(), args.precision).map_err(fail)?;
    let items: TokenStream = code.parse().map_err(|e| {
        fail(format!(
            "policy file `{}`: the generated Rust does not tokenize: {e}",
            path.display()
        ))
    })?;
    let tracked = path.to_str().ok_or_else(|| {
        fail(format!(
            "policy file `{}`: the path is not UTF-8, which include_bytes! needs",
            path.display()
        ))
    })?;
    let tracked = LitStr::new(tracked, Span::call_site());
    Ok(quote! {
        #items
        // Makes the policy file an input of this crate, so editing it rebuilds the controller.
        const _: &[u8] = include_bytes!(#tracked);
    })
}

/// What `efs-codegen emit --lang rust` writes for the policy at `path`.
fn controller_source(
    path: &Path,
    name: Option<&str>,
    precision: Precision,
) -> Result<String, String> {
    let policy = efs_ir::policy::load_policy(path).map_err(|e| e.to_string())?;
    let name = name.map_or_else(|| policy.policy().env.replace('-', "_"), str::to_owned);
    let files = efs_codegen::generate_with(&policy, Lang::Rust, &name, "policy", precision)
        .map_err(|e| format!("policy file `{}`: {e}", path.display()))?;
    files.into_iter().next().map(|f| f.contents).ok_or_else(|| {
        format!(
            "policy file `{}`: the Rust backend wrote no file",
            path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    fn args(text: &str) -> syn::Result<Args> {
        syn::parse_str(text)
    }

    #[test]
    fn expands_to_exactly_the_emitted_module_and_the_tracking_const() {
        for (env, precision, file) in [
            ("cartpole", "f64", "policy.rs"),
            ("industrial-benchmark", "f32", "policy_f32.rs"),
        ] {
            let a = args(&format!(
                r#""generated/{env}/policy.json", precision = "{precision}""#
            ))
            .unwrap();
            let got = expand(&a, Some(&root())).unwrap().to_string();
            let emitted =
                std::fs::read_to_string(root().join("generated").join(env).join(file)).unwrap();
            let emitted: TokenStream = emitted.parse().unwrap();
            let json = root().join("generated").join(env).join("policy.json");
            let tracked = LitStr::new(json.to_str().unwrap(), Span::call_site());
            let want = quote! { #emitted const _: &[u8] = include_bytes!(#tracked); };
            assert_eq!(got, want.to_string(), "{env} {precision}");
        }
    }

    #[test]
    fn errors_name_the_file_and_the_problem() {
        let e = |text: &str| match expand(&args(text).unwrap(), Some(&root())) {
            Ok(_) => panic!("{text} expanded"),
            Err(e) => e.to_string(),
        };
        let missing = e(r#""no/such/policy.json""#);
        assert!(
            missing.contains("no/such/policy.json") && missing.contains("cannot read"),
            "{missing}"
        );
        let not_policy = e(r#""generated/teachers/cartpole/teacher.json""#);
        assert!(
            not_policy.contains("teacher.json") && not_policy.contains("invalid policy"),
            "{not_policy}"
        );
    }

    #[test]
    fn bad_options_are_reported() {
        let unknown = args(r#""p.json", colour = "red""#)
            .err()
            .unwrap()
            .to_string();
        assert_eq!(unknown, "unknown option `colour` (known: name, precision)");
        let precision = args(r#""p.json", precision = "f16""#)
            .err()
            .unwrap()
            .to_string();
        assert!(precision.contains("f16"), "{precision}");
        assert!(args("p.json").is_err(), "the path must be a string literal");
        let named = args(r#""p.json", name = "pole","#).unwrap();
        assert_eq!(named.name.as_deref(), Some("pole"));
    }
}
