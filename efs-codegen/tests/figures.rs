//! The SVG figures: statistics against hand-worked values, determinism, what the SVG contains,
//! degenerate and bad inputs.

mod common;

use std::path::{Path, PathBuf};

use efs_codegen::figures::{
    self, BOX_PLOT_NOTE, BoxPlotOptions, BoxStats, FigureErrorKind, LineChartOptions, Series,
    quantile_sorted, quartiles, render_box_plot, render_line_chart,
};

/// A fresh directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    common::temp("efs-figures", name)
}

fn groups(list: &[(&str, &[f64])]) -> Vec<(String, Vec<f64>)> {
    list.iter()
        .map(|(n, v)| ((*n).to_owned(), v.to_vec()))
        .collect()
}

/// The methods of the paper's Table 3 with a few CartPole-like rewards each.
fn methods() -> Vec<(String, Vec<f64>)> {
    groups(&[
        ("EFS", &[1001.0, 1001.0, 987.5, 1001.0, 940.0, 1001.0]),
        ("GP", &[376.4, 120.0, 801.0, 9.0, 512.0]),
        ("Linear regression", &[844.8, 830.0, 860.1, 845.0]),
        (
            "Decision tree",
            &[238.1, 200.0, 1001.0, 240.0, 236.0, 239.0],
        ),
        ("KNN", &[286.5, 290.0, 280.0]),
        ("Neural network", &[303.5, 1001.0, 12.0]),
    ])
}

fn count(haystack: &str, needle: &str) -> usize {
    haystack.matches(needle).count()
}

/// The text of every `<text>` element, in document order.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .map(|t| {
            let body = &t[t.find('>').unwrap() + 1..];
            body[..body.find("</text>").unwrap()].trim().to_owned()
        })
        .collect()
}

fn assert_svg(svg: &str) {
    assert!(svg.starts_with("<svg "), "{}", &svg[..svg.len().min(80)]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("xmlns=\"http://www.w3.org/2000/svg\""));
    assert_eq!(count(svg, "<svg"), 1);
    assert_eq!(count(svg, "<text"), count(svg, "</text>"));
    // Every attribute value is plain text or made of finite numbers.
    for attr in svg.split('"').skip(1).step_by(2) {
        assert!(
            !attr.contains("NaN") && !attr.contains("inf"),
            "non-finite attribute {attr}"
        );
    }
}

#[test]
fn quantiles_by_linear_interpolation() {
    let check = |v: &[f64], q: f64, want: f64| {
        let got = quantile_sorted(v, q).unwrap();
        assert!((got - want).abs() < 1e-12, "{v:?} at {q}: {got} != {want}");
    };
    // h = (n - 1) q: n = 4 gives h = 0.75, 1.5, 2.25 for the quartiles.
    check(&[1.0, 2.0, 3.0, 4.0], 0.25, 1.75);
    check(&[1.0, 2.0, 3.0, 4.0], 0.5, 2.5);
    check(&[1.0, 2.0, 3.0, 4.0], 0.75, 3.25);
    check(&[1.0, 2.0, 3.0, 4.0], 0.0, 1.0);
    check(&[1.0, 2.0, 3.0, 4.0], 1.0, 4.0);
    // n = 5: exact order statistics.
    check(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.25, 2.0);
    check(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.75, 4.0);
    // n = 6, values 10, 20, 40, 80, 160, 320: h(0.25) = 1.25 → 20 + 0.25·20 = 25;
    // h(0.5) = 2.5 → 60; h(0.75) = 3.75 → 80 + 0.75·80 = 140.
    let six = [10.0, 20.0, 40.0, 80.0, 160.0, 320.0];
    check(&six, 0.25, 25.0);
    check(&six, 0.5, 60.0);
    check(&six, 0.75, 140.0);
    check(&[-3.5], 0.25, -3.5);
    check(&[2.0, 2.0, 2.0], 0.75, 2.0);
    // Rejected inputs.
    assert_eq!(quantile_sorted(&[], 0.5), None);
    assert_eq!(quantile_sorted(&[1.0, 2.0], 1.5), None);
    assert_eq!(quantile_sorted(&[1.0, 2.0], f64::NAN), None);
    assert_eq!(quantile_sorted(&[3.0, 1.0], 0.5), None);
    assert_eq!(quantile_sorted(&[1.0, f64::NAN], 0.5), None);
    // Unsorted input with NaN and infinities: only the finite values count.
    assert_eq!(
        quartiles(&[
            320.0,
            f64::INFINITY,
            10.0,
            160.0,
            f64::NAN,
            20.0,
            80.0,
            40.0
        ]),
        Some((25.0, 60.0, 140.0))
    );
    assert_eq!(quartiles(&[f64::NAN, f64::NEG_INFINITY]), None);
}

