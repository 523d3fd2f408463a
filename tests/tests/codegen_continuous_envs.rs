//! Every continuous controller in its environment, compiled by the real toolchains, against
//! the interpreter, step for step, in binary64 and binary32.
//!
//! The controllers are the shipped ones (each `generated/<env>/policy.json` whose policy is
//! continuous, compiled from the checked-in `policy.{c,h,rs,py}` and
//! `policy_f32.{c,h,rs,py}` on disk, as a user takes them) and the fixtures of
//! `tests/in/continuous/` (freshly emitted). For each precision the interpreter's
//! closed-loop episodes are recorded ([`EPISODES`] from seed 0, full length; in binary32 the
//! interpreter's `commands_f32`, widened, drives the environment), and then
//!
//! - gcc (`GCC_FLAGS`), rustc (`-D warnings`) and python3 controllers, one program per
//!   language and precision, must print the interpreter's command bits at every recorded
//!   observation;
//! - each of those programs, driven closed-loop (one observation in, one command out, the
//!   environment stepped with the printed command), must pass through exactly the recorded
//!   observations and give the recorded returns and lengths bit for bit.
//!
//! `closed_loop_catches_a_flipped_coefficient` shows the closed-loop check failing on a
//! controller whose C has one coefficient changed in its last bit.

use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use efs_codegen::Lang;
use efs_codegen::namer::default_controller_name;
use efs_core::efs::derive::protocol_env_options;
use efs_core::env::make;
use efs_core::policy::ValidPolicy;
use efs_tests::episodes::Trajectories;
use efs_tests::firmware::{PRECISIONS, Precision, line_commands, record_commands, run_commands};
use efs_tests::toolchain::{GCC_FLAGS, fresh_dir, obs_cells, run};
use efs_tests::{ContinuousController, continuous_controllers};

/// A way to start a driver.
type Program<'a> = dyn Fn() -> Command + 'a;

/// Episodes per controller and precision, seeds `SEED..SEED + EPISODES`.
const EPISODES: usize = 20;
const SEED: u64 = 0;

/// One controller's compiled sources in one precision.
struct Sources {
    /// The controller's name in the code (`NAME_act`, `NAME_N_OBS`).
    name: String,
    /// `NAME.h` / `policy.h`, `.c`, `.rs`, `.py`.
    h: PathBuf,
    c: PathBuf,
    rs: PathBuf,
    py: PathBuf,
}

/// The sources of `case` in `precision`: the checked-in files of a shipped controller, or
/// a fixture emitted into `dir` as `p{i}` (its name unique among the cases).
fn sources(case: &ContinuousController, i: usize, precision: Precision, dir: &Path) -> Sources {
    if let Some(shipped) = &case.shipped {
        let stem = match precision {
            Precision::F64 => "policy",
            Precision::F32 => "policy_f32",
        };
        let s = Sources {
            name: default_controller_name(&case.env),
            h: shipped.join(format!("{stem}.h")),
            c: shipped.join(format!("{stem}.c")),
            rs: shipped.join(format!("{stem}.rs")),
            py: shipped.join(format!("{stem}.py")),
        };
        for f in [&s.h, &s.c, &s.rs, &s.py] {
            assert!(
                f.is_file(),
                "{}: {} is not checked in",
                case.label,
                f.display()
            );
        }
        let header = std::fs::read_to_string(&s.h).expect("read the header");
        let real = match precision {
            Precision::F64 => "double",
            Precision::F32 => "float",
        };
        let api = format!("void {}_act(const {real} obs[", s.name);
        assert!(
            header.contains(&api),
            "{}: {} does not declare `{api}...`",
            case.label,
            s.h.display()
        );
        return s;
    }
    let name = format!("p{i}");
    for lang in [Lang::C, Lang::Rust, Lang::Python] {
        for f in efs_codegen::generate_with(&case.policy, lang, &name, &name, precision)
            .unwrap_or_else(|e| panic!("{}: generating {lang}: {e}", case.label))
        {
            std::fs::write(dir.join(f.file_name(&name)), f.contents).expect("write");
        }
    }
    Sources {
        h: dir.join(format!("{name}.h")),
        c: dir.join(format!("{name}.c")),
        rs: dir.join(format!("{name}.rs")),
        py: dir.join(format!("{name}.py")),
        name,
    }
}

/// A command's bits as the drivers print them.
fn hex(x: f64, precision: Precision) -> String {
    match precision {
        Precision::F64 => format!("0x{:016x}", x.to_bits()),
        Precision::F32 => format!("0x{:08x}", (x as f32).to_bits()),
    }
}

/// The interpreter's commands in `precision` (binary32 widened exactly).
fn interpreter(policy: &ValidPolicy, obs: &[f64], precision: Precision) -> Vec<f64> {
    efs_tests::firmware::interpreter_commands(policy, obs, precision)
}

