//! Generated C controllers cross-compiled and run on other targets, against the interpreter.
//!
//! Three targets ([`Target`]):
//!
//! - **x86-64 musl**: `musl-gcc -static`, run natively;
//! - **aarch64 glibc**: `aarch64-linux-gnu-gcc -static`, run under `qemu-aarch64`;
//! - **Cortex-M4F bare metal**: `arm-none-eabi-gcc` with picolibc (`-mfloat-abi=hard
//!   -mfpu=fpv4-sp-d16`), run on QEMU's MPS2-AN386 board with semihosting.
//!
//! A [`Firmware`] batch compiles many controllers (`p0`, `p1`, ...) in either precision
//! ([`Precision`]) with the strict flags of [`GCC_FLAGS`] into one program per target. The
//! bare-metal board has no file system, so the observation rows are **embedded in the
//! program** as a generated `const` array of IEEE-754 bit patterns (`uint64_t` or `uint32_t`,
//! `memcpy`'d into `double`/`float`), which keeps every value exact: ±0, subnormals, ±inf,
//! NaN. Per row the program prints the interpreter's line `policy_index,action,score_hex,...`
//! (every NaN canonical: `0x7ff8000000000000` / `0x7fc00000`), for a continuous controller
//! `policy_index,c,score_hex,...,command_hex,...` (the commands' raw bits, from
//! `void NAME_act(obs, act)`), formatted by hand into a buffer, no `printf`. Large batches are split into several programs on the M4
//! ([`Target::limits`]). [`undefined_symbols`] reads an object's `nm -u`.
//!
//! # Running the proofs locally
//!
//! Install the tools (Debian/Ubuntu; about 3 minutes on a fresh machine):
//!
//! ```text
//! sudo apt-get install -y musl-tools gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user \
//!     gcc-arm-none-eabi picolibc-arm-none-eabi qemu-system-arm
//! cargo test -p efs-tests --test firmware                    # the proofs (about a minute)
//! EFS_FIRMWARE=require cargo test -p efs-tests --test firmware   # as CI: a missing tool fails
//! EFS_FIRMWARE_POLICIES=2000 cargo test -p efs-tests --test firmware random  # a longer corpus
//! cargo run --release -p efs-tests --bin footprint -- --out generated/FIRMWARE.md
//! ```
//!
//! Without `EFS_FIRMWARE=require` a test whose tools are missing prints
//! `skipped: <tool> not found` to stderr and passes, so the rest of the suite runs on machines
//! without cross compilers. The scratch directories are under `target/tmp/` (the generated
//! `driver.c` of a failing batch is there to rerun by hand).

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use efs_core::dag::{Dag, NodeId};
use efs_core::env::Env;
use efs_core::infix::hex_bits_f32;
pub use efs_core::ops::Precision;
use efs_core::ops::{Op, argmax, argmax_f32};
use efs_core::policy::{
    Bound, CONTINUOUS_FORMAT_VERSION, FORMAT_VERSION, Form, Head, Policy, ValidPolicy,
};

use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::toolchain::{GCC_FLAGS, run};

/// Both precisions, binary64 first.
pub const PRECISIONS: [Precision; 2] = [Precision::F64, Precision::F32];

/// The generated C files (`.h`, `.c`) of one controller named `name` in `precision`.
///
/// # Panics
/// If generation fails.
pub fn c_files(
    policy: &ValidPolicy,
    name: &str,
    precision: Precision,
) -> Vec<efs_codegen::GeneratedFile> {
    efs_codegen::generate_with(policy, efs_codegen::Lang::C, name, name, precision)
        .unwrap_or_else(|e| panic!("generating {precision} C for {name}: {e}"))
}

/// The precisions every proof runs in.
pub fn available_precisions() -> Vec<Precision> {
    PRECISIONS.to_vec()
}

/// A machine a controller runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// x86-64 Linux, statically linked against musl, run natively.
    MuslX86_64,
    /// aarch64 Linux (glibc, static), under `qemu-aarch64`.
    Aarch64,
    /// Cortex-M4F bare metal with picolibc, on QEMU's MPS2-AN386 board, semihosting I/O.
    CortexM4,
}

/// How many controllers and rows one program may hold on a target.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Controllers per program.
    pub policies: usize,
    /// Observation rows per program.
    pub rows: usize,
}

/// The Cortex-M4 link: picolibc's linker script with a 4 MiB flash at 0 and 4 MiB RAM at
/// 0x2000_0000 (the MPS2-AN386 memory map as QEMU models it), 16 KiB stack.
pub const M4_LINK: &[&str] = &[
    "-Wl,--defsym=__flash=0",
    "-Wl,--defsym=__flash_size=0x400000",
    "-Wl,--defsym=__ram=0x20000000",
    "-Wl,--defsym=__ram_size=0x400000",
    "-Wl,--defsym=__stack_size=0x4000",
    "-T",
    "picolibc.ld",
];

/// The Cortex-M4F code-generation flags (hard-float ABI, single-precision FPU).
pub const M4_CPU: &[&str] = &[
    "--specs=picolibc.specs",
    "--oslib=semihost",
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfloat-abi=hard",
    "-mfpu=fpv4-sp-d16",
];

/// The QEMU command line for a Cortex-M4 ELF (without `-kernel`).
pub const M4_QEMU: &[&str] = &[
    "-M",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-nographic",
    "-monitor",
    "none",
    "-semihosting-config",
    "enable=on,target=native",
];

impl Target {
    /// Every target.
    pub const ALL: [Target; 3] = [Target::MuslX86_64, Target::Aarch64, Target::CortexM4];

