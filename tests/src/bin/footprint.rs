//! The shipped controllers' footprint on a Cortex-M4F, against their teachers'.
//!
//! ```text
//! cargo run --release -p efs-tests --bin footprint -- --out generated/FIRMWARE.md
//! ```
//!
//! For each shipped controller (`generated/<env>/policy.json`) in binary64 and binary32: the
//! `-Os` text/data/bss of the controller object (`arm-none-eabi-size`), the worst-case stack
//! of `act` (call graph and frames from `-fcallgraph-info=su`), and the executed instructions
//! per `act` call under QEMU (deterministic: one instruction per translation block, every
//! executed block logged), beside the teacher's weight bytes (4 per f32 parameter) and a dense
//! forward pass's multiply-adds. The continuous controllers (format version 2,
//! `void NAME_act(obs, act)`) are measured the same way: each shipped one (every
//! `generated/<env>/policy.json` whose policy is continuous) beside its teacher, a TD3 actor
//! (an MLP whose outputs are `tanh`-scaled to the bounds: weight bytes and multiply-adds
//! counted as for the other MLPs), and the deterministic fixture of `tests/in/continuous/`
//! in its place for an environment with no shipped continuous controller. The file is
//! written atomically and has no timestamps.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use efs_core::efs::derive::protocol_env_options;
use efs_core::env::make;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_teacher::Teacher;
use efs_teacher::teacher::Backend;
use efs_tests::firmware::{
    PRECISIONS, Precision, Target, c_files, m4_instructions_per_act, m4_object, on_path,
    one_insn_per_tb, record,
};
use efs_tests::toolchain::fresh_dir;

const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

/// Rows (interpreter observations) the instruction count averages over.
const ROWS: usize = 256;

fn first_line(cmd: &mut Command) -> String {
    cmd.output()
        .ok()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .next()
                .unwrap_or("")
                .trim()
                .to_owned()
        })
        .unwrap_or_default()
}

fn picolibc_version() -> String {
    let out = Command::new("sh")
        .arg("-c")
        .arg(
            "echo '#include <picolibc.h>' | arm-none-eabi-gcc --specs=picolibc.specs \
             -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -dM -E - \
             | grep '__PICOLIBC_VERSION__'",
        )
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    out.split_whitespace()
        .nth(2)
        .unwrap_or("unknown")
        .trim_matches('"')
        .to_owned()
}

/// A shipped controller's teacher, for comparison.
#[derive(Clone)]
struct TeacherSize {
    /// `MLP` or, for a continuous teacher, `TD3 actor MLP`.
    kind: &'static str,
    bytes: usize,
    macs: usize,
    shape: String,
}

struct Row {
    env: String,
    precision: Precision,
    nodes: usize,
    text: u64,
    data_bss: u64,
    stack: String,
    insns: f64,
    teacher: Option<TeacherSize>,
    /// A fixture of `tests/in/continuous/` (`env` is its file stem).
    fixture: bool,
}

/// The teacher of a shipped controller.
fn teacher_size(root: &Path, env_id: &str) -> TeacherSize {
    let teacher = Teacher::load(&root.join("generated/teachers").join(env_id))
        .unwrap_or_else(|e| panic!("generated/teachers/{env_id}: {e}"));
    let Backend::Candle(mlp) = teacher.backend() else {
        panic!("the shipped teachers are candle networks");
    };
    let dims = mlp.spec().layer_dims();
    let mut widths = vec![mlp.spec().input];
    widths.extend(&mlp.spec().hidden);
    widths.push(mlp.spec().output);
    TeacherSize {
        kind: if teacher.is_continuous() {
            "TD3 actor MLP"
        } else {
            "MLP"
        },
        bytes: 4 * mlp.spec().n_params(),
        macs: dims.iter().map(|(i, o)| i * o).sum(),
        shape: widths
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("-"),
    }
}

