//! Behaviour datasets: what a teacher did, step by step, as CSV.
//!
//! # Format
//! A header, then one line per step:
//!
//! ```text
//! episode,step,<observation names>,action,score_<action name>...
//! ```
//!
//! Observation columns are named as the environment names them, `action` is the
//! environment's action index, and the optional `score_<action>` columns hold the teacher's
//! per-action scores (f32). Floats are written in the shortest form that reads back to the
//! same bits, so [`Dataset::to_csv`] → [`read_dataset`] is exact.
//!
//! # Continuous actions
//! An environment with continuous actions (a command of one value per action name, within
//! the environment's bounds) has a command column per action name instead of `action` and
//! the score columns:
//!
//! ```text
//! episode,step,<observation names>,<action names>
//! ```
//!
//! Each action-name column holds that component of the command (f64, written like the
//! observations), so [`Dataset::to_csv`] → [`read_continuous_dataset`] is exact too.
//!
//! # Users' own logs
//! [`read_dataset`] also reads logs written elsewhere: the observation columns and `action`
//! are enough (columns may come in any order; `episode` and `step` default to one episode
//! counted from 0; `reward`, `done`, `terminated`, `truncated` and `return` are ignored).
//! Every cell is checked and each problem is reported with its file line and column:
//! ragged rows, non-numeric or non-finite cells, actions out of range, unknown or missing
//! columns. Actions numbered differently from the environment are translated with an
//! [`ActionMap`]. [`read_continuous_dataset`] reads continuous logs the same way: the
//! observation and command columns are enough, and every command must be finite and within
//! its bounds ([`read_env_dataset`] picks the reader an environment needs).

use std::path::Path;

use efs_env::source::EnvSpec;
use efs_ir::policy::{Bound, PolicyFileError, ValidPolicy};
use sha2::{Digest as _, Sha256};

pub use crate::data::DataError;
use crate::data::parse_cell;

/// Translation of a log's action labels into environment actions.
///
/// Written `2,0,1` (label `i` → environment action `map[i]`, labels 0, 1, 2, ...) or as
/// explicit pairs `-1:0,0:1,1:2` (label → action), for logs that number actions −1/0/+1.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActionMap {
    pairs: Vec<(i64, u32)>,
}

/// Reads and validates a policy file, like [`efs_ir::policy::load_policy`] (an empty file is
/// called empty rather than a JSON syntax error), and also checks the data handling recorded
/// in its provenance: the action map must parse and name only
/// the policy's actions. The tools that read policies use this; the code generator alone
/// (which never reads provenance) does not need it.
pub fn load_policy(path: &Path) -> Result<ValidPolicy, PolicyFileError> {
    let bytes =
        std::fs::read(path).map_err(|e| PolicyFileError::new(path, format!("cannot read: {e}")))?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(PolicyFileError::new(
            path,
            "the file is empty (expected a policy, JSON)",
        ));
    }
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        PolicyFileError::new(path, format!("not UTF-8 text (byte {})", e.valid_up_to()))
    })?;
    let policy = efs_ir::policy::parse_policy(text, path)?;
    check_provenance(&policy).map_err(|message| PolicyFileError::new(path, message))?;
    Ok(policy)
}

/// Checks a policy's provenance action map (see [`load_policy`]).
pub fn check_provenance(policy: &ValidPolicy) -> Result<(), String> {
    if let Some(text) = &policy.policy().provenance.action_map {
        ActionMap::parse(text, policy.policy().actions.len()).map_err(|message| {
            format!("invalid policy: provenance action_map {text:?}: {message}")
        })?;
    }
    Ok(())
}

