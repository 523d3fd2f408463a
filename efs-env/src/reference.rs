//! Replays Gymnasium golden trajectories against the native ports.
//!
//! The golden files (`tests/reference/golden/classic_control/*.csv`) have one header line and one
//! row per reset and per step; columns are found by name (see the folder's README):
//! `episode, step, reset_seed, reset_low, reset_high, max_episode_steps, variant, action,
//! reward, terminated, truncated, before_<state>…, after_<state>…, obs0…obsK` (`policy` and
//! any other extra column is ignored). The environment is recognised from the state column
//! names, which are the ports' [`Env::state_names`].
//!
//! [`replay_classic`] runs three passes and compares every value bit for bit:
//!
//! * [`ReplayPass::PerStep`]: for every step row, set the state to `before_*` and the elapsed
//!   counter to `step − 1`, apply `action`, compare `after_*`, `obs*`, `reward`, `terminated`
//!   and `truncated`;
//! * [`ReplayPass::FreeRunning`]: from every reset row's `after_*`, step with the recorded
//!   actions to the end of the episode, comparing the reset row's observation and every step;
//! * [`ReplayPass::SeededReset`]: one environment per file performs every reset from
//!   `reset_seed` (empty = continue the generator) and `reset_low`/`reset_high`, comparing
//!   `after_*` and `obs*`.
//!
//! [`replay_continuous`] replays the continuous-control goldens
//! (`tests/reference/golden/continuous_control/*.csv`: Pendulum-v1 and
//! MountainCarContinuous-v0) with the same three passes: the same columns, except that
//! `action` is the float64 command, applied with [`Env::step_command`], and that
//! `reset_low`/`reset_high` and `variant` may be absent.

use std::fmt;
use std::path::{Path, PathBuf};

use super::seeding::{Pcg64, seed_words_decimal};
use super::{
    Acrobot, CartPole, Dynamics, Env, EnvError, Integrator, MountainCar, MountainCarContinuous,
    Pendulum, StepResult,
};

/// Errors of the replay: unreadable or malformed golden files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("{}: the file is empty (expected a golden trajectory, CSV)", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not follow the golden format (or holds values the environment rejects).
    #[error("{}:{line}: {}{message}", file.display(), column.as_ref().map(|c| format!("column `{c}`: ")).unwrap_or_default())]
    Format {
        /// The file.
        file: PathBuf,
        /// The 1-based line number (1 = the header).
        line: usize,
        /// The column concerned, if there is one.
        column: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// The reference folder was not found.
    #[error("reference data not found; tried: {}", tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NoReferenceDir {
        /// The folders that were tried.
        tried: Vec<PathBuf>,
    },
}

/// The folder of the classic-control goldens: `$EFS_REFERENCE_DIR/classic_control` if the
/// variable is set and that folder exists, else the copy vendored in the repository,
/// `<workspace>/tests/reference/golden/classic_control` (located from this crate's manifest
/// at build time).
pub fn classic_reference_dir() -> Result<PathBuf, ReplayError> {
    reference_dir("classic_control")
}

/// `$EFS_REFERENCE_DIR/<folder>` if the variable is set and that folder exists, else
/// `<workspace>/tests/reference/golden/<folder>`.
fn reference_dir(folder: &str) -> Result<PathBuf, ReplayError> {
    let mut tried = Vec::new();
    if let Some(dir) = std::env::var_os("EFS_REFERENCE_DIR") {
        tried.push(PathBuf::from(dir).join(folder));
    }
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    if let Some(workspace) = manifest.parent() {
        tried.push(workspace.join("tests/reference/golden").join(folder));
    }
    match tried.iter().find(|p| p.is_dir()) {
        Some(p) => Ok(p.clone()),
        None => Err(ReplayError::NoReferenceDir { tried }),
    }
}

/// The folder of the continuous-control goldens, as [`classic_reference_dir`] finds the
/// classic ones: `$EFS_REFERENCE_DIR/continuous_control` if set and present, else the
/// vendored `<workspace>/tests/reference/golden/continuous_control`.
pub fn continuous_reference_dir() -> Result<PathBuf, ReplayError> {
    reference_dir("continuous_control")
}

/// The three comparisons [`replay_classic`] (and [`replay_continuous`]) makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayPass {
    /// Each step from its recorded `before_*` state.
    PerStep,
    /// Each episode from its recorded reset state, with the recorded actions.
    FreeRunning,
    /// Each reset from its recorded seed and bounds.
    SeededReset,
}

impl fmt::Display for ReplayPass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::PerStep => "per-step",
            Self::FreeRunning => "free-running",
            Self::SeededReset => "seeded-reset",
        })
    }
}