/// Measures `policy` (for environment `env_id`) in both precisions on the M4.
fn measure(
    base: &Path,
    label: &str,
    env_id: &str,
    policy: &ValidPolicy,
    teacher: Option<&TeacherSize>,
    fixture: bool,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for precision in PRECISIONS {
        let dir = fresh_dir(
            base,
            &format!("footprint-{}-{precision}", label.replace('-', "_")),
        );
        let name = "ctl";
        for f in c_files(policy, name, precision) {
            std::fs::write(dir.join(f.file_name(name)), f.contents).expect("write");
        }
        let obj = m4_object(&dir, name, precision);
        let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
        let mut obs = record(env.as_mut(), policy, precision, 2, 0).rows;
        obs.truncate(ROWS);
        let insns = m4_instructions_per_act(&dir, name, precision, &obs, policy.is_continuous());
        let stack = format!(
            "{}{} ({})",
            obj.stack,
            if obj.stack_bounded { "" } else { "+" },
            obj.stack_path.join(" → ")
        );
        rows.push(Row {
            env: label.to_owned(),
            precision,
            nodes: policy.live_nodes().len(),
            text: obj.text,
            data_bss: obj.data + obj.bss,
            stack,
            insns,
            teacher: teacher.cloned(),
            fixture,
        });
        eprintln!("{label} {precision}: done");
    }
    rows
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut out = efs_tests::root().join("generated/FIRMWARE.md");
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => match args.next() {
                Some(p) => out = PathBuf::from(p),
                None => {
                    eprintln!("error: --out needs a path");
                    return ExitCode::FAILURE;
                }
            },
            "-h" | "--help" => {
                println!("usage: footprint [--out FILE]   (default generated/FIRMWARE.md)");
                return ExitCode::SUCCESS;
            }
            other => {
                eprintln!("error: unknown argument `{other}` (usage: footprint [--out FILE])");
                return ExitCode::FAILURE;
            }
        }
    }
    for tool in Target::CortexM4.tools() {
        if !on_path(tool) {
            eprintln!("error: {tool} not found (see efs_tests::firmware for the packages)");
            return ExitCode::FAILURE;
        }
    }
    let root = efs_tests::root();
    let base = root.join("target/tmp");
    let mut rows = Vec::new();
    for env_id in ENVS {
        let policy = load_policy(&root.join(format!("generated/{env_id}/policy.json")))
            .unwrap_or_else(|e| panic!("generated/{env_id}/policy.json: {e}"));
        let teacher = teacher_size(&root, env_id);
        rows.extend(measure(
            &base,
            env_id,
            env_id,
            &policy,
            Some(&teacher),
            false,
        ));
    }
    let shipped = efs_tests::shipped_continuous();
    for c in &shipped {
        let teacher = teacher_size(&root, &c.env);
        rows.extend(measure(
            &base,
            &c.env,
            &c.env,
            &c.policy,
            Some(&teacher),
            false,
        ));
    }
    // A fixture stands in for an environment with no shipped continuous controller.
    for c in efs_tests::continuous_fixtures() {
        if shipped.iter().all(|s| s.env != c.env) {
            let stem = c.label.trim_start_matches("tests/in/continuous/");
            rows.extend(measure(&base, stem, &c.env, &c.policy, None, true));
        }
    }
    let text = render(&rows);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        let _ = std::fs::create_dir_all(parent);
    }
    if let Err(e) = efs_core::json::write_atomic(&out, text.as_bytes()) {
        eprintln!("error: {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    print!("{text}");
    ExitCode::SUCCESS
}

fn render(rows: &[Row]) -> String {
    let mut s = String::from(
        "# Firmware footprint of the shipped controllers\n\n\
         Generated by `cargo run --release -p efs-tests --bin footprint -- --out generated/FIRMWARE.md`\n\
         (do not edit). Target: Cortex-M4F (`-mcpu=cortex-m4 -mthumb -mfloat-abi=hard \
         -mfpu=fpv4-sp-d16`), controller compiled alone at `-Os` with the strict flags the tests use.\n\n\
         Every controller here is MISRA C:2012 clean under cppcheck 2.10's MISRA addon \
         but for deviation D1 (rule 21.15, the bit-pattern `memcpy` of four 3-line helpers; \
         checked without a caller also D2, rule 2.5, the API macro `NAME_PRECISION`), \
         and compiles without a warning under the strict set of `docs/MISRA.md` \
         (`-Wconversion -Wdouble-promotion -Wfloat-equal ... -Werror`) with gcc, clang and \
         arm-none-eabi-gcc; `tests/tests/misra.rs` checks both.\n\n",
    );
    for env in ENVS {
        let _ = writeln!(s, "## {env}\n");
        render_with_teacher(&mut s, rows, env);
    }
    render_continuous(&mut s, rows);
    let gcc = first_line(Command::new("arm-none-eabi-gcc").arg("--version"));
    let qemu = first_line(Command::new("qemu-system-arm").arg("--version"));
    let _ = write!(
        s,
        "## Method\n\n\
         - **text, data+bss**: `arm-none-eabi-size` of the controller's object alone (no libc, \
         no driver). binary64 on this FPU-less-for-double core calls the EABI soft-float helpers \
         (`__aeabi_dadd`, ...), which are linked from libgcc and not counted here; binary32 runs \
         on the FPU and references no double helper (the tests check this).\n\
         - **worst stack**: the deepest path from `act` through the object's call graph \
         (`-fcallgraph-info=su`), each function's frame from `-fstack-usage` (all static, i.e. \
         bounded; a `+` would mark a dynamic frame). Library routines outside the object \
         (soft-float helpers, `sqrt`/`fmod`) are not included.\n\
         - **instructions / act**: executed guest instructions under QEMU (`{}`, `-d exec,nochain`: \
         one logged translation block per executed instruction, so the count is deterministic). \
         Two programs that differ only in a `volatile` repeat count call `act` once and twice on \
         each of up to {ROWS} observations of the interpreter's own episodes (seed 0, the paper's \
         environment options); the difference divided by the rows is the mean per call, \
         including the call and one loop iteration (about 6 instructions) and the library \
         routines `act` calls. QEMU counts instructions, not cycles.\n\
         - **teacher weights**: 4 bytes per f32 parameter of the teacher's MLP \
         (`generated/teachers/<env>/`, layer widths in the teacher column); **dense \
         multiply-adds**: Σ in·out over its linear layers, i.e. one forward pass without \
         normalisation and activations.\n\n\
         Toolchain: {gcc}; picolibc {}; {qemu}.\n",
        one_insn_per_tb().join(" "),
        picolibc_version()
    );
    s
}

/// The table of a shipped controller's rows (`env`), beside its teacher.
fn render_with_teacher(s: &mut String, rows: &[Row], env: &str) {
    let rows = rows.iter().filter(|r| !r.fixture && r.env == env);
    s.push_str(
        "| precision | live nodes | text (B) | data+bss (B) | worst stack of act (B, path) | instructions / act | teacher | teacher weights (B) | dense multiply-adds / forward | weights / text |\n\
         |---|---:|---:|---:|---|---:|---|---:|---:|---:|\n",
    );
    for r in rows {
        let t = r
            .teacher
            .as_ref()
            .expect("a shipped controller has a teacher");
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.1} | {} {} | {} | {} | {:.0}× |",
            r.precision,
            r.nodes,
            r.text,
            r.data_bss,
            r.stack,
            r.insns,
            t.kind,
            t.shape,
            t.bytes,
            t.macs,
            t.bytes as f64 / r.text.max(1) as f64
        );
    }
    s.push('\n');
}

