//! Safe identifiers per target language.
//!
//! Policy names are already plain ASCII identifiers (validation guarantees it), but an
//! observation may still be called `int`, `class`, `fn`, `def`, `None`, `NAN` or `obs`. The
//! [`Namer`] turns a wanted name into one that is valid in the target language, is not one of
//! its keywords or well-known library names, does not clash with the names the generated code
//! itself uses (temporaries `t0`, `t1`, ..., scores `s0`, ..., helpers, parameters), and is distinct from every
//! name handed out before. Renaming appends `_` (then `_2`, `_3`, ...), so `int` becomes
//! `int_`: still recognisable in review.
//!
//! The rules, all languages:
//! - characters other than ASCII letters, digits and `_` become `_`; a name starting with a
//!   digit or `_` gets a `v` in front (leading underscores are reserved in C, mangled in
//!   Python classes, and `_` alone is not a Rust expression);
//! - Rust names are lower-cased (the `non_snake_case` lint is an error under
//!   `#![deny(warnings)]`);
//! - C names without a lower-case letter are treated as macro names (`NAN`, `EDOM`,
//!   `INT32_MAX`) and renamed;
//! - C names starting with `efs_` get a `v` in front too: the prefix is the generated code's
//!   own (its helpers and portable functions, `efs_sin`, `efs_rem_pio2`, ...).

use std::collections::HashSet;

use crate::Lang;

/// Rust keywords (strict, reserved and 2024-edition), primitive types and path roots.
const RUST_RESERVED: &[&str] = &[
    "abstract",
    "alloc",
    "as",
    "async",
    "await",
    "become",
    "bool",
    "box",
    "break",
    "char",
    "const",
    "continue",
    "core",
    "crate",
    "do",
    "dyn",
    "else",
    "enum",
    "extern",
    "f128",
    "f16",
    "f32",
    "f64",
    "false",
    "final",
    "fn",
    "for",
    "gen",
    "i128",
    "i16",
    "i32",
    "i64",
    "i8",
    "if",
    "impl",
    "in",
    "isize",
    "let",
    "loop",
    "macro",
    "macro_rules",
    "match",
    "mod",
    "move",
    "mut",
    "override",
    "priv",
    "pub",
    "raw",
    "ref",
    "return",
    "safe",
    "self",
    "static",
    "std",
    "str",
    "struct",
    "super",
    "trait",
    "true",
    "try",
    "type",
    "typeof",
    "u128",
    "u16",
    "u32",
    "u64",
    "u8",
    "union",
    "unsafe",
    "unsized",
    "use",
    "usize",
    "virtual",
    "where",
    "while",
    "yield",
];

/// C keywords (C89 to C23), C++ keywords (a `.c` file is sometimes compiled as C++), and the
/// identifiers of the headers the generated code includes (`math.h`, `stdint.h`,
/// `string.h`, `float.h`) that are not caught by the macro-name rule.
const C_RESERVED: &[&str] = &[
    // C
    "alignas",
    "alignof",
    "auto",
    "bool",
    "break",
    "case",
    "char",
    "complex",
    "const",
    "constexpr",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "false",
    "float",
    "for",
    "goto",
    "if",
    "imaginary",
    "inline",
    "int",
    "long",
    "noreturn",
    "nullptr",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "static_assert",
    "struct",
    "switch",
    "thread_local",
    "true",
    "typedef",
    "typeof",
    "typeof_unqual",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    // C++
    "and",
    "and_eq",
    "asm",
    "bitand",
    "bitor",
    "catch",
    "char16_t",
    "char32_t",
    "char8_t",
    "class",
    "co_await",
    "co_return",
    "co_yield",
    "compl",
    "concept",
    "const_cast",
    "consteval",
    "constinit",
    "decltype",
    "delete",
    "dynamic_cast",
    "explicit",
    "export",
    "friend",
    "mutable",
    "namespace",
    "new",
    "noexcept",
    "not",
    "not_eq",
    "operator",
    "or",
    "or_eq",
    "private",
    "protected",
    "public",
    "reinterpret_cast",
    "requires",
    "static_cast",
    "template",
    "this",
    "throw",
    "try",
    "typeid",
    "typename",
    "using",
    "virtual",
    "wchar_t",
    "xor",
    "xor_eq",
    // math.h functions (each also with an `f` and an `l` suffix, see `is_reserved`) and
    // function-like macros
    "acos",
    "acosh",
    "asin",
    "asinh",
    "atan",
    "atan2",
    "atanh",
    "cbrt",
    "ceil",
    "copysign",
    "cos",
    "cosh",
    "erf",
    "erfc",
    "exp",
    "exp2",
    "expm1",
    "fabs",
    "fdim",
    "floor",
    "fma",
    "fmax",
    "fmin",
    "fmod",
    "fpclassify",
    "frexp",
    "hypot",
    "ilogb",
    "isfinite",
    "isgreater",
    "isgreaterequal",
    "isinf",
    "isless",
    "islessequal",
    "islessgreater",
    "isnan",
    "isnormal",
    "isunordered",
    "ldexp",
    "lgamma",
    "llrint",
    "llround",
    "log",
    "log10",
    "log1p",
    "log2",
    "logb",
    "lrint",
    "lround",
    "math_errhandling",
    "modf",
    "nan",
    "nearbyint",
    "nextafter",
    "nexttoward",
    "pow",
    "remainder",
    "remquo",
    "rint",
    "round",
    "scalbln",
    "scalbn",
    "signbit",
    "sin",
    "sinh",
    "sqrt",
    "tan",
    "tanh",
    "tgamma",
    "trunc",
    "double_t",
    "float_t",
    "y0",
    "y1",
    "yn",
    "j0",
    "j1",
    "jn",
    "gamma",
    "drem",
    "significand",
    "exp10",
    "pow10",
    "sincos",
    // string.h, stdint.h, stddef.h, errno
    "memcpy",
    "memmove",
    "memset",
    "memcmp",
    "memchr",
    "strlen",
    "errno",
    "offsetof",
    "size_t",
    "ptrdiff_t",
    "uint64_t",
    "uint32_t",
    "int64_t",
    "int32_t",
    "uint8_t",
    "int8_t",
    "uint16_t",
    "int16_t",
    "uintptr_t",
    "intptr_t",
    "intmax_t",
    "uintmax_t",
    "assert",
    "main",
    "abs",
    "labs",
    "exit",
    "abort",
];

