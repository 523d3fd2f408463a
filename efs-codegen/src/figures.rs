//! SVG figures for `efs-codegen reproduce`: box plots and line charts, plain data in, one SVG
//! file out.
//!
//! - [`box_plot`]: one box per group, e.g. the reward of every run per method in one environment
//!   (the paper's Fig. 7). Boxes follow Tukey: the box spans the quartiles, the line inside is
//!   the median, the whiskers reach the most extreme values within 1.5 IQR of the box, values
//!   beyond are drawn as hollow circles, and a `×` marks the mean. Quartiles are
//!   [`quantile_sorted`]'s linear interpolation (numpy's default, Hyndman–Fan type 7).
//! - [`line_chart`]: one line per [`Series`] with an optional light band (min/max or ±std),
//!   a legend, a distinct colour and marker per series, and an optional log-scale y axis
//!   ([`LineChartOptions::y_log`]) for imitation errors that span decades (Figs. 6 and 10).
//!
//! The output is deterministic: the same data gives the same bytes (integer pixel coordinates,
//! no timestamps, no hash maps). Text is plain SVG `<text>` in the generic `sans-serif` family;
//! no font files are read (plotters is built without `ttf`, so its text layout is an estimate
//! from the character count and labels are wrapped conservatively). Files are written
//! atomically with [`efs_core::json::write_atomic`].
//!
//! Bad data never panics: NaN and infinite values (and, on a log axis, values ≤ 0) are skipped;
//! a group or series left with nothing to draw, empty input, and values too large to place on
//! an axis are errors that name the file.
//!
//! ```
//! use efs_codegen::figures::{self, LineChartOptions, Series};
//!
//! let dir = std::env::temp_dir().join(format!("efs-figures-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let groups = vec![
//!     ("EFS".to_owned(), vec![1001.0, 990.5, 1001.0]),
//!     ("GP".to_owned(), vec![376.4, 120.0, 801.0]),
//! ];
//! figures::box_plot(&dir.join("reward.svg"), "CartPole", "mean reward", &groups).unwrap();
//! let mse = Series::new("EFS", vec![(1.0, 0.2), (2.0, 0.05), (3.0, 0.004)]);
//! let opts = LineChartOptions { y_log: true, ..LineChartOptions::default() };
//! figures::line_chart(&dir.join("mse.svg"), "CartPole", "generation", "MSE", &[mse], &opts)
//!     .unwrap();
//! let svg = std::fs::read_to_string(dir.join("reward.svg")).unwrap();
//! assert!(svg.starts_with("<svg") && svg.contains("CartPole") && svg.contains("GP"));
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The default figure size in pixels (width, height).
pub const DEFAULT_SIZE: (u32, u32) = (800, 500);

/// The font family of every text element (a generic family: no font file is needed).
const FONT: &str = "sans-serif";
const TITLE_SIZE: u32 = 22;
const DESC_SIZE: u32 = 16;
const TICK_SIZE: u32 = 14;
const NOTE_SIZE: u32 = 12;
const MARGIN: u32 = 12;

/// The colours, in the order series and groups get them (Okabe–Ito, without the yellow that
/// is unreadable on white).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];
const GRID: RGBColor = RGBColor(225, 225, 225);
const NOTE: RGBColor = RGBColor(90, 90, 90);

