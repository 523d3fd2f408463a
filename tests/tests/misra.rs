//! The generated C controllers against MISRA C:2012 (cppcheck's addon) and a strict warning
//! set (gcc, clang, and arm-none-eabi-gcc at `-Os` for the Cortex-M4F), in binary64 and
//! binary32: the shipped controllers (the four argmax ones and each continuous
//! `generated/<env>/policy.json` once checked in), the continuous fixtures of
//! `tests/in/continuous/` and seeded corpora of random policies over all 19 operators (argmax and continuous, the
//! latter with `efs_clip` and `void NAME_act(obs, act)`), each beside a caller translation
//! unit that uses its whole API.
//!
//! Every MISRA finding must be covered by a deviation of `docs/MISRA.md` (rule and
//! function), and every deviation there must still be needed. Both gates are shown to fail
//! on an injected finding. Needs `cppcheck`, `clang` and `arm-none-eabi-gcc` (`.ci/run`
//! installs them); without them the test says so and skips, unless `EFS_FIRMWARE=require`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use efs_core::policy::{ValidPolicy, load_policy};
use efs_tests::firmware::{
    M4_CPU, PRECISIONS, Precision, c_files, continuous_corpus, on_path, random_corpus, required,
};
use efs_tests::root;
use efs_tests::toolchain::fresh_dir;

const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

/// The strict warning set of the issue (and of docs/MISRA.md).
const STRICT: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wconversion",
    "-Wsign-conversion",
    "-Wdouble-promotion",
    "-Wfloat-equal",
    "-Wshadow",
    "-Wcast-qual",
    "-Wstrict-prototypes",
    "-Wmissing-prototypes",
    "-Wundef",
    "-Werror",
];