    /// A short name for messages and directories.
    pub fn name(self) -> &'static str {
        match self {
            Target::MuslX86_64 => "x86_64-musl",
            Target::Aarch64 => "aarch64-glibc-qemu",
            Target::CortexM4 => "cortex-m4f-picolibc-qemu",
        }
    }

    /// The C compiler.
    pub fn cc(self) -> &'static str {
        match self {
            Target::MuslX86_64 => "musl-gcc",
            Target::Aarch64 => "aarch64-linux-gnu-gcc",
            Target::CortexM4 => "arm-none-eabi-gcc",
        }
    }

    /// The symbol lister for the target's objects.
    pub fn nm(self) -> &'static str {
        match self {
            Target::MuslX86_64 => "nm",
            Target::Aarch64 => "aarch64-linux-gnu-nm",
            Target::CortexM4 => "arm-none-eabi-nm",
        }
    }

    /// The emulator, if the program does not run natively.
    pub fn emulator(self) -> Option<&'static str> {
        match self {
            Target::MuslX86_64 => None,
            Target::Aarch64 => Some("qemu-aarch64"),
            Target::CortexM4 => Some("qemu-system-arm"),
        }
    }

    /// Every program the target needs on `PATH`.
    pub fn tools(self) -> Vec<&'static str> {
        let mut t = vec![self.cc(), self.nm()];
        t.extend(self.emulator());
        if self == Target::CortexM4 {
            t.push("arm-none-eabi-size");
        }
        t
    }

    /// Compiler flags for controllers and drivers: [`GCC_FLAGS`], the target's CPU flags,
    /// and for binary32 on the M4 `-Wdouble-promotion` (an error under `-Werror`: nothing may
    /// silently compute in double).
    pub fn cflags(self, precision: Precision) -> Vec<&'static str> {
        let mut f: Vec<&str> = GCC_FLAGS.to_vec();
        match self {
            Target::MuslX86_64 | Target::Aarch64 => f.push("-static"),
            Target::CortexM4 => {
                f.extend(M4_CPU);
                if precision == Precision::F32 {
                    f.push("-Wdouble-promotion");
                }
            }
        }
        f
    }

    /// Flags for the final link only.
    pub fn link_flags(self) -> &'static [&'static str] {
        match self {
            Target::CortexM4 => M4_LINK,
            _ => &[],
        }
    }

    /// How much one program may hold. The M4 program must fit 4 MiB of flash (code and the
    /// row table) and finish printing over semihosting well within its timeout.
    pub fn limits(self) -> Limits {
        match self {
            Target::CortexM4 => Limits {
                policies: 150,
                rows: 12_000,
            },
            _ => Limits {
                policies: 2_000,
                rows: 1_000_000,
            },
        }
    }

    /// Runs a linked program and returns its standard output.
    pub fn execute(self, exe: &Path) -> String {
        match self {
            Target::MuslX86_64 => run(&mut Command::new(exe), ""),
            Target::Aarch64 => run(Command::new("qemu-aarch64").arg(exe), ""),
            // picolibc's semihosting stdout reaches QEMU's stderr: take both, in order.
            Target::CortexM4 => run(
                Command::new("sh")
                    .arg("-c")
                    .arg("exec timeout 600 qemu-system-arm \"$@\" 2>&1")
                    .arg("qemu")
                    .args(M4_QEMU)
                    .arg("-kernel")
                    .arg(exe),
                "",
            ),
        }
    }
}

/// Whether `tool` is an executable file in a `PATH` directory.
pub fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|d| {
            let p = d.join(tool);
            p.is_file()
                && std::fs::metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::PermissionsExt as _;
                    m.permissions().mode() & 0o111 != 0
                })
        })
    })
}

/// Whether `EFS_FIRMWARE=require` is set (CI): then a missing tool fails the test.
pub fn required() -> bool {
    std::env::var_os("EFS_FIRMWARE").is_some_and(|v| v == "require")
}

/// `true` if every tool of `target` is installed. Otherwise panics under
/// `EFS_FIRMWARE=require`, or prints a loud `skipped: <tool> not found` to stderr and
/// returns `false`.
#[track_caller]
pub fn tools_present(target: Target, what: &str) -> bool {
    for tool in target.tools() {
        if !on_path(tool) {
            assert!(
                !required(),
                "EFS_FIRMWARE=require and {tool} not found (needed for {}); install it \
                 (see efs_tests::firmware)",
                target.name()
            );
            eprintln!(
                "\n********************************************************************\n\
                 *** {what} on {}: skipped: {tool} not found\n\
                 ********************************************************************\n",
                target.name()
            );
            return false;
        }
    }
    true
}

/// The interpreter's line for one row in `precision` (`action,score_hex,...`); in binary32
/// the observation is first rounded to `f32`. For a continuous policy the line is
/// `c,score_hex,...,command_hex,...`: the scores with every NaN canonical, then the commands'
/// raw bits ([`ValidPolicy::commands`] / [`ValidPolicy::commands_f32`]).
pub fn exact_line(policy: &ValidPolicy, obs: &[f64], precision: Precision) -> String {
    if policy.is_continuous() {
        return continuous_line(policy, obs, precision);
    }
    match precision {
        Precision::F64 => crate::toolchain::exact_line(policy, obs),
        Precision::F32 => {
            let o: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
            let scores = policy.scores_f32(&o);
            let mut line = argmax_f32(&scores).to_string();
            for s in scores {
                line.push(',');
                line.push_str(&hex_bits_f32(s));
            }
            line
        }
    }
}

/// [`exact_line`] of a continuous policy.
fn continuous_line(policy: &ValidPolicy, obs: &[f64], precision: Precision) -> String {
    let mut line = String::from("c");
    match precision {
        Precision::F64 => {
            for s in policy.scores(obs) {
                let _ = write!(line, ",{}", efs_core::infix::hex_bits(s));
            }
            for c in policy.commands(obs) {
                let _ = write!(line, ",0x{:016x}", c.to_bits());
            }
        }
        Precision::F32 => {
            let o: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
            for s in policy.scores_f32(&o) {
                let _ = write!(line, ",{}", hex_bits_f32(s));
            }
            for c in policy.commands_f32(obs) {
                let _ = write!(line, ",0x{:08x}", c.to_bits());
            }
        }
    }
    line
}

/// The commands of a continuous controller's output line (the last `n` cells, see
/// [`exact_line`]) as the values an environment is stepped with (binary32 widened exactly).
///
/// # Panics
/// If the line has fewer than `n` cells or a cell is not a hexadecimal bit pattern.
pub fn line_commands(line: &str, n: usize, precision: Precision) -> Vec<f64> {
    let cells: Vec<&str> = line.split(',').collect();
    assert!(cells.len() >= n, "a line with {n} commands: {line}");
    cells[cells.len() - n..]
        .iter()
        .map(|c| {
            let bits = u64::from_str_radix(c.trim_start_matches("0x"), 16)
                .unwrap_or_else(|e| panic!("{c} in {line}: {e}"));
            match precision {
                Precision::F64 => f64::from_bits(bits),
                Precision::F32 => f64::from(f32::from_bits(
                    u32::try_from(bits).expect("a binary32 bit pattern"),
                )),
            }
        })
        .collect()
}

