//! Continuous controllers (format version 2) against the interpreter, in every language and
//! both precisions: a seeded corpus of random policies over all 19 operators, each given
//! bounds that its scores often cross (tight, degenerate, huge, and bounds that binary32
//! rounds), compiled by gcc (`GCC_FLAGS`), rustc (`-D warnings`) and run by python3, one
//! program per language and precision. Every command's bits must equal
//! [`ValidPolicy::commands`] (binary64) or [`ValidPolicy::commands_f32`] (binary32) on every
//! row, NaN, infinite and boundary observations included.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use efs_codegen::Lang;
use efs_core::policy::{Bound, CONTINUOUS_FORMAT_VERSION, Form, ValidPolicy};
use efs_tests::firmware::{Precision, Rng, random_corpus};
use efs_tests::toolchain::{GCC_FLAGS, fresh_dir, obs_cells, run};

/// Bounds drawn for the commands: a NaN score takes the midpoint, so these also fix what
/// NaN gives.
const BOUNDS: [[f64; 2]; 7] = [
    [-1.0, 1.0],
    [-2.0, 2.0],
    [0.0, 0.0],
    [3.0, 3.0],
    [-0.1, 0.7],
    [-1e300, 1e300],
    [-0.0, 1e-7],
];

/// The corpus, each policy made continuous with bounds from [`BOUNDS`].
fn corpus() -> Vec<(ValidPolicy, Vec<Vec<f64>>)> {
    let mut rng = Rng::new(26);
    random_corpus(2026, 60)
        .into_iter()
        .map(|(p, mut rows)| {
            let n_obs = p.n_obs();
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                rows.push(vec![x; n_obs]);
            }
            let mut p = p.into_policy();
            let bounds = (0..p.actions.len())
                .map(|_| Bound::from(BOUNDS[rng.below(BOUNDS.len())]))
                .collect();
            p.format_version = CONTINUOUS_FORMAT_VERSION;
            p.form = Form::Continuous { bounds };
            (p.validate().expect("bounds are valid"), rows)
        })
        .collect()
}

fn hex(x: f64, precision: Precision) -> String {
    match precision {
        Precision::F64 => format!("0x{:016x}", x.to_bits()),
        Precision::F32 => format!("0x{:08x}", (x as f32).to_bits()),
    }
}

/// The interpreter's lines: `policy,command_hex,...`.
fn expected(corpus: &[(ValidPolicy, Vec<Vec<f64>>)], precision: Precision) -> String {
    let mut out = String::new();
    for (i, (p, rows)) in corpus.iter().enumerate() {
        for r in rows {
            let cmds: Vec<f64> = match precision {
                Precision::F64 => p.commands(r),
                Precision::F32 => p.commands_f32(r).into_iter().map(f64::from).collect(),
            };
            let cells: Vec<String> = cmds.iter().map(|&c| hex(c, precision)).collect();
            let _ = writeln!(out, "{i},{}", cells.join(","));
        }
    }
    out
}

fn input(corpus: &[(ValidPolicy, Vec<Vec<f64>>)]) -> String {
    let mut s = String::new();
    for (i, (_, rows)) in corpus.iter().enumerate() {
        for r in rows {
            let _ = writeln!(s, "{i},{}", obs_cells(r));
        }
    }
    s
}

fn write(dir: &Path, corpus: &[(ValidPolicy, Vec<Vec<f64>>)], lang: Lang, precision: Precision) {
    for (i, (p, _)) in corpus.iter().enumerate() {
        let name = format!("p{i}");
        for f in efs_codegen::generate_with(p, lang, &name, &name, precision)
            .unwrap_or_else(|e| panic!("generating {lang} for policy {i}: {e}"))
        {
            std::fs::write(dir.join(f.file_name(&name)), f.contents).expect("write");
        }
    }
}

