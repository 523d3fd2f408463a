//! Nanoseconds per `act` call of the generated controllers, and the size of the C object.
//!
//! `cargo bench -p efs-tests --bench act` (a plain program, not a test). For each
//! environment's controller it times, on the observations of 20 interpreter episodes cycled
//! through: the generated Rust (compiled into this benchmark), the generated C (`gcc -O2`,
//! timed by a C driver with `clock_gettime`), and the interpreter (`ValidPolicy::scores_into`
//! with reused scratch space). It prints the `size` of the controller's `.o`: text, data and
//! bss, against the policy's parameter bytes (8 per constant and coefficient). The teacher
//! networks' forward pass and weight bytes are added once the teachers are in the tree.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use efs_core::dag::Node;
use efs_core::env::{EnvOptions, make};
use efs_core::ops::argmax;
use efs_core::policy::ValidPolicy;
use efs_tests::episodes::record;
use efs_tests::toolchain::{GCC_FLAGS, fresh_dir, run};
use efs_tests::{codegen_inputs, controller_name};

/// Declares the generated modules through a macro so that `cargo fmt` does not follow the
/// paths and reformat generated files (prettyplease and rustfmt lay code out differently).
macro_rules! generated {
    ($($module:ident => $file:literal,)*) => {
        $(
            #[path = $file]
            mod $module;
        )*
    };
}

generated! {
    acrobot => "../out/codegen/rust/acrobot.rs",
    cartpole_linear => "../out/codegen/rust/cartpole_linear.rs",
    industrial_benchmark => "../out/codegen/rust/industrial-benchmark.rs",
    mountaincar => "../out/codegen/rust/mountaincar.rs",
}

/// Calls per timing run.
const CALLS: usize = 2_000_000;
/// Timing runs; the fastest is reported.
const RUNS: usize = 5;

fn time_ns(mut f: impl FnMut(usize) -> usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..RUNS {
        let start = Instant::now();
        let mut acc = 0usize;
        for i in 0..CALLS {
            acc = acc.wrapping_add(f(i));
        }
        black_box(acc);
        best = best.min(start.elapsed().as_nanos() as f64 / CALLS as f64);
    }
    best
}

fn rust_ns(stem: &str, rows: &[Vec<f64>]) -> f64 {
    macro_rules! bench {
        ($m:ident) => {{
            let obs: Vec<[f64; $m::N_OBS]> =
                rows.iter().map(|r| r[..].try_into().unwrap()).collect();
            time_ns(|i| $m::act(black_box(&obs[i % obs.len()])))
        }};
    }
    match stem {
        "acrobot" => bench!(acrobot),
        "cartpole_linear" => bench!(cartpole_linear),
        "industrial-benchmark" => bench!(industrial_benchmark),
        "mountaincar" => bench!(mountaincar),
        _ => unreachable!("no compiled-in controller for {stem}"),
    }
}

fn interpreter_ns(policy: &ValidPolicy, rows: &[Vec<f64>]) -> f64 {
    let mut values = Vec::new();
    let mut scores = vec![0.0; policy.n_actions()];
    time_ns(|i| {
        policy.scores_into(black_box(&rows[i % rows.len()]), &mut values, &mut scores);
        argmax(&scores)
    })
}