/// The interpreter's commands in `precision` (binary32 widened exactly to `f64`).
pub fn interpreter_commands(policy: &ValidPolicy, obs: &[f64], precision: Precision) -> Vec<f64> {
    match precision {
        Precision::F64 => policy.commands(obs),
        Precision::F32 => policy
            .commands_f32(obs)
            .into_iter()
            .map(f64::from)
            .collect(),
    }
}

/// Runs the continuous `act` (observation to command) closed-loop on `env` for `episodes`
/// episodes, episode `i` reset with `seed + i`: each episode's return and length.
pub fn run_commands(
    env: &mut dyn Env,
    act: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    episodes: usize,
    seed: u64,
) -> (Vec<f64>, Vec<usize>) {
    let mut obs = vec![0.0; env.obs_dim()];
    let (mut returns, mut lengths) = (Vec::new(), Vec::new());
    for e in 0..episodes {
        env.reset(Some(seed.wrapping_add(e as u64)), &mut obs);
        let (mut ret, mut len) = (0.0, 0);
        loop {
            let command = act(&obs);
            let r = env
                .step_command(&command, &mut obs)
                .expect("a valid command");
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

/// The interpreter's episodes of a continuous policy in `precision` ([`record`] for
/// commands): the observations a controller of that precision sees closed-loop.
pub fn record_commands(
    env: &mut dyn Env,
    policy: &ValidPolicy,
    precision: Precision,
    episodes: usize,
    seed: u64,
) -> crate::episodes::Trajectories {
    let mut rows = Vec::new();
    let (returns, lengths) = run_commands(
        env,
        &mut |obs| {
            rows.push(obs.to_vec());
            interpreter_commands(policy, obs, precision)
        },
        episodes,
        seed,
    );
    crate::episodes::Trajectories {
        rows,
        returns,
        lengths,
    }
}

/// The interpreter's action in `precision`.
pub fn interpreter_act(policy: &ValidPolicy, obs: &[f64], precision: Precision) -> usize {
    match precision {
        Precision::F64 => argmax(&policy.scores(obs)),
        Precision::F32 => policy.act_f32(obs),
    }
}

/// The interpreter's episodes in `precision` (see [`crate::episodes`]): in binary32 the
/// actions are the binary32 interpreter's, so the recorded observations are exactly what a
/// binary32 controller sees closed-loop. A continuous policy is [`record_commands`].
pub fn record(
    env: &mut dyn Env,
    policy: &ValidPolicy,
    precision: Precision,
    episodes: usize,
    seed: u64,
) -> crate::episodes::Trajectories {
    if policy.is_continuous() {
        return record_commands(env, policy, precision, episodes, seed);
    }
    let mut rows = Vec::new();
    let (returns, lengths) = crate::episodes::run(
        env,
        &mut |obs| {
            rows.push(obs.to_vec());
            interpreter_act(policy, obs, precision)
        },
        episodes,
        seed,
    );
    crate::episodes::Trajectories {
        rows,
        returns,
        lengths,
    }
}

/// What one target run produced.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// The program's lines, in row order (all programs of a split batch concatenated).
    pub lines: String,
    /// Each controller object's undefined symbols (`nm -u`), as `(object file, symbols)`.
    pub undefined: Vec<(String, Vec<String>)>,
    /// Programs built (more than one when the batch was split).
    pub programs: usize,
}

/// A batch of controllers, the rows to evaluate them on, and the precision to generate them
/// in.
pub struct Firmware<'a> {
    /// The controllers, `p0`, `p1`, ... in the generated code.
    pub policies: &'a [ValidPolicy],
    /// `(policy index, observation)` rows, in any order.
    pub rows: &'a [(usize, Vec<f64>)],
    /// binary64 or binary32 controllers.
    pub precision: Precision,
}

impl Firmware<'_> {
    /// The interpreter's expected output, `policy_index,action,score_hex,...` per row
    /// (`policy_index,c,score_hex,...,command_hex,...` for a continuous controller).
    pub fn expected(&self) -> String {
        let mut out = String::new();
        for (i, obs) in self.rows {
            let _ = writeln!(
                out,
                "{i},{}",
                exact_line(&self.policies[*i], obs, self.precision)
            );
        }
        out
    }

    /// Consecutive policy ranges, each within `limits`, and the rows (indices into
    /// [`Firmware::rows`]) of each; rows keep their order within a part, and parts are in
    /// policy order.
    fn parts(&self, limits: Limits) -> Vec<(std::ops::Range<usize>, Vec<usize>)> {
        let mut per_policy = vec![Vec::new(); self.policies.len()];
        for (r, (i, _)) in self.rows.iter().enumerate() {
            per_policy[*i].push(r);
        }
        let mut parts = Vec::new();
        let mut start = 0;
        while start < self.policies.len() {
            let mut end = start;
            let mut rows = 0;
            while end < self.policies.len()
                && end - start < limits.policies
                && (end == start || rows + per_policy[end].len() <= limits.rows)
            {
                rows += per_policy[end].len();
                end += 1;
            }
            parts.push((start..end, Vec::new()));
            start = end;
        }
        // Rows in their original order within each part.
        for (r, (i, _)) in self.rows.iter().enumerate() {
            let p = parts
                .iter()
                .position(|(range, _)| range.contains(i))
                .expect("every policy is in a part");
            parts[p].1.push(r);
        }
        parts.retain(|(_, rows)| !rows.is_empty());
        parts
    }

    /// Whether the rows are sorted by policy (then the split output is in row order).
    fn sorted_by_policy(&self) -> bool {
        self.rows.windows(2).all(|w| w[0].0 <= w[1].0)
    }

    /// Generates, compiles (objects in parallel, one compiler call per core), links and runs
    /// the batch on `target` under `dir`, split into several programs if the target's
    /// [`Limits`] ask for it. The output lines are in row order when the rows are sorted by
    /// policy or the batch fits one program; otherwise grouped by part.
    pub fn run(&self, target: Target, dir: &Path) -> Output {
        let parts = self.parts(target.limits());
        let mut out = Output::default();
        let sorted = parts.len() <= 1 || self.sorted_by_policy();
        let mut lines: Vec<(usize, String)> = Vec::new();
        for (k, (range, rows)) in parts.iter().enumerate() {
            let part_dir = crate::toolchain::fresh_dir(dir, &format!("part{k}"));
            let (text, undefined) = self.run_part(target, &part_dir, range.clone(), rows);
            out.undefined.extend(undefined);
            out.programs += 1;
            for (line, &r) in text.lines().zip(rows) {
                lines.push((r, line.to_owned()));
            }
            let produced = text.lines().count();
            if produced != rows.len() {
                // Keep what came out, so the comparison names the first missing line.
                lines.extend(
                    text.lines()
                        .skip(rows.len())
                        .map(|l| (usize::MAX, l.to_owned())),
                );
            }
        }
        if sorted {
            lines.sort_by_key(|(r, _)| *r);
        }
        for (_, l) in lines {
            out.lines.push_str(&l);
            out.lines.push('\n');
        }
        out
    }

    fn run_part(
        &self,
        target: Target,
        dir: &Path,
        range: std::ops::Range<usize>,
        rows: &[usize],
    ) -> (String, Vec<(String, Vec<String>)>) {
        let precision = self.precision;
        let mut sources = Vec::new();
        for i in range.clone() {
            let name = format!("p{i}");
            for f in c_files(&self.policies[i], &name, precision) {
                std::fs::write(dir.join(f.file_name(&name)), f.contents).expect("write");
            }
            sources.push(format!("p{i}.c"));
        }
        let flags = target.cflags(precision);
        let objects = compile_objects(target.cc(), &flags, dir, &sources);
        let undefined = undefined_symbols(target.nm(), dir, &objects);
        std::fs::write(dir.join("driver.c"), self.driver(range, rows)).expect("write driver");
        let mut cc = Command::new(target.cc());
        cc.current_dir(dir)
            .args(&flags)
            .args(["-o", "driver.elf", "driver.c"])
            .args(&objects)
            .arg("-lm")
            .args(target.link_flags());
        run(&mut cc, "");
        (target.execute(&dir.join("driver.elf")), undefined)
    }

    /// The C program for policies `range` on `rows`: the controller table, the row table
    /// (policy and bit patterns), and a loop printing one interpreter-format line per row.
    fn driver(&self, range: std::ops::Range<usize>, rows: &[usize]) -> String {
        let (real, bits, digits, nan) = match self.precision {
            Precision::F64 => ("double", "uint64_t", 16, "0x7ff8000000000000u"),
            Precision::F32 => ("float", "uint32_t", 8, "0x7fc00000u"),
        };
        let mut d = String::from(
            "// generated by efs_tests::firmware: runs controllers on embedded rows\n\
             #include <stdint.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n",
        );
        for i in range.clone() {
            let _ = writeln!(d, "#include \"p{i}.h\"");
        }
        let max_obs = range
            .clone()
            .map(|i| self.policies[i].n_obs())
            .max()
            .unwrap_or(1)
            .max(1);
        let max_act = range
            .clone()
            .map(|i| self.policies[i].n_actions())
            .max()
            .unwrap_or(1)
            .max(1);
        let _ = write!(
            d,
            "typedef {real} real;\n\
             typedef {bits} bits;\n\
             typedef void (*scores_fn)(const real *, real *);\n\
             typedef int (*act_fn)(const real *);\n\
             struct controller {{ scores_fn scores; act_fn act; scores_fn commands; unsigned n_obs; unsigned n_actions; unsigned long index; }};\n\
             static const struct controller controllers[] = {{\n"
        );
        // A continuous controller's `act` writes its commands (`act` is NULL in the table).
        for i in range.clone() {
            let row = if self.policies[i].is_continuous() {
                format!("p{i}_scores, NULL, p{i}_act, P{i}_N_OBS, P{i}_N_ACT")
            } else {
                format!("p{i}_scores, p{i}_act, NULL, P{i}_N_OBS, P{i}_N_ACTIONS")
            };
            let _ = writeln!(d, "    {{{row}, {i}ul}},");
        }
        d.push_str("};\n");
        let _ = writeln!(d, "#define N_ROWS {}ul", rows.len());
        d.push_str("static const unsigned short row_controller[N_ROWS] = {\n");
        for chunk in rows.chunks(32) {
            let cells: Vec<String> = chunk
                .iter()
                .map(|&r| (self.rows[r].0 - range.start).to_string())
                .collect();
            let _ = writeln!(d, "    {},", cells.join(","));
        }
        d.push_str("};\nstatic const bits row_bits[] = {\n");
        for &r in rows {
            let cells: Vec<String> = self.rows[r]
                .1
                .iter()
                .map(|&x| match self.precision {
                    Precision::F64 => format!("0x{:016x}u", x.to_bits()),
                    Precision::F32 => format!("0x{:08x}u", (x as f32).to_bits()),
                })
                .collect();
            let _ = writeln!(d, "    {},", cells.join(","));
        }
        // A trailing element keeps the array non-empty for zero-input controllers.
        d.push_str("    0u\n};\n");
        let _ = write!(
            d,
            "static char buf[4096];\n\
             static size_t len;\n\
             static void flush(void) {{ fwrite(buf, 1, len, stdout); len = 0; }}\n\
             static void put(char c) {{ buf[len++] = c; }}\n\
             static void put_dec(unsigned long v) {{\n\
             \x20   char t[24];\n\
             \x20   int n = 0;\n\
             \x20   do {{ t[n++] = (char)('0' + (int)(v % 10u)); v /= 10u; }} while (v != 0u);\n\
             \x20   while (n > 0) {{ put(t[--n]); }}\n\
             }}\n\
             static void put_hex(bits b) {{\n\
             \x20   int k;\n\
             \x20   put('0'); put('x');\n\
             \x20   for (k = {digits} - 1; k >= 0; k--) {{ put(\"0123456789abcdef\"[(b >> (4 * k)) & 0xfu]); }}\n\
             }}\n\
             int main(void) {{\n\
             \x20   real obs[{max_obs}], s[{max_act}], u[{max_act}];\n\
             \x20   size_t off = 0;\n\
             \x20   unsigned long r;\n\
             \x20   for (r = 0; r < N_ROWS; r++) {{\n\
             \x20       const struct controller *c = &controllers[row_controller[r]];\n\
             \x20       unsigned k;\n\
             \x20       int a;\n\
             \x20       memcpy(obs, &row_bits[off], c->n_obs * sizeof obs[0]);\n\
             \x20       off += c->n_obs;\n\
             \x20       c->scores(obs, s);\n\
             \x20       put_dec(c->index);\n\
             \x20       put(',');\n\
             \x20       if (c->act != NULL) {{\n\
             \x20           a = c->act(obs);\n\
             \x20           put_dec((unsigned long)a);\n\
             \x20       }} else {{\n\
             \x20           c->commands(obs, u);\n\
             \x20           put('c');\n\
             \x20       }}\n\
             \x20       for (k = 0; k < c->n_actions; k++) {{\n\
             \x20           bits b = {nan};\n\
             \x20           if (s[k] == s[k]) {{ memcpy(&b, &s[k], sizeof b); }}\n\
             \x20           put(',');\n\
             \x20           put_hex(b);\n\
             \x20       }}\n\
             \x20       for (k = 0; c->act == NULL && k < c->n_actions; k++) {{\n\
             \x20           bits b;\n\
             \x20           memcpy(&b, &u[k], sizeof b);\n\
             \x20           put(',');\n\
             \x20           put_hex(b);\n\
             \x20       }}\n\
             \x20       put('\\n');\n\
             \x20       if (len > sizeof buf - 512) {{ flush(); }}\n\
             \x20   }}\n\
             \x20   flush();\n\
             \x20   fflush(stdout);\n\
             \x20   exit(0);\n\
             }}\n"
        );
        d
    }
}

