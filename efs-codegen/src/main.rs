//! The `efs-codegen` command line.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context as _, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use efs_codegen::Lang;
use efs_core::dataset::load_policy;
use efs_core::ops::Precision;
use efs_core::policy::ValidPolicy;
use efs_core::printed::{self, Digits};

/// `println!` for the command's output: a closed standard output (`efs-codegen … | head`)
/// is the error "writing the output: Broken pipe" instead of a panic. The enclosing function
/// returns `anyhow::Result`.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        anyhow::Context::context(writeln!(std::io::stdout(), $($t)*), "writing the output")?
    }};
}

/// `print!` likewise ([`outln!`]).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        anyhow::Context::context(write!(std::io::stdout(), $($t)*), "writing the output")?
    }};
}

/// `eprintln!` that does not panic when standard error is closed (`… 2>&1 | head`):
/// diagnostics with nowhere to go are dropped, and the work and its exit status stand.
macro_rules! errln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

mod cli_derive;
mod cli_diff;
mod cli_env;
mod cli_front;
mod cli_gym;
mod cli_teach;
mod reproduce;

/// Turn a black-box RL agent into a small, readable controller.
///
/// efs-codegen derives interpretable policies from trained networks by Evolutionary Feature
/// Synthesis and compiles them into standalone Rust, C and Python. A policy is a JSON file:
/// a shared expression DAG over the observations and one linear score per action; the
/// controller picks the action with the highest score (ties to the lowest index).
#[derive(Debug, Parser)]
#[command(name = "efs-codegen", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a policy: each action's score formula, its features' sizes and depths, and how
    /// much each score's terms cancel.
    ///
    /// Every intercept and coefficient is printed to `--digits` significant digits (default
    /// 4), and so is every constant inside a feature: the printed formula is a policy of its
    /// own, the one a reader would type in (the file keeps the exact numbers). In a built-in
    /// environment `show` says how often that formula takes the policy's action on the
    /// evaluation episodes (seeds 0..=99); `derive` checks it on the held-out episodes.
    ///
    /// The cancellation ratio of a head is Σ|c|·sd(feature) / sd(score): 1 when its terms
    /// vary together, large when large terms cancel to a small score (rounding to D digits
    /// moves the score of a head with ratio R by up to about R·5·10^-D of its spread; `—` for
    /// a score that does not vary). It is computed over the observation rows of `--data`, else over the
    /// states the policy visits in its built-in environment on the evaluation episodes; the
    /// output names the rows.
    Show {
        /// The policy file (JSON).
        #[arg(long, short)]
        policy: PathBuf,
        /// Show the coefficients as a binary32 controller uses them (rounded to f32), and
        /// how much rounding changed the constants.
        #[arg(long, value_enum, default_value = "f64")]
        precision: PrecisionArg,
        /// Significant digits of every printed intercept, coefficient and constant (1 to 17;
        /// 17 prints every number exactly).
        #[arg(long, value_name = "D", default_value_t = Digits::DEFAULT)]
        digits: Digits,
        /// Observation rows (CSV, as `eval --obs` reads them: a behaviour dataset works, its
        /// other columns are ignored) to compute the cancellation ratios over, instead of the
        /// states the policy visits in its environment.
        #[arg(long, value_name = "CSV")]
        data: Option<PathBuf>,
    },
    /// Evaluate a policy on observation rows and print the scores and chosen actions.
    ///
    /// The CSV either has a header naming the policy's observations (other columns are
    /// ignored, `x0`, `x1`, ... also work) or no header and exactly one column per
    /// observation. `nan`, `inf` and `-inf` are accepted. Output: a header line
    /// `action,<action names>`, then one line per row.
    Eval {
        /// The policy file (JSON).
        #[arg(long, short)]
        policy: PathBuf,
        /// Observation rows (CSV).
        #[arg(long)]
        obs: PathBuf,
        /// Print scores as IEEE-754 bit patterns in hex (`0x3ff0000000000000`) instead of
        /// shortest round-trip decimals: the reference every backend test compares against.
        /// Every NaN prints as `0x7ff8000000000000` (NaN signs and payloads are not portable);
        /// with `--precision f32`, 8-digit binary32 patterns and NaN as `0x7fc00000`.
        #[arg(long)]
        exact: bool,
        /// The arithmetic: `f64` (the policy file's) or `f32`, as an `emit --precision f32`
        /// controller computes (observations rounded to f32, every operation in binary32).
        #[arg(long, value_enum, default_value = "f64")]
        precision: PrecisionArg,
    },
    /// Derive a policy from a teacher's behaviour: operator search, EFS, simplification,
    /// evaluation; writes `policy.json` and `REPORT.md` into `--out` (default
    /// `generated/<env>`).
    Derive(Box<cli_derive::DeriveArgs>),
    /// Write one level of the front `derive` wrote (`front.json`) as a policy file, without
    /// deriving again: `--level K`, or `--max-size N` for the level `derive`'s rule picks
    /// among those of total feature size at most N. The file is the one `derive` would have
    /// written had it shipped that level.
    Pick(cli_front::PickArgs),
    /// Reproduce the paper's comparison: EFS, GP, linear regression, decision tree, KNN and
    /// the teacher over independent runs per environment; REPORT.md with Tables 3–8 beside
    /// the paper's, and SVG figures. `--runs A..B` runs a shard of the runs (no report),
    /// `--render` writes the report from saved runs.
    Reproduce(reproduce::ReproduceArgs),
    /// Compile a policy into a standalone controller in C, Rust or Python.
    ///
    /// C writes a header and a source (`STEM.h`, `STEM.c`); `--lang all` writes `STEM.rs`,
    /// `STEM.h`, `STEM.c` and `STEM.py`. The output is deterministic: the same policy gives
    /// the same bytes on every machine.
    Emit {
        /// The target language.
        #[arg(long, value_enum)]
        lang: LangArg,
        /// The policy file (JSON).
        #[arg(long, short)]
        policy: PathBuf,
        /// The controller name: C's function and macro prefix (`NAME_act`, `NAME_N_OBS`).
        /// Default: the environment id with `-` made `_`.
        #[arg(long)]
        name: Option<String>,
        /// Where to write: a directory (files `NAME.<ext>` in it), a file (for C and `all`,
        /// its name without extension is the stem), or `-` for standard output (Rust and
        /// Python only). Default: `NAME.<ext>` in the current directory.
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// The controller's arithmetic: `f64` (double) or `f32` (float throughout, for
        /// single-precision FPUs: no double-precision operation). The policy file stays f64;
        /// `f32` rounds its constants and coefficients to the nearest f32 once.
        #[arg(long, value_enum, default_value = "f64")]
        precision: PrecisionArg,
        /// Write nothing; exit with status 1, naming the files, if what is on disk differs
        /// from what this command would write now (for CI: generated code kept current).
        #[arg(long)]
        check: bool,
    },
    /// Compare two policies for review: features kept, removed and added per action, the
    /// coefficient, operator and size changes, and, in an environment, how often they act
    /// alike on the same episodes, their paired returns and their largest disagreements.
    ///
    /// Markdown (a pull-request comment) or `--json`. `--max-disagreement X` exits with
    /// status 1 after the report when the policies disagree on more than a fraction X of the
    /// steps.
    Diff(cli_diff::DiffArgs),
    /// Train a teacher network (DQN or policy gradient with candle) and write it with its card.
    Teach(cli_teach::TeachArgs),
    /// Record a teacher's behaviour as a dataset (CSV).
    Collect(cli_teach::CollectArgs),
    /// Behaviour datasets and logs.
    #[command(subcommand)]
    Dataset(cli_teach::DatasetCommand),
    /// Environments: replay reference trajectories, roll policies and teachers out.
    #[command(subcommand)]
    Env(cli_env::EnvCommand),
}