impl ActionMap {
    /// Parses `2,0,1` or `-1:0,0:1,1:2` and checks every target is below `n_actions`
    /// and no label appears twice.
    pub fn parse(text: &str, n_actions: usize) -> Result<ActionMap, String> {
        let mut pairs: Vec<(i64, u32)> = Vec::new();
        for (i, item) in text.split(',').enumerate() {
            let item = item.trim();
            let (label, action) = match item.split_once(':') {
                Some((l, a)) => (l.trim(), a.trim()),
                None => ("", item),
            };
            let label: i64 = if label.is_empty() {
                i as i64
            } else {
                label.parse().map_err(|_| {
                    format!(
                        "action map item {}: label {label:?} is not an integer",
                        i + 1
                    )
                })?
            };
            let action: u32 = action.parse().map_err(|_| {
                format!(
                    "action map item {}: action {action:?} is not a non-negative integer",
                    i + 1
                )
            })?;
            if action as usize >= n_actions {
                return Err(format!(
                    "action map item {}: action {action} is out of range (the environment has {n_actions} actions)",
                    i + 1
                ));
            }
            if pairs.iter().any(|&(l, _)| l == label) {
                return Err(format!("action map: label {label} appears twice"));
            }
            pairs.push((label, action));
        }
        Ok(ActionMap { pairs })
    }

    /// The environment action of a data label.
    pub fn get(&self, label: i64) -> Option<u32> {
        self.pairs
            .iter()
            .find(|&&(l, _)| l == label)
            .map(|&(_, a)| a)
    }

    /// The canonical spelling `label:action,...`, for provenance.
    pub fn to_spec(&self) -> String {
        self.pairs
            .iter()
            .map(|(l, a)| format!("{l}:{a}"))
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// One behaviour dataset, in row order.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Observation names (the environment's, in its order).
    pub obs_names: Vec<String>,
    /// Action names (the environment's, in its order); their count is the number of actions.
    pub action_names: Vec<String>,
    /// Episode number of each row.
    pub episodes: Vec<u32>,
    /// Step within the episode of each row.
    pub steps: Vec<u32>,
    /// Observations, row-major (`len() × obs_dim()`).
    pub obs: Vec<f64>,
    /// The action taken (environment numbering) of each row.
    pub actions: Vec<u32>,
    /// The teacher's scores, row-major (`len() × n_actions()`), when recorded.
    pub scores: Option<Vec<f32>>,
    /// For continuous actions, the command of each row, row-major (`len() × n_actions()`,
    /// one value per action name); `actions` and `scores` are then empty and `None`.
    pub commands: Option<Vec<f64>>,
}

/// Column names that [`read_dataset`] skips in users' logs.
pub const IGNORED_COLUMNS: &[&str] = &["reward", "done", "terminated", "truncated", "return"];

/// The score column of an action: `score_<name>`.
pub fn score_column(action_name: &str) -> String {
    format!("score_{action_name}")
}

impl Dataset {
    /// An empty dataset for an environment's names.
    pub fn new(obs_names: &[&str], action_names: &[&str], with_scores: bool) -> Dataset {
        Dataset {
            obs_names: obs_names.iter().map(|s| s.to_string()).collect(),
            action_names: action_names.iter().map(|s| s.to_string()).collect(),
            episodes: Vec::new(),
            steps: Vec::new(),
            obs: Vec::new(),
            actions: Vec::new(),
            scores: with_scores.then(Vec::new),
            commands: None,
        }
    }

    /// An empty dataset of continuous commands (one value per action name, see the module
    /// documentation).
    pub fn new_continuous(obs_names: &[&str], action_names: &[&str]) -> Dataset {
        Dataset {
            commands: Some(Vec::new()),
            ..Dataset::new(obs_names, action_names, false)
        }
    }

    /// Whether the rows hold continuous commands rather than discrete actions.
    pub fn is_continuous(&self) -> bool {
        self.commands.is_some()
    }

    /// Appends a row of a continuous dataset: `command` has one value per action name.
    #[track_caller]
    pub fn push_command(&mut self, episode: u32, step: u32, obs: &[f64], command: &[f64]) {
        assert_eq!(obs.len(), self.obs_dim(), "observation length");
        assert_eq!(command.len(), self.n_actions(), "command length");
        let Some(all) = &mut self.commands else {
            panic!("push_command on a dataset of discrete actions (use push)");
        };
        all.extend_from_slice(command);
        self.episodes.push(episode);
        self.steps.push(step);
        self.obs.extend_from_slice(obs);
    }