/// Compiles the controller and a timing driver; returns (ns per act, `size` of the `.o`).
fn c_ns(dir: &Path, policy: &ValidPolicy, rows: &[Vec<f64>]) -> (f64, String) {
    let name = "ctl";
    for f in efs_codegen::generate_with_stem(policy, efs_codegen::Lang::C, name, name).unwrap() {
        std::fs::write(dir.join(f.file_name(name)), f.contents).unwrap();
    }
    let mut d = String::from(
        "#define _POSIX_C_SOURCE 199309L\n#include <stdint.h>\n#include <stdio.h>\n#include <string.h>\n#include <time.h>\n\
         #include \"ctl.h\"\n",
    );
    let _ = writeln!(
        d,
        "static const uint64_t bits[{}][CTL_N_OBS] = {{",
        rows.len()
    );
    for r in rows {
        let cells: Vec<String> = r
            .iter()
            .map(|x| format!("0x{:016x}u", x.to_bits()))
            .collect();
        let _ = writeln!(d, "    {{{}}},", cells.join(", "));
    }
    let _ = write!(
        d,
        "}};\n\
         int main(void) {{\n\
         \x20   static double obs[{n}][CTL_N_OBS];\n\
         \x20   double best = 1e300;\n\
         \x20   volatile long sink = 0;\n\
         \x20   int run;\n\
         \x20   memcpy(obs, bits, sizeof obs);\n\
         \x20   for (run = 0; run < {RUNS}; run++) {{\n\
         \x20       struct timespec a, b;\n\
         \x20       long i, acc = 0;\n\
         \x20       double ns;\n\
         \x20       clock_gettime(CLOCK_MONOTONIC, &a);\n\
         \x20       for (i = 0; i < {CALLS}L; i++) {{ acc += ctl_act(obs[i % {n}]); }}\n\
         \x20       clock_gettime(CLOCK_MONOTONIC, &b);\n\
         \x20       sink += acc;\n\
         \x20       ns = ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / {CALLS}.0;\n\
         \x20       if (ns < best) best = ns;\n\
         \x20   }}\n\
         \x20   printf(\"%.2f\\n\", best);\n\
         \x20   return 0;\n\
         }}\n",
        n = rows.len()
    );
    std::fs::write(dir.join("bench.c"), d).unwrap();
    // The controller in its own object, so that the driver cannot inline it into the loop
    // (a caller links it the same way).
    run(
        Command::new("gcc")
            .current_dir(dir)
            .args(GCC_FLAGS)
            .args(["-c", "ctl.c"]),
        "",
    );
    run(
        Command::new("gcc")
            .current_dir(dir)
            .args(["-std=c99", "-O2", "-o", "bench", "bench.c", "ctl.o", "-lm"]),
        "",
    );
    let ns: f64 = run(&mut Command::new(dir.join("bench")), "")
        .trim()
        .parse()
        .unwrap();
    let size = run(Command::new("size").current_dir(dir).arg("ctl.o"), "");
    let size = size
        .lines()
        .nth(1)
        .unwrap_or("")
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" / ");
    (ns, size)
}

/// Bytes of the policy's numbers: 8 per constant node, coefficient and intercept.
fn parameter_bytes(policy: &ValidPolicy) -> usize {
    let constants = policy
        .live_nodes()
        .iter()
        .filter(|&&id| matches!(policy.dag().node(id), Node::Const(_)))
        .count();
    let coefficients: usize = policy.heads().iter().map(|h| h.len() + 1).sum();
    8 * (constants + coefficients)
}

fn main() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    println!(
        "{:<22} {:>6} {:>10} {:>10} {:>12}   {:<22} {:>7}",
        "controller", "nodes", "Rust ns", "C ns", "interp. ns", "C .o text/data/bss", "params"
    );
    for (env_id, stem) in [
        ("cartpole", "cartpole_linear"),
        ("acrobot", "acrobot"),
        ("mountaincar", "mountaincar"),
        ("industrial-benchmark", "industrial-benchmark"),
    ] {
        let (_, policy) = codegen_inputs()
            .into_iter()
            .find(|(s, _)| s == stem)
            .unwrap();
        let mut env = make(env_id, &EnvOptions::default()).unwrap();
        let mut rows = record(env.as_mut(), &policy, 20, 0).rows;
        rows.truncate(4096);
        let dir = fresh_dir(base, &format!("bench-{}", controller_name(stem)));
        let rust = rust_ns(stem, &rows);
        let (c, size) = c_ns(&dir, &policy, &rows);
        let interp = interpreter_ns(&policy, &rows);
        println!(
            "{:<22} {:>6} {:>10.2} {:>10.2} {:>12.2}   {:<22} {:>7}",
            stem,
            policy.live_nodes().len(),
            rust,
            c,
            interp,
            size,
            parameter_bytes(&policy)
        );
    }
    println!("(the teacher networks' forward pass and weight bytes: pending the teachers merge)");
}