/// `--lang`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LangArg {
    /// C99: `.h` and `.c`.
    C,
    /// Rust: `.rs`.
    Rust,
    /// Python 3: `.py`.
    Python,
    /// All three.
    All,
}

/// `--precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum PrecisionArg {
    /// IEEE-754 binary64 (double).
    F64,
    /// IEEE-754 binary32 (float).
    F32,
}

impl PrecisionArg {
    pub(crate) fn precision(self) -> Precision {
        match self {
            PrecisionArg::F64 => Precision::F64,
            PrecisionArg::F32 => Precision::F32,
        }
    }
}

impl LangArg {
    fn langs(self) -> Vec<Lang> {
        match self {
            LangArg::C => vec![Lang::C],
            LangArg::Rust => vec![Lang::Rust],
            LangArg::Python => vec![Lang::Python],
            LangArg::All => Lang::ALL.to_vec(),
        }
    }
}

fn main() -> ExitCode {
    let matches = <Cli as clap::CommandFactory>::command().get_matches();
    let mut cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    // `derive` chooses some defaults by environment: it is told which flags were given.
    if let (Command::Derive(a), Some(m)) = (&mut cli.command, matches.subcommand_matches("derive"))
    {
        a.given = m
            .ids()
            .filter(|id| {
                m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
            })
            .map(|id| id.as_str().to_string())
            .collect();
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            errln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes on one line, `outer: inner: ...`, each cause once: a cause whose
/// text the message already ends with (an error that prints its source, as
/// `PATH: cannot read: OS ERROR` does) is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if part.is_empty() || text.ends_with(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Show {
            policy,
            precision,
            digits,
            data,
        } => {
            let policy = load_policy(&policy)?;
            let rows = show_rows(&policy, data.as_deref(), digits)?;
            out!("{}", show(&policy, precision.precision(), digits, &rows));
            Ok(())
        }
        Command::Eval {
            policy,
            obs,
            exact,
            precision,
        } => {
            let policy = load_policy(&policy)?;
            let rows = efs_core::data::read_observations(&obs, &policy.policy().observations)?;
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            write_eval(&policy, &rows, exact, precision.precision(), &mut out)
                .context("writing the output")?;
            out.flush().context("writing the output")?;
            Ok(())
        }
        Command::Emit {
            lang,
            policy,
            name,
            output,
            precision,
            check,
        } => emit(&policy, lang, name, output, precision.precision(), check),
        Command::Diff(args) => cli_diff::run(&args),
        Command::Pick(args) => cli_front::run_pick(&args),
        Command::Env(cmd) => cli_env::run_env(cmd),
        Command::Teach(a) => cli_teach::run_teach(a),
        Command::Collect(a) => cli_teach::run_collect(a),
        Command::Dataset(c) => cli_teach::run_dataset(c),
        Command::Derive(args) => {
            let line: Vec<String> = std::env::args().skip(1).collect();
            cli_derive::run(&args, &format!("efs-codegen {}", line.join(" ")))
        }
        Command::Reproduce(args) => {
            let line: Vec<String> = std::env::args().skip(1).collect();
            reproduce::run(&args, &format!("efs-codegen {}", line.join(" ")))
        }
    }
}

