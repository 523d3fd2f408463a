//! Continuous policies (format version 2): the file, its validation, and the clip with its
//! NaN rule, in binary64 and binary32.

use std::path::Path;

use efs_ir::policy::{Bound, Form, parse_policy};
use serde_json::Value;

/// A pendulum-like policy: `torque = clip(0.5 - 2 * theta_dot + x0 * x1, -2, 2)`, and a
/// second actuator `valve = clip(x1, 0, 1)`.
const BASE: &str = r#"{
  "format_version": 2,
  "env": "pendulum",
  "observations": ["cos_theta", "sin_theta", "theta_dot"],
  "actions": ["torque", "valve"],
  "operators": ["mul"],
  "nodes": [
    {"input": 2},
    {"input": 0},
    {"input": 1},
    {"op": "mul", "args": [1, 2]}
  ],
  "heads": [
    {"intercept": 0.5, "features": [0, 3], "coefficients": [-2.0, 1.0]},
    {"intercept": 0.0, "features": [2], "coefficients": [1.0]}
  ],
  "form": {
    "kind": "continuous",
    "bounds": [[-2.0, 2.0], [0.0, 1.0]]
  },
  "provenance": {"seed": 7, "tool_version": "0.1.0"}
}
"#;

fn edit(f: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(BASE).unwrap();
    f(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

#[track_caller]
fn rejection(text: &str) -> String {
    match parse_policy(text, Path::new("bad.json")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_continuous_policy_round_trips_byte_for_byte() {
    let p = parse_policy(BASE, Path::new("p.json")).unwrap();
    assert_eq!(p.to_json(), BASE, "the base text is canonical");
    assert!(p.is_continuous());
    let bounds = p.form().bounds().unwrap();
    assert_eq!(
        bounds,
        [
            Bound {
                low: -2.0,
                high: 2.0
            },
            Bound {
                low: 0.0,
                high: 1.0
            }
        ]
    );
}

#[test]
fn commands_are_the_scores_clipped_and_a_nan_is_the_midpoint() {
    let p = parse_policy(BASE, Path::new("p.json")).unwrap();
    // torque = 0.5 - 2 * 0.1 + 0.5 * 0.25 = 0.425; valve = 0.25.
    assert_eq!(
        p.commands(&[0.5, 0.25, 0.1]),
        [0.5 - 2.0 * 0.1 + 0.5 * 0.25, 0.25]
    );
    // Clipped both ways.
    assert_eq!(p.commands(&[0.0, 3.0, -5.0]), [2.0, 1.0]);
    assert_eq!(p.commands(&[0.0, -3.0, 5.0]), [-2.0, 0.0]);
    // NaN scores give the midpoints, 0 and 0.5.
    assert_eq!(p.commands(&[0.0, f64::NAN, 0.0]), [0.0, 0.5]);
    // Infinite scores clip (0 * inf would be a NaN: cos_theta is 1 here).
    assert_eq!(p.commands(&[1.0, f64::INFINITY, 0.0]), [2.0, 1.0]);
    // A -0.0 score inside the bounds stays -0.0 (no max/min that might flip its sign).
    let b = Bound {
        low: -1.0,
        high: 1.0,
    };
    assert_eq!(b.command(-0.0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(b.command_f32(-0.0).to_bits(), (-0.0f32).to_bits());
    // The same as the scores where nothing is clipped.
    let obs = [0.3, 0.2, 0.05];
    assert_eq!(p.commands(&obs), p.scores(&obs));
    let mut rows = [0.0; 4];
    p.command_rows(&[0.5, 0.25, 0.1, 0.0, 3.0, -5.0], &mut rows);
    assert_eq!(rows, [0.5 - 2.0 * 0.1 + 0.5 * 0.25, 0.25, 2.0, 1.0]);
}

#[test]
fn binary32_commands_round_the_bounds_and_the_midpoint_once() {
    let b = Bound {
        low: -0.1,
        high: 0.7,
    };
    assert_eq!(b.command_f32(-5.0).to_bits(), (-0.1f32).to_bits());
    assert_eq!(b.command_f32(5.0).to_bits(), 0.7f32.to_bits());
    let mid = (0.5 * -0.1 + 0.5 * 0.7) as f32;
    assert_eq!(b.command_f32(f32::NAN).to_bits(), mid.to_bits());
    assert_eq!(b.midpoint(), 0.5 * -0.1 + 0.5 * 0.7);
    // A score between the f64 bound and its f32 rounding is compared with the f32 bound.
    let low32 = -0.1f32;
    let inside = f32::from_bits(low32.to_bits() - 1); // just above -0.1f32 in value
    assert!(inside > low32);
    assert_eq!(b.command_f32(inside).to_bits(), inside.to_bits());
    let p = parse_policy(BASE, Path::new("p.json")).unwrap();
    assert_eq!(p.commands_f32(&[0.0, 3.0, -5.0]), [2.0f32, 1.0]);
    assert_eq!(p.commands_f32(&[0.0, f64::NAN, 0.0]), [0.0f32, 0.5]);
}

#[test]
fn version_1_has_no_form_and_version_2_may_be_argmax() {
    let e = rejection(&edit(|v| v["format_version"] = 1.into()));
    assert!(
        e.contains("bad.json") && e.contains("needs format_version 2, the file says 1"),
        "{e}"
    );
    let e = rejection(&edit(|v| v["format_version"] = 3.into()));
    assert!(e.contains("unsupported format_version 3"), "{e}");
    // Version 2 without a form is an argmax policy, and is written as it was read.
    let text = edit(|v| {
        v.as_object_mut().unwrap().remove("form");
    });
    let p = parse_policy(&text, Path::new("p.json")).unwrap();
    assert_eq!(p.form(), &Form::Argmax);
    assert_eq!(p.policy().format_version, 2);
    assert!(!p.to_json().contains("\"form\""));
    // Scores [0.5, 0.9] and [0.5, 0.1].
    assert_eq!(p.act(&[0.0, 0.9, 0.0]), 1);
    assert_eq!(p.act(&[0.0, 0.1, 0.0]), 0);
}

#[test]
fn inconsistent_bounds_are_refused() {
    let e = rejection(&edit(|v| {
        v["form"]["bounds"] = serde_json::json!([[-2.0, 2.0]])
    }));
    assert!(e.contains("2 actions but 1 bounds"), "{e}");
    let e = rejection(&edit(|v| {
        v["form"]["bounds"][1] = serde_json::json!([1.0, 0.0])
    }));
    assert!(
        e.contains("action valve: bounds [1, 0] are not finite numbers with low <= high"),
        "{e}"
    );
    let e = rejection(&edit(|v| {
        v["form"]["bounds"][0] = serde_json::json!([-2.0])
    }));
    assert!(e.contains("bad.json") && e.contains("line"), "{e}");
    let e = rejection(&edit(|v| v["form"]["kind"] = "softmax".into()));
    assert!(e.contains("softmax"), "{e}");
    let e = rejection(&edit(|v| v["form"]["scale"] = 1.0.into()));
    assert!(e.contains("scale"), "{e}");
    // JSON has no infinity: an out-of-range number is a parse error naming the place.
    let text = BASE.replace("[-2.0, 2.0]", "[-2.0, 1e999]");
    let e = rejection(&text);
    assert!(
        e.contains("bad.json: line 19") && e.contains("out of range"),
        "{e}"
    );
}