/// A figure that could not be drawn or written, with the file it was for.
#[derive(Debug, thiserror::Error)]
#[error("figure {}: {kind}", .path.display())]
pub struct FigureError {
    /// The SVG file that was to be written.
    pub path: PathBuf,
    /// What went wrong.
    #[source]
    pub kind: FigureErrorKind,
}

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FigureErrorKind {
    /// No group or no series at all.
    #[error("nothing to draw: no {0}")]
    Empty(&'static str),
    /// A group or series whose values are all NaN or infinite (or absent).
    #[error("{what} `{name}` has no finite value")]
    NoFiniteValue {
        /// `group` or `series`.
        what: &'static str,
        /// The group's or series' name.
        name: String,
    },
    /// A series with no point that a log-scale axis can show (finite, with y > 0).
    #[error("series `{0}` has no finite point with y > 0 for the log-scale y axis")]
    NoPositiveValue(String),
    /// Finite values so far apart that the axis range overflows.
    #[error("the {0} values span more than a finite range")]
    Range(&'static str),
    /// A figure size outside 100..=10000 pixels.
    #[error("size {width}×{height} is outside 100..=10000 pixels")]
    BadSize {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// plotters reported an error while drawing.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The SVG could not be written.
    #[error("cannot write: {0}")]
    Io(#[from] std::io::Error),
}

impl FigureErrorKind {
    fn at(self, path: &Path) -> FigureError {
        FigureError {
            path: path.to_owned(),
            kind: self,
        }
    }
}

fn draw_err<E: std::error::Error>(e: E) -> FigureErrorKind {
    FigureErrorKind::Draw(e.to_string())
}

// ---------------------------------------------------------------------------------------------
// Statistics
// ---------------------------------------------------------------------------------------------

/// The `q` quantile of ascending, finite values by linear interpolation between order
/// statistics (numpy's default `linear` method, Hyndman–Fan type 7): with `h = (n − 1) q`,
/// the result is `x[⌊h⌋] + (h − ⌊h⌋) (x[⌊h⌋ + 1] − x[⌊h⌋])` (0-based).
///
/// `None` when `sorted` is empty, not ascending or not finite, or `q` is outside `[0, 1]`.
///
/// ```
/// use efs_codegen::figures::quantile_sorted;
/// assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.25), Some(1.75));
/// assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.5));
/// assert_eq!(quantile_sorted(&[7.0], 0.75), Some(7.0));
/// assert_eq!(quantile_sorted(&[2.0, 1.0], 0.5), None);
/// ```
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty()
        || !(0.0..=1.0).contains(&q)
        || sorted.iter().any(|v| !v.is_finite())
        || sorted.windows(2).any(|w| w[0] > w[1])
    {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    let a = sorted[lo];
    Some(match sorted.get(lo + 1) {
        Some(&b) if frac > 0.0 => a + frac * (b - a),
        _ => a,
    })
}

/// The first quartile, median and third quartile of the finite values in `values` (any
/// order), as [`quantile_sorted`] computes them; `None` when no value is finite.
///
/// ```
/// use efs_codegen::figures::quartiles;
/// assert_eq!(quartiles(&[5.0, 1.0, f64::NAN, 3.0, 2.0, 4.0]), Some((2.0, 3.0, 4.0)));
/// ```
pub fn quartiles(values: &[f64]) -> Option<(f64, f64, f64)> {
    let sorted = sorted_finite(values);
    Some((
        quantile_sorted(&sorted, 0.25)?,
        quantile_sorted(&sorted, 0.5)?,
        quantile_sorted(&sorted, 0.75)?,
    ))
}

fn sorted_finite(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The numbers one box of a [`box_plot`] shows (Tukey's box plot).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// The number of finite values the box summarises.
    pub n: usize,
    /// The number of NaN or infinite values left out.
    pub skipped: usize,
    /// The smallest finite value.
    pub min: f64,
    /// The first quartile ([`quantile_sorted`] at 0.25).
    pub q1: f64,
    /// The median.
    pub median: f64,
    /// The third quartile.
    pub q3: f64,
    /// The largest finite value.
    pub max: f64,
    /// The mean of the finite values.
    pub mean: f64,
    /// The lower whisker: the smallest value ≥ `q1 − 1.5 (q3 − q1)`.
    pub whisker_low: f64,
    /// The upper whisker: the largest value ≤ `q3 + 1.5 (q3 − q1)`.
    pub whisker_high: f64,
    /// The values beyond the whiskers, ascending.
    pub outliers: Vec<f64>,
}

impl BoxStats {
    /// Summarises the finite values of `values` (any order); `None` when none is finite.
    ///
    /// ```
    /// use efs_codegen::figures::BoxStats;
    /// let b = BoxStats::from_values(&[1.0, 2.0, 3.0, 4.0, 100.0]).unwrap();
    /// assert_eq!((b.q1, b.median, b.q3), (2.0, 3.0, 4.0));
    /// assert_eq!((b.whisker_low, b.whisker_high), (1.0, 4.0));
    /// assert_eq!(b.outliers, vec![100.0]);
    /// assert_eq!(b.mean, 22.0);
    /// ```
    pub fn from_values(values: &[f64]) -> Option<BoxStats> {
        let sorted = sorted_finite(values);
        let (&min, &max) = (sorted.first()?, sorted.last()?);
        let q1 = quantile_sorted(&sorted, 0.25)?;
        let median = quantile_sorted(&sorted, 0.5)?;
        let q3 = quantile_sorted(&sorted, 0.75)?;
        let iqr = q3 - q1;
        let (lo_fence, hi_fence) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
        // Whiskers end at data points; the quartiles themselves lie within the fences, so
        // some value does too (if the fences overflow to ±inf every value is inside).
        let whisker_low = sorted
            .iter()
            .copied()
            .find(|&v| v >= lo_fence)
            .unwrap_or(min);
        let whisker_high = sorted
            .iter()
            .rev()
            .copied()
            .find(|&v| v <= hi_fence)
            .unwrap_or(max);
        let outliers = sorted
            .iter()
            .copied()
            .filter(|&v| v < whisker_low || v > whisker_high)
            .collect();
        let n = sorted.len();
        let sum: f64 = sorted.iter().sum();
        let mean = if sum.is_finite() {
            sum / n as f64
        } else {
            // Large values whose sum overflows: average the scaled values instead.
            sorted.iter().map(|v| v / n as f64).sum()
        };
        Some(BoxStats {
            n,
            skipped: values.len() - n,
            min,
            q1,
            median,
            q3,
            max,
            mean,
            whisker_low,
            whisker_high,
            outliers,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Axes: ranges, ticks, labels
// ---------------------------------------------------------------------------------------------

/// A resolved axis: the plotted range (in plot space: log10 of the value on a log axis), the
/// ticks with their labels, and light grid positions.
#[derive(Debug, Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
    labels: Vec<String>,
    light: Vec<f64>,
}

impl Axis {
    fn label_of(&self, v: f64) -> String {
        self.ticks
            .iter()
            .position(|&t| t == v)
            .map(|i| self.labels[i].clone())
            .unwrap_or_default()
    }

    fn widest_label(&self) -> usize {
        self.labels
            .iter()
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(0)
    }
}

/// The axis as a plotters coordinate: linear in plot space, with exactly our ticks (plotters'
/// own `WithKeyPoints` cannot format `f64` labels in 0.3.7).
impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        // As plotters maps f64 ranges; `lo < hi` always holds for our axes.
        let frac = (value - self.lo) / (self.hi - self.lo);
        let len = limit.1 - limit.0;
        if !frac.is_finite() || len == 0 {
            return limit.0;
        }
        if len > 0 {
            limit.0 + (f64::from(len) * frac + 1e-3).floor() as i32
        } else {
            limit.0 + (f64::from(len) * frac - 1e-3).ceil() as i32
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.max_num_points() == 0 {
            // `x_labels(0)`: no ticks (the box plot labels its categories itself).
            vec![]
        } else if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// The smallest and largest of `values` (all finite), or `None` for none.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Pads `[lo, hi]` by `frac` of its span on each side; a (near-)degenerate range gets
/// `±5 %` of the value, or `±1` around zero (`±0.5` for `integer` data).
fn padded(
    lo: f64,
    hi: f64,
    frac: f64,
    integer: bool,
    what: &'static str,
) -> Result<(f64, f64), FigureErrorKind> {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    let (a, b) = if span > scale * 1e-9 {
        (lo - frac * span, hi + frac * span)
    } else if integer {
        (lo - 0.5, hi + 0.5)
    } else if scale > 0.0 {
        (lo - 0.05 * scale, hi + 0.05 * scale)
    } else {
        (lo - 1.0, hi + 1.0)
    };
    if a.is_finite() && b.is_finite() && (b - a).is_finite() && a < b {
        Ok((a, b))
    } else {
        Err(FigureErrorKind::Range(what))
    }
}

/// About `max_ticks` "nice" ticks (1, 2 or 5 times a power of ten apart) inside `[lo, hi]`;
/// whole numbers only when `integer`.
fn linear_axis(lo: f64, hi: f64, max_ticks: usize, integer: bool) -> Axis {
    // With at least 3 ticks wanted the step is below the span, so some tick lies inside.
    let max_ticks = max_ticks.max(3);
    let raw = (hi - lo) / max_ticks as f64;
    let mut exp = raw.log10().floor();
    let mut step = 0.0;
    'search: for _ in 0..3 {
        for m in [1.0, 2.0, 5.0] {
            let s = m * 10f64.powf(exp);
            if s >= raw && (!integer || s >= 1.0) {
                step = s;
                break 'search;
            }
        }
        exp += 1.0;
    }
    if step == 0.0 || !step.is_finite() {
        step = 10f64
            .powf(raw.log10().ceil())
            .max(if integer { 1.0 } else { 0.0 });
    }
    let first = (lo / step).ceil();
    let last = (hi / step).floor();
    let count = ((last - first).max(0.0) as usize).min(4 * max_ticks) + 1;
    let ticks: Vec<f64> = (0..count)
        .map(|i| (first + i as f64) * step)
        .filter(|t| *t >= lo && *t <= hi)
        .map(|t| if t == 0.0 { 0.0 } else { t }) // no "-0"
        .collect();
    let step_exp = step.log10().floor() as i32;
    let labels = ticks.iter().map(|&t| format_linear(t, step_exp)).collect();
    Axis {
        lo,
        hi,
        ticks,
        labels,
        light: vec![],
    }
}

/// A tick label for a multiple of `10^step_exp`: plain decimals, scientific for very large
/// or small magnitudes.
fn format_linear(v: f64, step_exp: i32) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let decimals = (-step_exp).max(0) as usize;
    if v.abs() >= 1e6 || decimals > 5 {
        let digits = (v.abs().log10().floor() as i32 - step_exp).max(0) as usize;
        trim_scientific(&format!("{v:.digits$e}"))
    } else {
        format!("{v:.decimals$}")
    }
}

fn trim_scientific(s: &str) -> String {
    match s.split_once('e') {
        Some((mantissa, exp)) if mantissa.contains('.') => {
            let m = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{exp}")
        }
        _ => s.to_owned(),
    }
}

/// A log-scale axis in log10 space over positive `[min, max]`: at least one decade, ticks at
/// powers of ten (every few decades when there are many; 1-2-5 within short ranges), light
/// lines at 2..9 times each power when the decades are few.
fn log_axis(min: f64, max: f64, max_ticks: usize) -> Result<Axis, FigureErrorKind> {
    let (a, b) = (min.log10(), max.log10());
    let span = (b - a).max(1.0);
    let mid = (a + b) / 2.0;
    let (lo, hi) = (mid - span * 0.54, mid + span * 0.54);
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(FigureErrorKind::Range("y"));
    }
    let (first, last) = (lo.ceil() as i32, hi.floor() as i32);
    let decades = (last - first + 1).max(0) as usize;
    let mut ticks = vec![];
    let mut light = vec![];
    if decades >= 3 {
        let every = decades.div_ceil(max_ticks.max(2));
        for e in (first..=last).step_by(every) {
            ticks.push(f64::from(e));
        }
        if every == 1 && decades <= 8 {
            for e in (first - 1)..=last {
                for m in 2..=9 {
                    let l = f64::from(e) + f64::from(m).log10();
                    if l > lo && l < hi {
                        light.push(l);
                    }
                }
            }
        }
    } else {
        for e in (first - 1)..=last {
            for m in [1.0f64, 2.0, 5.0] {
                let t = f64::from(e) + m.log10();
                if t >= lo && t <= hi {
                    ticks.push(t);
                }
            }
        }
    }
    let labels = ticks.iter().map(|&t| format_log(t)).collect();
    Ok(Axis {
        lo,
        hi,
        ticks,
        labels,
        light,
    })
}

/// The label of a log-space tick `log10(m · 10^e)` with m ∈ {1, 2, 5}.
fn format_log(t: f64) -> String {
    let e = t.floor();
    let m = 10f64.powf(t - e).round() as i64;
    let e = e as i32;
    if (-3..=4).contains(&e) {
        let decimals = (-e).max(0) as usize;
        format!("{:.decimals$}", m as f64 * 10f64.powi(e))
    } else {
        format!("{m}e{e}")
    }
}

// ---------------------------------------------------------------------------------------------
// Text layout (estimates: without font files, the width of a glyph is a guess)
// ---------------------------------------------------------------------------------------------

/// A conservative width estimate in pixels of `text` at plotters font size `size` (plotters
/// renders `size / 1.24` px; 0.62 em per character covers wide sans-serif fonts).
fn text_width(text: &str, size: u32) -> f64 {
    f64::from(size) / 1.24 * 0.62 * text.chars().count() as f64
}

/// Greedy word wrap to lines at most `max_px` wide (a longer word stays on its own line).
fn wrap(text: &str, size: u32, max_px: f64) -> Vec<String> {
    let mut lines: Vec<String> = vec![];
    let mut line = String::new();
    for word in text.split_whitespace() {
        let candidate = if line.is_empty() {
            word.to_owned()
        } else {
            format!("{line} {word}")
        };
        if !line.is_empty() && text_width(&candidate, size) > max_px {
            lines.push(std::mem::replace(&mut line, word.to_owned()));
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

fn line_height(size: u32) -> i32 {
    (f64::from(size) * 0.95).round() as i32 + 2
}

/// Width of the left label area: tick labels, tick marks, and the rotated axis description.
fn y_area_width(axis: &Axis) -> u32 {
    let labels = text_width(&"0".repeat(axis.widest_label()), TICK_SIZE);
    (labels + 14.0 + f64::from(DESC_SIZE) + 14.0).ceil() as u32
}

fn check_size(width: u32, height: u32) -> Result<(), FigureErrorKind> {
    if (100..=10_000).contains(&width) && (100..=10_000).contains(&height) {
        Ok(())
    } else {
        Err(FigureErrorKind::BadSize { width, height })
    }
}

/// Renders into a string with a white background; `draw` does the rest.
fn render_svg(
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), FigureErrorKind>,
) -> Result<String, FigureErrorKind> {
    check_size(width, height)?;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

fn write_svg(path: &Path, svg: Result<String, FigureErrorKind>) -> Result<(), FigureError> {
    let svg = svg.map_err(|k| k.at(path))?;
    efs_core::json::write_atomic(path, svg.as_bytes()).map_err(|e| FigureErrorKind::Io(e).at(path))
}

// ---------------------------------------------------------------------------------------------
// Box plots
// ---------------------------------------------------------------------------------------------

/// Options of [`box_plot_with`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoxPlotOptions {
    /// Width in pixels (100..=10000).
    pub width: u32,
    /// Height in pixels (100..=10000).
    pub height: u32,
}

impl Default for BoxPlotOptions {
    fn default() -> Self {
        BoxPlotOptions {
            width: DEFAULT_SIZE.0,
            height: DEFAULT_SIZE.1,
        }
    }
}

/// The note under every box plot that says how to read it.
pub const BOX_PLOT_NOTE: &str =
    "box: quartiles, line: median, ×: mean, whiskers: furthest values within 1.5 IQR, ○: beyond";

/// Writes a box plot of `groups` (name, values) to `path` at [`DEFAULT_SIZE`]: see
/// [`render_box_plot`] for what is drawn.
pub fn box_plot(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<(), FigureError> {
    box_plot_with(path, title, y_label, groups, &BoxPlotOptions::default())
}

/// [`box_plot`] with options.
pub fn box_plot_with(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
    opts: &BoxPlotOptions,
) -> Result<(), FigureError> {
    write_svg(path, render_box_plot(title, y_label, groups, opts))
}

/// Category labels wrapped to a box's slot, and the font size they fit at: the tick size,
/// shrunk (down to 9 px) while a word is wider than the slot.
fn category_labels(groups: &[(String, Vec<f64>)], slot: f64) -> (Vec<Vec<String>>, u32) {
    let mut label_size = TICK_SIZE;
    loop {
        let names: Vec<Vec<String>> = groups
            .iter()
            .map(|(name, _)| wrap(name, label_size, slot))
            .collect();
        let fits = names
            .iter()
            .flatten()
            .all(|l| text_width(l, label_size) <= slot);
        if fits || label_size <= 9 {
            return (names, label_size);
        }
        label_size -= 1;
    }
}

/// The chart a box plot draws in: categories on x, the values on y.
type BoxChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<Axis, Axis>>;

/// Box `i`: whiskers with caps, the interquartile box, the median, outliers and the mean.
fn draw_box(chart: &mut BoxChart<'_, '_>, i: usize, s: &BoxStats) -> Result<(), FigureErrorKind> {
    let c = PALETTE[i % PALETTE.len()];
    let x = i as f64;
    let (l, r) = (x - 0.25, x + 0.25);
    let line = |pts: Vec<(f64, f64)>, style: ShapeStyle| PathElement::new(pts, style);
    let thin = c.stroke_width(2);
    chart
        .draw_series([
            line(vec![(x, s.whisker_low), (x, s.q1)], thin),
            line(vec![(x, s.q3), (x, s.whisker_high)], thin),
            line(
                vec![(x - 0.12, s.whisker_low), (x + 0.12, s.whisker_low)],
                thin,
            ),
            line(
                vec![(x - 0.12, s.whisker_high), (x + 0.12, s.whisker_high)],
                thin,
            ),
        ])
        .map_err(draw_err)?;
    chart
        .draw_series([Rectangle::new([(l, s.q1), (r, s.q3)], c.mix(0.25).filled())])
        .map_err(draw_err)?;
    chart
        .draw_series([
            line(
                vec![(l, s.q1), (r, s.q1), (r, s.q3), (l, s.q3), (l, s.q1)],
                thin,
            ),
            line(vec![(l, s.median), (r, s.median)], BLACK.stroke_width(3)),
        ])
        .map_err(draw_err)?;
    chart
        .draw_series(
            s.outliers
                .iter()
                .map(|&v| Circle::new((x, v), 4, c.stroke_width(2))),
        )
        .map_err(draw_err)?;
    chart
        .draw_series([Cross::new((x, s.mean), 5, BLACK.stroke_width(2))])
        .map_err(draw_err)?;
    Ok(())
}

/// One category's label lines and its count line, centred at `(x, y)` downwards.
fn draw_category_label(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    (x, mut y): (i32, i32),
    lines: &[String],
    label_size: u32,
    count: &str,
) -> Result<(), FigureErrorKind> {
    let label_style = TextStyle::from((FONT, label_size).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    let count_style = TextStyle::from((FONT, NOTE_SIZE).into_font())
        .color(&NOTE)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for l in lines {
        root.draw(&Text::new(l.as_str(), (x, y), label_style.clone()))
            .map_err(draw_err)?;
        y += line_height(label_size);
    }
    root.draw(&Text::new(count, (x, y), count_style))
        .map_err(draw_err)?;
    Ok(())
}

/// The SVG text of a box plot: one Tukey box per group, left to right in the given order, in
/// the group's colour (see [`BoxStats`]; whiskers at the furthest values within 1.5 IQR of
/// the quartiles, values beyond as hollow circles, `×` at the mean). Each group is labelled
/// under the axis with its name (wrapped to the box's slot) and `n = …` finite values
/// (`, k skipped` when NaN or infinite values were left out); [`BOX_PLOT_NOTE`] is printed at
/// the bottom. The y axis covers every value with 5 % padding (a group of equal values, or a
/// single value, gets a small range around it).
///
/// The boxes are the only `<rect>` elements besides the white background, one per group.
pub fn render_box_plot(
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
    opts: &BoxPlotOptions,
) -> Result<String, FigureErrorKind> {
    if groups.is_empty() {
        return Err(FigureErrorKind::Empty("groups"));
    }
    let stats = groups
        .iter()
        .map(|(name, values)| {
            BoxStats::from_values(values).ok_or_else(|| FigureErrorKind::NoFiniteValue {
                what: "group",
                name: name.clone(),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    check_size(opts.width, opts.height)?;
    let (lo, hi) = extent(stats.iter().flat_map(|s| [s.min, s.max, s.mean]))
        .ok_or(FigureErrorKind::Empty("groups"))?;
    let (lo, hi) = padded(lo, hi, 0.05, false, "y")?;
    let plot_height = f64::from(opts.height) * 0.6;
    let y_axis = linear_axis(
        lo,
        hi,
        (plot_height / 45.0).clamp(3.0, 10.0) as usize,
        false,
    );
    let y_area = y_area_width(&y_axis);

    // Category labels: wrapped to the slot of each box, shrinking the font when a word does
    // not fit.
    let n = groups.len();
    let plot_width = f64::from(opts.width) - f64::from(y_area) - f64::from(3 * MARGIN);
    let slot = (plot_width / n as f64 * 0.92).max(10.0);
    let (names, label_size) = category_labels(groups, slot);
    let counts: Vec<String> = stats
        .iter()
        .map(|s| match s.skipped {
            0 => format!("n = {}", s.n),
            k => format!("n = {}, {k} skipped", s.n),
        })
        .collect();
    let note = wrap(
        BOX_PLOT_NOTE,
        NOTE_SIZE,
        f64::from(opts.width) - f64::from(2 * MARGIN),
    );
    let name_lines = names.iter().map(Vec::len).max().unwrap_or(1) as i32;
    let x_area = 10
        + name_lines * line_height(label_size)
        + line_height(NOTE_SIZE)
        + 8
        + note.len() as i32 * line_height(NOTE_SIZE);

    render_svg((opts.width, opts.height), |root| {
        let x_axis = Axis {
            lo: -0.5,
            hi: n as f64 - 0.5,
            ticks: (0..n).map(|i| i as f64).collect(),
            labels: vec![String::new(); n],
            light: vec![],
        };
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, TITLE_SIZE))
            .margin(MARGIN)
            .margin_right(2 * MARGIN)
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d(x_axis, y_axis.clone())
            .map_err(draw_err)?;
        let y_fmt = |v: &f64| y_axis.label_of(*v);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .y_label_formatter(&y_fmt)
            .y_desc(y_label)
            .axis_desc_style((FONT, DESC_SIZE))
            .label_style((FONT, TICK_SIZE))
            .draw()
            .map_err(draw_err)?;

        for (i, s) in stats.iter().enumerate() {
            draw_box(&mut chart, i, s)?;
        }

        // Category labels and counts under the axis, the note at the bottom.
        for (i, lines) in names.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(i as f64, y_axis.lo));
            draw_category_label(root, (px, py + 10), lines, label_size, &counts[i])?;
        }
        let note_style = TextStyle::from((FONT, NOTE_SIZE).into_font())
            .color(&NOTE)
            .pos(Pos::new(HPos::Center, VPos::Bottom));
        let bottom = opts.height as i32 - 4;
        let lh = line_height(NOTE_SIZE);
        for (j, l) in note.iter().enumerate() {
            let y = bottom - (note.len() - 1 - j) as i32 * lh;
            root.draw(&Text::new(
                l.as_str(),
                (opts.width as i32 / 2, y),
                note_style.clone(),
            ))
            .map_err(draw_err)?;
        }
        Ok(())
    })
}

// ---------------------------------------------------------------------------------------------
// Line charts
// ---------------------------------------------------------------------------------------------

/// One line of a [`line_chart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The name shown in the legend.
    pub name: String,
    /// The points, connected in this order; a non-finite point breaks the line.
    pub points: Vec<(f64, f64)>,
    /// An optional band `(x, low, high)` drawn lightly under the line (e.g. min/max over runs
    /// or mean ± std), in this order; a non-finite entry breaks the band.
    pub band: Option<Vec<(f64, f64, f64)>>,
}

impl Series {
    /// A series without a band.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            band: None,
        }
    }

    /// The series with a band `(x, low, high)`.
    pub fn with_band(mut self, band: Vec<(f64, f64, f64)>) -> Series {
        self.band = Some(band);
        self
    }
}

/// Options of [`line_chart`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineChartOptions {
    /// Width in pixels (100..=10000).
    pub width: u32,
    /// Height in pixels (100..=10000).
    pub height: u32,
    /// A log10-scale y axis (points and band edges with y ≤ 0 are then skipped).
    pub y_log: bool,
}

impl Default for LineChartOptions {
    fn default() -> Self {
        LineChartOptions {
            width: DEFAULT_SIZE.0,
            height: DEFAULT_SIZE.1,
            y_log: false,
        }
    }
}

/// The markers, in the order series get them (with [`PALETTE`]'s 7 colours, 42 series get
/// distinct colour–marker pairs).
#[derive(Debug, Clone, Copy)]
enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
    Cross,
    TriangleDown,
}

const MARKERS: [Marker; 6] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::Diamond,
    Marker::Cross,
    Marker::TriangleDown,
];

/// At most this many markers per series (denser series get every k-th point marked).
const MAX_MARKERS: usize = 40;

fn polygon_points(marker: Marker) -> Vec<(i32, i32)> {
    match marker {
        Marker::Square => vec![(-4, -4), (4, -4), (4, 4), (-4, 4)],
        Marker::Triangle => vec![(0, -5), (5, 4), (-5, 4)],
        Marker::Diamond => vec![(0, -5), (5, 0), (0, 5), (-5, 0)],
        Marker::TriangleDown => vec![(0, 5), (5, -4), (-5, -4)],
        Marker::Circle | Marker::Cross => vec![],
    }
}

/// A series reduced to what is drawn: runs of plottable points (plot space) and band runs.
struct Prepared {
    runs: Vec<Vec<(f64, f64)>>,
    bands: Vec<Vec<(f64, f64, f64)>>,
}

/// Splits `items` into maximal runs of `Some`.
fn runs<T>(items: impl IntoIterator<Item = Option<T>>) -> Vec<Vec<T>> {
    let mut out = vec![];
    let mut cur = vec![];
    for item in items {
        match item {
            Some(t) => cur.push(t),
            None if !cur.is_empty() => out.push(std::mem::take(&mut cur)),
            None => {}
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn prepare(series: &Series, y_log: bool) -> Result<Prepared, FigureErrorKind> {
    let y = |v: f64| -> Option<f64> {
        if !v.is_finite() {
            None
        } else if y_log {
            (v > 0.0).then(|| v.log10())
        } else {
            Some(v)
        }
    };
    let runs_of_points = runs(series.points.iter().map(|&(px, py)| {
        if px.is_finite() {
            y(py).map(|py| (px, py))
        } else {
            None
        }
    }));
    if runs_of_points.is_empty() {
        return Err(
            if y_log
                && series
                    .points
                    .iter()
                    .any(|p| p.0.is_finite() && p.1.is_finite())
            {
                FigureErrorKind::NoPositiveValue(series.name.clone())
            } else {
                FigureErrorKind::NoFiniteValue {
                    what: "series",
                    name: series.name.clone(),
                }
            },
        );
    }
    let bands = runs(series.band.iter().flatten().map(|&(bx, lo, hi)| {
        match (bx.is_finite(), y(lo), y(hi)) {
            (true, Some(lo), Some(hi)) => Some((bx, lo.min(hi), lo.max(hi))),
            _ => None,
        }
    }));
    Ok(Prepared {
        runs: runs_of_points,
        bands,
    })
}

/// Writes a line chart of `series` to `path`: see [`render_line_chart`].
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    opts: &LineChartOptions,
) -> Result<(), FigureError> {
    write_svg(
        path,
        render_line_chart(title, x_label, y_label, series, opts),
    )
}

/// The SVG text of a line chart: each series as a line with markers (colour and marker by
/// position in `series`), its band as a light polygon underneath, and a legend in the corner
/// of the plot that covers the fewest drawn points. Non-finite points are skipped and break
/// the line; a series with no finite point is an error. The x axis covers every point with
/// 3 % padding (ticks at whole numbers when every x is whole, as for k or generations); the y
/// axis 5 % (linear) or at least one decade (log).
pub fn render_line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    opts: &LineChartOptions,
) -> Result<String, FigureErrorKind> {
    if series.is_empty() {
        return Err(FigureErrorKind::Empty("series"));
    }
    let prepared = series
        .iter()
        .map(|s| prepare(s, opts.y_log))
        .collect::<Result<Vec<_>, _>>()?;
    check_size(opts.width, opts.height)?;
    let all_points = || {
        prepared.iter().flat_map(|p| {
            p.runs.iter().flatten().copied().chain(
                p.bands
                    .iter()
                    .flatten()
                    .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]),
            )
        })
    };
    let (x_lo, x_hi) = extent(all_points().map(|p| p.0)).ok_or(FigureErrorKind::Empty("series"))?;
    let (y_lo, y_hi) = extent(all_points().map(|p| p.1)).ok_or(FigureErrorKind::Empty("series"))?;
    let integer_x = all_points().all(|p| p.0.fract() == 0.0);
    let (xa, xb) = padded(x_lo, x_hi, 0.03, integer_x, "x")?;
    let plot_width = f64::from(opts.width) * 0.75;
    let plot_height = f64::from(opts.height) * 0.7;
    let x_axis = linear_axis(
        xa,
        xb,
        (plot_width / 80.0).clamp(2.0, 12.0) as usize,
        integer_x,
    );
    let y_ticks = (plot_height / 45.0).clamp(3.0, 10.0) as usize;
    let y_axis = if opts.y_log {
        log_axis(10f64.powf(y_lo), 10f64.powf(y_hi), y_ticks)?
    } else {
        let (ya, yb) = padded(y_lo, y_hi, 0.05, false, "y")?;
        linear_axis(ya, yb, y_ticks, false)
    };
    let y_area = y_area_width(&y_axis);
    let x_area = (line_height(TICK_SIZE) + line_height(DESC_SIZE) + 16) as u32;

    render_svg((opts.width, opts.height), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, TITLE_SIZE))
            .margin(MARGIN)
            .margin_right(2 * MARGIN)
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d(x_axis.clone(), y_axis.clone())
            .map_err(draw_err)?;
        let x_fmt = |v: &f64| x_axis.label_of(*v);
        let y_fmt = |v: &f64| y_axis.label_of(*v);
        chart
            .configure_mesh()
            .bold_line_style(GRID)
            .light_line_style(RGBColor(242, 242, 242))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_desc(x_label)
            .y_desc(y_label)
            .axis_desc_style((FONT, DESC_SIZE))
            .label_style((FONT, TICK_SIZE))
            .draw()
            .map_err(draw_err)?;

        for (i, p) in prepared.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            for band in &p.bands {
                if band.len() == 1 {
                    let (x, lo, hi) = band[0];
                    chart
                        .draw_series([PathElement::new(
                            vec![(x, lo), (x, hi)],
                            c.mix(0.35).stroke_width(6),
                        )])
                        .map_err(draw_err)?;
                } else {
                    let outline: Vec<(f64, f64)> = band
                        .iter()
                        .map(|&(x, lo, _)| (x, lo))
                        .chain(band.iter().rev().map(|&(x, _, hi)| (x, hi)))
                        .collect();
                    chart
                        .draw_series([Polygon::new(outline, c.mix(0.15).filled())])
                        .map_err(draw_err)?;
                }
            }
        }
        for (i, (s, p)) in series.iter().zip(&prepared).enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            for run in &p.runs {
                chart
                    .draw_series(LineSeries::new(run.iter().copied(), c.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            let total: usize = p.runs.iter().map(Vec::len).sum();
            let every = total.div_ceil(MAX_MARKERS).max(1);
            let marked: Vec<(f64, f64)> = p.runs.iter().flatten().copied().step_by(every).collect();
            draw_markers(&mut chart, &marked, MARKERS[i % MARKERS.len()], c, &s.name)?;
        }

        let font = TextStyle::from((FONT, TICK_SIZE).into_font());
        let legend_pos = legend_corner(&chart, series, &prepared, &font)?;
        chart
            .configure_series_labels()
            .position(legend_pos)
            .legend_area_size(LEGEND_KEY)
            .margin(LEGEND_MARGIN)
            .label_font(font)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(draw_err)?;
        Ok(())
    })
}

const LEGEND_KEY: u32 = 34;
const LEGEND_MARGIN: u32 = 8;

type LineChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<Axis, Axis>>;

/// Draws one series' markers and registers its legend entry (a line through the marker).
fn draw_markers<'a, 'b: 'a>(
    chart: &mut LineChart<'a, 'b>,
    points: &[(f64, f64)],
    marker: Marker,
    c: RGBColor,
    name: &str,
) -> Result<(), FigureErrorKind> {
    let key = move |(x, y): (i32, i32)| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(0, 0), (LEGEND_KEY as i32 - 8, 0)], c.stroke_width(2))
    };
    let mid = (LEGEND_KEY as i32 - 8) / 2;
    let anno = match marker {
        Marker::Circle => {
            let anno = chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| EmptyElement::at(p) + Circle::new((0, 0), 4, c.filled())),
                )
                .map_err(draw_err)?;
            anno.legend(move |p| key(p) + Circle::new((mid, 0), 4, c.filled()));
            anno
        }
        Marker::Cross => {
            let anno = chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| EmptyElement::at(p) + Cross::new((0, 0), 4, c.stroke_width(2))),
                )
                .map_err(draw_err)?;
            anno.legend(move |p| key(p) + Cross::new((mid, 0), 4, c.stroke_width(2)));
            anno
        }
        shape => {
            let poly = polygon_points(shape);
            let at_mid: Vec<(i32, i32)> = poly.iter().map(|&(x, y)| (x + mid, y)).collect();
            let anno = chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| EmptyElement::at(p) + Polygon::new(poly.clone(), c.filled())),
                )
                .map_err(draw_err)?;
            anno.legend(move |p| key(p) + Polygon::new(at_mid.clone(), c.filled()));
            anno
        }
    };
    anno.label(name);
    Ok(())
}