fn emit(
    path: &Path,
    lang: LangArg,
    name: Option<String>,
    output: Option<PathBuf>,
    precision: Precision,
    check: bool,
) -> Result<()> {
    let policy = load_policy(path)?;
    let name = match name {
        Some(n) => {
            efs_codegen::namer::check_controller_name(&n).context("--name")?;
            n
        }
        None => efs_codegen::namer::default_controller_name(&policy.policy().env),
    };
    efs_codegen::namer::check_controller_name(&name)?;
    let langs = lang.langs();
    let single_file = matches!(lang, LangArg::Rust | LangArg::Python);
    if output.as_deref() == Some(Path::new("-")) {
        if check {
            bail!("--check compares files on disk: it cannot be used with `-o -`");
        }
        if !single_file {
            bail!("`-o -` (standard output) works for one file: use --lang rust or python");
        }
        let files = efs_codegen::generate_with(&policy, langs[0], &name, "policy", precision)?;
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        out.write_all(files[0].contents.as_bytes())
            .and_then(|()| out.flush())
            .context("writing the output")?;
        return Ok(());
    }
    let (dir, stem, exact) = emit_target(output.as_deref(), &name, single_file)?;
    let mut planned = Vec::new();
    for lang in langs {
        for f in efs_codegen::generate_with(&policy, lang, &name, &stem, precision)? {
            let target = exact
                .clone()
                .unwrap_or_else(|| dir.join(f.file_name(&stem)));
            planned.push((target, f.contents));
        }
    }
    if check {
        return check_emitted(&planned);
    }
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("{}: cannot create the directory", dir.display()))?;
    for (target, contents) in planned {
        efs_core::json::write_atomic(&target, contents.as_bytes())
            .with_context(|| format!("{}: cannot write", target.display()))?;
        errln!("wrote {}", target.display());
    }
    Ok(())
}