/// Deviation statistics of one column in one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnStats {
    /// The column name, as in the file header.
    pub column: String,
    /// How many values were compared.
    pub compared: usize,
    /// How many differed in any bit.
    pub mismatches: usize,
    /// The largest `|port − file|` (`inf` if a NaN was involved; 1 for a flipped flag).
    pub max_abs_dev: f64,
    /// The largest `|port − file| / |file|` (`inf` where the file has 0 and the port not).
    pub max_rel_dev: f64,
    /// The line of the first mismatch.
    pub first_mismatch_line: Option<usize>,
}

impl ColumnStats {
    fn new(column: String) -> Self {
        Self {
            column,
            compared: 0,
            mismatches: 0,
            max_abs_dev: 0.0,
            max_rel_dev: 0.0,
            first_mismatch_line: None,
        }
    }

    fn record_f64(&mut self, got: f64, want: f64, line: usize) {
        self.compared += 1;
        if got.to_bits() == want.to_bits() {
            return;
        }
        let abs = (got - want).abs();
        let abs = if abs.is_nan() { f64::INFINITY } else { abs };
        let rel = if want == 0.0 {
            if abs > 0.0 { f64::INFINITY } else { 0.0 }
        } else {
            abs / want.abs()
        };
        self.mismatch(abs, rel, line);
    }

    fn record_bool(&mut self, got: bool, want: bool, line: usize) {
        self.compared += 1;
        if got != want {
            self.mismatch(1.0, 1.0, line);
        }
    }

    fn mismatch(&mut self, abs: f64, rel: f64, line: usize) {
        self.mismatches += 1;
        self.max_abs_dev = self.max_abs_dev.max(abs);
        self.max_rel_dev = self.max_rel_dev.max(rel);
        self.first_mismatch_line.get_or_insert(line);
    }
}

/// The result of one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct PassReport {
    /// Which pass.
    pub pass: ReplayPass,
    /// Rows compared.
    pub rows: usize,
    /// Rows that could not be compared because the port refused to continue (a free-running
    /// episode whose port copy terminated before the file's did). Each counts as a mismatch.
    pub failed_rows: usize,
    /// Per-column statistics, in file order.
    pub columns: Vec<ColumnStats>,
}

impl PassReport {
    /// Mismatched values plus failed rows.
    pub fn mismatches(&self) -> usize {
        self.failed_rows + self.columns.iter().map(|c| c.mismatches).sum::<usize>()
    }

    /// Values compared.
    pub fn compared(&self) -> usize {
        self.columns.iter().map(|c| c.compared).sum()
    }
}

/// The result of [`replay_classic`] or [`replay_continuous`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// The file replayed.
    pub file: PathBuf,
    /// The registry id of the environment recognised from the header.
    pub env_id: &'static str,
    /// Number of episodes (reset rows).
    pub episodes: usize,
    /// Number of step rows.
    pub step_rows: usize,
    /// The three passes, in the order per-step, free-running, seeded-reset.
    pub passes: Vec<PassReport>,
}

impl ReplayReport {
    /// Mismatches over all passes.
    pub fn total_mismatches(&self) -> usize {
        self.passes.iter().map(PassReport::mismatches).sum()
    }

    /// True if every value of every pass matched bit for bit.
    pub fn is_exact(&self) -> bool {
        self.total_mismatches() == 0
    }

    /// The report of one pass.
    pub fn pass(&self, pass: ReplayPass) -> Option<&PassReport> {
        self.passes.iter().find(|p| p.pass == pass)
    }
}

impl fmt::Display for ReplayReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} ({}): {} episodes, {} steps, {} mismatches",
            self.file.display(),
            self.env_id,
            self.episodes,
            self.step_rows,
            self.total_mismatches()
        )?;
        for p in &self.passes {
            writeln!(
                f,
                "  {}: {} rows, {} values, {} mismatches{}",
                p.pass,
                p.rows,
                p.compared(),
                p.mismatches(),
                if p.failed_rows > 0 {
                    format!(" ({} rows not comparable)", p.failed_rows)
                } else {
                    String::new()
                }
            )?;
            for c in p.columns.iter().filter(|c| c.mismatches > 0) {
                writeln!(
                    f,
                    "    {:<18} {:>6} of {:>6} differ, max abs {:.3e}, max rel {:.3e}, first at line {}",
                    c.column,
                    c.mismatches,
                    c.compared,
                    c.max_abs_dev,
                    c.max_rel_dev,
                    c.first_mismatch_line.unwrap_or(0)
                )?;
            }
        }
        Ok(())
    }
}

