//! Workspace-level integration tests live in `tests/tests/`; this crate holds their shared
//! helpers: paths into the repository and the reference material, and snapshot comparison.

use std::path::{Path, PathBuf};

use efs_core::policy::{PolicyBuilder, Provenance, ValidPolicy};

pub mod firmware;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Compares `actual` with the checked-in file `rel` (relative to the workspace root). With
/// `EFS_BLESS=1` in the environment the file is rewritten instead.
///
/// # Panics
/// When the file differs (naming the command that regenerates it) or cannot be read.
pub fn check_snapshot(rel: &str, actual: &str) {
    let path = root().join(rel);
    if std::env::var_os("EFS_BLESS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().expect("a file has a parent")).expect("create dir");
        std::fs::write(&path, actual).expect("write snapshot");
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run `EFS_BLESS=1 cargo test -p efs-tests` to create it",
            path.display()
        )
    });
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .map_or_else(
                || expected.lines().count().min(actual.lines().count()) + 1,
                |i| i + 1,
            );
        panic!(
            "{} is stale (first difference at line {line}); regenerate it with `EFS_BLESS=1 cargo test -p efs-tests`",
            path.display()
        );
    }
}

fn example_provenance(note: &str) -> Provenance {
    Provenance {
        note: Some(note.to_owned()),
        tool_version: env!("CARGO_PKG_VERSION").to_owned(),
        ..Provenance::default()
    }
}

/// `examples/policies/all_ops.json`: three actions over three inputs, using all 19 operators,
/// with subexpressions shared between actions.
pub fn all_ops_policy() -> ValidPolicy {
    let mut b = PolicyBuilder::new("none", &["a", "b", "c"], &["act_a", "act_b", "act_c"]);
    b.head(
        0.25,
        &[
            (1.5, "sqrt_abs(a) * b % c"),
            (-0.75, "logistic(a - b)"),
            (2.0, "max(sin(a), cos(b))"),
        ],
    )
    .and_then(|b| {
        b.head(
            -0.5,
            &[
                (1.0, "a / c"),
                (0.3, "ln(b)"),
                (0.2, "log2(a * c)"),
                (0.1, "log10(abs(b) + c)"),
                (0.125, "sqrt_abs(a) * b % c"),
            ],
        )
    })
    .and_then(|b| {
        b.head(
            0.0,
            &[
                (0.1, "cube(min(a, -c))"),
                (0.05, "square(cbrt(b))"),
                (1.0, "-a + b"),
                (0.01, "sin(a)"),
            ],
        )
    })
    .expect("formulas parse");
    b.provenance(example_provenance(
        "hand-written example using all 19 operators",
    ));
    b.build().expect("example is valid")
}

/// `examples/policies/cartpole_linear.json`: Gymnasium's `cp_linear` heuristic (push right iff
/// 0.1 x + 0.5 x_dot + 3 theta + theta_dot > 0) as a policy.
pub fn cartpole_linear_policy() -> ValidPolicy {
    let mut b = PolicyBuilder::new(
        "cartpole",
        &["x", "x_dot", "theta", "theta_dot"],
        &["push_left", "push_right"],
    );
    b.head(0.0, &[])
        .and_then(|b| {
            b.head(
                0.0,
                &[
                    (0.1, "x"),
                    (0.5, "x_dot"),
                    (3.0, "theta"),
                    (1.0, "theta_dot"),
                ],
            )
        })
        .expect("formulas parse");
    b.provenance(example_provenance(
        "hand-written: the cp_linear reference heuristic",
    ));
    b.build().expect("example is valid")
}

/// Running generated controllers with the real toolchains (gcc, python3, rustc), many
/// policies per compiler invocation.
pub mod toolchain {
    use std::fmt::Write as _;
    use std::io::Write as _;
    use std::path::{Path, PathBuf};
    use std::process::{Command, Stdio};

    use efs_codegen::Lang;
    use efs_core::infix::{hex_bits, literal};
    use efs_core::ops::argmax;
    use efs_core::policy::ValidPolicy;

    /// The flags the generated C must compile cleanly with (`-ffp-contract=off` is implied by
    /// `-std=c99` in gcc, and spelled out as the generated header asks).
    pub use efs_codegen::back::c::GCC_FLAGS;

