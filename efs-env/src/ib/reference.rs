//! Replay of golden Industrial Benchmark trajectories (the CSV format of
//! `tests/reference/golden/industrial_benchmark/`, see its README).
//!
//! A trajectory file has a header line naming its columns (matched by name; their order
//! and any extra columns do not matter) and one row per step: row `step = 0` is the state
//! after construction, row `t ≥ 1` the action, the draws and the state of step t. The
//! replay builds the simulator with the file's setpoint and mode, feeds each row's
//! recorded draws ([`IbRecordedDraws`]) and actions, and compares every state column
//! ([`STATE_NAMES`]) with the recording.
//!
//! The setpoint and the stationary flag come from, in order of precedence: the
//! overrides in [`IbReplayOptions`]; the entry for the file in a `manifest.json` beside
//! it (fields `file`, `setpoint`, `stationary_setpoint`); the file itself (stationary iff
//! row 0 has `sp_step = 0`; the setpoint is row 0's `p`, less the rate `sp_rate` in
//! non-stationary mode).

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use super::{
    IbDrawError, IbDrawRecord, IbRecordedDraws, IbSeqDraws, IbSim, STATE_DIM, STATE_NAMES,
    discrete_deltas,
};

/// Errors of reading a trajectory or its parameters. Every variant names the file; value
/// errors also name the line (1 = header) and the column.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IbRefError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file has no header line.
    #[error("{file}: the file is empty (no header line)")]
    Empty {
        /// The file.
        file: String,
    },
    /// A required column is missing from the header.
    #[error("{file}:1: missing column `{column}`")]
    MissingColumn {
        /// The file.
        file: String,
        /// The missing column.
        column: &'static str,
    },
    /// A column name occurs twice in the header.
    #[error("{file}:1: column `{column}` occurs more than once")]
    DuplicateColumn {
        /// The file.
        file: String,
        /// The repeated column.
        column: String,
    },
    /// A row has a different number of fields than the header.
    #[error("{file}:{line}: expected {expected} fields (as in the header), found {found}")]
    FieldCount {
        /// The file.
        file: String,
        /// The 1-based line.
        line: usize,
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
    },
    /// A field does not hold a valid value for its column.
    #[error("{file}:{line}: column `{column}`: {message} (found `{value}`)")]
    Value {
        /// The file.
        file: String,
        /// The 1-based line.
        line: usize,
        /// The column.
        column: &'static str,
        /// The field as written.
        value: String,
        /// What is wrong with it.
        message: String,
    },
    /// The file has a header but no data rows.
    #[error("{file}: no data rows")]
    NoRows {
        /// The file.
        file: String,
    },
    /// The manifest exists but cannot be used.
    #[error("{file}: manifest {manifest}: {message}")]
    Manifest {
        /// The trajectory file.
        file: String,
        /// The manifest file.
        manifest: String,
        /// What is wrong.
        message: String,
    },
    /// The replay parameters cannot be determined or are invalid.
    #[error("{file}: {message}")]
    Params {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// One row of a trajectory file.
#[derive(Debug, Clone, PartialEq)]
pub struct IbRow {
    /// The 1-based line of the row in the file.
    pub line: usize,
    /// The `step` column (equal to the row's position, 0 first).
    pub step: u64,
    /// The `action_index` column (−1 for continuous actions and row 0), if the file has it.
    pub action_index: Option<i64>,
    /// The action `(a_v, a_g, a_h)` as passed in, before clipping.
    pub action: [f64; 3],
    /// The draws of this step.
    pub draws: IbDrawRecord,
    /// The recorded state after the step, in the order of [`STATE_NAMES`].
    pub state: [f64; STATE_DIM],
}

/// A parsed trajectory file.
#[derive(Debug, Clone, PartialEq)]
pub struct IbTrajectory {
    /// The file name used in messages.
    pub file: String,
    /// The rows, row `step = 0` first.
    pub rows: Vec<IbRow>,
}

const STEP: &str = "step";
const ACTION_INDEX: &str = "action_index";
const ACTION_COLUMNS: [&str; 3] = ["a_v", "a_g", "a_h"];
const DRAW_COLUMNS: [&str; 15] = [
    "d_exp_g",
    "d_exp_v",
    "d_unif_g",
    "d_unif_v",
    "d_bern_g",
    "d_bern_v",
    "d_alpha_drawn",
    "d_alpha_normal",
    "d_cons_normal",
    "d_sp_newseq",
    "d_sp_len",
    "d_sp_u_rate",
    "d_sp_u_zero",
    "d_sp_flip_drawn",
    "d_sp_flip_u",
];

/// Reads one data line; knows the column positions.
struct RowReader<'a> {
    file: &'a str,
    line: usize,
    fields: Vec<&'a str>,
    index: &'a HashMap<&'static str, usize>,
}