/// Compiles `sources` (in `dir`) to objects with `cc flags -c`, one compiler process per
/// available core; returns the object file names.
pub fn compile_objects(cc: &str, flags: &[&str], dir: &Path, sources: &[String]) -> Vec<String> {
    let jobs = std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .clamp(1, 8);
    let per = sources.len().div_ceil(jobs).max(1);
    std::thread::scope(|scope| {
        for chunk in sources.chunks(per) {
            scope.spawn(move || {
                let mut c = Command::new(cc);
                c.current_dir(dir).args(flags).arg("-c").args(chunk);
                run(&mut c, "");
            });
        }
    });
    sources
        .iter()
        .map(|s| format!("{}.o", s.trim_end_matches(".c")))
        .collect()
}

/// `nm -u` of each object in `dir`: `(object, undefined symbols)`, sorted.
pub fn undefined_symbols(nm: &str, dir: &Path, objects: &[String]) -> Vec<(String, Vec<String>)> {
    objects
        .chunks(500)
        .flat_map(|chunk| {
            let text = run(Command::new(nm).current_dir(dir).arg("-u").args(chunk), "");
            parse_nm_u(&text, chunk)
        })
        .collect()
}

/// Parses `nm -u` output for `objects` (one object prints no `file:` header).
pub fn parse_nm_u(text: &str, objects: &[String]) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    if objects.len() == 1 {
        out.push((objects[0].clone(), Vec::new()));
    }
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(obj) = line.strip_suffix(':') {
            out.push((obj.to_owned(), Vec::new()));
            continue;
        }
        let sym = line.split_whitespace().last().unwrap_or("");
        if let Some(last) = out.last_mut() {
            last.1.push(sym.to_owned());
        }
    }
    for (_, syms) in &mut out {
        syms.sort();
        syms.dedup();
    }
    out
}