    /// A fresh, empty directory `base/name`.
    pub fn fresh_dir(base: &Path, name: &str) -> PathBuf {
        let dir = base.join(name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create a scratch directory");
        dir
    }

    /// Runs a command to completion with `stdin`; returns stdout, panicking with the
    /// command's stderr on failure.
    #[track_caller]
    pub fn run(cmd: &mut Command, stdin: &str) -> String {
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        let mut input = child.stdin.take().expect("piped stdin");
        let text = stdin.to_owned();
        let writer = std::thread::spawn(move || {
            let _ = input.write_all(text.as_bytes());
        });
        let out = child.wait_with_output().expect("wait for the command");
        writer.join().expect("stdin writer");
        assert!(
            out.status.success(),
            "{cmd:?} failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).expect("UTF-8 output")
    }

    /// An observation as CSV cells that C's `strtod` and Python's `float` read back exactly.
    pub fn obs_cells(obs: &[f64]) -> String {
        let cells: Vec<String> = obs
            .iter()
            .map(|&x| {
                if x.is_nan() {
                    "nan".to_owned()
                } else if x.is_infinite() {
                    if x > 0.0 { "inf" } else { "-inf" }.to_owned()
                } else {
                    literal(x)
                }
            })
            .collect();
        cells.join(",")
    }

    /// The interpreter's line for one row: `action,score_hex,...` (as `eval --exact`).
    pub fn exact_line(policy: &ValidPolicy, obs: &[f64]) -> String {
        let scores = policy.scores(obs);
        let mut line = argmax(&scores).to_string();
        for s in scores {
            line.push(',');
            line.push_str(&hex_bits(s));
        }
        line
    }

    /// A batch of controllers and the rows to evaluate each on: generates every language
    /// into `dir`, builds one C driver and one Rust driver for all of them, and runs them and
    /// one Python process. Input lines are `policy_index,obs...`; output lines
    /// `policy_index,action,score_hex,...`.
    pub struct Batch<'a> {
        /// The controllers, named `p0`, `p1`, ... in the generated code.
        pub policies: &'a [ValidPolicy],
        /// `(policy index, observation)` rows.
        pub rows: &'a [(usize, Vec<f64>)],
    }

    impl Batch<'_> {
        /// The interpreter's expected output.
        pub fn expected(&self) -> String {
            let mut out = String::new();
            for (i, obs) in self.rows {
                let _ = writeln!(out, "{i},{}", exact_line(&self.policies[*i], obs));
            }
            out
        }

        fn input(&self) -> String {
            let mut s = String::new();
            for (i, obs) in self.rows {
                let _ = writeln!(s, "{i},{}", obs_cells(obs));
            }
            s
        }

        fn write(&self, dir: &Path, lang: Lang) {
            for (i, p) in self.policies.iter().enumerate() {
                let name = format!("p{i}");
                for f in efs_codegen::generate_with_stem(p, lang, &name, &name)
                    .unwrap_or_else(|e| panic!("generating {lang} for policy {i}: {e}"))
                {
                    std::fs::write(dir.join(f.file_name(&name)), f.contents).expect("write");
                }
            }
        }

        /// Compiles every policy's C with [`GCC_FLAGS`] (one gcc call), links a driver, and
        /// returns its output.
        pub fn run_c(&self, dir: &Path) -> String {
            self.write(dir, Lang::C);
            let n = self.policies.len();
            let mut d = String::from(
                "#include <stdint.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n",
            );
            for i in 0..n {
                let _ = writeln!(d, "#include \"p{i}.h\"");
            }
            d.push_str(
                "typedef void (*scores_fn)(const double *, double *);\n\
                 typedef int (*act_fn)(const double *);\n\
                 struct controller { scores_fn scores; act_fn act; int n_obs; int n_actions; };\n\
                 static const struct controller controllers[] = {\n",
            );
            for i in 0..n {
                let _ = writeln!(
                    d,
                    "    {{p{i}_scores, p{i}_act, P{i}_N_OBS, P{i}_N_ACTIONS}},"
                );
            }
            d.push_str(
                "};\n\
                 static void hex(double x) {\n\
                 \x20   uint64_t b = 0x7ff8000000000000u;\n\
                 \x20   if (x == x) memcpy(&b, &x, sizeof b);\n\
                 \x20   printf(\",0x%016llx\", (unsigned long long)b);\n\
                 }\n\
                 int main(void) {\n\
                 \x20   static char line[1 << 16];\n\
                 \x20   double obs[256], s[256];\n\
                 \x20   while (fgets(line, sizeof line, stdin)) {\n\
                 \x20       char *p = line, *end;\n\
                 \x20       long i = strtol(p, &end, 10);\n\
                 \x20       const struct controller *c = &controllers[i];\n\
                 \x20       int k;\n\
                 \x20       for (k = 0; k < c->n_obs; k++) { obs[k] = strtod(end + 1, &end); }\n\
                 \x20       c->scores(obs, s);\n\
                 \x20       printf(\"%ld,%d\", i, c->act(obs));\n\
                 \x20       for (k = 0; k < c->n_actions; k++) { hex(s[k]); }\n\
                 \x20       printf(\"\\n\");\n\
                 \x20   }\n\
                 \x20   return 0;\n\
                 }\n",
            );
            std::fs::write(dir.join("driver.c"), d).expect("write the driver");
            let mut gcc = Command::new("gcc");
            gcc.current_dir(dir)
                .args(GCC_FLAGS)
                .args(["-o", "driver", "driver.c"]);
            for i in 0..n {
                gcc.arg(format!("p{i}.c"));
            }
            gcc.arg("-lm");
            run(&mut gcc, "");
            run(&mut Command::new(dir.join("driver")), &self.input())
        }

        /// Runs every policy's Python module in one `python3` process.
        pub fn run_python(&self, dir: &Path) -> String {
            self.write(dir, Lang::Python);
            let driver = r#"
import importlib.util, math, struct, sys
mods = []
for path in sys.argv[1:]:
    spec = importlib.util.spec_from_file_location("m%d" % len(mods), path)
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    mods.append(m)
def hexbits(x):
    return "0x7ff8000000000000" if math.isnan(x) else "0x%016x" % struct.unpack("<Q", struct.pack("<d", x))[0]
out = []
for line in sys.stdin:
    cells = line.strip().split(",")
    i = int(cells[0])
    obs = [float(c) for c in cells[1:]]
    m = mods[i]
    s = m.scores(obs)
    out.append(",".join([str(i), str(m.act(obs))] + [hexbits(x) for x in s]))
sys.stdout.write("".join(l + "\n" for l in out))
"#;
            std::fs::write(dir.join("driver.py"), driver).expect("write the driver");
            let mut py = Command::new("python3");
            py.current_dir(dir).arg("driver.py");
            for i in 0..self.policies.len() {
                py.arg(format!("p{i}.py"));
            }
            run(&mut py, &self.input())
        }

        /// Compiles every policy's Rust into one program (with `rustc -D warnings`) and runs
        /// it.
        pub fn run_rust(&self, dir: &Path) -> String {
            self.write(dir, Lang::Rust);
            let mut d = String::from(
                "use std::io::{BufRead, Write};\n\
                 fn hex(x: f64) -> String {\n\
                 \x20   let b = if x.is_nan() { 0x7ff8_0000_0000_0000 } else { x.to_bits() };\n\
                 \x20   format!(\",0x{b:016x}\")\n\
                 }\n",
            );
            for i in 0..self.policies.len() {
                let _ = writeln!(d, "#[path = \"p{i}.rs\"]\nmod p{i};");
            }
            d.push_str(
                "fn main() {\n\
                 \x20   let stdin = std::io::stdin();\n\
                 \x20   let mut out = std::io::BufWriter::new(std::io::stdout().lock());\n\
                 \x20   for line in stdin.lock().lines() {\n\
                 \x20       let line = line.unwrap();\n\
                 \x20       let mut cells = line.split(',');\n\
                 \x20       let i: usize = cells.next().unwrap().parse().unwrap();\n\
                 \x20       let v: Vec<f64> = cells.map(|c| c.parse().unwrap()).collect();\n\
                 \x20       let (a, s): (usize, Vec<f64>) = match i {\n",
            );
            for i in 0..self.policies.len() {
                let _ = writeln!(
                    d,
                    "            {i} => {{ let o: [f64; p{i}::N_OBS] = v.try_into().unwrap(); \
                     (p{i}::act(&o), p{i}::scores(&o).to_vec()) }}"
                );
            }
            d.push_str(
                "            _ => unreachable!(),\n\
                 \x20       };\n\
                 \x20       let hexes: String = s.iter().map(|&x| hex(x)).collect();\n\
                 \x20       writeln!(out, \"{i},{a}{hexes}\").unwrap();\n\
                 \x20   }\n\
                 }\n",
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
            run(&mut Command::new(dir.join("driver")), &self.input())
        }
    }

    /// Panics with the first line where `got` differs from `want`, naming the policy.
    #[track_caller]
    pub fn assert_same(what: &str, got: &str, want: &str, policies: &[ValidPolicy]) {
        if got == want {
            return;
        }
        for (n, (g, w)) in got.lines().zip(want.lines()).enumerate() {
            if g != w {
                let i: usize = w
                    .split(',')
                    .next()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(0);
                panic!(
                    "{what} differs from the interpreter at output line {}:\n  got  {g}\n  want {w}\npolicy p{i}:\n{}",
                    n + 1,
                    policies
                        .get(i)
                        .map_or_else(String::new, ValidPolicy::to_json)
                );
            }
        }
        panic!(
            "{what}: {} output lines, expected {}",
            got.lines().count(),
            want.lines().count()
        );
    }
}

/// Boundary values for observations and constants: zeros, the protection threshold 1e-6 and
/// its floating-point neighbours, ±1, tiny, huge and non-finite values, and the arguments where
/// `exp` overflows or underflows.
pub fn boundary_values() -> Vec<f64> {
    let eps = efs_core::ops::PROTECT_EPS;
    let up = |x: f64| f64::from_bits(x.to_bits() + 1);
    let down = |x: f64| f64::from_bits(x.to_bits() - 1);
    let mut v = vec![
        0.0,
        1.0,
        0.5,
        2.0,
        3.0,
        eps,
        up(eps),
        down(eps),
        1e-300,
        5e-324,
        f64::MIN_POSITIVE,
        1e300,
        f64::MAX,
        1e16,
        std::f64::consts::PI,
        709.78,
        710.0,
        745.2,
        27.0,
        f64::INFINITY,
    ];
    let neg: Vec<f64> = v.iter().map(|x| -x).collect();
    v.extend(neg);
    v.push(f64::NAN);
    v
}

/// The policies the code generators are snapshot-tested on: `tests/in/codegen/*.json` and
/// `examples/policies/*.json`, as `(file stem, policy)`, sorted by stem.
pub fn codegen_inputs() -> Vec<(String, ValidPolicy)> {
    let mut out = Vec::new();
    for dir in ["tests/in/codegen", "examples/policies"] {
        let entries = std::fs::read_dir(root().join(dir)).expect("read an input directory");
        for e in entries {
            let path = e.expect("directory entry").path();
            if path.extension().is_some_and(|x| x == "json") {
                let stem = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .expect("UTF-8 file name")
                    .to_owned();
                let policy = efs_core::policy::load_policy(&path)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                out.push((stem, policy));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// A file stem made a controller name (`industrial-benchmark` becomes `industrial_benchmark`).
pub fn controller_name(stem: &str) -> String {
    stem.replace('-', "_")
}

/// Episodes of a policy in an environment, for the step-for-step proof that a generated
/// controller acts exactly like the interpreter.
///
/// The argument: environments are deterministic given the seed and the actions. If a
/// controller returns the interpreter's action (and scores, bit for bit) at every observation
/// of the interpreter's own episodes, then run closed-loop it sees exactly those observations,
/// takes exactly those actions, and earns exactly the same returns. So C and Python are checked
/// on the recorded observations, in one process each; the Rust controller, compiled into the
/// test, is also run closed-loop and its returns compared directly.
pub mod episodes {
    use efs_core::env::Env;
    use efs_core::ops::argmax;
    use efs_core::policy::ValidPolicy;

    /// A compiled controller as seen by the tests: observation to `(action, scores)`.
    pub type Controller = dyn Fn(&[f64]) -> (usize, Vec<f64>);

    /// What the interpreter did: every observation it acted on, and each episode's return
    /// and length.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Trajectories {
        /// The observations, in episode and step order.
        pub rows: Vec<Vec<f64>>,
        /// Each episode's return (rewards summed in step order).
        pub returns: Vec<f64>,
        /// Each episode's number of steps.
        pub lengths: Vec<usize>,
    }

    /// Runs `act` closed-loop for `episodes` episodes, episode `i` reset with `seed + i`,
    /// calling `observe(obs)` before each step.
    pub fn run(
        env: &mut dyn Env,
        act: &mut dyn FnMut(&[f64]) -> usize,
        episodes: usize,
        seed: u64,
    ) -> (Vec<f64>, Vec<usize>) {
        let mut obs = vec![0.0; env.obs_dim()];
        let (mut returns, mut lengths) = (Vec::new(), Vec::new());
        for e in 0..episodes {
            env.reset(Some(seed.wrapping_add(e as u64)), &mut obs);
            let (mut ret, mut len) = (0.0, 0);
            loop {
                let a = act(&obs);
                let r = env.step(a, &mut obs).expect("a valid action");
                ret += r.reward;
                len += 1;
                if r.terminated || r.truncated {
                    break;
                }
            }
            returns.push(ret);
            lengths.push(len);
        }
        (returns, lengths)
    }

    /// The interpreter's episodes.
    pub fn record(
        env: &mut dyn Env,
        policy: &ValidPolicy,
        episodes: usize,
        seed: u64,
    ) -> Trajectories {
        let mut rows = Vec::new();
        let (returns, lengths) = run(
            env,
            &mut |obs| {
                rows.push(obs.to_vec());
                argmax(&policy.scores(obs))
            },
            episodes,
            seed,
        );
        Trajectories {
            rows,
            returns,
            lengths,
        }
    }

    /// Runs a compiled controller (`obs -> (action, scores)`) closed-loop, checking at every
    /// step that it agrees with the interpreter bit for bit; returns its episodes' returns and
    /// lengths, or the first disagreement.
    pub fn replay(
        env: &mut dyn Env,
        policy: &ValidPolicy,
        controller: &Controller,
        episodes: usize,
        seed: u64,
    ) -> Result<(Vec<f64>, Vec<usize>), String> {
        let mut error = None;
        let mut step = 0usize;
        let result = run(
            env,
            &mut |obs| {
                let (a, s) = controller(obs);
                let want = policy.scores(obs);
                let same = s.len() == want.len()
                    && s.iter()
                        .zip(&want)
                        .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()));
                if error.is_none() && (!same || a != argmax(&want)) {
                    error = Some(format!(
                        "step {step}, observation {obs:?}: controller chose {a} with scores \
                         {s:?}, the interpreter {} with {want:?}",
                        argmax(&want)
                    ));
                }
                step += 1;
                a
            },
            episodes,
            seed,
        );
        match error {
            Some(e) => Err(e),
            None => Ok(result),
        }
    }
}

/// A continuous controller the proofs run on: a fixture of `tests/in/continuous/` or a
/// shipped `generated/<env>/policy.json` whose policy is continuous.
#[derive(Debug, Clone)]
pub struct ContinuousController {
    /// `tests/in/continuous/<stem>` or `generated/<env>`.
    pub label: String,
    /// The environment id (`policy.env`).
    pub env: String,
    /// The policy.
    pub policy: ValidPolicy,
    /// For a shipped controller, its directory (`generated/<env>/`, holding the emitted
    /// `policy.{c,h,rs,py}` and `policy_f32.{c,h,rs,py}`); `None` for a fixture.
    pub shipped: Option<PathBuf>,
}

impl ContinuousController {
    /// A C identifier for the label, unique among [`continuous_controllers`]
    /// (`generated/mountaincar-continuous` becomes `generated_mountaincar_continuous`).
    pub fn ident(&self) -> String {
        self.label
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect()
    }
}

/// The continuous fixtures `tests/in/continuous/*.json`, sorted by file name.
///
/// # Panics
/// If the directory cannot be read, a file does not load, is not continuous, or there is
/// no pendulum fixture.
pub fn continuous_fixtures() -> Vec<ContinuousController> {
    let dir = root().join("tests/in/continuous");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    let out: Vec<ContinuousController> = paths
        .iter()
        .map(|path| {
            let policy = efs_core::policy::load_policy(path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(policy.is_continuous(), "{}: not continuous", path.display());
            let stem = path.file_stem().expect("a file name").to_string_lossy();
            ContinuousController {
                label: format!("tests/in/continuous/{stem}"),
                env: policy.policy().env.clone(),
                policy,
                shipped: None,
            }
        })
        .collect();
    assert!(
        out.iter().any(|c| c.env == "pendulum"),
        "tests/in/continuous has no pendulum controller"
    );
    out
}

/// Every shipped continuous controller: each `generated/<env>/policy.json` whose policy is
/// continuous, sorted by environment (none before they are checked in).
///
/// # Panics
/// If a `generated/<env>/policy.json` does not load or names another environment.
pub fn shipped_continuous() -> Vec<ContinuousController> {
    let dir = root().join("generated");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|d| d.join("policy.json").is_file())
        .collect();
    dirs.sort();
    let mut out = Vec::new();
    for d in dirs {
        let path = d.join("policy.json");
        let policy = efs_core::policy::load_policy(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if !policy.is_continuous() {
            continue;
        }
        let env = policy.policy().env.clone();
        let name = d.file_name().expect("a directory name").to_string_lossy();
        assert_eq!(env, name, "{}: the policy's environment", path.display());
        out.push(ContinuousController {
            label: format!("generated/{env}"),
            env,
            policy,
            shipped: Some(d),
        });
    }
    out
}

/// The shipped continuous controllers, then the fixtures ([`shipped_continuous`],
/// [`continuous_fixtures`]).
pub fn continuous_controllers() -> Vec<ContinuousController> {
    let mut out = shipped_continuous();
    out.extend(continuous_fixtures());
    out
}