    /// Appends a row. `scores` must be given exactly when the dataset records scores.
    #[track_caller]
    pub fn push(
        &mut self,
        episode: u32,
        step: u32,
        obs: &[f64],
        action: u32,
        scores: Option<&[f32]>,
    ) {
        assert_eq!(obs.len(), self.obs_dim(), "observation length");
        assert!(
            !self.is_continuous(),
            "push on a dataset of continuous commands (use push_command)"
        );
        assert!((action as usize) < self.n_actions(), "action out of range");
        self.episodes.push(episode);
        self.steps.push(step);
        self.obs.extend_from_slice(obs);
        self.actions.push(action);
        match (&mut self.scores, scores) {
            (Some(all), Some(s)) => {
                assert_eq!(s.len(), self.action_names.len(), "score count");
                all.extend_from_slice(s);
            }
            (None, None) => {}
            _ => panic!("scores given for a dataset without scores or missing for one with"),
        }
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// The observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_names.len()
    }

    /// The number of actions (for continuous actions: the command's length).
    pub fn n_actions(&self) -> usize {
        self.action_names.len()
    }

    /// The number of distinct episodes.
    pub fn n_episodes(&self) -> usize {
        let mut e = self.episodes.clone();
        e.sort_unstable();
        e.dedup();
        e.len()
    }

    /// The observation of row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let d = self.obs_dim();
        &self.obs[i * d..(i + 1) * d]
    }

    /// The scores of row `i`, when recorded.
    pub fn row_scores(&self, i: usize) -> Option<&[f32]> {
        let a = self.n_actions();
        self.scores.as_ref().map(|s| &s[i * a..(i + 1) * a])
    }

    /// The command of row `i`, for continuous actions.
    pub fn row_command(&self, i: usize) -> Option<&[f64]> {
        let a = self.n_actions();
        self.commands.as_ref().map(|c| &c[i * a..(i + 1) * a])
    }

    /// Every command column (`n_actions()` vectors of `len()` values, component `j` of every
    /// row's command in column `j`), for continuous actions.
    pub fn command_columns(&self) -> Option<Vec<Vec<f64>>> {
        let commands = self.commands.as_ref()?;
        let a = self.n_actions();
        let mut cols = vec![Vec::with_capacity(self.len()); a];
        for row in commands.chunks_exact(a.max(1)) {
            for (c, &x) in cols.iter_mut().zip(row) {
                c.push(x);
            }
        }
        Some(cols)
    }

    /// Observation component `j` of every row.
    pub fn column(&self, j: usize) -> Vec<f64> {
        let d = self.obs_dim();
        self.obs.iter().skip(j).step_by(d).copied().collect()
    }

    /// Every observation column (`obs_dim()` vectors of `len()` values): the layout the
    /// batch evaluator takes.
    pub fn columns(&self) -> Vec<Vec<f64>> {
        let d = self.obs_dim();
        let mut cols = vec![Vec::with_capacity(self.len()); d];
        for row in self.obs.chunks_exact(d.max(1)) {
            for (c, &x) in cols.iter_mut().zip(row) {
                c.push(x);
            }
        }
        cols
    }

    /// The dataset as EFS reads it: its observation columns, actions and episodes, and for
    /// continuous data its commands with `spec`'s bounds.
    pub fn recording(&self, spec: &EnvSpec) -> crate::efs::Recording {
        let commands = self
            .command_columns()
            .zip(env_bounds(spec))
            .map(|(columns, bounds)| crate::efs::RecordedCommands { columns, bounds });
        crate::efs::Recording {
            columns: self.columns(),
            actions: self.actions.clone(),
            episodes: self.episodes.clone(),
            n_actions: self.n_actions(),
            commands,
        }
    }

