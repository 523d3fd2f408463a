//! Behaviour datasets: exact round trip, users' logs, action maps and rejection messages.

use efs_core::dataset::{ActionMap, Dataset, parse_dataset, read_dataset};

const CP_OBS: &[&str] = &["x", "x_dot", "theta", "theta_dot"];
const CP_ACT: &[&str] = &["push_left", "push_right"];
const MC_OBS: &[&str] = &["position", "velocity"];
const MC_ACT: &[&str] = &["accel_left", "no_accel", "accel_right"];

fn parse(
    text: &str,
    obs: &[&str],
    act: &[&str],
    map: Option<&ActionMap>,
) -> Result<Dataset, String> {
    parse_dataset(text.as_bytes(), "log.csv", obs, act, map).map_err(|e| e.to_string())
}

fn err(text: &str) -> String {
    parse(text, CP_OBS, CP_ACT, None).unwrap_err()
}

fn sample() -> Dataset {
    let mut ds = Dataset::new(CP_OBS, CP_ACT, true);
    let awkward = [
        0.1,
        -0.0,
        1e-300,
        -2.5e300,
        f64::MIN_POSITIVE,
        std::f64::consts::PI,
        1.0 / 3.0,
        5e-324,
    ];
    for i in 0..40u32 {
        let o = [
            awkward[i as usize % 8],
            f64::from(i) * 0.7,
            -awkward[(i as usize + 3) % 8],
            f64::from(i).sqrt(),
        ];
        let s = [f32::from_bits(0x3e4c_cccd + i), -1.0e-30 * i as f32];
        ds.push(i / 10, i % 10, &o, i % 2, Some(&s));
    }
    ds
}

#[test]
fn round_trip_is_exact() {
    let ds = sample();
    let dir = std::env::temp_dir().join(format!("efs-dataset-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("data.csv");
    ds.write(&path).unwrap();
    let back = read_dataset(&path, CP_OBS, CP_ACT, None).unwrap();
    assert_eq!(back.len(), 40);
    for (a, b) in ds.obs.iter().zip(&back.obs) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    let (s1, s2) = (ds.scores.as_ref().unwrap(), back.scores.as_ref().unwrap());
    for (a, b) in s1.iter().zip(s2) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    assert_eq!(back, ds);
    assert_eq!(back.digest(), ds.digest());
    assert_eq!(back.n_episodes(), 4);
    assert_eq!(back.column(1)[3], 3.0 * 0.7);
    let cols = back.columns();
    assert_eq!(cols.len(), 4);
    assert_eq!(cols[3][9], 3.0);
    assert_eq!(back.row(2)[1], cols[1][2]);
    // The file is exactly the canonical text, and no temporary file is left behind.
    assert_eq!(std::fs::read_to_string(&path).unwrap(), ds.to_csv());
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("data.csv")]);
    std::fs::remove_dir_all(&dir).unwrap();
    let head = ds.to_csv().lines().next().unwrap().to_string();
    assert_eq!(
        head,
        "episode,step,x,x_dot,theta,theta_dot,action,score_push_left,score_push_right"
    );
    // A different value changes the digest.
    let mut other = ds.clone();
    other.obs[5] = f64::from_bits(other.obs[5].to_bits() + 1);
    assert_ne!(other.digest(), ds.digest());
}

#[test]
fn users_logs_need_only_observations_and_action() {
    let ds = parse(
        "theta_dot,action,theta,reward,x_dot,x\n0.5,1,0.25,1.0,-1,2\n0.75,0,0,1,0,1e-3\n",
        CP_OBS,
        CP_ACT,
        None,
    )
    .unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.row(0), [2.0, -1.0, 0.25, 0.5]);
    assert_eq!(ds.actions, [1, 0]);
    assert_eq!(ds.episodes, [0, 0]);
    assert_eq!(ds.steps, [0, 1]);
    assert!(ds.scores.is_none());
}

#[test]
fn action_maps() {
    let m = ActionMap::parse("2,0,1", 3).unwrap();
    assert_eq!(
        (m.get(0), m.get(1), m.get(2), m.get(3)),
        (Some(2), Some(0), Some(1), None)
    );
    assert_eq!(m.to_spec(), "0:2,1:0,2:1");
    let pm = ActionMap::parse("-1:0, 0:1, 1:2", 3).unwrap();
    let log = "position,velocity,action\n-0.5,0.01,-1\n-0.4,0.02,1\n-0.3,0,0\n";
    let ds = parse(log, MC_OBS, MC_ACT, Some(&pm)).unwrap();
    assert_eq!(ds.actions, [0, 2, 1]);
    let e = parse(log, MC_OBS, MC_ACT, None).unwrap_err();
    assert_eq!(
        e,
        "log.csv:2: column action: action -1 is out of range: the environment has 3 actions (0..2); use --action-map to translate other labels"
    );
    let e = parse(log, MC_OBS, MC_ACT, Some(&m)).unwrap_err();
    assert_eq!(
        e,
        "log.csv:2: column action: label -1 is not in the action map (0:2,1:0,2:1)"
    );
    assert_eq!(
        ActionMap::parse("0,3", 3).unwrap_err(),
        "action map item 2: action 3 is out of range (the environment has 3 actions)"
    );
    assert_eq!(
        ActionMap::parse("1:0,1:2", 3).unwrap_err(),
        "action map: label 1 appears twice"
    );
    assert_eq!(
        ActionMap::parse("a:1", 3).unwrap_err(),
        "action map item 1: label \"a\" is not an integer"
    );
    assert_eq!(
        ActionMap::parse("0,-2", 3).unwrap_err(),
        "action map item 2: action \"-2\" is not a non-negative integer"
    );
}