impl RowReader<'_> {
    fn raw(&self, column: &'static str) -> &str {
        // Every looked-up column was checked to be in the header.
        self.index
            .get(column)
            .and_then(|&i| self.fields.get(i))
            .copied()
            .unwrap_or("")
    }

    fn error(&self, column: &'static str, message: impl Into<String>) -> IbRefError {
        IbRefError::Value {
            file: self.file.to_string(),
            line: self.line,
            column,
            value: self.raw(column).to_string(),
            message: message.into(),
        }
    }

    fn float(&self, column: &'static str) -> Result<f64, IbRefError> {
        self.raw(column)
            .parse::<f64>()
            .map_err(|_| self.error(column, "not a number"))
    }

    fn finite(&self, column: &'static str) -> Result<f64, IbRefError> {
        let x = self.float(column)?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.error(column, "expected a finite number"))
        }
    }

    fn int(&self, column: &'static str) -> Result<i64, IbRefError> {
        self.raw(column)
            .parse::<i64>()
            .map_err(|_| self.error(column, "not an integer"))
    }

    fn flag(&self, column: &'static str) -> Result<bool, IbRefError> {
        match self.int(column)? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(self.error(column, "expected 0 or 1")),
        }
    }

    /// A conditional draw: the value of `column` if `flag_column` is 1 (then it must be
    /// finite), else `None` (the value, normally `nan`, is ignored).
    fn conditional(
        &self,
        flag_column: &'static str,
        column: &'static str,
    ) -> Result<Option<f64>, IbRefError> {
        if self.flag(flag_column)? {
            let x = self.float(column)?;
            if x.is_finite() {
                Ok(Some(x))
            } else {
                Err(self.error(
                    column,
                    format!("`{flag_column}` = 1 but the draw is not a finite number"),
                ))
            }
        } else {
            Ok(None)
        }
    }

    fn draws(&self) -> Result<IbDrawRecord, IbRefError> {
        let sp_newseq = if self.flag("d_sp_newseq")? {
            let len = self.int("d_sp_len")?;
            if !(1..=99).contains(&len) {
                return Err(self.error("d_sp_len", "`d_sp_newseq` = 1 needs a length in 1..=99"));
            }
            let u_rate = self.finite("d_sp_u_rate")?;
            let u_zero = self.finite("d_sp_u_zero")?;
            Some(IbSeqDraws {
                len: len as u32,
                u_rate,
                u_zero,
            })
        } else {
            None
        };
        Ok(IbDrawRecord {
            sp_newseq,
            sp_flip_u: self.conditional("d_sp_flip_drawn", "d_sp_flip_u")?,
            exp_g: self.finite("d_exp_g")?,
            exp_v: self.finite("d_exp_v")?,
            unif_g: self.finite("d_unif_g")?,
            unif_v: self.finite("d_unif_v")?,
            bern_g: self.flag("d_bern_g")?,
            bern_v: self.flag("d_bern_v")?,
            alpha_normal: self.conditional("d_alpha_drawn", "d_alpha_normal")?,
            cons_normal: self.finite("d_cons_normal")?,
        })
    }
}