/// Where `emit -o OUTPUT` writes: (directory, stem), and one exact path for a single-file
/// language given a file name.
fn emit_target(
    output: Option<&Path>,
    name: &str,
    single_file: bool,
) -> Result<(PathBuf, String, Option<PathBuf>)> {
    let (dir, stem, exact) = match output {
        None => (PathBuf::from("."), name.to_owned(), None),
        Some(o) if o.is_dir() || o.as_os_str().to_string_lossy().ends_with('/') => {
            (o.to_path_buf(), name.to_owned(), None)
        }
        Some(o) => {
            let dir = o
                .parent()
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
            let known = ["rs", "c", "h", "py"];
            let stem_path = match o.extension().and_then(|e| e.to_str()) {
                Some(e) if known.contains(&e) => o.with_extension(""),
                _ => o.to_path_buf(),
            };
            let stem = stem_path
                .file_name()
                .and_then(|s| s.to_str())
                .with_context(|| format!("{}: not a usable file name", o.display()))?
                .to_owned();
            (dir, stem, single_file.then(|| o.to_path_buf()))
        }
    };
    let dir = if dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        dir
    };
    Ok((dir, stem, exact))
}

/// `emit --check`: every planned file must be on disk with exactly these bytes. Writes
/// nothing; the error names each file that is missing or differs.
fn check_emitted(planned: &[(PathBuf, String)]) -> Result<()> {
    // (file, whether it is missing rather than different)
    let mut stale: Vec<(&Path, bool)> = Vec::new();
    for (target, contents) in planned {
        match std::fs::read(target) {
            Ok(bytes) if bytes == contents.as_bytes() => {}
            Ok(_) => stale.push((target, false)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => stale.push((target, true)),
            Err(e) => bail!("{}: cannot read: {e}", target.display()),
        }
    }
    match stale.as_slice() {
        [] => {
            let n = planned.len();
            errln!("up to date: {n} file{}", if n == 1 { "" } else { "s" });
            Ok(())
        }
        [(file, true)] => bail!(
            "{}: does not exist (emit would write it: run the command without --check)",
            file.display()
        ),
        [(file, false)] => bail!(
            "{}: differs from what emit would write now (run the command without --check to \
             rewrite it)",
            file.display()
        ),
        _ => {
            let named: Vec<String> = stale
                .iter()
                .map(|(file, missing)| {
                    let what = if *missing { "is missing" } else { "differs" };
                    format!("{} {what}", file.display())
                })
                .collect();
            bail!(
                "{} of {} files are not what emit would write now: {} (run the command \
                 without --check to rewrite them)",
                stale.len(),
                planned.len(),
                named.join(", ")
            )
        }
    }
}

/// Formats a coefficient for display with 4 significant digits.
pub(crate) fn round4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = 3 - x.abs().log10().floor() as i32;
    if (0..=12).contains(&digits) {
        format!("{x:.*}", digits as usize)
    } else {
        format!("{x:.3e}")
    }
}

/// The rows `show` computes the cancellation ratios over: their columns and what they are,
/// with the printed formula's agreement when they are the policy's own episodes.
struct ShowRows {
    /// The rows, column by column (`None`: there are none, and `what` says why).
    columns: Option<Vec<Vec<f64>>>,
    /// What the rows are, for the output.
    what: String,
    /// The printed formula along the policy's own trajectories, when it ran them.
    agreement: Option<efs_core::efs::derive::Agreement>,
}

