//! Code generation from validated policies: lowering and the Rust, C and Python backends.
//!
//! ```text
//! ValidPolicy --lower--> Program --back::rust--> policy.rs   (quote + syn + prettyplease)
//!                                \--back::c-----> policy.h, policy.c   (askama templates)
//!                                 \-back::python-> policy.py           (askama templates)
//! ```
//!
//! Backends take a [`ValidPolicy`], the proof that the policy
//! passed validation, so they never re-check it. [`lower::Program`] fixes *what* is computed
//! and in which order (shared nodes once, dead nodes dropped, temporaries renumbered); each
//! backend only decides the spelling, with a [`namer::Namer`] for safe identifiers and
//! [`text`] for anything that goes into a comment. The output is deterministic: the same
//! policy gives the same bytes on every machine.
//!
//! ```
//! use efs_ir::policy::PolicyBuilder;
//! use efs_codegen::{Lang, generate};
//!
//! let mut b = PolicyBuilder::new("cartpole", &["x", "x_dot", "theta", "theta_dot"], &["left", "right"]);
//! b.head(0.0, &[]).unwrap();
//! b.head(0.0, &[(3.0, "theta"), (1.0, "theta_dot")]).unwrap();
//! let policy = b.build().unwrap();
//! let files = generate(&policy, Lang::C, "cartpole").unwrap();
//! assert_eq!(files[0].file_name("policy"), "policy.h");
//! assert!(files[0].contents.contains("int cartpole_act(const double obs[CARTPOLE_N_OBS]);"));
//! assert!(files[1].contents.contains("scores[1] = 0.0 + (3.0 * theta) + (1.0 * theta_dot);"));
//! ```
#![warn(missing_docs)]

use std::fmt;
use std::str::FromStr;

use efs_ir::ops::Precision;
use efs_ir::policy::ValidPolicy;

pub mod back;
#[cfg(feature = "cli")]
pub mod figures;
pub mod lower;
pub mod namer;
pub mod text;

/// The target languages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Lang {
    /// C99: a header and a source file.
    C,
    /// Rust: one module file.
    Rust,
    /// Python 3: one module that is also a command-line program.
    Python,
}

impl Lang {
    /// Every language, in the order `--lang all` writes them.
    pub const ALL: [Lang; 3] = [Lang::Rust, Lang::C, Lang::Python];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Lang::C => "c",
            Lang::Rust => "rust",
            Lang::Python => "python",
        }
    }
}

impl fmt::Display for Lang {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown language name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown language `{0}` (known: c, rust, python)")]
pub struct UnknownLang(pub String);

impl FromStr for Lang {
    type Err = UnknownLang;
    fn from_str(s: &str) -> Result<Lang, UnknownLang> {
        match s {
            "c" => Ok(Lang::C),
            "rust" => Ok(Lang::Rust),
            "python" => Ok(Lang::Python),
            _ => Err(UnknownLang(s.to_owned())),
        }
    }
}

/// One generated file: its extension and contents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeneratedFile {
    /// `rs`, `h`, `c` or `py`.
    pub extension: &'static str,
    /// The file's text (LF line endings, ending with a newline).
    pub contents: String,
}

impl GeneratedFile {
    /// `stem.extension`.
    pub fn file_name(&self, stem: &str) -> String {
        format!("{stem}.{}", self.extension)
    }
}