/// The library routines a controller object may call: exact operations only (`sqrt`, `fabs`,
/// `fmod`, `memcpy` and their `f` variants; `memset`, which arm-none-eabi-gcc emits to
/// zero-initialise local arrays), plus on the Cortex-M4 the compiler's EABI
/// run-time helpers (`__aeabi_*`: soft-float double arithmetic, which is exact IEEE-754).
pub fn allowed_symbol(target: Target, sym: &str) -> bool {
    matches!(
        sym,
        "sqrt" | "sqrtf" | "fabs" | "fabsf" | "fmod" | "fmodf" | "memcpy" | "memset"
    ) || (target == Target::CortexM4 && sym.starts_with("__aeabi_"))
}

/// Symbols an M4 binary32 object must not reference: the double-precision soft-float
/// helpers and the float-to-double conversion.
pub fn double_helper(sym: &str) -> bool {
    sym.starts_with("__aeabi_d") || sym == "__aeabi_f2d"
}

/// Every `(object, symbol)` that breaks the rules on `target` in `precision`.
pub fn forbidden_symbols(
    target: Target,
    precision: Precision,
    undefined: &[(String, Vec<String>)],
) -> Vec<String> {
    let mut bad = Vec::new();
    for (obj, syms) in undefined {
        for s in syms {
            let m4_double =
                target == Target::CortexM4 && precision == Precision::F32 && double_helper(s);
            if !allowed_symbol(target, s) || m4_double {
                bad.push(format!("{obj}: {s}"));
            }
        }
    }
    bad
}

/// Panics with the first line where `got` differs from `want`, naming the policy, the row and
/// the target.
#[track_caller]
pub fn assert_lines(what: &str, got: &str, want: &str, batch: &Firmware<'_>) {
    if got == want {
        return;
    }
    let n = got
        .lines()
        .zip(want.lines())
        .position(|(g, w)| g != w)
        .unwrap_or_else(|| got.lines().count().min(want.lines().count()));
    let (i, obs) = batch.rows.get(n).cloned().unwrap_or_default();
    let differing = got
        .lines()
        .zip(want.lines())
        .filter(|(g, w)| g != w)
        .count();
    panic!(
        "{what}: {differing} of {} lines differ from the interpreter ({} lines produced); first at line {} \
         (policy p{i}, observation {obs:?}):\n  got  {}\n  want {}\npolicy p{i}:\n{}",
        want.lines().count(),
        got.lines().count(),
        n + 1,
        got.lines().nth(n).unwrap_or("(nothing)"),
        want.lines().nth(n).unwrap_or("(nothing)"),
        batch
            .policies
            .get(i)
            .map_or_else(String::new, ValidPolicy::to_json)
    );
}

// ---------------------------------------------------------------------------------------
// Observation rows and the random corpus.

/// The corpus's seeded generator: the project's seeded stream (`rand_chacha`), with the few
/// draws the corpus needs.
#[derive(Debug, Clone)]
pub struct Rng(ChaCha8Rng);

impl Rng {
    /// Seeded.
    pub fn new(seed: u64) -> Rng {
        Rng(ChaCha8Rng::seed_from_u64(seed))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.random()
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        self.0.random_range(0..n)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        self.0.random()
    }

    /// A standard normal deviate (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u = 1.0 - self.unit();
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// One element of `v`.
    pub fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[self.below(v.len())]
    }
}

/// [`crate::boundary_values`] plus the binary32 boundaries: the protection threshold as an
/// `f32` and its `f32` neighbours, the smallest `f32` subnormal and normal, `f32::MAX` and
/// the arguments where `expf` overflows and underflows (all exact in `f64`), and `-0.0`.
pub fn boundary_values_both() -> Vec<f64> {
    let eps = efs_core::ops::PROTECT_EPS_F32;
    let up = |x: f32| f32::from_bits(x.to_bits() + 1);
    let down = |x: f32| f32::from_bits(x.to_bits() - 1);
    let mut v = crate::boundary_values();
    let extra: Vec<f64> = [
        eps,
        up(eps),
        down(eps),
        f32::from_bits(1),
        f32::MIN_POSITIVE,
        f32::MAX,
        88.72,
        89.0,
        103.98,
        1e-30,
        1e30,
    ]
    .iter()
    .map(|&x| f64::from(x))
    .collect();
    for x in extra {
        v.push(x);
        v.push(-x);
    }
    v.push(-0.0);
    v
}