/// Python keywords, the constants, and the builtins and modules the generated code uses or
/// that a reader would not expect to see shadowed.
const PYTHON_RESERVED: &[&str] = &[
    "False",
    "None",
    "True",
    "and",
    "as",
    "assert",
    "async",
    "await",
    "break",
    "class",
    "continue",
    "def",
    "del",
    "elif",
    "else",
    "except",
    "finally",
    "for",
    "from",
    "global",
    "if",
    "import",
    "in",
    "is",
    "lambda",
    "nonlocal",
    "not",
    "or",
    "pass",
    "raise",
    "return",
    "try",
    "while",
    "with",
    "yield",
    "abs",
    "all",
    "any",
    "bool",
    "bytes",
    "dict",
    "enumerate",
    "float",
    "int",
    "isinstance",
    "iter",
    "len",
    "list",
    "map",
    "max",
    "min",
    "next",
    "object",
    "open",
    "print",
    "range",
    "round",
    "set",
    "str",
    "sum",
    "tuple",
    "type",
    "zip",
    "math",
    "struct",
    "sys",
    "csv",
    "annotations",
    "ValueError",
    "OverflowError",
    "Exception",
    "self",
    "print_function",
    "divmod",
    "pow",
    "id",
    "input",
    "format",
    "hash",
    "vars",
    "locals",
    "globals",
    "exec",
    "eval",
    "compile",
    "super",
    "property",
    "staticmethod",
    "classmethod",
];

/// True if `word` must not be used as a local name in `lang` (before considering the names the
/// generated code itself reserves).
pub fn is_reserved(lang: Lang, word: &str) -> bool {
    if is_temporary(word) {
        return true;
    }
    match lang {
        Lang::Rust => RUST_RESERVED.contains(&word),
        Lang::Python => PYTHON_RESERVED.contains(&word),
        Lang::C => {
            let bare = |w: &str| C_RESERVED.contains(&w);
            bare(word)
                || word.strip_suffix('f').is_some_and(bare)
                || word.strip_suffix('l').is_some_and(bare)
                || is_c_macro_like(word)
                || word.starts_with("efs_")
        }
    }
}