/// Replays a golden file (see the module documentation).
pub fn replay_classic(path: impl AsRef<Path>) -> Result<ReplayReport, ReplayError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    replay_classic_text(path, &text)
}

/// Replays golden-file contents already in memory; `file` names them in reports and errors.
pub fn replay_classic_text(
    file: impl AsRef<Path>,
    text: &str,
) -> Result<ReplayReport, ReplayError> {
    replay_text(file.as_ref(), text, false)
}

/// Replays a continuous-control golden file (Pendulum-v1, MountainCarContinuous-v0; see the
/// module documentation).
pub fn replay_continuous(path: impl AsRef<Path>) -> Result<ReplayReport, ReplayError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    replay_continuous_text(path, &text)
}

/// [`replay_continuous`] on contents already in memory; `file` names them in reports and
/// errors.
pub fn replay_continuous_text(
    file: impl AsRef<Path>,
    text: &str,
) -> Result<ReplayReport, ReplayError> {
    replay_text(file.as_ref(), text, true)
}

/// Replays a golden file of the discrete ports or (`continuous`) of the continuous ones.
fn replay_text(file: &Path, text: &str, continuous: bool) -> Result<ReplayReport, ReplayError> {
    let file = file.to_path_buf();
    if text.trim().is_empty() {
        return Err(ReplayError::Empty { path: file });
    }
    let golden = Golden::parse(&file, text, continuous)?;
    let passes = vec![
        golden.per_step()?,
        golden.free_running()?,
        golden.seeded_resets()?,
    ];
    Ok(ReplayReport {
        env_id: golden.env_id,
        episodes: golden.episodes.len(),
        step_rows: golden.episodes.iter().map(|e| e.steps.len()).sum(),
        passes,
        file,
    })
}

/// A port with the knobs the replay needs beyond [`Env`].
#[derive(Debug, Clone)]
enum Port {
    CartPole(CartPole),
    Acrobot(Acrobot),
    MountainCar(MountainCar),
    Pendulum(Pendulum),
    MountainCarContinuous(MountainCarContinuous),
}

/// A step row's action: an index for the discrete ports, a command for the continuous ones.
#[derive(Debug, Clone, Copy)]
enum Action {
    Index(usize),
    Command(f64),
}

impl Port {
    /// The ports a file may be of: the discrete ones, or the continuous ones.
    fn all(continuous: bool) -> Vec<Port> {
        if continuous {
            vec![
                Port::Pendulum(Pendulum::new()),
                Port::MountainCarContinuous(MountainCarContinuous::new()),
            ]
        } else {
            vec![
                Port::CartPole(CartPole::new()),
                Port::Acrobot(Acrobot::new()),
                Port::MountainCar(MountainCar::new()),
            ]
        }
    }

    fn env(&mut self) -> &mut dyn Env {
        match self {
            Port::CartPole(e) => e,
            Port::Acrobot(e) => e,
            Port::MountainCar(e) => e,
            Port::Pendulum(e) => e,
            Port::MountainCarContinuous(e) => e,
        }
    }

    fn env_ref(&self) -> &dyn Env {
        match self {
            Port::CartPole(e) => e,
            Port::Acrobot(e) => e,
            Port::MountainCar(e) => e,
            Port::Pendulum(e) => e,
            Port::MountainCarContinuous(e) => e,
        }
    }

    fn step(&mut self, action: Action, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        match action {
            Action::Index(a) => self.env().step(a, obs),
            Action::Command(u) => self.env().step_command(&[u], obs),
        }
    }

    /// Sets a step row's `before_*` state: MountainCarContinuous's state is float32 after
    /// a step (`step > 1`), which decides its next step's arithmetic.
    fn set_before_state(
        &mut self,
        state: &[f64],
        step: usize,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        match self {
            Port::MountainCarContinuous(e) if step > 1 => e.set_stepped_state(state, obs),
            other => other.env().set_state(state, obs),
        }
    }