#[test]
fn tukey_box_statistics() {
    // q1 = 2, q3 = 4, IQR = 2: fences at -1 and 7.
    let b = BoxStats::from_values(&[4.0, -5.0, 2.0, 3.0, 100.0, 1.0, 2.5, f64::NAN]).unwrap();
    // Sorted finite: -5, 1, 2, 2.5, 3, 4, 100 (n = 7): h(0.25) = 1.5 → 1.5,
    // h(0.5) = 3 → 2.5, h(0.75) = 4.5 → 3.5; IQR 2, fences -1.5 and 6.5.
    assert_eq!(b.n, 7);
    assert_eq!(b.skipped, 1);
    assert_eq!((b.q1, b.median, b.q3), (1.5, 2.5, 3.5));
    assert_eq!((b.min, b.max), (-5.0, 100.0));
    assert_eq!((b.whisker_low, b.whisker_high), (1.0, 4.0));
    assert_eq!(b.outliers, vec![-5.0, 100.0]);
    assert!((b.mean - 107.5 / 7.0).abs() < 1e-12);

    // No outliers: whiskers at min and max.
    let b = BoxStats::from_values(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!((b.whisker_low, b.whisker_high), (1.0, 4.0));
    assert!(b.outliers.is_empty());
    assert_eq!(b.mean, 2.5);

    // All equal: a flat box, no outliers.
    let b = BoxStats::from_values(&[1001.0; 30]).unwrap();
    assert_eq!(
        (b.min, b.q1, b.median, b.q3, b.max),
        (1001.0, 1001.0, 1001.0, 1001.0, 1001.0)
    );
    assert_eq!(
        (b.whisker_low, b.whisker_high, b.mean),
        (1001.0, 1001.0, 1001.0)
    );
    assert!(b.outliers.is_empty());

    // Huge values: the mean does not overflow.
    let b = BoxStats::from_values(&[1e308, 1e308]).unwrap();
    assert_eq!(b.mean, 1e308);

    assert_eq!(BoxStats::from_values(&[]), None);
    assert_eq!(BoxStats::from_values(&[f64::NAN]), None);
}

#[test]
fn box_plot_contents() {
    let g = methods();
    let svg = render_box_plot("CartPole", "mean reward", &g, &BoxPlotOptions::default()).unwrap();
    assert_svg(&svg);
    assert!(svg.starts_with("<svg width=\"800\" height=\"500\""));
    let t = texts(&svg);
    assert!(t.contains(&"CartPole".to_owned()));
    assert!(t.contains(&"mean reward".to_owned()));
    // Every group's name, possibly wrapped over lines, and its count.
    let joined = t.join(" ");
    for (name, values) in &g {
        assert!(joined.contains(name.as_str()), "{name} missing in {t:?}");
        assert!(
            t.contains(&format!("n = {}", values.len())),
            "count of {name}"
        );
    }
    // One box per group: the boxes are the only rects besides the background.
    assert_eq!(count(&svg, "<rect"), g.len() + 1);
    // Hand-worked Tukey fences: EFS (q1 990.875, q3 1001) has 940 below; Decision tree
    // (q1 236.525, q3 239.75) has 200 and 1001 beyond; the others have none.
    let outliers: Vec<Vec<f64>> = g
        .iter()
        .map(|(_, v)| BoxStats::from_values(v).unwrap().outliers)
        .collect();
    assert_eq!(
        outliers,
        [
            vec![940.0],
            vec![],
            vec![],
            vec![200.0, 1001.0],
            vec![],
            vec![]
        ]
    );
    assert_eq!(count(&svg, "<circle"), 3);
    // Ticks on the y axis read as plain numbers.
    assert!(
        t.contains(&"0".to_owned()) && t.contains(&"1000".to_owned()),
        "{t:?}"
    );
    let note: String = BOX_PLOT_NOTE
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    assert!(joined.contains("whiskers:") && note.contains("whiskers:"));
}

#[test]
fn box_plot_degenerate_groups() {
    // Every run scores 1001, a single value, and NaNs mixed in.
    let g = groups(&[
        ("EFS", &[1001.0; 30]),
        ("single", &[1001.0]),
        ("with NaN", &[f64::NAN, 1001.0, f64::INFINITY]),
    ]);
    let svg = render_box_plot("flat", "reward", &g, &BoxPlotOptions::default()).unwrap();
    assert_svg(&svg);
    assert_eq!(count(&svg, "<rect"), 4);
    let t = texts(&svg);
    assert!(t.contains(&"n = 30".to_owned()));
    assert!(t.contains(&"n = 1".to_owned()));
    assert!(t.contains(&"n = 1, 2 skipped".to_owned()), "{t:?}");
    // The axis is padded around 1001 (±5 %), with ticks inside.
    assert!(t.contains(&"1000".to_owned()), "{t:?}");
    // All zero: padded by ±1.
    let zero = render_box_plot(
        "zero",
        "r",
        &groups(&[("z", &[0.0, 0.0])]),
        &BoxPlotOptions::default(),
    )
    .unwrap();
    assert!(texts(&zero).contains(&"0".to_owned()));
    // Negative rewards, one group.
    let neg = render_box_plot(
        "Industrial Benchmark",
        "reward",
        &groups(&[("EFS", &[-1994.72, -2010.0, -1980.5])]),
        &BoxPlotOptions::default(),
    )
    .unwrap();
    assert_svg(&neg);
    assert!(texts(&neg).iter().any(|t| t.starts_with('-')));
}

#[test]
fn box_plot_errors_name_the_file() {
    let dir = scratch("box-errors");
    let path = dir.join("reward.svg");
    let err = figures::box_plot(&path, "t", "y", &[]).unwrap_err();
    assert_eq!(err.path, path);
    assert!(matches!(err.kind, FigureErrorKind::Empty("groups")));
    assert!(err.to_string().contains("reward.svg"), "{err}");

    let g = groups(&[
        ("ok", &[1.0]),
        ("GP", &[f64::NAN, f64::NEG_INFINITY]),
        ("empty", &[]),
    ]);
    let err = figures::box_plot(&path, "t", "y", &g).unwrap_err();
    match &err.kind {
        FigureErrorKind::NoFiniteValue { what, name } => {
            assert_eq!((*what, name.as_str()), ("group", "GP"));
        }
        other => panic!("{other:?}"),
    }
    assert!(
        err.to_string().contains("`GP` has no finite value"),
        "{err}"
    );
    assert!(!path.exists(), "nothing written on error");

    // Finite values too far apart for an axis.
    let err = render_box_plot(
        "t",
        "y",
        &groups(&[("a", &[-1e308, 1e308])]),
        &BoxPlotOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, FigureErrorKind::Range("y")), "{err:?}");

    let tiny = BoxPlotOptions {
        width: 10,
        height: 500,
    };
    let err = render_box_plot("t", "y", &groups(&[("a", &[1.0])]), &tiny).unwrap_err();
    assert!(matches!(err, FigureErrorKind::BadSize { width: 10, .. }));

    // A directory that does not exist: an I/O error with the path.
    let missing = dir.join("no-such-dir").join("x.svg");
    let err = figures::box_plot(&missing, "t", "y", &groups(&[("a", &[1.0])])).unwrap_err();
    assert!(matches!(err.kind, FigureErrorKind::Io(_)));
    assert_eq!(err.path, missing);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Simplification-like curves: mean reward against k with a min/max band.
fn simplification() -> Vec<Series> {
    let efs: Vec<(f64, f64)> = [
        838.7, 832.0, 610.1, 609.9, 614.1, 507.8, 500.6, 508.4, 939.5, 931.4, 981.7,
    ]
    .iter()
    .enumerate()
    .map(|(k, &r)| (k as f64, r))
    .collect();
    let band = efs
        .iter()
        .map(|&(k, r)| (k, r - 80.0, (r + 60.0).min(1001.0)))
        .collect();
    let linear = vec![(0.0, 844.8), (10.0, 844.8)];
    vec![
        Series::new("EFS (simplified)", efs).with_band(band),
        Series::new("Linear regression", linear),
    ]
}

#[test]
fn line_chart_contents() {
    let s = simplification();
    let svg = render_line_chart(
        "CartPole",
        "k",
        "mean reward",
        &s,
        &LineChartOptions::default(),
    )
    .unwrap();
    assert_svg(&svg);
    let t = texts(&svg);
    for want in [
        "CartPole",
        "k",
        "mean reward",
        "EFS (simplified)",
        "Linear regression",
    ] {
        assert!(t.contains(&want.to_owned()), "{want} missing in {t:?}");
    }
    // Whole-number x ticks only (k is an integer).
    for tick in ["0", "2", "4", "6", "8", "10"] {
        assert!(t.contains(&tick.to_owned()), "x tick {tick} in {t:?}");
    }
    assert!(!t.iter().any(|l| l == "0.5" || l == "2.5"), "{t:?}");
    // The band is a filled polygon; the square markers of the second series are polygons
    // too: one band + 2 markers + 1 legend key.
    assert_eq!(count(&svg, "<polygon"), 1 + 2 + 1);
    // Circle markers of the first series: 11 points + 1 legend key.
    assert_eq!(count(&svg, "<circle"), 12);
    // One line and one legend key per series.
    assert_eq!(count(&svg, "stroke=\"#0072B2\" stroke-width=\"2\""), 2);
    assert_eq!(count(&svg, "stroke=\"#D55E00\" stroke-width=\"2\""), 2);
    // The two series have different colours.
    assert!(svg.contains("#0072B2") && svg.contains("#D55E00"));
}

#[test]
fn log_scale_line_chart() {
    // Imitation MSE over generations, spanning four decades, with a zero and a NaN.
    let efs: Vec<(f64, f64)> = (0..=50)
        .map(|g| (g as f64, 0.2 * (-(g as f64) / 6.0).exp()))
        .collect();
    let mut gp: Vec<(f64, f64)> = (0..=50)
        .map(|g| (g as f64, 0.25 / (1.0 + g as f64)))
        .collect();
    gp[10].1 = 0.0; // not drawable on a log axis: skipped
    gp[20].1 = f64::NAN;
    let opts = LineChartOptions {
        y_log: true,
        ..LineChartOptions::default()
    };
    let series = [Series::new("EFS", efs), Series::new("GP", gp)];
    let svg = render_line_chart("CartPole", "generation", "imitation MSE", &series, &opts).unwrap();
    assert_svg(&svg);
    let t = texts(&svg);
    // Powers of ten label the axis: 0.2·e^(-50/6) ≈ 4.8e-5 … 0.25.
    for tick in ["1e-4", "0.001", "0.01", "0.1"] {
        assert!(t.contains(&tick.to_owned()), "y tick {tick} in {t:?}");
    }
    // GP is broken in three runs by the zero and the NaN; EFS is one; plus a legend key each.
    assert_eq!(count(&svg, "stroke=\"#0072B2\" stroke-width=\"2\""), 2);
    assert_eq!(count(&svg, "stroke=\"#D55E00\" stroke-width=\"2\""), 4);
    // 51 points per series, at most 40 markers: every second point (26 for EFS, 25 for GP
    // after the two dropped points among 49), + 1 legend key each.
    assert_eq!(count(&svg, "<circle"), 26 + 1);
    assert_eq!(count(&svg, "<polygon"), 25 + 1);

    // A short log range still gets ticks (1-2-5 within a decade).
    let narrow = [Series::new("a", vec![(0.0, 0.3), (1.0, 0.4)])];
    let svg = render_line_chart("n", "x", "y", &narrow, &opts).unwrap();
    let t = texts(&svg);
    assert!(
        t.contains(&"0.2".to_owned()) && t.contains(&"0.5".to_owned()),
        "{t:?}"
    );

    // Nothing positive: a log axis cannot show it.
    let neg = [Series::new("neg", vec![(0.0, -1.0), (1.0, 0.0)])];
    let err = render_line_chart("n", "x", "y", &neg, &opts).unwrap_err();
    assert!(
        matches!(&err, FigureErrorKind::NoPositiveValue(n) if n == "neg"),
        "{err:?}"
    );
    // …but a linear axis can.
    render_line_chart("n", "x", "y", &neg, &LineChartOptions::default()).unwrap();
}

#[test]
fn line_chart_degenerate_inputs() {
    let d = LineChartOptions::default();
    // One point; a constant series; a band of one entry; NaN band entries.
    let series = [
        Series::new("one point", vec![(3.0, 5.0)]),
        Series::new("constant", vec![(0.0, 5.0), (1.0, 5.0), (f64::NAN, 1.0)])
            .with_band(vec![(0.0, f64::NAN, 1.0), (1.0, 4.0, 6.0)]),
    ];
    let svg = render_line_chart("degenerate", "x", "y", &series, &d).unwrap();
    assert_svg(&svg);
    let svg = render_line_chart("single", "x", "y", &series[..1], &d).unwrap();
    assert_svg(&svg);
    assert!(
        texts(&svg).contains(&"5".to_owned()) || texts(&svg).iter().any(|t| t.starts_with('5'))
    );

    assert!(matches!(
        render_line_chart("t", "x", "y", &[], &d),
        Err(FigureErrorKind::Empty("series"))
    ));
    let bad = [
        Series::new("fine", vec![(0.0, 1.0)]),
        Series::new("all NaN", vec![(f64::NAN, 1.0), (1.0, f64::INFINITY)]),
    ];
    let err = render_line_chart("t", "x", "y", &bad, &d).unwrap_err();
    assert!(
        matches!(&err, FigureErrorKind::NoFiniteValue { what: "series", name } if name == "all NaN"),
        "{err:?}"
    );
    let err = render_line_chart("t", "x", "y", &[Series::new("empty", vec![])], &d).unwrap_err();
    assert!(matches!(err, FigureErrorKind::NoFiniteValue { .. }));
    let err = render_line_chart(
        "t",
        "x",
        "y",
        &[Series::new("far", vec![(-1e308, 0.0), (1e308, 1.0)])],
        &d,
    )
    .unwrap_err();
    assert!(matches!(err, FigureErrorKind::Range("x")), "{err:?}");
}

/// The smallest allowed figure, crowded: drawn without panicking.
#[test]
fn tiny_figures_still_render() {
    let many: Vec<(String, Vec<f64>)> = (0..12)
        .map(|i| {
            (
                format!("a rather long method name {i}"),
                vec![f64::from(i), 2.0 * f64::from(i)],
            )
        })
        .collect();
    let small = BoxPlotOptions {
        width: 100,
        height: 100,
    };
    assert_svg(
        &render_box_plot("a long title for a small figure", "reward", &many, &small).unwrap(),
    );
    let series: Vec<Series> = (0..9)
        .map(|i| {
            Series::new(
                format!("series {i}"),
                vec![(0.0, 1.0), (1.0, f64::from(i) + 2.0)],
            )
        })
        .collect();
    for y_log in [false, true] {
        let opts = LineChartOptions {
            width: 100,
            height: 100,
            y_log,
        };
        assert_svg(&render_line_chart("t", "x", "y", &series, &opts).unwrap());
    }
}

#[test]
fn text_is_escaped() {
    let g = groups(&[("a < b & \"c\"", &[1.0, 2.0])]);
    let svg = render_box_plot("x<y", "r&d", &g, &BoxPlotOptions::default()).unwrap();
    assert_svg(&svg);
    let t = texts(&svg);
    assert!(t.contains(&"x&lt;y".to_owned()), "{t:?}");
    assert!(t.contains(&"r&amp;d".to_owned()), "{t:?}");
    assert!(svg.contains("&lt;") && svg.contains("&quot;c&quot;"));
    assert!(!svg.contains("a < b"));
}

/// Renders each figure twice to files and compares the bytes; a changed input changes them.
#[test]
fn output_is_deterministic_and_atomic() {
    let dir = scratch("determinism");
    let write = |p: &Path| {
        figures::box_plot(p, "CartPole", "reward", &methods()).unwrap();
        std::fs::read(p).unwrap()
    };
    let (a, b) = (dir.join("a.svg"), dir.join("b.svg"));
    assert_eq!(write(&a), write(&b));
    let opts = LineChartOptions::default();
    let line = |p: &Path, s: &[Series]| {
        figures::line_chart(p, "CartPole", "k", "reward", s, &opts).unwrap();
        std::fs::read(p).unwrap()
    };
    let s = simplification();
    assert_eq!(line(&a, &s), line(&b, &s));
    let mut changed = s.clone();
    changed[1].points[0].1 = 700.0;
    assert_ne!(line(&a, &s), line(&b, &changed));
    // Overwriting in place leaves no temporary behind.
    line(&a, &s);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["a.svg", "b.svg"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Writes sample figures for a person to look at when `EFS_FIGURES_DIR` is set.
#[test]
fn sample_figures_for_inspection() {
    let Some(dir) = std::env::var_os("EFS_FIGURES_DIR") else {
        return;
    };
    let dir = PathBuf::from(dir);
    std::fs::create_dir_all(&dir).unwrap();
    figures::box_plot(
        &dir.join("box.svg"),
        "CartPole: reward per method",
        "mean reward over 100 episodes",
        &methods(),
    )
    .unwrap();
    figures::line_chart(
        &dir.join("simplification.svg"),
        "CartPole: simplification",
        "k (evolved features kept)",
        "mean reward",
        &simplification(),
        &LineChartOptions::default(),
    )
    .unwrap();
    // Degenerate and crowded box plots: every run at 1001, a single value, NaNs; then ten
    // groups with long names.
    let flat = groups(&[
        ("EFS", &[1001.0; 30]),
        ("single", &[1001.0]),
        ("with NaN", &[f64::NAN, 990.0, f64::INFINITY]),
    ]);
    figures::box_plot(&dir.join("box_flat.svg"), "CartPole: flat", "reward", &flat).unwrap();
    let many: Vec<(String, Vec<f64>)> = (0..10)
        .map(|i| {
            let v = (0..15)
                .map(|j| -2000.0 - 10.0 * f64::from(i) - f64::from(j * j))
                .collect();
            (format!("EFS without operator optimisation {i}"), v)
        })
        .collect();
    figures::box_plot(
        &dir.join("box_many.svg"),
        "Industrial Benchmark",
        "reward",
        &many,
    )
    .unwrap();
    let efs: Vec<(f64, f64)> = (0..=50)
        .map(|g| (g as f64, 0.2 * (-(g as f64) / 6.0).exp()))
        .collect();
    let band = efs.iter().map(|&(g, m)| (g, m * 0.5, m * 2.0)).collect();
    let gp: Vec<(f64, f64)> = (0..=50)
        .map(|g| (g as f64, 0.25 / (1.0 + g as f64)))
        .collect();
    figures::line_chart(
        &dir.join("mse.svg"),
        "CartPole: imitation error",
        "generation",
        "imitation MSE",
        &[
            Series::new("EFS", efs).with_band(band),
            Series::new("GP", gp),
        ],
        &LineChartOptions {
            y_log: true,
            ..LineChartOptions::default()
        },
    )
    .unwrap();
}