fn run_c(dir: &Path, corpus: &[(ValidPolicy, Vec<Vec<f64>>)], precision: Precision) -> String {
    write(dir, corpus, Lang::C, precision);
    let (real, bits, fmt) = match precision {
        Precision::F64 => ("double", "uint64_t", "0x%016llx"),
        Precision::F32 => ("float", "uint32_t", "0x%08llx"),
    };
    let mut d = String::from(
        "#include <stdint.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n",
    );
    for i in 0..corpus.len() {
        let _ = writeln!(d, "#include \"p{i}.h\"");
    }
    let _ = write!(
        d,
        "int main(void) {{\n\
         \x20   static char line[1 << 16];\n\
         \x20   {real} obs[8], act[8];\n\
         \x20   while (fgets(line, sizeof line, stdin)) {{\n\
         \x20       char *end;\n\
         \x20       long i = strtol(line, &end, 10);\n\
         \x20       int k, n_obs = 0, n_act = 0;\n\
         \x20       switch (i) {{\n"
    );
    for i in 0..corpus.len() {
        let _ = writeln!(
            d,
            "        case {i}: n_obs = P{i}_N_OBS; n_act = P{i}_N_ACT; break;"
        );
    }
    d.push_str("        default: return 1;\n        }\n");
    let _ = write!(
        d,
        "        for (k = 0; k < n_obs; k++) {{ obs[k] = ({real})strtod(end + 1, &end); }}\n\
         \x20       switch (i) {{\n"
    );
    for i in 0..corpus.len() {
        let _ = writeln!(d, "        case {i}: p{i}_act(obs, act); break;");
    }
    let _ = write!(
        d,
        "        default: return 1;\n\
         \x20       }}\n\
         \x20       printf(\"%ld\", i);\n\
         \x20       for (k = 0; k < n_act; k++) {{\n\
         \x20           {bits} b;\n\
         \x20           memcpy(&b, &act[k], sizeof b);\n\
         \x20           printf(\",{fmt}\", (unsigned long long)b);\n\
         \x20       }}\n\
         \x20       printf(\"\\n\");\n\
         \x20   }}\n\
         \x20   return 0;\n\
         }}\n"
    );
    std::fs::write(dir.join("driver.c"), d).expect("write the driver");
    let mut gcc = Command::new("gcc");
    gcc.current_dir(dir)
        .args(GCC_FLAGS)
        .args(["-o", "driver", "driver.c"]);
    for i in 0..corpus.len() {
        gcc.arg(format!("p{i}.c"));
    }
    gcc.arg("-lm");
    run(&mut gcc, "");
    run(&mut Command::new(dir.join("driver")), &input(corpus))
}

fn run_python(dir: &Path, corpus: &[(ValidPolicy, Vec<Vec<f64>>)], precision: Precision) -> String {
    write(dir, corpus, Lang::Python, precision);
    let hex = match precision {
        Precision::F64 => r#""0x%016x" % struct.unpack("<Q", struct.pack("<d", x))[0]"#,
        Precision::F32 => r#""0x%08x" % struct.unpack("<I", struct.pack("<f", x))[0]"#,
    };
    let driver = format!(
        r#"
import importlib.util, struct, sys
mods = []
for path in sys.argv[1:]:
    spec = importlib.util.spec_from_file_location("m%d" % len(mods), path)
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    mods.append(m)
def hexbits(x):
    return {hex}
out = []
for line in sys.stdin:
    cells = line.strip().split(",")
    i = int(cells[0])
    obs = [float(c) for c in cells[1:]]
    out.append(",".join([str(i)] + [hexbits(x) for x in mods[i].act(obs)]))
sys.stdout.write("".join(l + "\n" for l in out))
"#
    );
    std::fs::write(dir.join("driver.py"), driver).expect("write the driver");
    let mut py = Command::new("python3");
    py.current_dir(dir).arg("driver.py");
    for i in 0..corpus.len() {
        py.arg(format!("p{i}.py"));
    }
    run(&mut py, &input(corpus))
}