    /// The header line's column names.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["episode".to_string(), "step".to_string()];
        h.extend(self.obs_names.iter().cloned());
        if self.is_continuous() {
            h.extend(self.action_names.iter().cloned());
            return h;
        }
        h.push("action".into());
        if self.scores.is_some() {
            h.extend(self.action_names.iter().map(|a| score_column(a)));
        }
        h
    }

    /// The dataset as CSV text (the canonical form behind [`Dataset::digest`]).
    pub fn to_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut s =
            String::with_capacity(self.len() * (16 + 24 * (self.obs_dim() + self.n_actions())));
        s.push_str(&self.header().join(","));
        s.push('\n');
        for i in 0..self.len() {
            let _ = write!(s, "{},{}", self.episodes[i], self.steps[i]);
            for x in self.row(i) {
                let _ = write!(s, ",{x:?}");
            }
            if let Some(command) = self.row_command(i) {
                for x in command {
                    let _ = write!(s, ",{x:?}");
                }
                s.push('\n');
                continue;
            }
            let _ = write!(s, ",{}", self.actions[i]);
            if let Some(sc) = self.row_scores(i) {
                for x in sc {
                    let _ = write!(s, ",{x:?}");
                }
            }
            s.push('\n');
        }
        s
    }

    /// SHA-256 (lowercase hex) of [`Dataset::to_csv`]: the same rows give the same digest
    /// whatever file they were read from.
    pub fn digest(&self) -> String {
        Sha256::digest(self.to_csv().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Writes the dataset to `path` atomically (see [`write_atomic`]).
    pub fn write(&self, path: &Path) -> Result<(), DataError> {
        write_atomic(path, self.to_csv().as_bytes()).map_err(|e| DataError {
            path: path.display().to_string(),
            line: None,
            column: None,
            message: format!("cannot write: {e}"),
        })
    }
}

/// Writes a file atomically (temporary file in the same directory, then rename).
pub use crate::json::write_atomic;

/// Reads a behaviour dataset (or a user's log) for an environment with observations
/// `obs_names` and actions `action_names`. `action_map` translates the `action` column's
/// labels; without it, labels must be environment actions `0..n_actions`.
pub fn read_dataset(
    path: &Path,
    obs_names: &[&str],
    action_names: &[&str],
    action_map: Option<&ActionMap>,
) -> Result<Dataset, DataError> {
    let text = read_bytes(path)?;
    parse_dataset(
        &text,
        &path.display().to_string(),
        obs_names,
        action_names,
        action_map,
    )
}

/// Reads a dataset (or a user's log) of continuous commands: the observation columns
/// `obs_names` and one command column per name of `action_names`, whose values must lie
/// within `bounds` (one per action name, in order); see the module documentation.
pub fn read_continuous_dataset(
    path: &Path,
    obs_names: &[&str],
    action_names: &[&str],
    bounds: &[Bound],
) -> Result<Dataset, DataError> {
    let text = read_bytes(path)?;
    parse_continuous_dataset(
        &text,
        &path.display().to_string(),
        obs_names,
        action_names,
        bounds,
    )
}

/// The dataset reader an environment needs: [`read_continuous_dataset`] with the
/// environment's bounds for continuous actions, else [`read_dataset`]. An action map is
/// refused for continuous actions (there are no labels to translate).
pub fn read_env_dataset(
    path: &Path,
    spec: &EnvSpec,
    action_map: Option<&ActionMap>,
) -> Result<Dataset, DataError> {
    let (obs, actions) = (spec.obs_refs(), spec.action_refs());
    let Some(bounds) = env_bounds(spec) else {
        return read_dataset(path, &obs, &actions, action_map);
    };
    if let Some(m) = action_map {
        return Err(Origin(&path.display().to_string()).err(
            None,
            None,
            format!(
                "an action map ({}) translates discrete action labels, but `{}` has continuous \
                 actions ({}): its data has a command column per action instead",
                m.to_spec(),
                spec.id,
                actions.join(", ")
            ),
        ));
    }
    read_continuous_dataset(path, &obs, &actions, &bounds)
}

/// The command bounds of an environment with continuous actions, as [`Bound`]s (`None` for
/// discrete actions): what [`read_continuous_dataset`] checks its data against.
pub fn env_bounds(spec: &EnvSpec) -> Option<Vec<Bound>> {
    spec.action_bounds
        .as_ref()
        .map(|b| b.iter().map(|&b| Bound::from(b)).collect())
}

/// The bytes of `path`, or a [`DataError`] naming it.
fn read_bytes(path: &Path) -> Result<Vec<u8>, DataError> {
    std::fs::read(path).map_err(|e| DataError {
        path: path.display().to_string(),
        line: None,
        column: None,
        message: format!("cannot read: {e}"),
    })
}

/// [`read_dataset`] on bytes already in memory; `origin` names them in messages.
pub fn parse_dataset(
    text: &[u8],
    origin: &str,
    obs_names: &[&str],
    action_names: &[&str],
    action_map: Option<&ActionMap>,
) -> Result<Dataset, DataError> {
    parse_any(
        text,
        Origin(origin),
        obs_names,
        action_names,
        Actions::Discrete(action_map),
    )
}

/// [`read_continuous_dataset`] on bytes already in memory; `origin` names them in messages.
///
/// # Panics
/// If `bounds` does not have one bound per action name.
pub fn parse_continuous_dataset(
    text: &[u8],
    origin: &str,
    obs_names: &[&str],
    action_names: &[&str],
    bounds: &[Bound],
) -> Result<Dataset, DataError> {
    assert_eq!(bounds.len(), action_names.len(), "one bound per action");
    parse_any(
        text,
        Origin(origin),
        obs_names,
        action_names,
        Actions::Continuous(bounds),
    )
}

/// What the action columns of a dataset hold.
#[derive(Clone, Copy)]
enum Actions<'a> {
    /// An `action` column of labels (translated by the map, if any) and optional scores.
    Discrete(Option<&'a ActionMap>),
    /// One command column per action name, each within its bound.
    Continuous(&'a [Bound]),
}

/// The reader behind [`parse_dataset`] and [`parse_continuous_dataset`].
fn parse_any(
    text: &[u8],
    origin: Origin<'_>,
    obs_names: &[&str],
    action_names: &[&str],
    kind: Actions<'_>,
) -> Result<Dataset, DataError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text);
    let mut records = reader.records();
    let header = match records.next() {
        None => return Err(origin.err(None, None, "the file is empty".into())),
        Some(r) => r.map_err(|e| origin.csv_err(&e))?,
    };
    let header: Vec<String> = header.iter().map(str::to_string).collect();
    let continuous = matches!(kind, Actions::Continuous(_));
    let layout = Layout::resolve(header, obs_names, action_names, continuous, origin)?;
    let mut rows = RowReader {
        layout: &layout,
        origin,
        kind,
        n_actions: action_names.len(),
        obs: Vec::with_capacity(layout.obs.len()),
        scores: Vec::with_capacity(layout.scores.len()),
        command: Vec::with_capacity(layout.commands.len()),
        auto_step: 0,
    };
    let mut ds = if continuous {
        Dataset::new_continuous(obs_names, action_names)
    } else {
        Dataset::new(obs_names, action_names, !layout.scores.is_empty())
    };
    for record in records {
        let record = record.map_err(|e| origin.csv_err(&e))?;
        if record.len() == 1 && record[0].is_empty() {
            continue; // a blank line
        }
        let (episode, step, action) = rows.parse(&record)?;
        if continuous {
            ds.push_command(episode, step, &rows.obs, &rows.command);
        } else {
            ds.push(
                episode,
                step,
                &rows.obs,
                action,
                (!layout.scores.is_empty()).then_some(rows.scores.as_slice()),
            );
        }
    }
    if ds.is_empty() {
        return Err(origin.err(None, None, "no data rows after the header".into()));
    }
    Ok(ds)
}