/// The plot corner where the legend covers the fewest drawn points (sampled along lines and
/// band edges every few pixels); ties go to upper right, upper left, lower right, lower left.
fn legend_corner(
    chart: &LineChart<'_, '_>,
    series: &[Series],
    prepared: &[Prepared],
    font: &TextStyle<'_>,
) -> Result<SeriesLabelPosition, FigureErrorKind> {
    let mut text = MultiLineText::<(i32, i32), &str>::new((0, 0), font);
    for s in series {
        text.push_line(s.name.as_str());
    }
    let (tw, th) = text.estimate_dimension().map_err(draw_err)?;
    // plotters' estimate is a little narrow for real fonts: leave some room.
    let widest = series
        .iter()
        .map(|s| text_width(&s.name, TICK_SIZE))
        .fold(0.0, f64::max)
        .ceil() as i32;
    let w = tw.max(widest) + LEGEND_KEY as i32 + 2 * LEGEND_MARGIN as i32;
    let h = th + 2 * LEGEND_MARGIN as i32;
    let area = chart.plotting_area();
    let (base_x, base_y) = area.get_base_pixel();
    let (aw, ah) = area.dim_in_pixel();
    let (aw, ah) = (aw as i32, ah as i32);
    let corners = [
        (aw - w - 5, 5),
        (5, 5),
        (aw - w - 5, ah - h - 5),
        (5, ah - h - 5),
    ];
    let mut pixels: Vec<(i32, i32)> = vec![];
    let mut add_path = |pts: &[(f64, f64)]| {
        let px: Vec<(i32, i32)> = pts
            .iter()
            .map(|p| {
                let (x, y) = chart.backend_coord(p);
                (x - base_x, y - base_y)
            })
            .collect();
        pixels.extend(px.first().copied());
        for seg in px.windows(2) {
            let (a, b) = (seg[0], seg[1]);
            let len = (a.0 - b.0).abs().max((a.1 - b.1).abs()).min(4000);
            let steps = (len / 4).max(1);
            for k in 1..=steps {
                pixels.push((a.0 + (b.0 - a.0) * k / steps, a.1 + (b.1 - a.1) * k / steps));
            }
        }
    };
    for p in prepared {
        for run in &p.runs {
            add_path(run);
        }
        for band in &p.bands {
            let lo: Vec<(f64, f64)> = band.iter().map(|&(x, l, _)| (x, l)).collect();
            let hi: Vec<(f64, f64)> = band.iter().map(|&(x, _, h)| (x, h)).collect();
            add_path(&lo);
            add_path(&hi);
        }
    }
    let covered = |(cx, cy): (i32, i32)| {
        pixels
            .iter()
            .filter(|&&(x, y)| x >= cx - 6 && x <= cx + w + 6 && y >= cy - 6 && y <= cy + h + 6)
            .count()
    };
    let best = corners
        .iter()
        .copied()
        .min_by_key(|&c| covered(c))
        .unwrap_or(corners[0]);
    Ok(SeriesLabelPosition::Coordinate(best.0, best.1))
}