/// Parses a trajectory from CSV text; `file` names it in error messages.
pub fn parse_trajectory(text: &str, file: &str) -> Result<IbTrajectory, IbRefError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)));
    let (_, header) = lines.next().ok_or_else(|| IbRefError::Empty {
        file: file.to_string(),
    })?;
    let header = header.strip_prefix('\u{feff}').unwrap_or(header);
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index: HashMap<&'static str, usize> = HashMap::new();
    let required = std::iter::once(STEP)
        .chain(ACTION_COLUMNS)
        .chain(DRAW_COLUMNS)
        .chain(STATE_NAMES);
    for column in required.chain(std::iter::once(ACTION_INDEX)) {
        let mut hits = names.iter().enumerate().filter(|(_, n)| **n == column);
        match (hits.next(), hits.next()) {
            (Some((i, _)), None) => {
                index.insert(column, i);
            }
            (Some(_), Some(_)) => {
                return Err(IbRefError::DuplicateColumn {
                    file: file.to_string(),
                    column: column.to_string(),
                });
            }
            (None, _) if column == ACTION_INDEX => {}
            (None, _) => {
                return Err(IbRefError::MissingColumn {
                    file: file.to_string(),
                    column,
                });
            }
        }
    }
    let has_action_index = index.contains_key(ACTION_INDEX);

    // Trailing empty lines are allowed; an empty line inside the data is not.
    let body: Vec<(usize, &str)> = lines.collect();
    let last = body
        .iter()
        .rposition(|(_, l)| !l.trim().is_empty())
        .map_or(0, |i| i + 1);
    let mut rows = Vec::with_capacity(last);
    for &(line, text) in &body[..last] {
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(IbRefError::FieldCount {
                file: file.to_string(),
                line,
                expected: names.len(),
                found: fields.len(),
            });
        }
        let r = RowReader {
            file,
            line,
            fields,
            index: &index,
        };
        let step = r.int(STEP)?;
        if step != rows.len() as i64 {
            return Err(r.error(
                STEP,
                format!("expected step {} (rows are consecutive from 0)", rows.len()),
            ));
        }
        let action_index = if has_action_index {
            let a = r.int(ACTION_INDEX)?;
            if !(-1..=26).contains(&a) {
                return Err(r.error(ACTION_INDEX, "expected −1 or a discrete action 0..=26"));
            }
            Some(a)
        } else {
            None
        };
        let mut action = [0.0; 3];
        for (a, column) in action.iter_mut().zip(ACTION_COLUMNS) {
            *a = r.float(column)?;
            if a.is_nan() {
                return Err(r.error(column, "the action is NaN"));
            }
        }
        let draws = r.draws()?;
        let mut state = [0.0; STATE_DIM];
        for (x, column) in state.iter_mut().zip(STATE_NAMES) {
            *x = r.float(column)?;
        }
        rows.push(IbRow {
            line,
            step: step as u64,
            action_index,
            action,
            draws,
            state,
        });
    }
    if rows.is_empty() {
        return Err(IbRefError::NoRows {
            file: file.to_string(),
        });
    }
    Ok(IbTrajectory {
        file: file.to_string(),
        rows,
    })
}

/// Reads and parses a trajectory file.
pub fn read_trajectory(path: &Path) -> Result<IbTrajectory, IbRefError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| IbRefError::Io {
        file: file.clone(),
        source,
    })?;
    parse_trajectory(&text, &file)
}

/// Overrides for [`replay_with`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IbReplayOptions {
    /// The setpoint p₀ given to the constructor (else from the manifest or the file).
    pub setpoint: Option<f64>,
    /// Stationary setpoint or not (else from the manifest or the file).
    pub stationary: Option<bool>,
    /// The manifest to look the file up in (default: `manifest.json` beside the file;
    /// a missing default manifest is not an error, a missing given one is).
    pub manifest: Option<PathBuf>,
}

/// Where a replay parameter came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IbParamSource {
    /// From [`IbReplayOptions`].
    Override,
    /// From the manifest entry of the file.
    Manifest,
    /// Derived from the file's rows.
    Derived,
}

impl fmt::Display for IbParamSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            IbParamSource::Override => "override",
            IbParamSource::Manifest => "manifest",
            IbParamSource::Derived => "derived from the file",
        })
    }
}

/// The simulator parameters a replay uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IbReplayParams {
    /// The setpoint p₀ given to the constructor.
    pub setpoint: f64,
    /// Stationary setpoint or not.
    pub stationary: bool,
    /// Where `setpoint` came from.
    pub setpoint_source: IbParamSource,
    /// Where `stationary` came from.
    pub stationary_source: IbParamSource,
}