/// The C driver: reads `case,obs...` lines, prints `case,command_hex,...`, flushing each
/// line (so it can be driven closed-loop). Compiled with every controller in one gcc call.
fn build_c(dir: &Path, srcs: &[Sources], precision: Precision) -> PathBuf {
    let (real, bits, fmt) = match precision {
        Precision::F64 => ("double", "uint64_t", "0x%016llx"),
        Precision::F32 => ("float", "uint32_t", "0x%08llx"),
    };
    let mut d = String::from(
        "#include <stdint.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n",
    );
    for s in srcs {
        let _ = writeln!(d, "#include \"{}\"", s.h.display());
    }
    let _ = write!(
        d,
        "int main(void) {{\n\
         \x20   static char line[1 << 16];\n\
         \x20   {real} obs[16], act[16];\n\
         \x20   while (fgets(line, sizeof line, stdin)) {{\n\
         \x20       char *end;\n\
         \x20       long i = strtol(line, &end, 10);\n\
         \x20       int k, n_obs = 0, n_act = 0;\n\
         \x20       switch (i) {{\n"
    );
    for (i, s) in srcs.iter().enumerate() {
        let upper = s.name.to_ascii_uppercase();
        let _ = writeln!(
            d,
            "        case {i}: n_obs = {upper}_N_OBS; n_act = {upper}_N_ACT; break;"
        );
    }
    let _ = write!(
        d,
        "        default: return 1;\n\
         \x20       }}\n\
         \x20       for (k = 0; k < n_obs; k++) {{ obs[k] = ({real})strtod(end + 1, &end); }}\n\
         \x20       switch (i) {{\n"
    );
    for (i, s) in srcs.iter().enumerate() {
        let _ = writeln!(d, "        case {i}: {}_act(obs, act); break;", s.name);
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
         \x20       fflush(stdout);\n\
         \x20   }}\n\
         \x20   return 0;\n\
         }}\n"
    );
    std::fs::write(dir.join("driver.c"), d).expect("write the driver");
    let mut gcc = Command::new("gcc");
    gcc.current_dir(dir)
        .args(GCC_FLAGS)
        .args(["-o", "driver", "driver.c"]);
    for s in srcs {
        gcc.arg(&s.c);
    }
    gcc.arg("-lm");
    run(&mut gcc, "");
    dir.join("driver")
}

/// The Rust driver (the protocol of [`build_c`]), every controller a `#[path]` module.
fn build_rust(dir: &Path, srcs: &[Sources], precision: Precision) -> PathBuf {
    let (real, width) = match precision {
        Precision::F64 => ("f64", 16),
        Precision::F32 => ("f32", 8),
    };
    let mut d = String::from("use std::io::{BufRead, Write};\n");
    for (i, s) in srcs.iter().enumerate() {
        let _ = writeln!(d, "#[path = \"{}\"]\nmod c{i};", s.rs.display());
    }
    let _ = write!(
        d,
        "fn main() {{\n\
         \x20   let stdin = std::io::stdin();\n\
         \x20   let mut out = std::io::stdout().lock();\n\
         \x20   for line in stdin.lock().lines() {{\n\
         \x20       let line = line.unwrap();\n\
         \x20       let mut cells = line.split(',');\n\
         \x20       let i: usize = cells.next().unwrap().parse().unwrap();\n\
         \x20       let v: Vec<{real}> = cells.map(|c| c.parse::<f64>().unwrap() as {real}).collect();\n\
         \x20       let a: Vec<{real}> = match i {{\n"
    );
    for i in 0..srcs.len() {
        let _ = writeln!(
            d,
            "            {i} => {{ let o: [{real}; c{i}::N_OBS] = v.try_into().unwrap(); \
             c{i}::act(&o).to_vec() }}"
        );
    }
    let _ = write!(
        d,
        "            _ => unreachable!(),\n\
         \x20       }};\n\
         \x20       let hexes: String = a.iter().map(|x| format!(\",0x{{:0{width}x}}\", x.to_bits())).collect();\n\
         \x20       writeln!(out, \"{{i}}{{hexes}}\").unwrap();\n\
         \x20       out.flush().unwrap();\n\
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
    dir.join("driver")
}

/// The Python driver (the protocol of [`build_c`]): the command that runs it.
fn python(dir: &Path, srcs: &[Sources], precision: Precision) -> Command {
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
while True:
    line = sys.stdin.readline()
    if not line:
        break
    cells = line.strip().split(",")
    i = int(cells[0])
    obs = [float(c) for c in cells[1:]]
    sys.stdout.write(",".join([str(i)] + [hexbits(x) for x in mods[i].act(obs)]) + "\n")
    sys.stdout.flush()
"#
    );
    std::fs::write(dir.join("driver.py"), driver).expect("write the driver");
    let mut py = Command::new("python3");
    // Importing the checked-in modules must not write __pycache__ beside them.
    py.current_dir(dir)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .arg("driver.py");
    for s in srcs {
        py.arg(&s.py);
    }
    py
}

