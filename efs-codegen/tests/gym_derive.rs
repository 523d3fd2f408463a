//! `derive --env gym:MountainCar-v0` through the Gymnasium bridge ships the bytes the native
//! port ships: the same policy (but its environment id) and the same REPORT numbers, for the
//! same seed, teacher and settings. The native port is bit-exact to Gymnasium 1.4, so any
//! difference is a bridge bug.
//!
//! Needs an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`, as `.ci/run` sets it); fails,
//! never skips, without one.

mod common;

use common::{ok, root, run_with};

/// Small settings that still run every stage: operator search, evolution, DAgger,
/// simplification, refinement, structure search, the binary32 check and held-out episodes.
const SMALL: &[&str] = &[
    "--seed",
    "3",
    "--restarts",
    "2",
    "--dagger",
    "1",
    "--dagger-episodes",
    "10",
    "--generations",
    "8",
    "--ga-population",
    "4",
    "--ga-generations",
    "2",
    "--data-episodes",
    "20",
    "--eval-episodes",
    "20",
    "--validation-episodes",
    "20",
    "--held-out-episodes",
    "60",
    "--pick-episodes",
    "60",
    "--refine-evaluations",
    "30",
    "--refine-episodes",
    "20",
    "--structure-search",
    "2",
    "--structure-episodes",
    "20",
    "--structure-evaluations",
    "20",
];

/// REPORT.md without what names the run rather than measures it: the title, the command,
/// the policy digest (the file names its environment) and the times; the environment id
/// `id` reads `mountaincar`.
fn measured(report: &str, id: &str) -> String {
    let mut out = Vec::new();
    let mut times = false;
    for line in report.lines() {
        if line.starts_with("## ") {
            times = line == "## Time per stage";
        }
        if times
            || line.starts_with("# ")
            || line.starts_with("efs-codegen derive")
            || line.starts_with("| policy digest |")
        {
            continue;
        }
        // The refinement's wall time, "(0.2 s in all)".
        let line = match (line.find(" parameters ("), line.find(" s in all)")) {
            (Some(a), Some(b)) if a < b => format!("{}{}", &line[..a], &line[b..]),
            _ => line.to_string(),
        };
        out.push(line.replace(id, "mountaincar"));
    }
    out.join("\n")
}

#[test]
fn derive_through_the_bridge_ships_the_native_policy_and_report() {
    let dir = common::temp("efs-gym-derive", "mountaincar");
    let teacher = root().join("generated/teachers/mountaincar");
    let derive = |env: &str, extra: &[&str], out: &str| {
        let out = dir.join(out);
        let mut args: Vec<String> = vec!["derive".into(), "--env".into(), env.into()];
        args.extend(["--teacher".into(), teacher.display().to_string()]);
        args.extend(SMALL.iter().map(|s| s.to_string()));
        args.extend(extra.iter().map(|s| s.to_string()));
        args.extend(["--out".into(), out.display().to_string()]);
        ok(&run_with(&args, "2"));
        let policy = std::fs::read_to_string(out.join("policy.json")).unwrap();
        let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
        (policy, report)
    };
    let (native, native_report) = derive("mountaincar", &[], "native");
    let v: serde_json::Value = serde_json::from_str(&native).unwrap();
    let names = |k: &str| {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let (obs, acts) = (names("observations"), names("actions"));
    let (bridged, bridged_report) = derive(
        "gym:MountainCar-v0",
        &["--obs-names", &obs, "--action-names", &acts],
        "gym",
    );
    // The same policy, numbers bit for bit, but its environment and how it was made.
    let mut b: serde_json::Value = serde_json::from_str(&bridged).unwrap();
    assert_eq!(b["env"], "gym:MountainCar-v0");
    assert_eq!(
        b["provenance"]["gym"],
        serde_json::json!({"gymnasium": "1.4.0"})
    );
    b["env"] = "mountaincar".into();
    b["provenance"].as_object_mut().unwrap().remove("gym");
    assert_eq!(b, v, "the bridged policy differs");
    let (a, b) = (
        measured(&native_report, "mountaincar"),
        measured(&bridged_report, "gym:MountainCar-v0"),
    );
    assert!(a.contains("held-out"), "{a}");
    assert_eq!(a, b, "the REPORT numbers differ");
}