/// Boundary rows for a controller with `n_obs` inputs: every value of
/// [`boundary_values_both`] broadcast, then `extra` pseudo-random mixtures of boundary values
/// and ordinary ones.
pub fn boundary_rows(n_obs: usize, extra: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let values = boundary_values_both();
    let mut rows: Vec<Vec<f64>> = values.iter().map(|&v| vec![v; n_obs]).collect();
    for _ in 0..extra {
        rows.push(
            (0..n_obs)
                .map(|_| {
                    if rng.below(3) == 0 {
                        rng.unit() * 20.0 - 10.0
                    } else {
                        rng.pick(&values)
                    }
                })
                .collect(),
        );
    }
    rows
}

/// `n` Gaussian rows around the componentwise mean of `rows`, with 2x their standard deviation
/// (so that they leave the visited region).
pub fn gaussian_rows(rows: &[Vec<f64>], n: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let Some(first) = rows.first() else {
        return Vec::new();
    };
    let dim = first.len();
    let count = rows.len() as f64;
    let mean: Vec<f64> = (0..dim)
        .map(|k| rows.iter().map(|r| r[k]).sum::<f64>() / count)
        .collect();
    let std: Vec<f64> = (0..dim)
        .map(|k| {
            (rows.iter().map(|r| (r[k] - mean[k]).powi(2)).sum::<f64>() / count)
                .sqrt()
                .max(1e-3)
        })
        .collect();
    (0..n)
        .map(|_| {
            (0..dim)
                .map(|k| mean[k] + 2.0 * std[k] * rng.gaussian())
                .collect()
        })
        .collect()
}

/// Finite constants for random policies: the finite boundary values (±0, 1e-6 and its
/// neighbours in both precisions, subnormals, huge) and ordinary ones.
fn random_constant(rng: &mut Rng, finite: &[f64]) -> f64 {
    match rng.below(8) {
        0..=3 => rng.pick(finite),
        4..=6 => rng.unit() * 20.0 - 10.0,
        _ => loop {
            let x = f64::from_bits(rng.next_u64());
            if x.is_finite() {
                break x;
            }
        },
    }
}

/// A seeded corpus of `n` random valid policies over all 19 operators (the idea of
/// `tests/tests/codegen_diff.rs` without proptest): 1–4 inputs and actions, up to 24 nodes
/// (6 in 8 an operator, shared subexpressions, boundary constants), heads of up to 5 terms
/// with intercepts often ±0, each with 8 rows of boundary and ordinary observations.
pub fn random_corpus(seed: u64, n: usize) -> Vec<(ValidPolicy, Vec<Vec<f64>>)> {
    let mut rng = Rng::new(seed);
    let values = boundary_values_both();
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let mut out = Vec::new();
    while out.len() < n {
        let n_obs = 1 + rng.below(4);
        let n_actions = 1 + rng.below(4);
        let mut dag = Dag::new();
        for k in 0..n_obs {
            dag.input(k);
        }
        for _ in 0..1 + rng.below(23) {
            let len = dag.len();
            match rng.below(8) {
                0 => {
                    dag.input(rng.below(n_obs));
                }
                1 => {
                    dag.constant(random_constant(&mut rng, &finite));
                }
                _ => {
                    let op = rng.pick(&Op::ALL);
                    let a = NodeId::from_index(rng.below(len));
                    let b = NodeId::from_index(rng.below(len));
                    if dag.size(a).saturating_add(dag.size(b)) > 4096 {
                        continue;
                    }
                    if op.arity() == 1 {
                        dag.unary(op, a);
                    } else {
                        dag.binary(op, a, b);
                    }
                }
            }
        }
        let len = dag.len();
        let heads = (0..n_actions)
            .map(|_| {
                let intercept = match rng.below(6) {
                    0 => -0.0,
                    1 => 0.0,
                    _ => random_constant(&mut rng, &finite),
                };
                let mut features = Vec::new();
                let mut coefficients = Vec::new();
                for _ in 0..rng.below(5) {
                    // Prefer the later, larger nodes as features.
                    let f = (len - 1 - rng.below(len).min(rng.below(len))) as u32;
                    if !features.contains(&f) {
                        features.push(f);
                        coefficients.push(random_constant(&mut rng, &finite));
                    }
                }
                Head {
                    intercept,
                    features,
                    coefficients,
                }
            })
            .collect();
        let policy = Policy {
            format_version: FORMAT_VERSION,
            env: "none".into(),
            observations: (0..n_obs).map(|k| format!("x{k}")).collect(),
            actions: (0..n_actions).map(|a| format!("a{a}")).collect(),
            operators: Op::ALL.to_vec(),
            nodes: dag.nodes().to_vec(),
            heads,
            form: Default::default(),
            provenance: Default::default(),
        }
        .validate();
        let Ok(policy) = policy else { continue };
        let rows = (0..8)
            .map(|_| {
                (0..n_obs)
                    .map(|_| match rng.below(8) {
                        0..=3 => rng.pick(&values),
                        4..=6 => rng.unit() * 20.0 - 10.0,
                        _ => f64::from_bits(rng.next_u64()),
                    })
                    .collect()
            })
            .collect();
        out.push((policy, rows));
    }
    out
}

/// The bounds of [`continuous_corpus`]: tight, wide, degenerate (`low == high`), signed zero,
/// and bounds that binary32 rounds: to infinity (`±1e300`, `±f64::MAX`, midpoint 0), to zero
/// (`1e-300`), to subnormals (`±1e-40`), or to other values with a midpoint that rounds again
/// (`0.1..0.3`, `16777217..16777219`, neither end exact in `f32`).
pub const CONTINUOUS_BOUNDS: [[f64; 2]; 12] = [
    [-1.0, 1.0],
    [-2.0, 2.0],
    [0.0, 0.0],
    [3.0, 3.0],
    [-0.1, 0.7],
    [-1e300, 1e300],
    [-0.0, 1e-7],
    [-f64::MAX, f64::MAX],
    [1e-300, 1e-299],
    [-1e-40, 1e-40],
    [0.1, 0.3],
    [16_777_217.0, 16_777_219.0],
];