/// The name of the parsed input, for [`DataError`]s.
#[derive(Clone, Copy)]
struct Origin<'a>(&'a str);

impl Origin<'_> {
    fn err(self, line: Option<u64>, column: Option<&str>, message: String) -> DataError {
        DataError {
            path: self.0.to_string(),
            line,
            column: column.map(str::to_string),
            message,
        }
    }

    /// A CSV syntax or I/O error, at its line when the reader knows it.
    fn csv_err(self, e: &csv::Error) -> DataError {
        self.err(e.position().map(|p| p.line()), None, e.to_string())
    }
}

/// Where the columns the reader needs sit in the header (indices into it).
struct Layout {
    header: Vec<String>,
    /// One per environment observation, in the environment's order.
    obs: Vec<usize>,
    /// One per action, in the environment's order, or empty without score columns.
    scores: Vec<usize>,
    /// Continuous actions: one per action name, in the environment's order (else empty).
    commands: Vec<usize>,
    /// The `action` column (discrete actions only).
    action: Option<usize>,
    episode: Option<usize>,
    step: Option<usize>,
}

impl Layout {
    /// Checks the header (present, no column twice, every column known, none missing,
    /// score columns all or none) and locates the columns. `continuous`: the actions are
    /// command columns named as the actions, with neither `action` nor score columns.
    fn resolve(
        header: Vec<String>,
        obs_names: &[&str],
        action_names: &[&str],
        continuous: bool,
        origin: Origin<'_>,
    ) -> Result<Layout, DataError> {
        if header.iter().all(|c| parse_cell(c).is_some()) {
            let actions = if continuous {
                action_names.join(", ")
            } else {
                "action".to_string()
            };
            return Err(origin.err(
                Some(1),
                None,
                format!(
                    "no header: the first line must name the columns (episode, step, {}, {actions})",
                    obs_names.join(", ")
                ),
            ));
        }
        for (c, h) in header.iter().enumerate() {
            if header[..c].contains(h) {
                return Err(origin.err(Some(1), Some(h), "the column appears twice".into()));
            }
        }
        let find = |name: &str| header.iter().position(|h| h == name);
        let obs: Vec<Option<usize>> = obs_names.iter().map(|n| find(n)).collect();
        if continuous {
            return Layout::continuous(header, obs_names, obs, action_names, origin);
        }
        let score_names: Vec<String> = action_names.iter().map(|a| score_column(a)).collect();
        let scores: Vec<Option<usize>> = score_names.iter().map(|n| find(n)).collect();
        let action = find("action");
        check_columns(&header, obs_names, &obs, &score_names, action, origin)?;
        let n_scores = scores.iter().filter(|c| c.is_some()).count();
        if n_scores != 0 && n_scores != scores.len() {
            let absent: Vec<&str> = score_names
                .iter()
                .zip(&scores)
                .filter(|(_, c)| c.is_none())
                .map(|(n, _)| n.as_str())
                .collect();
            return Err(origin.err(
                Some(1),
                None,
                format!("some score columns but not {}", absent.join(", ")),
            ));
        }
        Ok(Layout {
            obs: obs.into_iter().flatten().collect(),
            scores: scores.into_iter().flatten().collect(),
            commands: Vec::new(),
            action,
            episode: find("episode"),
            step: find("step"),
            header,
        })
    }