    /// Applies an episode's step limit and variant.
    fn configure(&mut self, max_steps: usize, variant: &str) -> Result<(), String> {
        let ok = match self {
            Port::CartPole(e) => {
                e.set_max_steps(max_steps);
                match variant {
                    "default" | "euler" => e.set_integrator(Integrator::Euler),
                    "semi_implicit" => e.set_integrator(Integrator::SemiImplicit),
                    _ => return Err(format!("unknown CartPole variant `{variant}`")),
                }
                true
            }
            Port::Acrobot(e) => {
                e.set_max_steps(max_steps);
                match variant {
                    "default" | "book" => e.set_dynamics(Dynamics::Book),
                    "nips" => e.set_dynamics(Dynamics::Nips),
                    _ => return Err(format!("unknown Acrobot variant `{variant}`")),
                }
                true
            }
            Port::MountainCar(e) => {
                e.set_max_steps(max_steps);
                variant == "default"
            }
            Port::Pendulum(e) => {
                *e = e.clone().with_max_steps(max_steps);
                variant == "default"
            }
            Port::MountainCarContinuous(e) => {
                *e = e.clone().with_max_steps(max_steps);
                variant == "default"
            }
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "unknown {} variant `{variant}`",
                self.env_ref().id()
            ))
        }
    }

    fn set_elapsed(&mut self, n: usize) {
        match self {
            Port::CartPole(e) => e.set_elapsed_steps(n),
            Port::Acrobot(e) => e.set_elapsed_steps(n),
            Port::MountainCar(e) => e.set_elapsed_steps(n),
            Port::Pendulum(e) => e.set_elapsed_steps(n),
            Port::MountainCarContinuous(e) => e.set_elapsed_steps(n),
        }
    }

    /// Starts from a reset row's state as the reset that produced it would (Acrobot's reset
    /// state is float32 and its observation uses float32 trigonometry).
    fn start_from_reset_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), String> {
        match self {
            Port::Acrobot(e) => {
                let mut s = [0f32; 4];
                if state.len() != 4 {
                    return Err(format!("expected 4 state values, got {}", state.len()));
                }
                for (d, &v) in s.iter_mut().zip(state) {
                    let narrow = v as f32;
                    if f64::from(narrow).to_bits() != v.to_bits() {
                        return Err(format!(
                            "Acrobot reset states are float32, but {v:e} is not a float32 value"
                        ));
                    }
                    *d = narrow;
                }
                e.set_reset_state(s, obs).map_err(|e| e.to_string())
            }
            other => other.env().set_state(state, obs).map_err(|e| e.to_string()),
        }
    }

    fn set_rng(&mut self, rng: Pcg64) {
        match self {
            Port::CartPole(e) => e.set_rng(rng),
            Port::Acrobot(e) => e.set_rng(rng),
            Port::MountainCar(e) => e.set_rng(rng),
            Port::Pendulum(e) => e.set_rng(rng),
            Port::MountainCarContinuous(e) => e.set_rng(rng),
        }
    }

    fn has_rng(&self) -> bool {
        match self {
            Port::CartPole(e) => e.rng().is_some(),
            Port::Acrobot(e) => e.rng().is_some(),
            Port::MountainCar(e) => e.rng().is_some(),
            Port::Pendulum(e) => e.rng().is_some(),
            Port::MountainCarContinuous(e) => e.rng().is_some(),
        }
    }

    /// `reset(seed=None, options=…)` from the current generator.
    fn reset_bounds(
        &mut self,
        low: Option<f64>,
        high: Option<f64>,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        match self {
            Port::CartPole(e) => e.reset_with_bounds(None, low, high, obs),
            Port::Acrobot(e) => e.reset_with_bounds(None, low, high, obs),
            Port::MountainCar(e) => e.reset_with_bounds(None, low, high, obs),
            Port::Pendulum(e) => Env::reset_with_bounds(e, None, low, high, obs),
            Port::MountainCarContinuous(e) => e.reset_with_bounds(None, low, high, obs),
        }
    }
}

/// One parsed row.
#[derive(Debug, Clone)]
struct Row {
    line: usize,
    after: Vec<f64>,
    obs: Vec<f64>,
}