#[test]
fn rejections_name_row_and_column() {
    let h = "episode,step,x,x_dot,theta,theta_dot,action\n";
    let cases: &[(&str, &str)] = &[
        ("", "log.csv: the file is empty"),
        (h, "log.csv: no data rows after the header"),
        (
            "0,0,1,2,3,4,1\n",
            "log.csv:1: no header: the first line must name the columns (episode, step, x, x_dot, theta, theta_dot, action)",
        ),
        (
            &format!("{h}0,0,1,2,3,4,1\n0,1,1,2,3,1\n"),
            "log.csv:3: 6 cells, but the header has 7",
        ),
        (
            &format!("{h}0,0,1,2,3,4,1\n0,1,1,two,3,4,1\n"),
            "log.csv:3: column x_dot: not a number: \"two\"",
        ),
        (
            &format!("{h}0,0,1,2,nan,4,1\n"),
            "log.csv:2: column theta: not a finite number: \"nan\"",
        ),
        (
            &format!("{h}0,0,1,2,3,-inf,1\n"),
            "log.csv:2: column theta_dot: not a finite number: \"-inf\"",
        ),
        (
            &format!("{h}0,0,1,2,3,4,2\n"),
            "log.csv:2: column action: action 2 is out of range: the environment has 2 actions (0..1); use --action-map to translate other labels",
        ),
        (
            &format!("{h}0,0,1,2,3,4,1.0\n"),
            "log.csv:2: column action: not an integer action: \"1.0\"",
        ),
        (
            &format!("{h}-1,0,1,2,3,4,1\n"),
            "log.csv:2: column episode: not a non-negative integer: \"-1\"",
        ),
        (
            "episode,step,cart_pos,x_dot,theta,theta_dot,action\n0,0,1,2,3,4,1\n",
            "log.csv:1: missing column(s) x; unknown column(s) cart_pos; the environment's observations are x, x_dot, theta, theta_dot and the action column is `action`",
        ),
        (
            "x,x_dot,theta,theta_dot\n1,2,3,4\n",
            "log.csv:1: missing column(s) action; the environment's observations are x, x_dot, theta, theta_dot and the action column is `action`",
        ),
        (
            "x,x,x_dot,theta,theta_dot,action\n1,1,2,3,4,0\n",
            "log.csv:1: column x: the column appears twice",
        ),
        (
            "x,x_dot,theta,theta_dot,action,score_push_left\n1,2,3,4,0,0.5\n",
            "log.csv:1: some score columns but not score_push_right",
        ),
        (
            "x,x_dot,theta,theta_dot,action,score_push_left,score_push_right\n1,2,3,4,0,0.5,1e39\n",
            "log.csv:2: column score_push_right: not a finite number: \"1e39\"",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(err(text), *expected, "input: {text:?}");
    }
    let missing = read_dataset(
        std::path::Path::new("/nonexistent/x.csv"),
        CP_OBS,
        CP_ACT,
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        missing.starts_with("/nonexistent/x.csv: cannot read:"),
        "{missing}"
    );
}

#[test]
fn a_full_sized_dataset_is_fast() {
    // 100 episodes × 1001 steps, written and read back.
    let mut ds = Dataset::new(CP_OBS, CP_ACT, true);
    for e in 0..100u32 {
        for s in 0..1001u32 {
            let o = [f64::from(s) * 1e-3, -0.1, f64::from(e) * 0.01, 0.3333];
            ds.push(e, s, &o, (s + e) % 2, Some(&[0.25, -0.5]));
        }
    }
    let start = std::time::Instant::now();
    let text = ds.to_csv();
    let back = parse_dataset(text.as_bytes(), "big.csv", CP_OBS, CP_ACT, None).unwrap();
    assert_eq!(back.len(), 100_100);
    assert_eq!(back, ds);
    assert!(start.elapsed().as_secs_f64() < 5.0, "{:?}", start.elapsed());
}