/// The manifest entry of a file: (setpoint, stationary), each if present.
fn manifest_entry(
    traj_file: &str,
    file_name: &str,
    manifest: &Path,
) -> Result<(Option<f64>, Option<bool>), IbRefError> {
    let err = |message: String| IbRefError::Manifest {
        file: traj_file.to_string(),
        manifest: manifest.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(manifest).map_err(|e| err(format!("cannot read: {e}")))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| err(format!("invalid JSON: {e}")))?;
    let files = json
        .get("files")
        .and_then(|f| f.as_array())
        .ok_or_else(|| err("no `files` array".into()))?;
    let Some(entry) = files
        .iter()
        .find(|e| e.get("file").and_then(|f| f.as_str()) == Some(file_name))
    else {
        return Ok((None, None));
    };
    let setpoint = match entry.get("setpoint") {
        None => None,
        Some(v) => Some(
            v.as_f64()
                .ok_or_else(|| err(format!("`setpoint` of `{file_name}` is not a number")))?,
        ),
    };
    let stationary = match entry.get("stationary_setpoint") {
        None => None,
        Some(v) => Some(v.as_bool().ok_or_else(|| {
            err(format!(
                "`stationary_setpoint` of `{file_name}` is not a boolean"
            ))
        })?),
    };
    Ok((setpoint, stationary))
}

/// Row 0 of a trajectory.
fn first_row(traj: &IbTrajectory) -> Result<&IbRow, IbRefError> {
    traj.rows.first().ok_or_else(|| IbRefError::NoRows {
        file: traj.file.clone(),
    })
}

/// The stationary flag implied by the file: the constructor sets k = 0 and only the
/// non-stationary step increments it, so row 0 has `sp_step` 0 (stationary) or 1.
pub fn derive_stationary(traj: &IbTrajectory) -> Result<bool, IbRefError> {
    let k = first_row(traj)?.state[31];
    if k == 0.0 {
        Ok(true)
    } else if k == 1.0 {
        Ok(false)
    } else {
        Err(IbRefError::Params {
            file: traj.file.clone(),
            message: format!(
                "cannot derive the setpoint mode: row 0 has sp_step = {k} (expected 0 or 1); \
                 give it explicitly"
            ),
        })
    }
}

/// The constructor's setpoint p₀ implied by the file. Stationary: row 0's `p`.
/// Non-stationary: the p₀ ∈ [0, 100] with `clip(p₀ + sp_rate, 0, 100)` = row 0's `p`
/// (trying the nearest integer to `p − sp_rate` first, then that difference and its
/// neighbours); fails when the first step hit a bound, where p₀ is ambiguous.
pub fn derive_setpoint(traj: &IbTrajectory, stationary: bool) -> Result<f64, IbRefError> {
    let row0 = first_row(traj)?;
    let p = row0.state[0];
    let fail = |message: String| IbRefError::Params {
        file: traj.file.clone(),
        message,
    };
    if stationary {
        return if (0.0..=100.0).contains(&p) {
            Ok(p)
        } else {
            Err(fail(format!("row 0 has p = {p}, outside [0, 100]")))
        };
    }
    if row0.draws.sp_flip_u.is_some() {
        return Err(fail(
            "cannot derive the setpoint: the first step hit a setpoint bound; give it explicitly"
                .into(),
        ));
    }
    let r = row0.state[30];
    let d = p - r;
    // d and its two neighbours in magnitude (bit patterns ±1; d is finite).
    let (below, above) = if d == 0.0 {
        (d, d)
    } else {
        let b = d.to_bits();
        (f64::from_bits(b - 1), f64::from_bits(b + 1))
    };
    let candidates = [d.round(), d, below, above];
    candidates
        .into_iter()
        .find(|&c| (0.0..=100.0).contains(&c) && c + r == p)
        .ok_or_else(|| {
            fail(format!(
                "cannot derive the setpoint from row 0 (p = {p}, sp_rate = {r}); give it explicitly"
            ))
        })
}

/// Determines the replay parameters of `traj` read from `path` (precedence: overrides,
/// manifest, the file's rows).
pub fn resolve_params(
    path: &Path,
    traj: &IbTrajectory,
    opts: &IbReplayOptions,
) -> Result<IbReplayParams, IbRefError> {
    let (mut setpoint, mut stationary) = (
        opts.setpoint.map(|p| (p, IbParamSource::Override)),
        opts.stationary.map(|s| (s, IbParamSource::Override)),
    );
    if setpoint.is_none() || stationary.is_none() {
        let manifest = match &opts.manifest {
            Some(m) => Some(m.clone()),
            None => {
                let m = path.with_file_name("manifest.json");
                m.is_file().then_some(m)
            }
        };
        if let (Some(manifest), Some(name)) = (manifest, path.file_name().and_then(|n| n.to_str()))
        {
            let (p, s) = manifest_entry(&traj.file, name, &manifest)?;
            setpoint = setpoint.or(p.map(|p| (p, IbParamSource::Manifest)));
            stationary = stationary.or(s.map(|s| (s, IbParamSource::Manifest)));
        }
    }
    let (stationary, stationary_source) = match stationary {
        Some(s) => s,
        None => (derive_stationary(traj)?, IbParamSource::Derived),
    };
    let (setpoint, setpoint_source) = match setpoint {
        Some(p) => p,
        None => (derive_setpoint(traj, stationary)?, IbParamSource::Derived),
    };
    if !(0.0..=100.0).contains(&setpoint) {
        return Err(IbRefError::Params {
            file: traj.file.clone(),
            message: format!("setpoint {setpoint} is outside [0, 100]"),
        });
    }
    Ok(IbReplayParams {
        setpoint,
        stationary,
        setpoint_source,
        stationary_source,
    })
}