fn run_rust(dir: &Path, corpus: &[(ValidPolicy, Vec<Vec<f64>>)], precision: Precision) -> String {
    write(dir, corpus, Lang::Rust, precision);
    let (real, width) = match precision {
        Precision::F64 => ("f64", 16),
        Precision::F32 => ("f32", 8),
    };
    let mut d = String::from("use std::io::{BufRead, Write};\n");
    for i in 0..corpus.len() {
        let _ = writeln!(d, "#[path = \"p{i}.rs\"]\nmod p{i};");
    }
    let _ = write!(
        d,
        "fn main() {{\n\
         \x20   let stdin = std::io::stdin();\n\
         \x20   let mut out = std::io::BufWriter::new(std::io::stdout().lock());\n\
         \x20   for line in stdin.lock().lines() {{\n\
         \x20       let line = line.unwrap();\n\
         \x20       let mut cells = line.split(',');\n\
         \x20       let i: usize = cells.next().unwrap().parse().unwrap();\n\
         \x20       let v: Vec<{real}> = cells.map(|c| c.parse::<f64>().unwrap() as {real}).collect();\n\
         \x20       let a: Vec<{real}> = match i {{\n"
    );
    for i in 0..corpus.len() {
        let _ = writeln!(
            d,
            "            {i} => {{ let o: [{real}; p{i}::N_OBS] = v.try_into().unwrap(); \
             p{i}::act(&o).to_vec() }}"
        );
    }
    let _ = write!(
        d,
        "            _ => unreachable!(),\n\
         \x20       }};\n\
         \x20       let hexes: String = a.iter().map(|x| format!(\",0x{{:0{width}x}}\", x.to_bits())).collect();\n\
         \x20       writeln!(out, \"{{i}}{{hexes}}\").unwrap();\n\
         \x20   }}\n\
         }}\n"
    );
    std::fs::write(dir.join("driver.rs"), d).expect("write the driver");
    let mut rustc = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()));
    rustc.current_dir(dir).args([
        "--edition",
        "2024",
        "-D",
        "warnings",
        "-C",
        "opt-level=1",
        "-o",
        "driver",
        "driver.rs",
    ]);
    run(&mut rustc, "");
    run(&mut Command::new(dir.join("driver")), &input(corpus))
}

#[track_caller]
fn same(what: &str, got: &str, want: &str, corpus: &[(ValidPolicy, Vec<Vec<f64>>)]) {
    for (n, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        if g != w {
            let i: usize = w
                .split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(0);
            panic!(
                "{what}: line {}:\n  got  {g}\n  want {w}\npolicy p{i}:\n{}",
                n + 1,
                corpus[i].0.to_json()
            );
        }
    }
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "{what}: line count"
    );
}

#[test]
fn continuous_controllers_output_the_interpreters_commands_bit_for_bit() {
    let corpus = corpus();
    // The corpus exercises each clip branch: below, above, inside, and NaN scores.
    let (mut below, mut above, mut inside, mut nan) = (0, 0, 0, 0);
    for (p, rows) in &corpus {
        let bounds = p.form().bounds().expect("continuous");
        for r in rows {
            for (s, b) in p.scores(r).into_iter().zip(bounds) {
                match s {
                    s if s.is_nan() => nan += 1,
                    s if s < b.low => below += 1,
                    s if s > b.high => above += 1,
                    _ => inside += 1,
                }
            }
        }
    }
    assert!(
        below > 20 && above > 20 && inside > 20 && nan > 20,
        "clip branches: {below} below, {above} above, {inside} inside, {nan} NaN"
    );
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    for precision in [Precision::F64, Precision::F32] {
        let want = expected(&corpus, precision);
        let dir = |lang: &str| fresh_dir(base, &format!("continuous-{}-{lang}", precision.name()));
        let p = precision.name();
        same(
            &format!("C {p}"),
            &run_c(&dir("c"), &corpus, precision),
            &want,
            &corpus,
        );
        same(
            &format!("Python {p}"),
            &run_python(&dir("py"), &corpus, precision),
            &want,
            &corpus,
        );
        same(
            &format!("Rust {p}"),
            &run_rust(&dir("rs"), &corpus, precision),
            &want,
            &corpus,
        );
    }
}