/// The rows of `show --data`, or the states the policy visits in its built-in environment
/// on the evaluation episodes (seeds 0..=99), or none.
fn show_rows(p: &ValidPolicy, data: Option<&Path>, digits: Digits) -> Result<ShowRows> {
    use efs_core::efs::evaluator::{EVALUATION_SEED, Episodes, Evaluator, SeedPlan};
    let meta = p.policy();
    if let Some(path) = data {
        let rows = efs_core::data::read_observations(path, &meta.observations)?;
        let columns = (0..p.n_obs())
            .map(|k| rows.iter().map(|r| r[k]).collect())
            .collect();
        return Ok(ShowRows {
            columns: Some(columns),
            what: format!("the {} rows of {}", rows.len(), path.display()),
            agreement: None,
        });
    }
    let env = meta.env.as_str();
    if !efs_core::env::ENV_IDS.contains(&env) {
        return Ok(ShowRows {
            columns: None,
            what: format!("no rows: `{env}` is not a built-in environment (give --data CSV)"),
            agreement: None,
        });
    }
    let episodes = Episodes::new(EVALUATION_SEED, 100);
    let options = efs_core::efs::derive::protocol_env_options(env);
    let ev = Evaluator::new(env, &options, SeedPlan::protocol(episodes.count))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let probe = ev.spec();
    if meta.observations != probe.obs_names || meta.actions != probe.action_names {
        return Ok(ShowRows {
            columns: None,
            what: format!(
                "no rows: the policy's observations or actions are not {env}'s (give --data CSV)"
            ),
            agreement: None,
        });
    }
    if p.is_continuous() != probe.is_continuous() {
        return Ok(ShowRows {
            columns: None,
            what: format!(
                "no rows: the policy's actions are {}, `{env}`'s are not (give --data CSV)",
                if p.is_continuous() {
                    "continuous"
                } else {
                    "discrete"
                }
            ),
            agreement: None,
        });
    }
    let rounded = printed::print(p, digits);
    let (visited, agreement) = if p.is_continuous() {
        let visited = efs_core::efs::Recording::record_commands(
            ev.source(),
            &|o: &[f64], c: &mut [f64]| p.command_rows(o, c),
            None,
            episodes.count,
            episodes.first,
        );
        let commands =
            |o: &[f64], c: &mut [f64]| rounded.policy.commands_into(o, &mut Vec::new(), c);
        let found = efs_core::efs::agree::command_agreements(&ev, p, &[&commands], episodes);
        (visited, found)
    } else {
        let visited = efs_core::efs::Recording::record_source(
            ev.source(),
            &|o: &[f64], a: &mut [usize]| p.act_rows(o, a),
            None,
            episodes.count,
            episodes.first,
        );
        let act = |o: &[f64]| rounded.policy.act(o);
        let found = efs_core::efs::derive::agreements(&ev, p, &[&act], episodes);
        (visited, found)
    };
    let visited = visited.with_context(|| format!("running the policy in {env}"))?;
    let agreement = agreement
        .with_context(|| format!("running the policy in {env}"))?
        .into_iter()
        .next();
    Ok(ShowRows {
        what: format!(
            "the {} states the policy visits in {env} on the evaluation episodes ({episodes})",
            visited.n_rows()
        ),
        columns: Some(visited.columns),
        agreement,
    })
}