fn scratch(name: &str) -> PathBuf {
    fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

/// Whether every tool is installed; otherwise a loud skip, or a failure under
/// `EFS_FIRMWARE=require`.
fn tools(names: &[&str], what: &str) -> bool {
    for t in names {
        if !on_path(t) {
            assert!(
                !required(),
                "EFS_FIRMWARE=require and {t} not found (needed for {what})"
            );
            eprintln!("\n*** {what}: skipped: {t} not found\n");
            return false;
        }
    }
    true
}

/// A controller written to disk: its name and the paths of its source and caller.
struct Written {
    name: String,
    continuous: bool,
    source: PathBuf,
    caller: PathBuf,
}

/// A caller that uses the controller's whole API, as the firmware linking it does: for a
/// continuous controller `NAME_scores`, `void NAME_act(obs, act)` and `NAME_N_ACT`.
fn caller(name: &str, precision: Precision, continuous: bool) -> String {
    let upper = name.to_ascii_uppercase();
    let real = match precision {
        Precision::F64 => "double",
        Precision::F32 => "float",
    };
    if continuous {
        return format!(
            "#include \"{name}.h\"\n\n\
             void {name}_caller(const {real} obs[{upper}_N_OBS], {real} scores[{upper}_N_ACT], \
             {real} act[{upper}_N_ACT]);\n\
             const char *{name}_precision(void);\n\n\
             void {name}_caller(const {real} obs[{upper}_N_OBS], {real} scores[{upper}_N_ACT], \
             {real} act[{upper}_N_ACT])\n\
             {{\n    {name}_scores(obs, scores);\n    {name}_act(obs, act);\n}}\n\n\
             const char *{name}_precision(void)\n{{\n    return {upper}_PRECISION;\n}}\n"
        );
    }
    format!(
        "#include \"{name}.h\"\n\n\
         int {name}_caller(const {real} obs[{upper}_N_OBS], {real} scores[{upper}_N_ACTIONS]);\n\
         const char *{name}_precision(void);\n\n\
         int {name}_caller(const {real} obs[{upper}_N_OBS], {real} scores[{upper}_N_ACTIONS])\n\
         {{\n    {name}_scores(obs, scores);\n    return {name}_act(obs);\n}}\n\n\
         const char *{name}_precision(void)\n{{\n    return {upper}_PRECISION;\n}}\n"
    )
}

/// The continuous controllers as `(controller name stem, policy)`: every shipped
/// continuous `generated/<env>/policy.json` as `<env>` (like the argmax ones), and the
/// fixtures of `tests/in/continuous/` as `fixture<k>` (so the two never share a name, and
/// every macro stays distinct in its first 31 characters, MISRA rule 5.4).
fn continuous_controllers() -> Vec<(String, ValidPolicy)> {
    let mut out: Vec<(String, ValidPolicy)> = efs_tests::shipped_continuous()
        .into_iter()
        .map(|c| (c.env.replace('-', "_"), c.policy))
        .collect();
    out.extend(
        efs_tests::continuous_fixtures()
            .into_iter()
            .enumerate()
            .map(|(k, c)| (format!("fixture{k}"), c.policy)),
    );
    out
}

fn write(dir: &Path, policy: &ValidPolicy, name: &str, precision: Precision) -> Written {
    for f in c_files(policy, name, precision) {
        std::fs::write(dir.join(format!("{name}.{}", f.extension)), f.contents).unwrap();
    }
    let caller_path = dir.join(format!("{name}_caller.c"));
    std::fs::write(
        &caller_path,
        caller(name, precision, policy.is_continuous()),
    )
    .unwrap();
    Written {
        name: name.to_owned(),
        continuous: policy.is_continuous(),
        source: dir.join(format!("{name}.c")),
        caller: caller_path,
    }
}

/// The shipped controllers (argmax and continuous), the continuous fixtures
/// (`tests/in/continuous/`), the random
/// corpus and a random continuous corpus, in both precisions.
fn controllers(dir: &Path) -> Vec<Written> {
    let mut out = Vec::new();
    for precision in PRECISIONS {
        let p = precision.name();
        for env in ENVS {
            let path = root().join(format!("generated/{env}/policy.json"));
            let policy = load_policy(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let name = format!("{}_{p}", env.replace('-', "_"));
            out.push(write(dir, &policy, &name, precision));
        }
        for (i, (policy, _)) in random_corpus(0x004d_155a, 12).into_iter().enumerate() {
            out.push(write(dir, &policy, &format!("random{i}_{p}"), precision));
        }
        for (stem, policy) in continuous_controllers() {
            let name = format!("{stem}_{p}");
            out.push(write(dir, &policy, &name, precision));
        }
        // Two random continuous controllers, and the first whose binary32 bounds round to
        // infinity (the clip's `-INFINITY`/`INFINITY` arguments).
        let corpus = continuous_corpus(0x004d_1526, 12);
        let infinite = corpus
            .iter()
            .position(|(p, _)| {
                p.form().bounds().is_some_and(|b| {
                    b.iter()
                        .any(|b| (b.low as f32).is_infinite() || (b.high as f32).is_infinite())
                })
            })
            .expect("a continuous controller with bounds beyond binary32");
        for (i, (policy, _)) in corpus.into_iter().enumerate() {
            if i < 2 || i == infinite {
                out.push(write(
                    dir,
                    &policy,
                    &format!("continuous{i}_{p}"),
                    precision,
                ));
            }
        }
    }
    out
}

/// One MISRA finding: the rule (`21.15`), the file and the function it is in.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Finding {
    rule: String,
    file: String,
    line: usize,
    function: String,
}

/// The function of C source `text` that line `line` (1-based) is in: the last definition
/// that starts at column 0 before it (`static inline double efs_bits(double x)` → `efs_bits`);
/// on a `#define` line, the macro's name.
fn function_at(text: &str, line: usize) -> String {
    if let Some(def) = text
        .lines()
        .nth(line.saturating_sub(1))
        .and_then(|l| l.strip_prefix("#define "))
    {
        return def.split_whitespace().next().unwrap_or("").to_owned();
    }
    let mut name = String::from("(file scope)");
    for l in text.lines().take(line) {
        let starts = l.starts_with(|c: char| c.is_ascii_alphabetic()) && !l.ends_with(';');
        if let (true, Some(open)) = (starts, l.find('('))
            && let Some(n) = l[..open].split_whitespace().last()
        {
            name = n.trim_start_matches('*').to_owned();
        }
    }
    name
}

/// cppcheck's MISRA findings on the files, each with its function.
fn misra(files: &[&Path]) -> Vec<Finding> {
    let out = Command::new("cppcheck")
        .args(["--std=c99", "--addon=misra", "-q"])
        .arg("--template={file}:{line}:{id}")
        .args(files)
        .output()
        .expect("running cppcheck");
    assert!(out.status.success(), "cppcheck failed: {out:?}");
    let text =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    let mut found = Vec::new();
    for l in text.lines() {
        let mut parts = l.rsplitn(3, ':');
        let (Some(id), Some(line), Some(file)) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let Some(rule) = id.strip_prefix("misra-c2012-") else {
            continue;
        };
        let line: usize = line.parse().unwrap_or(0);
        let source = std::fs::read_to_string(file).unwrap_or_default();
        found.push(Finding {
            rule: rule.to_owned(),
            file: file.to_owned(),
            line,
            function: function_at(&source, line),
        });
    }
    found.sort();
    found
}

/// Each controller alone and with its caller, one cppcheck run each: `(alone, with caller)`.
fn check_each(part: &[Written]) -> (Vec<Finding>, Vec<Finding>) {
    let alone = part
        .iter()
        .flat_map(|w| misra(&[w.source.as_path()]))
        .collect();
    let with = part
        .iter()
        .flat_map(|w| misra(&[w.source.as_path(), w.caller.as_path()]))
        .collect();
    (alone, with)
}

/// A deviation of docs/MISRA.md: its id, rule and the functions it covers.
#[derive(Debug)]
struct Deviation {
    id: String,
    rule: String,
    functions: Vec<String>,
}

fn deviations() -> Vec<Deviation> {
    let text = std::fs::read_to_string(root().join("docs/MISRA.md")).expect("docs/MISRA.md");
    text.lines()
        .filter(|l| l.starts_with("| D"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            Deviation {
                id: cells[1].to_owned(),
                rule: cells[2].to_owned(),
                functions: cells[4].split(',').map(|f| f.trim().to_owned()).collect(),
            }
        })
        .collect()
}

impl Deviation {
    /// Whether it covers `f` (a `*` in front of a name matches any prefix).
    fn covers(&self, f: &Finding) -> bool {
        self.rule == f.rule
            && self.functions.iter().any(|n| match n.strip_prefix('*') {
                Some(suffix) => f.function.ends_with(suffix),
                None => *n == f.function,
            })
    }
}

/// The findings no deviation covers.
fn uncovered<'a>(found: &'a [Finding], devs: &[Deviation]) -> Vec<&'a Finding> {
    found
        .iter()
        .filter(|f| !devs.iter().any(|d| d.covers(f)))
        .collect()
}