    /// [`Layout::resolve`] for continuous actions, once the observations are located:
    /// refuses an `action` column (the commands have a column per action name), unknown
    /// and missing columns.
    fn continuous(
        header: Vec<String>,
        obs_names: &[&str],
        obs: Vec<Option<usize>>,
        action_names: &[&str],
        origin: Origin<'_>,
    ) -> Result<Layout, DataError> {
        let find = |name: &str| header.iter().position(|h| h == name);
        let actions = action_names.join(", ");
        if find("action").is_some() && !action_names.contains(&"action") {
            return Err(origin.err(
                Some(1),
                Some("action"),
                format!(
                    "a log of continuous actions has no `action` column: the command goes in \
                     the column(s) {actions} (one number per action name, within its bounds)"
                ),
            ));
        }
        let commands: Vec<Option<usize>> = action_names.iter().map(|n| find(n)).collect();
        let known = |h: &str| {
            h == "episode"
                || h == "step"
                || obs_names.contains(&h)
                || action_names.contains(&h)
                || IGNORED_COLUMNS.contains(&h)
        };
        let unknown: Vec<&str> = header
            .iter()
            .map(String::as_str)
            .filter(|h| !known(h))
            .collect();
        let missing: Vec<&str> = obs_names
            .iter()
            .zip(&obs)
            .chain(action_names.iter().zip(&commands))
            .filter(|(_, c)| c.is_none())
            .map(|(n, _)| *n)
            .collect();
        if !unknown.is_empty() || !missing.is_empty() {
            let mut parts = Vec::new();
            if !missing.is_empty() {
                parts.push(format!("missing column(s) {}", missing.join(", ")));
            }
            if !unknown.is_empty() {
                parts.push(format!("unknown column(s) {}", unknown.join(", ")));
            }
            return Err(origin.err(
                Some(1),
                None,
                format!(
                    "{}; the environment's observations are {} and its command columns are {actions}",
                    parts.join("; "),
                    obs_names.join(", ")
                ),
            ));
        }
        Ok(Layout {
            obs: obs.into_iter().flatten().collect(),
            scores: Vec::new(),
            commands: commands.into_iter().flatten().collect(),
            action: None,
            episode: find("episode"),
            step: find("step"),
            header,
        })
    }
}