/// [`random_corpus`] made continuous (format version 2): each action's bounds drawn from
/// [`CONTINUOUS_BOUNDS`], and each policy's rows extended by the broadcast NaN, `+inf` and
/// `-inf` observations, which give NaN and infinite scores.
pub fn continuous_corpus(seed: u64, n: usize) -> Vec<(ValidPolicy, Vec<Vec<f64>>)> {
    let mut rng = Rng::new(seed ^ 0x26);
    random_corpus(seed, n)
        .into_iter()
        .map(|(p, mut rows)| {
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                rows.push(vec![x; p.n_obs()]);
            }
            let mut p = p.into_policy();
            let bounds = (0..p.actions.len())
                .map(|_| Bound::from(rng.pick(&CONTINUOUS_BOUNDS)))
                .collect();
            p.format_version = CONTINUOUS_FORMAT_VERSION;
            p.form = Form::Continuous { bounds };
            (p.validate().expect("valid bounds"), rows)
        })
        .collect()
}

/// How the scores of continuous controllers met their bounds, counted over rows in one
/// precision (binary32: the binary32 scores against the bounds rounded to `f32`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClipBranches {
    /// Below `low` (the clip returns `low`).
    pub below: usize,
    /// Above `high`.
    pub above: usize,
    /// Within the bounds (the score itself).
    pub inside: usize,
    /// NaN (the midpoint).
    pub nan: usize,
    /// `+inf` scores.
    pub pos_inf: usize,
    /// `-inf` scores.
    pub neg_inf: usize,
}

/// [`ClipBranches`] of the continuous policies among `rows` (`(policy index, observation)`).
pub fn clip_branches(
    policies: &[ValidPolicy],
    rows: &[(usize, Vec<f64>)],
    precision: Precision,
) -> ClipBranches {
    let mut n = ClipBranches::default();
    for (i, obs) in rows {
        let p = &policies[*i];
        let Some(bounds) = p.form().bounds() else {
            continue;
        };
        let scores: Vec<(f64, f64, f64)> = match precision {
            Precision::F64 => p
                .scores(obs)
                .into_iter()
                .zip(bounds)
                .map(|(s, b)| (s, b.low, b.high))
                .collect(),
            Precision::F32 => {
                let o: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
                p.scores_f32(&o)
                    .into_iter()
                    .zip(bounds)
                    .map(|(s, b)| {
                        let (lo, hi) = (b.low as f32, b.high as f32);
                        (f64::from(s), f64::from(lo), f64::from(hi))
                    })
                    .collect()
            }
        };
        for (s, low, high) in scores {
            match s {
                s if s.is_nan() => n.nan += 1,
                s if s < low => n.below += 1,
                s if s > high => n.above += 1,
                _ => n.inside += 1,
            }
            n.pos_inf += usize::from(s == f64::INFINITY);
            n.neg_inf += usize::from(s == f64::NEG_INFINITY);
        }
    }
    n
}

/// The operators used by the live nodes of `policies`, as flags indexed by [`Op::index`].
pub fn operators_used(policies: &[ValidPolicy]) -> [bool; Op::ALL.len()] {
    let mut seen = [false; Op::ALL.len()];
    for p in policies {
        for &id in p.live_nodes() {
            if let Some(op) = p.dag().node(id).op() {
                seen[op.index()] = true;
            }
        }
    }
    seen
}

// ---------------------------------------------------------------------------------------
// Footprint on the Cortex-M4.

/// `-Os` footprint of one controller object on the Cortex-M4F.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct M4Object {
    /// `arm-none-eabi-size`: text, data, bss bytes.
    pub text: u64,
    /// Initialised data bytes.
    pub data: u64,
    /// Zero-initialised data bytes.
    pub bss: u64,
    /// Worst-case stack bytes of `act` within the object: the deepest path of the call graph
    /// (`-fcallgraph-info=su`) from `NAME_act`, summing each function's static frame
    /// (`-fstack-usage`); library routines outside the object are not counted.
    pub stack: u64,
    /// Whether every frame on that path was static (bounded) per `-fstack-usage`.
    pub stack_bounded: bool,
    /// The path, `act -> scores -> ...`.
    pub stack_path: Vec<String>,
    /// The object's undefined symbols.
    pub undefined: Vec<String>,
}

/// Compiles the controller `name` in `dir` (already generated there as `name.c`) for the
/// Cortex-M4F at `-Os` with `-fstack-usage -fcallgraph-info=su`, and measures it.
pub fn m4_object(dir: &Path, name: &str, precision: Precision) -> M4Object {
    let mut flags = Target::CortexM4.cflags(precision);
    flags.retain(|f| *f != "-O2");
    let mut cc = Command::new(Target::CortexM4.cc());
    cc.current_dir(dir)
        .args(&flags)
        .args(["-Os", "-fstack-usage", "-fcallgraph-info=su", "-c"])
        .arg(format!("{name}.c"));
    run(&mut cc, "");
    let obj = format!("{name}.o");
    let size = run(
        Command::new("arm-none-eabi-size")
            .current_dir(dir)
            .arg(&obj),
        "",
    );
    let nums: Vec<u64> = size
        .lines()
        .nth(1)
        .unwrap_or("")
        .split_whitespace()
        .take(3)
        .map(|v| v.parse().unwrap_or(0))
        .collect();
    let su = std::fs::read_to_string(dir.join(format!("{name}.su"))).unwrap_or_default();
    let ci = std::fs::read_to_string(dir.join(format!("{name}.ci"))).unwrap_or_default();
    let (stack, stack_bounded, stack_path) = worst_stack(&su, &ci, &format!("{name}_act"));
    let undefined = undefined_symbols("arm-none-eabi-nm", dir, std::slice::from_ref(&obj))
        .into_iter()
        .flat_map(|(_, s)| s)
        .collect();
    M4Object {
        text: nums.first().copied().unwrap_or(0),
        data: nums.get(1).copied().unwrap_or(0),
        bss: nums.get(2).copied().unwrap_or(0),
        stack,
        stack_bounded,
        stack_path,
        undefined,
    }
}