/// The deviations of one state column between the replay and the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct IbColumnDeviation {
    /// The column (one of [`STATE_NAMES`]).
    pub column: &'static str,
    /// The largest `|replayed − recorded|` (∞ if one side is NaN and the other not).
    pub max_abs: f64,
    /// The largest `|replayed − recorded| / max(|replayed|, |recorded|)` (0 where both are
    /// equal).
    pub max_rel: f64,
    /// The number of rows whose values differ (−0.0 and 0.0 count as equal, as do two
    /// NaNs).
    pub differing: usize,
    /// The first step whose value differs.
    pub first_differing_step: Option<u64>,
}

/// A replay that stopped because the simulator's draw requests did not match a row.
#[derive(Debug, Clone, PartialEq)]
pub struct IbDrawFailure {
    /// The 1-based line of the row.
    pub line: usize,
    /// The step of the row.
    pub step: u64,
    /// The mismatch.
    pub error: IbDrawError,
}

/// The result of replaying one trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct IbReplayReport {
    /// The file.
    pub file: String,
    /// The parameters used.
    pub params: IbReplayParams,
    /// Rows in the file.
    pub rows: usize,
    /// Rows whose state was compared (all of them unless the replay stopped).
    pub rows_compared: usize,
    /// State values compared (`rows_compared` × 33).
    pub values_compared: usize,
    /// Per state column, in the order of [`STATE_NAMES`].
    pub columns: Vec<IbColumnDeviation>,
    /// Set when a row's draws did not match the simulator's requests; the replay stops
    /// at that row (compared if the step completed, i.e. for an unconsumed draw).
    pub draw_failure: Option<IbDrawFailure>,
    /// Rows t ≥ 1 whose `action_index` (0..=26) does not map to their `a_v, a_g, a_h`.
    pub action_index_mismatches: usize,
    /// Conditional N(2.4, 0.4²) draws replayed (`d_alpha_drawn` = 1).
    pub alpha_draws: usize,
    /// New setpoint sequences replayed in rows t ≥ 1 (`d_sp_newseq` = 1).
    pub new_sequences: usize,
    /// Setpoint flip draws replayed (`d_sp_flip_drawn` = 1).
    pub flip_draws: usize,
    /// Σ cost over the replayed rows t ≥ 1.
    pub replayed_sum_cost: f64,
    /// Σ `cost` recorded over the same rows.
    pub recorded_sum_cost: f64,
}

impl IbReplayReport {
    /// The total number of differing values over all columns.
    pub fn differing_values(&self) -> usize {
        self.columns.iter().map(|c| c.differing).sum()
    }

    /// True iff every row replayed with matching draws and every value is identical.
    pub fn is_exact(&self) -> bool {
        self.draw_failure.is_none()
            && self.rows_compared == self.rows
            && self.differing_values() == 0
            && self.action_index_mismatches == 0
    }
}

impl fmt::Display for IbReplayReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = &self.params;
        writeln!(
            f,
            "{}: setpoint {} ({}), {} ({})",
            self.file,
            p.setpoint,
            p.setpoint_source,
            if p.stationary {
                "stationary"
            } else {
                "non-stationary"
            },
            p.stationary_source
        )?;
        writeln!(
            f,
            "  {} of {} rows compared, {} values, {} differing; {} alpha draws, {} new setpoint \
             sequences, {} flip draws; sum cost replayed {} recorded {}",
            self.rows_compared,
            self.rows,
            self.values_compared,
            self.differing_values(),
            self.alpha_draws,
            self.new_sequences,
            self.flip_draws,
            self.replayed_sum_cost,
            self.recorded_sum_cost
        )?;
        if self.action_index_mismatches > 0 {
            writeln!(
                f,
                "  {} rows whose action_index does not match a_v, a_g, a_h",
                self.action_index_mismatches
            )?;
        }
        if let Some(d) = &self.draw_failure {
            writeln!(
                f,
                "  replay stopped at line {} (step {}): {}",
                d.line, d.step, d.error
            )?;
        }
        for c in self.columns.iter().filter(|c| c.differing > 0) {
            writeln!(
                f,
                "  {}: {} differing (first at step {}), max abs {:e}, max rel {:e}",
                c.column,
                c.differing,
                c.first_differing_step.unwrap_or(0),
                c.max_abs,
                c.max_rel
            )?;
        }
        Ok(())
    }
}

