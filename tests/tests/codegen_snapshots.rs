//! Snapshot tests of the code generators, as naga does them: every policy in
//! `tests/in/codegen/` and `examples/policies/` is compiled to each language and compared with
//! the checked-in output in `tests/out/codegen/<lang>/` (binary32: `tests/out/codegen/f32/<lang>/`).
//! Re-bless with
//! `EFS_BLESS=1 cargo test -p efs-tests --test codegen_snapshots`.
//! `codegen_compiled.rs` compiles these outputs with the real toolchains.
//! The continuous controllers of `tests/in/continuous/` (format version 2) are snapshot in
//! `tests/out/codegen/continuous/<lang>/` and `tests/out/codegen/continuous/f32/<lang>/`
//! (`codegen_continuous.rs` and `firmware.rs` run continuous controllers against the
//! interpreter).

use efs_codegen::{Lang, generate_with, generate_with_stem};
use efs_core::ops::Precision;
use efs_core::policy::ValidPolicy;
use efs_tests::{check_snapshot, codegen_inputs, controller_name, root};

/// `tests/in/continuous/*.json` as `(file stem, policy)`, sorted by stem.
fn continuous_inputs() -> Vec<(String, ValidPolicy)> {
    let dir = root().join("tests/in/continuous");
    let mut out: Vec<(String, ValidPolicy)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|path| {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let p = efs_core::policy::load_policy(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (stem, p)
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Every language of `inputs` in both precisions against the snapshots under `out`
/// (`out/<lang>/`, binary32 `out/f32/<lang>/`).
fn check_snapshots(inputs: &[(String, ValidPolicy)], out: &str) {
    for (stem, policy) in inputs {
        for lang in Lang::ALL {
            let files = generate_with_stem(policy, lang, &controller_name(stem), stem)
                .unwrap_or_else(|e| panic!("{stem} ({lang}): {e}"));
            for f in files {
                check_snapshot(&format!("{out}/{lang}/{}", f.file_name(stem)), &f.contents);
            }
            let files = generate_with(policy, lang, &controller_name(stem), stem, Precision::F32)
                .unwrap_or_else(|e| panic!("{stem} ({lang}, f32): {e}"));
            for f in files {
                check_snapshot(
                    &format!("{out}/f32/{lang}/{}", f.file_name(stem)),
                    &f.contents,
                );
            }
        }
    }
}

#[test]
fn continuous_outputs_match_the_checked_in_snapshots() {
    let inputs = continuous_inputs();
    assert!(
        inputs.iter().any(|(s, _)| s == "pendulum"),
        "tests/in/continuous/pendulum.json went missing"
    );
    for (stem, p) in &inputs {
        assert!(p.is_continuous(), "{stem}: not a continuous policy");
    }
    check_snapshots(&inputs, "tests/out/codegen/continuous");
}

#[test]
fn outputs_match_the_checked_in_snapshots() {
    let inputs = codegen_inputs();
    assert!(inputs.len() >= 9, "inputs went missing: {}", inputs.len());
    check_snapshots(&inputs, "tests/out/codegen");
}

#[test]
fn output_is_deterministic_printable_ascii() {
    for (stem, policy) in codegen_inputs().into_iter().chain(continuous_inputs()) {
        for lang in Lang::ALL {
            let a = generate_with_stem(&policy, lang, "ctl", "ctl").unwrap();
            let b = generate_with_stem(&policy.clone(), lang, "ctl", "ctl").unwrap();
            assert_eq!(a, b, "{stem} ({lang}) is not deterministic");
            for f in &a {
                for (n, line) in f.contents.lines().enumerate() {
                    // The one non-ASCII character is the em dash of the fixed first line.
                    let line = line.replace("efs-codegen \u{2014} do not edit", "");
                    assert!(
                        line.bytes().all(|b| (0x20..0x7f).contains(&b)),
                        "{stem}.{}:{}: {line:?}",
                        f.extension,
                        n + 1
                    );
                }
                assert!(!f.contents.contains('\r') && f.contents.ends_with('\n'));
                assert!(!f.contents.ends_with("\n\n"));
            }
        }
    }
}

/// The lines of a file that are not comments.
fn code_lines(lang: Lang, text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| {
            let t = l.trim_start();
            match lang {
                Lang::C | Lang::Rust => !t.starts_with("//"),
                Lang::Python => !(t == "#" || t.starts_with("# ") || t.starts_with("#!")),
            }
        })
        .map(str::to_owned)
        .collect()
}

#[test]
fn hostile_provenance_only_reaches_comments() {
    let (_, hostile) = codegen_inputs()
        .into_iter()
        .find(|(s, _)| s == "hostile")
        .expect("tests/in/codegen/hostile.json");
    let mut benign = hostile.clone().into_policy();
    benign.provenance = Default::default();
    let benign = benign.validate().unwrap();
    for lang in Lang::ALL {
        let h = generate_with_stem(&hostile, lang, "ctl", "ctl").unwrap();
        let b = generate_with_stem(&benign, lang, "ctl", "ctl").unwrap();
        for (h, b) in h.iter().zip(&b) {
            assert_eq!(
                code_lines(lang, &h.contents),
                code_lines(lang, &b.contents),
                "{lang}: the provenance changed code, not just comments"
            );
            // Every comment line carrying policy text ends with a quote or the cut marker:
            // never with a backslash that could splice the next line in C.
            for line in h.contents.lines() {
                assert!(!line.ends_with('\\'), "{lang}: {line}");
            }
            // The first two lines, where Python reads a coding declaration, are fixed.
            let head: Vec<&str> = h.contents.lines().take(2).collect();
            let benign_head: Vec<&str> = b.contents.lines().take(2).collect();
            assert_eq!(head, benign_head);
        }
    }
}

#[test]
fn keywords_are_renamed_in_code() {
    let (_, p) = codegen_inputs()
        .into_iter()
        .find(|(s, _)| s == "keywords")
        .expect("tests/in/codegen/keywords.json");
    let c = &generate_with_stem(&p, Lang::C, "kw", "kw").unwrap()[1].contents;
    for decl in [
        "const double int_ = obs[0];",
        "const double class_ = obs[1];",
    ] {
        assert!(c.contains(decl), "{decl}");
    }
    let rs = &generate_with_stem(&p, Lang::Rust, "kw", "kw").unwrap()[0].contents;
    for decl in [
        "let fn_ = obs[2];",
        "let none = obs[4];",
        "let self_ = obs[12];",
    ] {
        assert!(rs.contains(decl), "{decl}");
    }
    let py = &generate_with_stem(&p, Lang::Python, "kw", "kw").unwrap()[0].contents;
    for decl in ["    def_ = float(obs[3])", "    None_ = float(obs[4])"] {
        assert!(py.contains(decl), "{decl}");
    }
}

/// The command that regenerates one environment's checked-in controllers.
fn regenerate_command(env: &str, precision: Precision) -> String {
    match precision {
        Precision::F64 => format!(
            "efs-codegen emit --lang all --policy generated/{env}/policy.json -o generated/{env}/policy"
        ),
        Precision::F32 => format!(
            "efs-codegen emit --lang all --precision f32 --policy generated/{env}/policy.json \
             -o generated/{env}/policy_f32"
        ),
    }
}

/// `generated/<env>/policy.{rs,h,c,py}` and `policy_f32.{rs,h,c,py}` must be what `emit` makes
/// of `policy.json` (with the default controller name and the stems `policy` and `policy_f32`).
/// Passes trivially until `derive` checks the first policies in.
#[test]
fn generated_controllers_are_current() {
    let dir = efs_tests::root().join("generated");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let mut envs: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("policy.json").exists())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    envs.sort();
    let bless = std::env::var_os("EFS_BLESS").is_some_and(|v| v == "1");
    for env in envs {
        let policy = efs_core::policy::load_policy(&dir.join(format!("{env}/policy.json")))
            .unwrap_or_else(|e| panic!("{e}"));
        let name = efs_codegen::namer::default_controller_name(&policy.policy().env);
        for (lang, precision) in Lang::ALL
            .into_iter()
            .flat_map(|l| [(l, Precision::F64), (l, Precision::F32)])
        {
            let stem = match precision {
                Precision::F64 => "policy",
                Precision::F32 => "policy_f32",
            };
            for f in generate_with(&policy, lang, &name, stem, precision).unwrap() {
                let path = dir.join(&env).join(f.file_name(stem));
                if bless {
                    std::fs::write(&path, &f.contents).unwrap();
                    continue;
                }
                let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
                assert!(
                    on_disk == f.contents,
                    "{} is stale or missing: regenerate it with `{}` \
                     (or EFS_BLESS=1 cargo test -p efs-tests --test codegen_snapshots)",
                    path.display(),
                    regenerate_command(&env, precision)
                );
            }
        }
    }
}