#[test]
fn every_misra_finding_is_a_recorded_deviation_and_every_deviation_is_needed() {
    if !tools(&["cppcheck"], "the MISRA check") {
        return;
    }
    let dir = scratch("misra");
    let written = controllers(&dir);
    // One controller with its caller per run, as a program with one controller is checked
    // (two controllers in one program share the names of their `static` helpers: rule 5.9,
    // advisory, see docs/MISRA.md). One run at a time: with two at once, a CI run once saw
    // rule 2.5 (an unused macro) on a header whose caller uses it, and not on the rerun.
    let (alone, found) = check_each(&written);
    let devs = deviations();
    assert!(!devs.is_empty(), "docs/MISRA.md has no deviation table");
    for (how, found) in [("alone", &alone), ("with its caller", &found)] {
        let bad = uncovered(found, &devs);
        assert!(
            bad.is_empty(),
            "MISRA findings without a deviation ({how}):\n{bad:#?}"
        );
    }
    for d in &devs {
        assert!(
            alone.iter().chain(&found).any(|f| d.covers(f)),
            "deviation {} (rule {}) is no longer needed",
            d.id,
            d.rule
        );
    }
    // With the caller, the API macro is used: D2 is not needed there.
    assert!(!found.iter().any(|f| f.rule == "2.5"), "{found:#?}");
    // The gate fails on an injected finding: a second exit point (rule 15.5), in a new
    // function of an argmax controller and in the `efs_clip` of a continuous one.
    let victim = &written[0];
    let mut text = std::fs::read_to_string(&victim.source).unwrap();
    text.push_str(&format!(
        "\nint {0}_injected(int a);\nint {0}_injected(int a)\n{{\n    if (a > 0) {{\n        \
         return 1;\n    }}\n    return 0;\n}}\n",
        victim.name
    ));
    let function = format!("{}_injected", victim.name);
    assert_injected_found(&dir, victim, &text, &function, &devs);
    let victim = continuous_victim(&written);
    let text = std::fs::read_to_string(&victim.source).unwrap().replacen(
        "        c = low;\n",
        "        return low;\n",
        1,
    );
    assert_injected_found(&dir, victim, &text, "efs_clip", &devs);
}