/// Replays a parsed trajectory with the given parameters (README "How to use the files
/// in tests"): row 0's draws build the simulator, each later row's draws and action drive
/// one step, and every state column is compared after each row.
pub fn replay_trajectory(traj: &IbTrajectory, params: &IbReplayParams) -> IbReplayReport {
    let mut columns: Vec<IbColumnDeviation> = STATE_NAMES
        .iter()
        .map(|&column| IbColumnDeviation {
            column,
            max_abs: 0.0,
            max_rel: 0.0,
            differing: 0,
            first_differing_step: None,
        })
        .collect();
    let mut report = IbReplayReport {
        file: traj.file.clone(),
        params: *params,
        rows: traj.rows.len(),
        rows_compared: 0,
        values_compared: 0,
        columns: Vec::new(),
        draw_failure: None,
        action_index_mismatches: 0,
        alpha_draws: 0,
        new_sequences: 0,
        flip_draws: 0,
        replayed_sum_cost: 0.0,
        recorded_sum_cost: 0.0,
    };
    let mut sim: Option<IbSim> = None;
    for row in &traj.rows {
        let mut draws = IbRecordedDraws::new(&row.draws);
        let stepped = match sim.as_mut() {
            None => IbSim::new(params.setpoint, params.stationary, &mut draws).map(|s| {
                sim = Some(s);
            }),
            Some(s) => s.step(row.action, &mut draws),
        };
        let failure = |error| IbDrawFailure {
            line: row.line,
            step: row.step,
            error,
        };
        if let Err(e) = stepped {
            report.draw_failure = Some(failure(e));
            break;
        }
        let unconsumed = draws.finish().err();
        let Some(s) = sim.as_ref() else { break };
        let state = s.state().to_array();
        for ((dev, &x), &y) in columns.iter_mut().zip(&state).zip(&row.state) {
            if x == y || (x.is_nan() && y.is_nan()) {
                continue;
            }
            let abs = (x - y).abs();
            let abs = if abs.is_nan() { f64::INFINITY } else { abs };
            let rel = abs / x.abs().max(y.abs());
            dev.max_abs = dev.max_abs.max(abs);
            dev.max_rel = dev
                .max_rel
                .max(if rel.is_nan() { f64::INFINITY } else { rel });
            dev.differing += 1;
            dev.first_differing_step.get_or_insert(row.step);
        }
        report.rows_compared += 1;
        report.alpha_draws += usize::from(row.draws.alpha_normal.is_some());
        report.flip_draws += usize::from(row.draws.sp_flip_u.is_some());
        if row.step > 0 {
            report.new_sequences += usize::from(row.draws.sp_newseq.is_some());
            report.replayed_sum_cost += s.state().cost;
            report.recorded_sum_cost += row.state[6];
            if let Some(i) = row.action_index.filter(|&i| i >= 0) {
                if discrete_deltas(i as usize) != Some(row.action) {
                    report.action_index_mismatches += 1;
                }
            }
        }
        if let Some(e) = unconsumed {
            report.draw_failure = Some(failure(e));
            break;
        }
    }
    report.values_compared = report.rows_compared * STATE_DIM;
    report.columns = columns;
    report
}

/// Reads `path` and replays it with the parameters from its manifest or its rows.
pub fn replay(path: &Path) -> Result<IbReplayReport, IbRefError> {
    replay_with(path, &IbReplayOptions::default())
}

/// Reads `path` and replays it, with overrides for the parameters.
pub fn replay_with(path: &Path, opts: &IbReplayOptions) -> Result<IbReplayReport, IbRefError> {
    let traj = read_trajectory(path)?;
    let params = resolve_params(path, &traj, opts)?;
    Ok(replay_trajectory(&traj, &params))
}