/// A driver run as a coprocessor: one line in, one line out.
struct Coprocess {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl Coprocess {
    fn start(mut cmd: Command) -> Coprocess {
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        let stdin = child.stdin.take().expect("piped stdin");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        Coprocess {
            child,
            stdin,
            stdout,
        }
    }

    fn ask(&mut self, line: &str) -> String {
        writeln!(self.stdin, "{line}").expect("write to the driver");
        self.stdin.flush().expect("flush to the driver");
        let mut answer = String::new();
        let n = self.stdout.read_line(&mut answer).expect("read the driver");
        assert!(n > 0, "the driver ended early (asked `{line}`)");
        answer.trim_end().to_owned()
    }

    fn finish(self) {
        let Coprocess {
            mut child, stdin, ..
        } = self;
        drop(stdin);
        let status = child.wait().expect("wait for the driver");
        assert!(status.success(), "the driver failed: {status}");
    }
}

/// Drives `case`'s environment with the commands driver `program` prints for case `i`:
/// every observation must be the recorded one and the returns and lengths the recorded
/// ones, bit for bit; otherwise the first difference.
fn closed_loop(
    program: &mut Coprocess,
    i: usize,
    case: &ContinuousController,
    precision: Precision,
    traj: &Trajectories,
) -> Result<(), String> {
    let mut env = make(&case.env, &protocol_env_options(&case.env)).expect("environment");
    let n = case.policy.n_actions();
    let mut step = 0usize;
    let mut error = None;
    let (returns, lengths) = run_commands(
        env.as_mut(),
        &mut |obs| {
            let same = traj.rows.get(step).is_some_and(|r| {
                r.len() == obs.len() && r.iter().zip(obs).all(|(a, b)| a.to_bits() == b.to_bits())
            });
            if !same && error.is_none() {
                error = Some(format!(
                    "step {step}: observation {obs:?} left the interpreter's trajectory"
                ));
            }
            step += 1;
            let line = program.ask(&format!("{i},{}", obs_cells(obs)));
            line_commands(&line, n, precision)
        },
        EPISODES,
        SEED,
    );
    if let Some(e) = error {
        return Err(e);
    }
    if lengths != traj.lengths {
        return Err(format!("lengths {lengths:?} != {:?}", traj.lengths));
    }
    let same = returns
        .iter()
        .zip(&traj.returns)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    if !same || returns.len() != traj.returns.len() {
        return Err(format!("returns {returns:?} != {:?}", traj.returns));
    }
    Ok(())
}

/// The interpreter's episodes of every case in `precision`.
fn record_all(cases: &[ContinuousController], precision: Precision) -> Vec<Trajectories> {
    cases
        .iter()
        .map(|c| {
            let mut env = make(&c.env, &protocol_env_options(&c.env)).expect("environment");
            record_commands(env.as_mut(), &c.policy, precision, EPISODES, SEED)
        })
        .collect()
}

/// Driver input and the interpreter's expected output over every recorded observation.
fn batch(
    cases: &[ContinuousController],
    trajs: &[Trajectories],
    precision: Precision,
) -> (String, String) {
    let (mut input, mut want) = (String::new(), String::new());
    for (i, (c, t)) in cases.iter().zip(trajs).enumerate() {
        for r in &t.rows {
            let _ = writeln!(input, "{i},{}", obs_cells(r));
            let cells: Vec<String> = interpreter(&c.policy, r, precision)
                .into_iter()
                .map(|x| hex(x, precision))
                .collect();
            let _ = writeln!(want, "{i},{}", cells.join(","));
        }
    }
    (input, want)
}

#[track_caller]
fn same_lines(what: &str, got: &str, want: &str, cases: &[ContinuousController]) {
    for (n, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        if g != w {
            let i: usize = w.split(',').next().and_then(|s| s.parse().ok()).unwrap();
            panic!(
                "{what}: line {}, {}:\n  got  {g}\n  want {w}",
                n + 1,
                cases[i].label
            );
        }
    }
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "{what}: line count"
    );
}