/// `t<digits>` or `s<digits>`: the names of temporaries and of scores.
pub fn is_temporary(word: &str) -> bool {
    word.strip_prefix(['t', 's'])
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

/// A C name without lower-case letters is a macro name by convention (`NAN`, `EDOM`,
/// `UINT64_C`), unless it ends in `_` or `_<digits>`, the forms the namer produces.
fn is_c_macro_like(word: &str) -> bool {
    if word.bytes().any(|b| b.is_ascii_lowercase()) {
        return false;
    }
    let tail = word.trim_end_matches(|c: char| c.is_ascii_digit());
    !tail.ends_with('_')
}

/// Hands out distinct, safe identifiers for one scope of generated code.
#[derive(Debug, Clone)]
pub struct Namer {
    lang: Lang,
    taken: HashSet<String>,
}

impl Namer {
    /// A namer for `lang` whose generated code itself uses the names in `reserved`.
    pub fn new(lang: Lang, reserved: &[&str]) -> Namer {
        Namer {
            lang,
            taken: reserved.iter().map(|s| (*s).to_owned()).collect(),
        }
    }

    /// The language this namer is for.
    pub fn lang(&self) -> Lang {
        self.lang
    }

    /// Marks `name` as used without handing it out.
    pub fn reserve(&mut self, name: &str) {
        self.taken.insert(name.to_owned());
    }

    fn usable(&self, name: &str) -> bool {
        !self.taken.contains(name) && !is_reserved(self.lang, name)
    }

    /// A fresh identifier as close to `wanted` as the language allows.
    pub fn name(&mut self, wanted: &str) -> String {
        let mut base: String = wanted
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        if self.lang == Lang::Rust {
            base.make_ascii_lowercase();
        }
        if !base.starts_with(|c: char| c.is_ascii_alphabetic())
            || (self.lang == Lang::C && base.starts_with("efs_"))
        {
            base.insert(0, 'v');
        }
        let mut name = base.clone();
        if !self.usable(&name) {
            name = format!("{base}_");
            let mut k = 2u64;
            while !self.usable(&name) {
                name = format!("{base}_{k}");
                k += 1;
            }
        }
        self.taken.insert(name.clone());
        name
    }
}

/// Why a controller name (`--name`) is unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "controller name {0:?} is not a plain identifier: it must start with an ASCII letter, \
     continue with letters, digits and `_`, and be at most 48 characters long"
)]
pub struct BadName(pub String);

/// Checks a controller name: `[A-Za-z][A-Za-z0-9_]*`, at most 48 characters (C prefixes its
/// functions and macros with it, so it needs no other escaping).
pub fn check_controller_name(name: &str) -> Result<(), BadName> {
    let ok = name.len() <= 48
        && name.starts_with(|c: char| c.is_ascii_alphabetic())
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(BadName(name.to_owned()))
    }
}

/// The default controller name: the environment id made an identifier (`-` becomes `_`).
pub fn default_controller_name(env: &str) -> String {
    let mut name: String = env
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !name.starts_with(|c: char| c.is_ascii_alphabetic()) {
        name.insert(0, 'p');
    }
    name.truncate(48);
    name
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(lang: Lang, wanted: &[&str], got: &[&str]) {
        let mut n = Namer::new(lang, &["obs", "scores"]);
        let names: Vec<String> = wanted.iter().map(|w| n.name(w)).collect();
        assert_eq!(names, got);
    }

    #[test]
    fn keywords_are_renamed_per_language() {
        let wanted = ["int", "class", "fn", "def", "None", "x"];
        check(
            Lang::C,
            &wanted,
            &["int_", "class_", "fn", "def", "None", "x"],
        );
        check(
            Lang::Rust,
            &wanted,
            &["int", "class", "fn_", "def", "none", "x"],
        );
        check(
            Lang::Python,
            &wanted,
            &["int_", "class_", "fn", "def_", "None_", "x"],
        );
        // The generated C's own prefix, for every helper and portable function.
        check(
            Lang::C,
            &["efs_sin", "efs_k_sin", "efs"],
            &["vefs_sin", "vefs_k_sin", "efs"],
        );
    }

    #[test]
    fn clashes_get_numbered_suffixes() {
        check(
            Lang::Python,
            &["obs", "obs_", "obs", "t3", "t3_", "scores"],
            &["obs_", "obs__", "obs_2", "t3_", "t3__", "scores_"],
        );
        check(Lang::Rust, &["X", "x", "x_"], &["x", "x_", "x__"]);
    }

    #[test]
    fn leading_underscores_digits_and_macros() {
        check(
            Lang::C,
            &["_", "__x", "_X", "NAN", "EDOM", "sqrt", "sqrtf", "errno"],
            &[
                "v_", "v__x", "v_X", "NAN_", "EDOM_", "sqrt_", "sqrtf_", "errno_",
            ],
        );
        check(Lang::Rust, &["_", "f64", "self"], &["v_", "f64_", "self_"]);
        check(Lang::Python, &["__name__"], &["v__name__"]);
    }

    #[test]
    fn controller_names() {
        assert_eq!(
            default_controller_name("industrial-benchmark"),
            "industrial_benchmark"
        );
        assert!(check_controller_name("cartpole").is_ok());
        for bad in ["", "_x", "9a", "a-b", "a b", "é", &"a".repeat(49)] {
            assert!(check_controller_name(bad).is_err(), "{bad:?}");
        }
    }
}