/// Any backend's error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// From the Rust backend.
    #[error(transparent)]
    Rust(#[from] back::rust::Error),
    /// From the C backend.
    #[error(transparent)]
    C(#[from] back::c::Error),
    /// From the Python backend.
    #[error(transparent)]
    Python(#[from] back::python::Error),
}

/// Generates the files of one language for a controller called `name` (C writes the header
/// first; its source includes `<stem>.h` with the stem `policy` — use the backend's own
/// `write_string` to choose another).
pub fn generate(policy: &ValidPolicy, lang: Lang, name: &str) -> Result<Vec<GeneratedFile>, Error> {
    generate_with_stem(policy, lang, name, "policy")
}

/// As [`generate`], with the file stem the C source uses to include its header.
pub fn generate_with_stem(
    policy: &ValidPolicy,
    lang: Lang,
    name: &str,
    stem: &str,
) -> Result<Vec<GeneratedFile>, Error> {
    generate_with(policy, lang, name, stem, Precision::F64)
}

/// As [`generate_with_stem`], in the given precision: [`Precision::F32`] gives a controller
/// that takes and returns binary32 and computes every operation in binary32, bit-identical
/// to [`ValidPolicy::scores_into_f32`].
pub fn generate_with(
    policy: &ValidPolicy,
    lang: Lang,
    name: &str,
    stem: &str,
    precision: Precision,
) -> Result<Vec<GeneratedFile>, Error> {
    Ok(match lang {
        Lang::Rust => {
            let opts = back::rust::Options {
                name: Some(name.to_owned()),
                precision,
            };
            vec![GeneratedFile {
                extension: "rs",
                contents: back::rust::write_string(policy, &opts)?,
            }]
        }
        Lang::C => {
            let opts = back::c::Options {
                name: Some(name.to_owned()),
                header_file: Some(format!("{stem}.h")),
                precision,
            };
            let files = back::c::write_string(policy, &opts)?;
            vec![
                GeneratedFile {
                    extension: "h",
                    contents: files.header,
                },
                GeneratedFile {
                    extension: "c",
                    contents: files.source,
                },
            ]
        }
        Lang::Python => {
            let opts = back::python::Options {
                name: Some(name.to_owned()),
                precision,
            };
            vec![GeneratedFile {
                extension: "py",
                contents: back::python::write_string(policy, &opts)?,
            }]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use efs_ir::policy::PolicyBuilder;

    fn policy(formulas: &[&str]) -> ValidPolicy {
        let mut b = PolicyBuilder::new("demo-env", &["a", "b"], &["left", "right"]);
        let terms: Vec<(f64, &str)> = formulas.iter().map(|f| (1.0, *f)).collect();
        b.head(0.0, &terms).unwrap();
        b.head(0.5, &[]).unwrap();
        b.build().unwrap()
    }

    fn all(p: &ValidPolicy) -> String {
        Lang::ALL
            .iter()
            .flat_map(|&l| generate(p, l, "demo").unwrap())
            .map(|f| f.contents)
            .collect()
    }

    #[test]
    fn only_the_helpers_a_policy_uses_are_emitted() {
        let plain = all(&policy(&["a * b + sin(a)"]));
        for helper in [
            "protected_div",
            "protected_mod",
            "logistic",
            "cbrt",
            "fn max",
            "_max",
        ] {
            assert!(
                !plain.contains(helper),
                "{helper} emitted for a policy without it"
            );
        }
        // sin is the portable algorithm, carried by every language (no libm sin).
        assert!(plain.contains("def _sin(x: float) -> float:"));
        assert!(plain.contains("static double efs_sin(double x)"));
        assert!(plain.contains("fn sin(x: f64) -> f64"));
        assert!(!plain.contains("math.sin(") && !plain.contains("f64::sin("));
        for absent in [
            "efs_exp", "efs_ln", "fn exp(", "def _ln(", "efs_cos", "fn cos(",
        ] {
            assert!(
                !plain.contains(absent),
                "{absent} emitted for a policy without it"
            );
        }
        let c = &generate(&policy(&["a / b", "cbrt(a)"]), Lang::C, "demo").unwrap()[1].contents;
        assert!(c.contains("static inline double efs_protected_div(double a, double b)"));
        assert!(c.contains("static double efs_cbrt(double x)"));
        assert!(c.contains("#include <stdint.h>"));
        assert!(!c.contains("efs_protected_mod"));
        let no_cbrt = &generate(&policy(&["a / b"]), Lang::C, "demo").unwrap()[1].contents;
        assert!(!no_cbrt.contains("#include <stdint.h>"));
    }

    #[test]
    fn binary32_controllers_use_float_throughout() {
        let p = policy(&["a * 0.1 + sin(b) / a", "logistic(a) + ln(b) % a", "cbrt(a)"]);
        let c = generate_with(&p, Lang::C, "demo", "policy", Precision::F32).unwrap();
        assert!(
            c[0].contents
                .contains("int demo_act(const float obs[DEMO_N_OBS]);")
        );
        assert!(c[0].contents.contains("#define DEMO_PRECISION \"f32\""));
        let src = &c[1].contents;
        let code: String = src
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect();
        assert!(!code.contains("double"), "a double in the f32 C:\n{src}");
        assert!(src.contains("a * 0.1f"), "f32 literals carry the f suffix");
        assert!(src.contains("efs_sinf(b)") && src.contains("efs_cbrtf(a)"));
        assert!(src.contains("fmodf(") && src.contains("fabsf("));
        let rust = &generate_with(&p, Lang::Rust, "demo", "policy", Precision::F32).unwrap()[0];
        assert!(
            rust.contents
                .contains("pub fn scores(obs: &[f32; N_OBS]) -> [f32; N_ACTIONS]")
        );
        let code: String = rust
            .contents
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect();
        assert!(
            !code.contains("f64"),
            "f64 in the f32 Rust:\n{}",
            rust.contents
        );
        let py = &generate_with(&p, Lang::Python, "demo", "policy", Precision::F32).unwrap()[0];
        // The f32 value of 0.1, exactly, and every rounded operation through _f32.
        assert!(py.contents.contains("_f32(a * 0.10000000149011612)"));
        assert!(py.contents.contains("return \"0x7fc00000\""));
    }

    #[test]
    fn names_and_header_files_are_checked() {
        let p = policy(&["a"]);
        for bad in ["", "1x", "a-b", "x\ny", "_x"] {
            assert!(generate(&p, Lang::C, bad).is_err(), "{bad:?}");
            assert!(generate(&p, Lang::Rust, bad).is_err(), "{bad:?}");
            assert!(generate(&p, Lang::Python, bad).is_err(), "{bad:?}");
        }
        let opts = back::c::Options {
            name: None,
            header_file: Some("x\".h".into()),
            ..Default::default()
        };
        assert!(matches!(
            back::c::write_string(&p, &opts),
            Err(back::c::Error::BadHeaderFile(_))
        ));
        // The default name is the environment id made an identifier.
        let files = back::c::write_string(&p, &back::c::Options::default()).unwrap();
        assert!(
            files
                .header
                .contains("int demo_env_act(const double obs[DEMO_ENV_N_OBS]);")
        );
        assert!(files.source.contains("#include \"demo_env.h\""));
    }

    #[test]
    fn identical_constants_in_every_language() {
        let p = policy(&["a * 0.1 + 1e-7 * b - 1.5e300 * a"]);
        for f in Lang::ALL
            .iter()
            .flat_map(|&l| generate(&p, l, "demo").unwrap())
        {
            if f.extension == "h" {
                continue;
            }
            for lit in ["a * 0.1", "1e-7 * b", "1.5e300 * a"] {
                assert!(f.contents.contains(lit), "{} lacks {lit}", f.extension);
            }
        }
    }
}