/// Refuses a header with unknown columns or without an observation or the action (one
/// message naming all of them).
fn check_columns(
    header: &[String],
    obs_names: &[&str],
    obs_cols: &[Option<usize>],
    score_names: &[String],
    action_col: Option<usize>,
    origin: Origin<'_>,
) -> Result<(), DataError> {
    let known = |h: &str| {
        h == "episode"
            || h == "step"
            || h == "action"
            || obs_names.contains(&h)
            || score_names.iter().any(|s| s == h)
            || IGNORED_COLUMNS.contains(&h)
    };
    let unknown: Vec<&str> = header
        .iter()
        .map(String::as_str)
        .filter(|h| !known(h))
        .collect();
    let missing: Vec<&str> = obs_names
        .iter()
        .zip(obs_cols)
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| *n)
        .chain(action_col.is_none().then_some("action"))
        .collect();
    if unknown.is_empty() && missing.is_empty() {
        return Ok(());
    }
    let mut parts = Vec::new();
    if !missing.is_empty() {
        parts.push(format!("missing column(s) {}", missing.join(", ")));
    }
    if !unknown.is_empty() {
        parts.push(format!("unknown column(s) {}", unknown.join(", ")));
    }
    Err(origin.err(
        Some(1),
        None,
        format!(
            "{}; the environment's observations are {} and the action column is `action`",
            parts.join("; "),
            obs_names.join(", ")
        ),
    ))
}

/// Parses data rows against a [`Layout`], into buffers reused from row to row.
struct RowReader<'a> {
    layout: &'a Layout,
    origin: Origin<'a>,
    kind: Actions<'a>,
    n_actions: usize,
    /// The last row's observation.
    obs: Vec<f64>,
    /// The last row's scores (empty without score columns).
    scores: Vec<f32>,
    /// The last row's command (continuous actions; else empty).
    command: Vec<f64>,
    /// The step of the next row when there is no `step` column.
    auto_step: u32,
}

