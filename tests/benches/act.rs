//! Nanoseconds per `act` call of the generated controllers, and the size of the C object.
//!
//! `cargo bench -p efs-tests --bench act` (a plain program, not a test). For each
//! environment's shipped controller (`generated/<env>/`) it times, on the observations of 20
//! interpreter episodes cycled through: the generated Rust (the checked-in `policy.rs`,
//! compiled into this benchmark), the generated C (`gcc -O2`, timed by a C driver with
//! `clock_gettime`), the interpreter (`ValidPolicy::scores_into` with reused scratch space),
//! and the teacher the policy imitates (`generated/teachers/<env>/`), both through candle
//! (`Teacher::act`, the tool's inference path) and as a plain f32 dense forward pass written
//! out in Rust (what a hand port of the network to firmware would run). It prints the `size`
//! of the controller's `.o` (text, data and bss) against the teacher's weight bytes (4 per
//! f32 parameter), and the two ratios.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use efs_core::efs::derive::protocol_env_options;
use efs_core::env::make;
use efs_core::ops::argmax;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_teacher::Teacher;
use efs_teacher::teacher::Backend;
use efs_tests::controller_name;
use efs_tests::episodes::record;
use efs_tests::toolchain::{GCC_FLAGS, fresh_dir, run};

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
    acrobot => "../../generated/acrobot/policy.rs",
    cartpole => "../../generated/cartpole/policy.rs",
    industrial_benchmark => "../../generated/industrial-benchmark/policy.rs",
    mountaincar => "../../generated/mountaincar/policy.rs",
}

/// Calls per timing run.
const CALLS: usize = 2_000_000;
/// Timing runs; the fastest is reported.
const RUNS: usize = 5;

fn time_ns(f: impl FnMut(usize) -> usize) -> f64 {
    time_n(CALLS, f)
}

/// The fastest of [`RUNS`] timings of `calls` calls, in ns per call.
fn time_n(calls: usize, mut f: impl FnMut(usize) -> usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..RUNS {
        let start = Instant::now();
        let mut acc = 0usize;
        for i in 0..calls {
            acc = acc.wrapping_add(f(i));
        }
        black_box(acc);
        best = best.min(start.elapsed().as_nanos() as f64 / calls as f64);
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
        "cartpole" => bench!(cartpole),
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

/// A plain dense forward pass of the teacher's MLP (normalisation, ReLU hidden layers, linear
/// output), with buffers reused between calls.
struct Dense {
    mean: Vec<f64>,
    std: Vec<f64>,
    layers: Vec<(usize, usize, Vec<f32>, Vec<f32>)>,
    a: Vec<f32>,
    b: Vec<f32>,
}

impl Dense {
    fn new(t: &Teacher) -> Dense {
        let Backend::Candle(mlp) = t.backend() else {
            panic!("the shipped teachers are candle networks");
        };
        let dims = mlp.spec().layer_dims();
        let layers = dims
            .into_iter()
            .zip(mlp.weights().expect("weights"))
            .map(|((i, o), (w, b))| (i, o, w, b))
            .collect();
        Dense {
            mean: t.norm().mean.clone(),
            std: t.norm().std.clone(),
            layers,
            a: Vec::new(),
            b: Vec::new(),
        }
    }

    fn act(&mut self, obs: &[f64]) -> usize {
        self.a.clear();
        self.a.extend(
            obs.iter()
                .zip(&self.mean)
                .zip(&self.std)
                .map(|((x, m), s)| ((x - m) / s) as f32),
        );
        let last = self.layers.len() - 1;
        for (k, (n_in, n_out, w, bias)) in self.layers.iter().enumerate() {
            self.b.clear();
            for o in 0..*n_out {
                let row = &w[o * n_in..(o + 1) * n_in];
                let mut s = bias[o];
                for (wi, xi) in row.iter().zip(&self.a) {
                    s += wi * xi;
                }
                self.b.push(if k < last { s.max(0.0) } else { s });
            }
            std::mem::swap(&mut self.a, &mut self.b);
        }
        let scores: Vec<f64> = self.a.iter().map(|&v| f64::from(v)).collect();
        argmax(&scores)
    }
}

fn main() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let root = efs_tests::root();
    println!(
        "{:<21} {:>5} {:>8} {:>8} {:>9} {:>11} {:>10}  {:<18} {:>9}  {:>9} {:>8}",
        "controller",
        "nodes",
        "Rust ns",
        "C ns",
        "interp ns",
        "candle ns",
        "dense ns",
        "C .o text/data/bss",
        "net bytes",
        "dense/C",
        "net/.o"
    );
    for (env_id, stem) in [
        ("cartpole", "cartpole"),
        ("acrobot", "acrobot"),
        ("mountaincar", "mountaincar"),
        ("industrial-benchmark", "industrial-benchmark"),
    ] {
        let policy = load_policy(&root.join("generated").join(env_id).join("policy.json"))
            .expect("a shipped policy");
        let teacher = Teacher::load(&root.join("generated/teachers").join(env_id))
            .expect("a shipped teacher");
        let mut env = make(env_id, &protocol_env_options(env_id)).unwrap();
        let mut rows = record(env.as_mut(), &policy, 20, 0).rows;
        rows.truncate(4096);
        let dir = fresh_dir(base, &format!("bench-{}", controller_name(stem)));
        let rust = rust_ns(stem, &rows);
        let (c, size) = c_ns(&dir, &policy, &rows);
        let interp = interpreter_ns(&policy, &rows);
        let candle = time_n(20_000, |i| {
            teacher.act(black_box(&rows[i % rows.len()])).unwrap()
        });
        let mut dense = Dense::new(&teacher);
        let dense_ns = time_n(200_000, |i| dense.act(black_box(&rows[i % rows.len()])));
        let net_bytes = 4 * teacher_params(&teacher);
        let text_data: usize = size
            .split(" / ")
            .take(2)
            .map(|v| v.trim().parse::<usize>().unwrap_or(0))
            .sum();
        println!(
            "{:<21} {:>5} {:>8.2} {:>8.2} {:>9.2} {:>11.0} {:>10.1}  {:<18} {:>9}  {:>8.0}x {:>7.0}x",
            stem,
            policy.live_nodes().len(),
            rust,
            c,
            interp,
            candle,
            dense_ns,
            size,
            net_bytes,
            dense_ns / c,
            net_bytes as f64 / text_data as f64
        );
    }
    println!(
        "(dense/C: the plain f32 forward pass of the teacher over the generated C's act; \
         net/.o: the teacher's weight bytes over the controller's text + data bytes)"
    );
}

fn teacher_params(t: &Teacher) -> usize {
    match t.backend() {
        Backend::Candle(m) => m.spec().n_params(),
        _ => 0,
    }
}