/// The deepest stack from `root` through the call graph `ci` (VCG edges) with frames from
/// `su` (`file:line:col:function<TAB>bytes<TAB>qualifier`).
fn worst_stack(su: &str, ci: &str, root: &str) -> (u64, bool, Vec<String>) {
    let mut frames = std::collections::BTreeMap::new();
    for line in su.lines() {
        let mut cells = line.split('\t');
        let (Some(loc), Some(bytes), qual) = (cells.next(), cells.next(), cells.next()) else {
            continue;
        };
        let f = loc.rsplit(':').next().unwrap_or(loc).to_owned();
        let bytes: u64 = bytes.trim().parse().unwrap_or(0);
        frames.insert(f, (bytes, qual.unwrap_or("").trim() == "static"));
    }
    let mut edges: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for line in ci.lines() {
        let Some(rest) = line.trim().strip_prefix("edge: { sourcename: \"") else {
            continue;
        };
        let mut parts = rest.split('"');
        let src = parts.next().unwrap_or("").to_owned();
        let dst = parts.nth(1).unwrap_or("").to_owned();
        let e = edges.entry(src).or_default();
        if !e.contains(&dst) {
            e.push(dst);
        }
    }
    fn deepest(
        f: &str,
        frames: &std::collections::BTreeMap<String, (u64, bool)>,
        edges: &std::collections::BTreeMap<String, Vec<String>>,
        depth: usize,
    ) -> (u64, bool, Vec<String>) {
        let Some(&(own, bounded)) = frames.get(f) else {
            return (0, true, Vec::new());
        };
        let mut best = (0, true, Vec::new());
        if depth < 64 {
            for callee in edges.get(f).into_iter().flatten() {
                let c = deepest(callee, frames, edges, depth + 1);
                if c.0 > best.0 {
                    best = c;
                }
            }
        }
        let mut path = vec![f.to_owned()];
        path.extend(best.2);
        (own + best.0, bounded && best.1, path)
    }
    deepest(root, &frames, &edges, 0)
}

/// Executed instructions per `act` call on the Cortex-M4 under QEMU, counted
/// deterministically: QEMU runs one instruction per translation block (`-singlestep`, without
/// block chaining) and logs every executed block (`-d exec,nochain`), so the log has one line
/// per executed instruction. Two programs identical but for one `volatile` count run `act`
/// once and twice on each row; the difference over the rows is the mean cost of one call,
/// including the call itself and one loop iteration (about 6 instructions). The controller is
/// compiled as in [`m4_object`] (`-Os`); `dir` must hold `name.c`/`name.h`. A `continuous`
/// controller's `void NAME_act(obs, act)` writes its commands into a static array.
pub fn m4_instructions_per_act(
    dir: &Path,
    name: &str,
    precision: Precision,
    rows: &[Vec<f64>],
    continuous: bool,
) -> f64 {
    let (real, bits) = match precision {
        Precision::F64 => ("double", "uint64_t"),
        Precision::F32 => ("float", "uint32_t"),
    };
    let upper = name.to_uppercase();
    let (commands, call) = if continuous {
        (
            format!("static {real} act[{upper}_N_ACT];\n"),
            format!("{name}_act(obs[r], act); sink += 1;"),
        )
    } else {
        (String::new(), format!("sink += {name}_act(obs[r]);"))
    };
    let mut counts = Vec::new();
    for reps in [1, 2] {
        let mut d = format!(
            "#include <stdint.h>\n#include <stdlib.h>\n#include <string.h>\n#include \"{name}.h\"\n\
             static const {bits} rows[{n}][{upper}_N_OBS] = {{\n",
            n = rows.len()
        );
        for r in rows {
            let cells: Vec<String> = r
                .iter()
                .map(|&x| match precision {
                    Precision::F64 => format!("0x{:016x}u", x.to_bits()),
                    Precision::F32 => format!("0x{:08x}u", (x as f32).to_bits()),
                })
                .collect();
            let _ = writeln!(d, "    {{{}}},", cells.join(","));
        }
        let _ = write!(
            d,
            "}};\n\
             static {real} obs[{n}][{upper}_N_OBS];\n\
             {commands}\
             static volatile int reps = {reps};\n\
             volatile int sink;\n\
             int main(void) {{\n\
             \x20   int r, k, n;\n\
             \x20   memcpy(obs, rows, sizeof obs);\n\
             \x20   for (r = 0; r < {n}; r++) {{\n\
             \x20       n = reps;\n\
             \x20       for (k = 0; k < n; k++) {{ {call} }}\n\
             \x20   }}\n\
             \x20   exit(0);\n\
             }}\n",
            n = rows.len()
        );
        let main = format!("count{reps}.c");
        std::fs::write(dir.join(&main), d).expect("write the counting program");
        let elf = format!("count{reps}.elf");
        let mut flags = Target::CortexM4.cflags(precision);
        flags.retain(|f| *f != "-O2");
        run(
            Command::new(Target::CortexM4.cc())
                .current_dir(dir)
                .args(&flags)
                .args(["-Os", "-o", &elf, &main, &format!("{name}.o"), "-lm"])
                .args(M4_LINK),
            "",
        );
        let log = dir.join(format!("count{reps}.log"));
        let _ = std::fs::remove_file(&log);
        run(
            Command::new("timeout")
                .arg("600")
                .arg("qemu-system-arm")
                .args(M4_QEMU)
                .args(one_insn_per_tb())
                .args(["-d", "exec,nochain", "-D"])
                .arg(&log)
                .arg("-kernel")
                .arg(dir.join(&elf)),
            "",
        );
        let text = std::fs::read(&log).expect("read the QEMU log");
        let lines = text
            .split(|&b| b == b'\n')
            .filter(|l| l.starts_with(b"Trace "))
            .count();
        counts.push(lines);
        let _ = std::fs::remove_file(&log);
    }
    (counts[1] as f64 - counts[0] as f64) / rows.len() as f64
}

/// QEMU's switch for one guest instruction per translation block: `-accel
/// tcg,one-insn-per-tb=on` from QEMU 8.1, `-singlestep` before.
pub fn one_insn_per_tb() -> Vec<&'static str> {
    let version = qemu_version();
    if version >= (8, 1) {
        vec!["-accel", "tcg,one-insn-per-tb=on"]
    } else {
        vec!["-singlestep"]
    }
}

/// `qemu-system-arm --version` as `(major, minor)` (`(0, 0)` if unreadable).
pub fn qemu_version() -> (u32, u32) {
    let text = Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let v = text
        .split_whitespace()
        .skip_while(|w| *w != "version")
        .nth(1)
        .unwrap_or("0.0");
    let mut nums = v.split('.').map(|n| n.parse().unwrap_or(0));
    (nums.next().unwrap_or(0), nums.next().unwrap_or(0))
}