/// The continuous controllers' section: the API, the clip, the shipped continuous
/// controllers' rows beside their teachers, and the rows of the fixtures standing in for
/// environments with none shipped.
fn render_continuous(s: &mut String, rows: &[Row]) {
    s.push_str(
        "## Continuous controllers\n\n\
         A continuous policy (format version 2, `\"form\": {\"kind\": \"continuous\", \"bounds\": \
         [[low, high], ...]}`) compiles to\n\n\
         ```c\n\
         void NAME_scores(const double obs[NAME_N_OBS], double scores[NAME_N_ACT]);\n\
         void NAME_act(const double obs[NAME_N_OBS], double act[NAME_N_ACT]);\n\
         ```\n\n\
         where `NAME_N_ACT`, the number of commands (one per head), replaces `NAME_N_ACTIONS` \
         (`float` throughout in binary32; Rust `act(&obs) -> [T; N_ACT]`, Python `act(obs) -> list`). \
         Command `j` is score `j` clipped to its bounds, and a NaN score gives the midpoint \
         `0.5 * low_j + 0.5 * high_j` (which cannot overflow). The clip is a `static` helper, \
         `efs_clip(x, low, high, mid)`, written with ordered comparisons only: `x < low` gives \
         `low`, else `x > high` gives `high`, else `x >= low` gives `x`, and a NaN, false in all \
         three, keeps `mid`; so a `-0.0` score inside the bounds stays `-0.0`, an infinite score \
         gives the bound it passes, and no float is compared for equality. In binary32 the \
         bounds and the midpoint (computed in binary64) are each rounded to `float` once, at \
         generation; the commands are `ValidPolicy::commands` / `commands_f32` bit for bit. \
         `tests/tests/firmware.rs` proves it on x86-64 musl, aarch64 and this Cortex-M4F in both \
         precisions (fixtures, a random continuous corpus over all 19 operators whose scores \
         fall below, above, inside the bounds and are NaN and ±inf, and closed-loop episodes of \
         `pendulum` and `mountaincar-continuous` driven by the M4's commands), with the same \
         symbol rules (only `sqrt`, `fabs`, `fmod`, `memcpy` and their `f` forms; no double \
         helper in binary32); `tests/tests/misra.rs` checks them under MISRA C:2012 and the \
         strict warning set with no new deviation.\n\n",
    );
    let mut shipped: Vec<&str> = Vec::new();
    let mut fixtures: Vec<&str> = Vec::new();
    for r in rows {
        let list = if r.fixture {
            &mut fixtures
        } else if ENVS.contains(&r.env.as_str()) {
            continue;
        } else {
            &mut shipped
        };
        if !list.contains(&r.env.as_str()) {
            list.push(&r.env);
        }
    }
    if shipped.is_empty() {
        s.push_str(
            "No continuous controller is shipped yet: the rows below are the hand-written fixtures \
             of `tests/in/continuous/` (no teacher to compare with), measured as the shipped \
             controllers are, on their own interpreter episodes in their environments.\n\n",
        );
    } else {
        s.push_str(
            "The shipped continuous controllers (`generated/<env>/policy.json`), measured as the \
             argmax ones, beside their teachers: TD3 actors, MLPs whose outputs are `tanh`-scaled \
             to the bounds (weights and multiply-adds counted as for the other MLPs).\n\n",
        );
    }
    for env in shipped {
        let _ = writeln!(s, "### {env}\n");
        render_with_teacher(s, rows, env);
    }
    for label in fixtures {
        let _ = writeln!(s, "### `tests/in/continuous/{label}.json`\n");
        s.push_str(
            "| precision | live nodes | text (B) | data+bss (B) | worst stack of act (B, path) | instructions / act |\n\
             |---|---:|---:|---:|---|---:|\n",
        );
        for r in rows.iter().filter(|r| r.fixture && r.env == label) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.1} |",
                r.precision, r.nodes, r.text, r.data_bss, r.stack, r.insns
            );
        }
        s.push('\n');
    }
}