fn scratch(name: &str) -> PathBuf {
    fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

#[test]
fn continuous_controllers_step_for_step_in_their_environments() {
    let cases = continuous_controllers();
    let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
    eprintln!("continuous controllers: {labels:?}");
    for precision in PRECISIONS {
        let p = precision.name();
        let dir = scratch(&format!("continuous-envs-{p}"));
        let srcs: Vec<Sources> = cases
            .iter()
            .enumerate()
            .map(|(i, c)| sources(c, i, precision, &dir))
            .collect();
        let trajs = record_all(&cases, precision);
        let (input, want) = batch(&cases, &trajs, precision);
        let c = build_c(&fresh_dir(&dir, "c"), &srcs, precision);
        let rs = build_rust(&fresh_dir(&dir, "rs"), &srcs, precision);
        let py_dir = fresh_dir(&dir, "py");
        let programs: [(&str, Box<Program<'_>>); 3] = [
            ("C", Box::new(|| Command::new(&c))),
            ("Rust", Box::new(|| Command::new(&rs))),
            ("Python", Box::new(|| python(&py_dir, &srcs, precision))),
        ];
        for (lang, program) in &programs {
            let what = format!("{lang} {p}");
            same_lines(&what, &run(&mut program(), &input), &want, &cases);
            let mut co = Coprocess::start(program());
            for (i, (case, traj)) in cases.iter().zip(&trajs).enumerate() {
                closed_loop(&mut co, i, case, precision, traj)
                    .unwrap_or_else(|e| panic!("{what} closed loop, {}: {e}", case.label));
                let mean = traj.returns.iter().sum::<f64>() / traj.returns.len() as f64;
                eprintln!(
                    "{what}: {}: {} steps, mean return {mean}",
                    case.label,
                    traj.rows.len()
                );
            }
            co.finish();
        }
    }
}

/// `text` with the first coefficient of its first `scores[0] = ...` line moved one ulp up
/// (binary64 C): the literal before the first ` * ` that parses as a number.
fn flip_a_coefficient(text: &str) -> String {
    let start = text.find("scores[0] = ").expect("a score line");
    let end = start + text[start..].find('\n').expect("a line end");
    let line = &text[start..end];
    for (at, _) in line.match_indices(" * ") {
        let from = line[..at].rfind(['(', ' ']).map_or(0, |k| k + 1);
        if let Ok(x) = line[from..at].parse::<f64>() {
            let flipped = efs_core::infix::literal(f64::from_bits(x.to_bits() + 1));
            let new_line = format!("{}{flipped}{}", &line[..from], &line[at..]);
            eprintln!("injected fault: `{line}` became `{new_line}`");
            return format!("{}{new_line}{}", &text[..start], &text[end..]);
        }
    }
    panic!("no coefficient in `{line}`");
}

/// The closed-loop check is not vacuous: the pendulum controller's binary64 C laid out as
/// `generated/pendulum/` is (the checked-in files, or the fixture emitted as `emit` writes
/// them: `policy.{c,h,rs,py}`, controller `pendulum`) passes it, and the same C with one
/// coefficient one ulp off fails it.
#[test]
fn closed_loop_catches_a_flipped_coefficient() {
    let precision = Precision::F64;
    let mut case = continuous_controllers()
        .into_iter()
        .find(|c| c.env == "pendulum")
        .expect("a pendulum controller");
    let dir = scratch("continuous-envs-fault");
    let files = fresh_dir(&dir, "pendulum");
    match &case.shipped {
        Some(shipped) => {
            for ext in ["c", "h", "rs", "py"] {
                let f = format!("policy.{ext}");
                std::fs::copy(shipped.join(&f), files.join(&f))
                    .unwrap_or_else(|e| panic!("{}: {e}", shipped.join(&f).display()));
            }
        }
        None => {
            let name = default_controller_name(&case.env);
            for lang in [Lang::C, Lang::Rust, Lang::Python] {
                for f in efs_codegen::generate_with(&case.policy, lang, &name, "policy", precision)
                    .expect("generate")
                {
                    std::fs::write(files.join(f.file_name("policy")), f.contents).expect("write");
                }
            }
        }
    }
    case.shipped = Some(files.clone());
    let srcs = [sources(&case, 0, precision, &dir)];
    let traj = &record_all(std::slice::from_ref(&case), precision)[0];
    let check = |build: &str| {
        let c = build_c(&fresh_dir(&dir, build), &srcs, precision);
        let mut co = Coprocess::start(Command::new(c));
        let result = closed_loop(&mut co, 0, &case, precision, traj);
        co.finish();
        result
    };
    check("intact").unwrap_or_else(|e| panic!("{}, intact: {e}", case.label));
    let c = files.join("policy.c");
    let text = std::fs::read_to_string(&c).expect("read the C");
    std::fs::write(&c, flip_a_coefficient(&text)).expect("write the faulty C");
    let e = check("faulty").expect_err("the faulty controller passed the closed-loop check");
    eprintln!("{}, faulty: {e}", case.label);
    assert!(e.contains("left the interpreter's trajectory"), "{e}");
}