fn show(p: &ValidPolicy, precision: Precision, digits: Digits, rows: &ShowRows) -> String {
    use std::fmt::Write as _;
    let meta = p.policy();
    // In binary32 every coefficient and constant is used rounded to the nearest f32.
    let round = |x: f64| match precision {
        Precision::F64 => x,
        Precision::F32 => f64::from(x as f32),
    };
    // The text and the numbers of the printed formula come from one place, so what is
    // printed is what `derive` checks.
    let printed = printed::print(p, digits);
    let mut s = show_header(p);
    let _ = writeln!(s, "digest:       {}", p.digest());
    let mut total_size = 0;
    for (a, (head, text)) in p.heads().iter().zip(&printed.heads).enumerate() {
        let intercept = match precision {
            Precision::F64 => text.intercept.clone(),
            Precision::F32 => printed::decimal(round(p.intercept(a)), digits),
        };
        let _ = writeln!(s, "\nscore[{a}] {} = {intercept}", meta.actions[a]);
        for (&(id, coef), term) in head.iter().zip(&text.terms) {
            let (negative, magnitude) = match precision {
                Precision::F64 => (term.negative, term.magnitude.clone()),
                Precision::F32 => {
                    let c = round(coef);
                    (c.is_sign_negative(), printed::decimal(c.abs(), digits))
                }
            };
            let sign = if negative { '-' } else { '+' };
            let size = p.dag().size(id);
            total_size += size;
            let _ = writeln!(
                s,
                "    {sign} {magnitude} * {}    [size {size}, depth {}]",
                term.factor,
                p.dag().depth(id)
            );
        }
    }
    let n_features: usize = p.heads().iter().map(Vec::len).sum();
    let _ = writeln!(
        s,
        "\n{n_features} terms, total feature size {total_size}, {} DAG nodes in use of {}",
        p.live_nodes().len(),
        p.dag().len()
    );
    match p.form().bounds() {
        Some(bounds) => {
            for (j, (name, b)) in p.policy().actions.iter().zip(bounds).enumerate() {
                let _ = writeln!(
                    s,
                    "command[{j}] {name} = score[{j}] clipped to [{}, {}]; NaN gives {}",
                    efs_core::infix::literal(b.low),
                    efs_core::infix::literal(b.high),
                    efs_core::infix::literal(b.midpoint())
                );
            }
        }
        None => {
            let _ = writeln!(s, "action = the first index with the highest score");
        }
    }
    let kept = if printed.kept > 0 {
        format!(
            "; {} feature(s) keep their constants unrounded (rounded, they would be another \
             feature of the same head)",
            printed.kept
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "numbers:      intercepts, coefficients and constants to {digits} significant digits \
         (--digits){kept}; the file keeps them exactly"
    );
    // In binary32 the numbers above are f32 values, not the printed formula's.
    if let Some(a) = rows
        .agreement
        .as_ref()
        .filter(|_| precision == Precision::F64)
    {
        let pct = 100.0 * a.rate();
        if let Some(dev) = a.max_deviation {
            let _ = writeln!(
                s,
                "printed:      the formula above gives commands within {} of the bounds' width \
                 of the policy's at {} of {} steps of its evaluation episodes ({pct:.4} %; \
                 largest |Δa| {})",
                efs_core::efs::agree::COMMAND_TOLERANCE,
                a.steps - a.differing,
                a.steps,
                printed::decimal(dev, Digits::DEFAULT)
            );
            show_cancellation(&mut s, p, rows);
            return s;
        }
        let margin = a
            .min_margin
            .map_or("–".to_owned(), |m| printed::decimal(m, Digits::DEFAULT));
        let _ = writeln!(
            s,
            "printed:      the formula above takes the policy's action at {} of {} steps of \
             its evaluation episodes ({pct:.4} %; smallest score margin {margin})",
            a.steps - a.differing,
            a.steps
        );
    }
    show_cancellation(&mut s, p, rows);
    if precision == Precision::F32 {
        show_f32(&mut s, p);
    }
    s
}

/// `show`'s first lines: names, operators, provenance.
fn show_header(p: &ValidPolicy) -> String {
    use std::fmt::Write as _;
    let meta = p.policy();
    let mut s = String::new();
    let _ = writeln!(s, "environment:  {}", meta.env);
    let _ = writeln!(s, "observations: {}", meta.observations.join(", "));
    let _ = writeln!(s, "actions:      {}", meta.actions.join(", "));
    let ops: Vec<&str> = meta.operators.iter().map(|o| o.name()).collect();
    let _ = writeln!(
        s,
        "operators:    {}",
        if ops.is_empty() {
            "(none)".into()
        } else {
            ops.join(", ")
        }
    );
    let prov = &meta.provenance;
    let mut facts = Vec::new();
    if let Some(seed) = prov.seed {
        facts.push(format!("seed {seed}"));
    }
    if let Some(t) = &prov.teacher {
        facts.push(format!("teacher {t}"));
    }
    if let Some(r) = prov.reward {
        let eps = prov
            .episodes
            .map(|e| format!(" over {e} episodes"))
            .unwrap_or_default();
        facts.push(format!("mean reward {r}{eps}"));
    }
    if !prov.tool_version.is_empty() {
        facts.push(format!("written by efs-codegen {}", prov.tool_version));
    }
    if let Some(note) = &prov.note {
        facts.push(note.clone());
    }
    if !facts.is_empty() {
        let _ = writeln!(s, "provenance:   {}", facts.join("; "));
    }
    s
}

/// `show`'s cancellation ratios, over the rows `rows` names.
fn show_cancellation(s: &mut String, p: &ValidPolicy, rows: &ShowRows) {
    use std::fmt::Write as _;
    let meta = p.policy();
    match &rows.columns {
        Some(columns) => {
            let cols: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
            let _ = writeln!(
                s,
                "cancellation: Σ|c|·sd(feature) / sd(score) per head, over {}",
                rows.what
            );
            match efs_core::efs::cancel::ratios(p, &cols) {
                Ok(ratios) => {
                    for (a, r) in ratios.iter().enumerate() {
                        let r = r.map_or("—".to_owned(), |r| {
                            printed::decimal(r, Digits::new(3).unwrap_or_default())
                        });
                        let _ = writeln!(s, "    score[{a}] {}: {r}", meta.actions[a]);
                    }
                }
                Err(e) => {
                    let _ = writeln!(s, "    not computed: {e}");
                }
            }
        }
        None => {
            let _ = writeln!(s, "cancellation: {}", rows.what);
        }
    }
}

/// `show --precision f32`'s account of what rounding to binary32 changed.
fn show_f32(s: &mut String, p: &ValidPolicy) {
    use std::fmt::Write as _;
    let round = |x: f64| f64::from(x as f32);
    let mut numbers: Vec<f64> = Vec::new();
    for (a, head) in p.heads().iter().enumerate() {
        numbers.push(p.intercept(a));
        numbers.extend(head.iter().map(|&(_, c)| c));
    }
    for &id in p.live_nodes() {
        if let efs_core::dag::Node::Const(c) = *p.dag().node(id) {
            numbers.push(c);
        }
    }
    let inexact = numbers.iter().filter(|&&x| round(x) != x).count();
    let overflow = numbers.iter().filter(|&&x| !round(x).is_finite()).count();
    let worst = numbers
        .iter()
        .filter(|&&x| x != 0.0 && round(x).is_finite())
        .map(|&x| ((round(x) - x) / x).abs())
        .fold(0.0f64, f64::max);
    let _ = writeln!(
        s,
        "precision:    f32 (binary32 throughout): {inexact} of {} constants and coefficients \
         rounded, largest relative change {worst:.2e}{}",
        numbers.len(),
        if overflow > 0 {
            format!(", {overflow} beyond the f32 range (infinite)")
        } else {
            String::new()
        }
    );
}

/// `eval` of a continuous policy: a header of the action names, then each row's commands
/// (their bits with `exact`), as the Python controller run as a program prints them.
fn write_commands(
    p: &ValidPolicy,
    rows: &[Vec<f64>],
    exact: bool,
    precision: Precision,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    use efs_core::infix::{hex_bits, hex_bits_f32, literal, literal_f32};
    writeln!(out, "{}", p.policy().actions.join(","))?;
    for row in rows {
        let cells: Vec<String> = if precision == Precision::F32 {
            let c = p.commands_f32(row);
            c.iter()
                .map(|&x| {
                    if exact {
                        hex_bits_f32(x)
                    } else {
                        literal_f32(x)
                    }
                })
                .collect()
        } else {
            let c = p.commands(row);
            c.iter()
                .map(|&x| if exact { hex_bits(x) } else { literal(x) })
                .collect()
        };
        writeln!(out, "{}", cells.join(","))?;
    }
    Ok(())
}

fn write_eval(
    p: &ValidPolicy,
    rows: &[Vec<f64>],
    exact: bool,
    precision: Precision,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    if p.is_continuous() {
        return write_commands(p, rows, exact, precision, out);
    }
    writeln!(out, "action,{}", p.policy().actions.join(","))?;
    if precision == Precision::F32 {
        let mut values = Vec::new();
        let mut scores = vec![0.0f32; p.n_actions()];
        let mut obs = Vec::new();
        let mut line = String::new();
        for row in rows {
            obs.clear();
            obs.extend(row.iter().map(|&x| x as f32));
            p.scores_into_f32(&obs, &mut values, &mut scores);
            line.clear();
            line.push_str(&efs_core::ops::argmax_f32(&scores).to_string());
            for &s in &scores {
                line.push(',');
                if exact {
                    line.push_str(&efs_core::infix::hex_bits_f32(s));
                } else {
                    line.push_str(&efs_core::infix::literal_f32(s));
                }
            }
            writeln!(out, "{line}")?;
        }
        return Ok(());
    }
    let mut values = Vec::new();
    let mut scores = vec![0.0; p.n_actions()];
    let mut line = String::new();
    for row in rows {
        p.scores_into(row, &mut values, &mut scores);
        line.clear();
        line.push_str(&efs_core::ops::argmax(&scores).to_string());
        for &s in &scores {
            line.push(',');
            if exact {
                line.push_str(&efs_core::infix::hex_bits(s));
            } else {
                line.push_str(&efs_core::infix::literal(s));
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}