/// The first continuous controller, whose source has the clip.
fn continuous_victim(written: &[Written]) -> &Written {
    let victim = written
        .iter()
        .find(|w| w.continuous)
        .expect("a continuous controller is checked");
    let text = std::fs::read_to_string(&victim.source).unwrap();
    assert!(
        text.contains("        c = low;\n"),
        "efs_clip changed shape"
    );
    victim
}

/// Checks `text` (the victim's source with an injected second return in `function`) with
/// the victim's caller: rule 15.5 must be reported there, uncovered.
#[track_caller]
fn assert_injected_found(
    dir: &Path,
    victim: &Written,
    text: &str,
    function: &str,
    devs: &[Deviation],
) {
    let injected = dir.join(format!("{}_injected.c", victim.name));
    std::fs::write(&injected, text).unwrap();
    let found = misra(&[injected.as_path(), victim.caller.as_path()]);
    let bad = uncovered(&found, devs);
    assert!(
        bad.iter()
            .any(|f| f.rule == "15.5" && f.function == function),
        "the injected second return in {function} was not reported: {found:#?}"
    );
}

/// Compiles `source` (with its header beside it) to an object with `cc` and `flags`: the
/// compiler's output when it fails.
fn compile(cc: &str, flags: &[&str], source: &Path) -> Result<(), String> {
    let out = Command::new(cc)
        .args(flags)
        .arg("-c")
        .arg(source)
        .arg("-o")
        .arg(source.with_extension(format!("{cc}.o")))
        .output()
        .unwrap_or_else(|e| panic!("running {cc}: {e}"));
    if out.status.success() && out.stderr.is_empty() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

#[test]
fn every_controller_compiles_without_a_warning_under_the_strict_set() {
    if !tools(
        &["gcc", "clang", "arm-none-eabi-gcc"],
        "the strict warning set",
    ) {
        return;
    }
    let dir = scratch("strict");
    let written = controllers(&dir);
    let o2: Vec<&str> = STRICT.iter().copied().chain(["-O2"]).collect();
    let m4: Vec<&str> = STRICT
        .iter()
        .copied()
        .chain(M4_CPU.iter().copied())
        .chain(["-Os"])
        .collect();
    let compilers: [(&str, &[&str]); 3] =
        [("gcc", &o2), ("clang", &o2), ("arm-none-eabi-gcc", &m4)];
    let mut failures = BTreeSet::new();
    for w in &written {
        for (cc, flags) in compilers {
            for file in [&w.source, &w.caller] {
                if let Err(e) = compile(cc, flags, file) {
                    failures.insert(format!("{cc} {}:\n{e}", file.display()));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "warnings:\n{}",
        failures.into_iter().collect::<Vec<_>>().join("\n")
    );
    // The gate fails on an injected warning: two floats compared for equality (clang lets
    // a comparison with an exactly representable literal pass), in a new function and in
    // the clip of a continuous controller (its `x >= low` made `x == low`; clang does not warn
    // on `x == x`, the NaN idiom).
    let victim = continuous_victim(&written);
    let text = std::fs::read_to_string(&victim.source).unwrap();
    assert!(
        text.contains("} else if (x >= low) {"),
        "efs_clip changed shape"
    );
    let injected = dir.join(format!("{}_injected.c", victim.name));
    std::fs::write(
        &injected,
        text.replacen("} else if (x >= low) {", "} else if (x == low) {", 1),
    )
    .unwrap();
    for (cc, flags) in compilers {
        let e = compile(cc, flags, &injected).expect_err("the injected comparison compiles clean");
        assert!(e.contains("float-equal"), "{cc}: {e}");
    }
    let victim = &written[0];
    let mut text = std::fs::read_to_string(&victim.source).unwrap();
    text.push_str(&format!(
        "\nint {0}_injected(double a, double b);\nint {0}_injected(double a, double b)\n{{\n    \
         return a == b;\n}}\n",
        victim.name
    ));
    let injected = dir.join(format!("{}_injected.c", victim.name));
    std::fs::write(&injected, text).unwrap();
    for (cc, flags) in compilers {
        let e = compile(cc, flags, &injected).expect_err("the injected comparison compiles clean");
        assert!(e.contains("float-equal"), "{cc}: {e}");
    }
}