impl RowReader<'_> {
    /// Parses one non-blank row into `obs`, `command` and `scores`; returns its episode,
    /// step and (environment) action (0 for continuous actions). Cells are checked in the
    /// order observations, action or commands, episode, step, scores, so the first bad one
    /// is reported.
    fn parse(&mut self, record: &csv::StringRecord) -> Result<(u32, u32, u32), DataError> {
        let line = record.position().map_or(0, |p| p.line());
        let width = self.layout.header.len();
        if record.len() != width {
            return Err(self.origin.err(
                Some(line),
                None,
                format!("{} cells, but the header has {width}", record.len()),
            ));
        }
        self.obs.clear();
        for &c in &self.layout.obs {
            self.obs.push(self.number(record, line, c)?);
        }
        let action = match (self.kind, self.layout.action) {
            (Actions::Discrete(map), Some(c)) => self.action(&record[c], line, map)?,
            (Actions::Continuous(bounds), _) => {
                self.command.clear();
                for (&c, b) in self.layout.commands.iter().zip(bounds) {
                    let v = self.number(record, line, c)?;
                    if !(b.low..=b.high).contains(&v) {
                        let cell = &record[c];
                        return Err(self.cell_err(
                            line,
                            c,
                            format!(
                                "the command {cell} is outside the bounds [{}, {}]",
                                b.low, b.high
                            ),
                        ));
                    }
                    self.command.push(v);
                }
                0
            }
            (Actions::Discrete(_), None) => unreachable!("a discrete layout has an action"),
        };
        let episode = match self.layout.episode {
            Some(c) => self.count(record, line, c)?,
            None => 0,
        };
        let step = match self.layout.step {
            Some(c) => self.count(record, line, c)?,
            None => self.auto_step,
        };
        self.auto_step = self.auto_step.saturating_add(1);
        self.scores.clear();
        for &c in &self.layout.scores {
            let cell = &record[c];
            let v = cell
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| self.cell_err(line, c, format!("not a finite number: {cell:?}")))?;
            self.scores.push(v);
        }
        Ok((episode, step, action))
    }

    /// An error in cell `c` of the row at `line`.
    fn cell_err(&self, line: u64, c: usize, message: String) -> DataError {
        self.origin
            .err(Some(line), Some(&self.layout.header[c]), message)
    }

    /// Cell `c` as a finite number.
    fn number(&self, record: &csv::StringRecord, line: u64, c: usize) -> Result<f64, DataError> {
        let cell = &record[c];
        let v = parse_cell(cell)
            .ok_or_else(|| self.cell_err(line, c, format!("not a number: {cell:?}")))?;
        if !v.is_finite() {
            return Err(self.cell_err(line, c, format!("not a finite number: {cell:?}")));
        }
        Ok(v)
    }

    /// Cell `c` as an episode or step number.
    fn count(&self, record: &csv::StringRecord, line: u64, c: usize) -> Result<u32, DataError> {
        let cell = &record[c];
        cell.parse::<u32>()
            .map_err(|_| self.cell_err(line, c, format!("not a non-negative integer: {cell:?}")))
    }

    /// The environment action of an `action` cell: its label through the action map, or
    /// the label itself when it is in range.
    fn action(
        &self,
        cell: &str,
        line: u64,
        action_map: Option<&ActionMap>,
    ) -> Result<u32, DataError> {
        let err = |message: String| self.origin.err(Some(line), Some("action"), message);
        let label: i64 = cell
            .parse()
            .map_err(|_| err(format!("not an integer action: {cell:?}")))?;
        match action_map {
            Some(m) => m.get(label).ok_or_else(|| {
                err(format!(
                    "label {label} is not in the action map ({})",
                    m.to_spec()
                ))
            }),
            None => {
                let n_actions = self.n_actions;
                if label < 0 || label as usize >= n_actions {
                    return Err(err(format!(
                        "action {label} is out of range: the environment has {n_actions} actions (0..{}); use --action-map to translate other labels",
                        n_actions - 1
                    )));
                }
                Ok(label as u32)
            }
        }
    }
}