/// A step row.
#[derive(Debug, Clone)]
struct StepRow {
    row: Row,
    step: usize,
    action: Action,
    before: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

/// A reset row and the steps that follow it.
#[derive(Debug, Clone)]
struct Episode {
    reset: Row,
    /// The seed as 32-bit words, `None` for an empty `reset_seed`.
    seed: Option<Vec<u32>>,
    low: Option<f64>,
    high: Option<f64>,
    max_steps: usize,
    variant: String,
    steps: Vec<StepRow>,
}

/// A parsed golden file.
#[derive(Debug)]
struct Golden {
    file: PathBuf,
    env_id: &'static str,
    port: Port,
    after_names: Vec<String>,
    obs_names: Vec<String>,
    episodes: Vec<Episode>,
}

/// Column indices.
#[derive(Debug)]
struct Columns {
    episode: usize,
    step: usize,
    reset_seed: usize,
    reset_low: Option<usize>,
    reset_high: Option<usize>,
    max_steps: usize,
    variant: Option<usize>,
    action: usize,
    reward: usize,
    terminated: usize,
    truncated: usize,
    before: Vec<usize>,
    after: Vec<usize>,
    obs: Vec<usize>,
}

struct Parser<'a> {
    file: &'a Path,
    header: Vec<&'a str>,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, column: Option<usize>, message: impl Into<String>) -> ReplayError {
        ReplayError::Format {
            file: self.file.to_path_buf(),
            line,
            column: column.map(|c| self.header.get(c).copied().unwrap_or("?").to_string()),
            message: message.into(),
        }
    }

    fn find(&self, name: &str) -> Result<usize, ReplayError> {
        self.header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| self.err(1, None, format!("missing column `{name}`")))
    }

    fn parse<T: std::str::FromStr>(
        &self,
        fields: &[&str],
        line: usize,
        col: usize,
        what: &str,
    ) -> Result<T, ReplayError> {
        let text = fields[col];
        text.parse::<T>()
            .map_err(|_| self.err(line, Some(col), format!("expected {what}, found `{text}`")))
    }

    /// The `reset_low`/`reset_high` column: required in a discrete file, optional in a
    /// continuous one.
    fn bound_column(&self, name: &str, optional: bool) -> Result<Option<usize>, ReplayError> {
        match self.find(name) {
            Ok(c) => Ok(Some(c)),
            Err(_) if optional => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// A step row's action: an index below the port's action count, or a command.
    fn action(
        &self,
        fields: &[&str],
        line: usize,
        col: usize,
        env: &dyn Env,
    ) -> Result<Action, ReplayError> {
        if env.is_continuous() {
            return self
                .parse(fields, line, col, "a number")
                .map(Action::Command);
        }
        let action: usize = self.parse(fields, line, col, "an action index")?;
        let n_actions = env.n_actions();
        if action >= n_actions {
            return Err(self.err(
                line,
                Some(col),
                format!("action {action} is out of range 0..{n_actions}"),
            ));
        }
        Ok(Action::Index(action))
    }

    fn opt_f64(
        &self,
        fields: &[&str],
        line: usize,
        col: Option<usize>,
    ) -> Result<Option<f64>, ReplayError> {
        let Some(col) = col else {
            return Ok(None);
        };
        if fields[col].is_empty() {
            Ok(None)
        } else {
            self.parse(fields, line, col, "a number").map(Some)
        }
    }

    fn flag(&self, fields: &[&str], line: usize, col: usize) -> Result<bool, ReplayError> {
        match fields[col] {
            "0" => Ok(false),
            "1" => Ok(true),
            other => Err(self.err(line, Some(col), format!("expected 0 or 1, found `{other}`"))),
        }
    }

    fn floats(
        &self,
        fields: &[&str],
        line: usize,
        cols: &[usize],
    ) -> Result<Vec<f64>, ReplayError> {
        cols.iter()
            .map(|&c| self.parse::<f64>(fields, line, c, "a number"))
            .collect()
    }

    /// Observations are float32 printed shortest-round-trip: parse them as `f32`.
    fn obs(&self, fields: &[&str], line: usize, cols: &[usize]) -> Result<Vec<f64>, ReplayError> {
        cols.iter()
            .map(|&c| {
                self.parse::<f32>(fields, line, c, "a float32")
                    .map(f64::from)
            })
            .collect()
    }
}

impl Golden {
    fn parse(file: &Path, text: &str, continuous: bool) -> Result<Self, ReplayError> {
        let mut lines = text.lines().map(|l| l.strip_suffix('\r').unwrap_or(l));
        let header_line = lines.next().unwrap_or("");
        let header: Vec<&str> = header_line.split(',').collect();
        let p = Parser { file, header };
        let mut state_names = Vec::new();
        let mut after = Vec::new();
        let mut obs = Vec::new();
        for (i, h) in p.header.iter().enumerate() {
            if let Some(name) = h.strip_prefix("after_") {
                state_names.push(name.to_string());
                after.push(i);
            }
        }
        for k in 0.. {
            match p.header.iter().position(|h| *h == format!("obs{k}")) {
                Some(i) => obs.push(i),
                None => break,
            }
        }
        let before = state_names
            .iter()
            .map(|n| p.find(&format!("before_{n}")))
            .collect::<Result<Vec<_>, _>>()?;
        let cols = Columns {
            episode: p.find("episode")?,
            step: p.find("step")?,
            reset_seed: p.find("reset_seed")?,
            reset_low: p.bound_column("reset_low", continuous)?,
            reset_high: p.bound_column("reset_high", continuous)?,
            max_steps: p.find("max_episode_steps")?,
            variant: p.header.iter().position(|h| *h == "variant"),
            action: p.find("action")?,
            reward: p.find("reward")?,
            terminated: p.find("terminated")?,
            truncated: p.find("truncated")?,
            before,
            after,
            obs,
        };
        let port = Port::all(continuous)
            .into_iter()
            .find(|port| {
                let env = port.env_ref();
                env.state_names().iter().eq(state_names.iter()) && env.obs_dim() == cols.obs.len()
            })
            .ok_or_else(|| {
                p.err(
                    1,
                    None,
                    format!(
                        "no environment has state ({}) and {} observations",
                        state_names.join(", "),
                        cols.obs.len()
                    ),
                )
            })?;

        let mut episodes: Vec<Episode> = Vec::new();
        let mut current_episode: Option<usize> = None;
        for (i, raw) in lines.enumerate() {
            let line = i + 2;
            if raw.is_empty() {
                continue;
            }
            let fields: Vec<&str> = raw.split(',').collect();
            if fields.len() != p.header.len() {
                return Err(p.err(
                    line,
                    None,
                    format!("{} fields, the header has {}", fields.len(), p.header.len()),
                ));
            }
            let episode: usize = p.parse(&fields, line, cols.episode, "an episode index")?;
            let step: usize = p.parse(&fields, line, cols.step, "a step index")?;
            let row = Row {
                line,
                after: p.floats(&fields, line, &cols.after)?,
                obs: p.obs(&fields, line, &cols.obs)?,
            };
            if step == 0 {
                let seed_text = fields[cols.reset_seed];
                let seed = if seed_text.is_empty() {
                    None
                } else {
                    Some(seed_words_decimal(seed_text).ok_or_else(|| {
                        p.err(
                            line,
                            Some(cols.reset_seed),
                            format!("expected a non-negative integer seed, found `{seed_text}`"),
                        )
                    })?)
                };
                let max_steps: usize = p.parse(&fields, line, cols.max_steps, "a step limit")?;
                if max_steps == 0 {
                    return Err(p.err(line, Some(cols.max_steps), "the step limit must be ≥ 1"));
                }
                let variant = cols
                    .variant
                    .map(|c| fields[c])
                    .filter(|v| !v.is_empty())
                    .unwrap_or("default")
                    .to_string();
                let mut probe = port.clone();
                probe
                    .configure(max_steps, &variant)
                    .map_err(|m| p.err(line, cols.variant, m))?;
                episodes.push(Episode {
                    reset: row,
                    seed,
                    low: p.opt_f64(&fields, line, cols.reset_low)?,
                    high: p.opt_f64(&fields, line, cols.reset_high)?,
                    max_steps,
                    variant,
                    steps: Vec::new(),
                });
                current_episode = Some(episode);
            } else {
                let Some(ep) = episodes
                    .last_mut()
                    .filter(|_| current_episode == Some(episode))
                else {
                    return Err(p.err(
                        line,
                        Some(cols.episode),
                        format!("step row of episode {episode} without its reset row"),
                    ));
                };
                let expected = ep.steps.len() + 1;
                if step != expected {
                    return Err(p.err(
                        line,
                        Some(cols.step),
                        format!("expected step {expected}, found {step}"),
                    ));
                }
                let action = p.action(&fields, line, cols.action, port.env_ref())?;
                let before = p.floats(&fields, line, &cols.before)?;
                if let Some(j) = before.iter().position(|v| !v.is_finite()) {
                    return Err(p.err(line, Some(cols.before[j]), "state value is not finite"));
                }
                ep.steps.push(StepRow {
                    step,
                    action,
                    before,
                    reward: p.parse(&fields, line, cols.reward, "a number")?,
                    terminated: p.flag(&fields, line, cols.terminated)?,
                    truncated: p.flag(&fields, line, cols.truncated)?,
                    row,
                });
            }
        }
        if episodes.is_empty() {
            return Err(p.err(1, None, "no data rows"));
        }
        let name = |i: usize| p.header[i].to_string();
        Ok(Self {
            file: file.to_path_buf(),
            env_id: port.env_ref().id(),
            port,
            after_names: cols.after.iter().map(|&i| name(i)).collect(),
            obs_names: cols.obs.iter().map(|&i| name(i)).collect(),
            episodes,
        })
    }

    fn err(&self, line: usize, message: String) -> ReplayError {
        ReplayError::Format {
            file: self.file.clone(),
            line,
            column: None,
            message,
        }
    }

    fn new_report(&self, pass: ReplayPass, with_step_columns: bool) -> PassReport {
        let mut columns: Vec<ColumnStats> = self
            .after_names
            .iter()
            .chain(&self.obs_names)
            .map(|n| ColumnStats::new(n.clone()))
            .collect();
        if with_step_columns {
            for n in ["reward", "terminated", "truncated"] {
                columns.push(ColumnStats::new(n.to_string()));
            }
        }
        PassReport {
            pass,
            rows: 0,
            failed_rows: 0,
            columns,
        }
    }

    /// Compares the state and observation of one row (columns `0..n_state + n_obs`).
    fn compare_state(report: &mut PassReport, state: &[f64], obs: &[f64], row: &Row) {
        let n = row.after.len();
        for (j, (&got, &want)) in state.iter().zip(&row.after).enumerate() {
            report.columns[j].record_f64(got, want, row.line);
        }
        for (j, (&got, &want)) in obs.iter().zip(&row.obs).enumerate() {
            report.columns[n + j].record_f64(got, want, row.line);
        }
    }

    fn compare_step(
        report: &mut PassReport,
        env: &dyn Env,
        obs: &[f64],
        r: StepResult,
        s: &StepRow,
    ) {
        Self::compare_state(report, &env.state(), obs, &s.row);
        let k = report.columns.len() - 3;
        report.columns[k].record_f64(r.reward, s.reward, s.row.line);
        report.columns[k + 1].record_bool(r.terminated, s.terminated, s.row.line);
        report.columns[k + 2].record_bool(r.truncated, s.truncated, s.row.line);
        report.rows += 1;
    }

    fn per_step(&self) -> Result<PassReport, ReplayError> {
        let mut report = self.new_report(ReplayPass::PerStep, true);
        let mut port = self.port.clone();
        let mut obs = vec![0.0; port.env_ref().obs_dim()];
        for ep in &self.episodes {
            port.configure(ep.max_steps, &ep.variant)
                .map_err(|m| self.err(ep.reset.line, m))?;
            for s in &ep.steps {
                port.set_before_state(&s.before, s.step, &mut obs)
                    .map_err(|e| self.err(s.row.line, e.to_string()))?;
                port.set_elapsed(s.step - 1);
                let r = port
                    .step(s.action, &mut obs)
                    .map_err(|e| self.err(s.row.line, e.to_string()))?;
                Self::compare_step(&mut report, port.env_ref(), &obs, r, s);
            }
        }
        Ok(report)
    }

    fn free_running(&self) -> Result<PassReport, ReplayError> {
        let mut report = self.new_report(ReplayPass::FreeRunning, true);
        let mut port = self.port.clone();
        let mut obs = vec![0.0; port.env_ref().obs_dim()];
        for ep in &self.episodes {
            port.configure(ep.max_steps, &ep.variant)
                .map_err(|m| self.err(ep.reset.line, m))?;
            port.start_from_reset_state(&ep.reset.after, &mut obs)
                .map_err(|m| self.err(ep.reset.line, m))?;
            Self::compare_state(&mut report, &port.env_ref().state(), &obs, &ep.reset);
            report.rows += 1;
            for (i, s) in ep.steps.iter().enumerate() {
                match port.step(s.action, &mut obs) {
                    Ok(r) => Self::compare_step(&mut report, port.env_ref(), &obs, r, s),
                    Err(_) => {
                        // The port's copy of the episode ended earlier than the file's.
                        report.failed_rows += ep.steps.len() - i;
                        break;
                    }
                }
            }
        }
        Ok(report)
    }

    fn seeded_resets(&self) -> Result<PassReport, ReplayError> {
        let mut report = self.new_report(ReplayPass::SeededReset, false);
        let mut port = self.port.clone();
        let mut obs = vec![0.0; port.env_ref().obs_dim()];
        for ep in &self.episodes {
            match &ep.seed {
                Some(words) => port.set_rng(Pcg64::from_seed_words(words)),
                None if !port.has_rng() => {
                    return Err(self.err(
                        ep.reset.line,
                        "empty reset_seed before any seeded reset: Gymnasium would have seeded \
                         from OS entropy"
                            .to_string(),
                    ));
                }
                None => {}
            }
            port.reset_bounds(ep.low, ep.high, &mut obs)
                .map_err(|e| self.err(ep.reset.line, e.to_string()))?;
            Self::compare_state(&mut report, &port.env_ref().state(), &obs, &ep.reset);
            report.rows += 1;
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "episode,step,reset_seed,reset_low,reset_high,max_episode_steps,variant,policy,action,reward,terminated,truncated,before_position,before_velocity,after_position,after_velocity,obs0,obs1";

    fn mc(rows: &[&str]) -> Result<ReplayReport, ReplayError> {
        let mut text = String::from(HEADER);
        for r in rows {
            text.push('\n');
            text.push_str(r);
        }
        replay_classic_text("mem.csv", &text)
    }

    const RESET: &str = "0,0,0,,,200,default,random,,,,,,,-0.47260766253570918,0,-0.47260767,0.0";
    const STEP: &str = "0,1,0,,,200,default,random,0,-1.0,0,0,-0.47260766253570918,0,-0.47398860608411836,-0.0013809435484091821,-0.4739886,-0.0013809436";

    #[test]
    fn tiny_file_replays_exactly() {
        let report = mc(&[RESET, STEP]).unwrap();
        assert_eq!(report.env_id, "mountaincar");
        assert_eq!((report.episodes, report.step_rows), (1, 1));
        assert!(report.is_exact(), "{report}");
        assert_eq!(report.pass(ReplayPass::PerStep).unwrap().compared(), 7);
        assert_eq!(
            report.pass(ReplayPass::FreeRunning).unwrap().compared(),
            4 + 7
        );
        assert_eq!(report.pass(ReplayPass::SeededReset).unwrap().compared(), 4);
    }

    #[test]
    fn deviations_are_measured() {
        // The file's velocity is off by a little, and the truncated flag is wrong.
        let bad = STEP
            .replace("-0.0013809435484091821", "-0.0013809435484091")
            .replace(",0,0,-0.47", ",0,1,-0.47");
        let report = mc(&[RESET, &bad]).unwrap();
        let per = report.pass(ReplayPass::PerStep).unwrap();
        let vel = per
            .columns
            .iter()
            .find(|c| c.column == "after_velocity")
            .unwrap();
        assert_eq!((vel.mismatches, vel.first_mismatch_line), (1, Some(3)));
        let want = -0.0013809435484091f64;
        let got = -0.0013809435484091821f64;
        assert_eq!(vel.max_abs_dev, (got - want).abs());
        assert_eq!(vel.max_rel_dev, (got - want).abs() / want.abs());
        let tr = per
            .columns
            .iter()
            .find(|c| c.column == "truncated")
            .unwrap();
        assert_eq!((tr.mismatches, tr.max_abs_dev), (1, 1.0));
        assert_eq!(per.mismatches(), 2);
        assert_eq!(report.total_mismatches(), 4);
        assert!(report.to_string().contains("after_velocity"));
    }

    #[test]
    fn malformed_input_names_file_line_and_column() {
        let e = mc(&[RESET, &STEP.replace(",0,-1.0,", ",x,-1.0,")]).unwrap_err();
        match &e {
            ReplayError::Format {
                file, line, column, ..
            } => {
                assert_eq!(file, Path::new("mem.csv"));
                assert_eq!(*line, 3);
                assert_eq!(column.as_deref(), Some("action"));
            }
            other => panic!("{other}"),
        }
        assert!(
            e.to_string().starts_with("mem.csv:3: column `action`:"),
            "{e}"
        );

        let e = mc(&[RESET, &STEP.replace(",0,-1.0,", ",7,-1.0,")]).unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
        let e = mc(&[STEP]).unwrap_err();
        assert!(e.to_string().contains("without its reset row"), "{e}");
        let e = mc(&[RESET, &STEP.replacen("0,1,", "0,2,", 1)]).unwrap_err();
        assert!(e.to_string().contains("expected step 1"), "{e}");
        let e = mc(&[RESET, "0,1"]).unwrap_err();
        assert!(e.to_string().contains("mem.csv:3:"), "{e}");
        let e = mc(&[&RESET.replace(",200,", ",200,nips,").replace("default,", "")]).unwrap_err();
        assert!(e.to_string().contains("column `variant`"), "{e}");
        let e = mc(&[&RESET.replacen("0,0,0,", "0,0,,", 1)]).unwrap_err();
        assert!(e.to_string().contains("OS entropy"), "{e}");
        let e = mc(&[&RESET.replacen("0,0,0,", "0,0,-3,", 1)]).unwrap_err();
        assert!(e.to_string().contains("column `reset_seed`"), "{e}");
        let e = replay_classic_text("h.csv", "episode,step\n0,0").unwrap_err();
        assert!(e.to_string().starts_with("h.csv:1:"), "{e}");
        let e = replay_classic_text("e.csv", " \n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.csv: the file is empty (expected a golden trajectory, CSV)"
        );
        let e = replay_classic(Path::new("/nonexistent/x.csv")).unwrap_err();
        assert!(matches!(e, ReplayError::Io { .. }));
        assert!(
            e.to_string()
                .starts_with("/nonexistent/x.csv: cannot read: "),
            "{e}"
        );
    }

    #[test]
    fn reference_dir_is_found() {
        let dir = classic_reference_dir().unwrap();
        assert!(dir.join("SPEC.md").is_file(), "{}", dir.display());
    }
}
