//! Datasets of continuous commands: exact round trip, users' logs, and rejection messages
//! with their line and column.

use efs_core::dataset::{
    ActionMap, Dataset, env_bounds, parse_continuous_dataset, read_continuous_dataset,
    read_env_dataset,
};
use efs_core::env::source::EnvSpec;
use efs_core::env::{EnvOptions, make};
use efs_core::policy::Bound;

const PD_OBS: &[&str] = &["cos_theta", "sin_theta", "theta_dot"];
const PD_ACT: &[&str] = &["torque"];
const PD_BOUNDS: &[Bound] = &[Bound {
    low: -2.0,
    high: 2.0,
}];
/// Two command components, for the order of command columns.
const TWO_ACT: &[&str] = &["left", "right"];
const TWO_BOUNDS: &[Bound] = &[
    Bound {
        low: -1.0,
        high: 1.0,
    },
    Bound {
        low: 0.0,
        high: 10.0,
    },
];

fn spec(id: &str) -> EnvSpec {
    EnvSpec::of(make(id, &EnvOptions::default()).unwrap().as_ref())
}

fn parse(text: &str) -> Result<Dataset, String> {
    parse_continuous_dataset(text.as_bytes(), "log.csv", PD_OBS, PD_ACT, PD_BOUNDS)
        .map_err(|e| e.to_string())
}

fn temp(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("efs-dataset-cont-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Awkward floats: signed zero, subnormals, values with long shortest forms, the bounds.
fn sample() -> Dataset {
    let mut ds = Dataset::new_continuous(PD_OBS, PD_ACT);
    let awkward = [
        0.1,
        -0.0,
        1e-300,
        -2.0,
        2.0,
        std::f64::consts::PI / 2.0,
        1.0 / 3.0,
        5e-324,
    ];
    for i in 0..40u32 {
        let o = [
            awkward[i as usize % 8],
            f64::from(i) * 0.7,
            -awkward[(i as usize + 3) % 8],
        ];
        let c = [awkward[(i as usize + 5) % 8].clamp(-2.0, 2.0)];
        ds.push_command(i / 10, i % 10, &o, &c);
    }
    ds
}

#[test]
fn the_names_are_pendulums() {
    let s = spec("pendulum");
    assert_eq!(s.obs_refs(), PD_OBS);
    assert_eq!(s.action_refs(), PD_ACT);
    assert_eq!(env_bounds(&s).unwrap(), PD_BOUNDS);
    assert_eq!(env_bounds(&spec("cartpole")), None);
}

#[test]
fn round_trip_is_exact() {
    let ds = sample();
    assert!(ds.is_continuous());
    assert_eq!(ds.len(), 40);
    assert!(ds.actions.is_empty() && ds.scores.is_none());
    let dir = temp("round-trip");
    let path = dir.join("data.csv");
    ds.write(&path).unwrap();
    let back = read_continuous_dataset(&path, PD_OBS, PD_ACT, PD_BOUNDS).unwrap();
    let via_env = read_env_dataset(&path, &spec("pendulum"), None).unwrap();
    assert_eq!(back, via_env);
    for (a, b) in ds.obs.iter().zip(&back.obs) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    let (c1, c2) = (
        ds.commands.as_ref().unwrap(),
        back.commands.as_ref().unwrap(),
    );
    assert_eq!(c1.len(), 40);
    for (a, b) in c1.iter().zip(c2) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    assert_eq!(back, ds);
    assert_eq!(back.digest(), ds.digest());
    assert_eq!(back.n_episodes(), 4);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), ds.to_csv());
    std::fs::remove_dir_all(&dir).unwrap();
    let text = ds.to_csv();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,step,cos_theta,sin_theta,theta_dot,torque"
    );
    assert_eq!(lines.next().unwrap(), "0,0,0.1,0.0,2.0,1.5707963267948966");
    assert_eq!(
        lines.next().unwrap(),
        "0,1,-0.0,0.7,-2.0,0.3333333333333333"
    );
    // The commands are in the digest: the sign of a zero command changes it.
    let mut other = ds.clone();
    let c = other.commands.as_mut().unwrap();
    let k = c.iter().position(|&x| x == 0.1).unwrap();
    c[k] = f64::from_bits(c[k].to_bits() + 1);
    assert_ne!(other.digest(), ds.digest());
    assert_eq!(ds.row_command(2), Some(&[5e-324][..]));
    assert_eq!(ds.command_columns().unwrap(), vec![c1.clone()]);
    // A discrete dataset has no commands.
    let discrete = Dataset::new(&["x"], &["a", "b"], false);
    assert!(!discrete.is_continuous());
    assert_eq!(discrete.command_columns(), None);
    assert_eq!(discrete.row_command(0), None);
}

#[test]
fn users_logs_in_any_column_order() {
    let ds = parse_continuous_dataset(
        b"right,theta_dot,reward,left,sin_theta,cos_theta\n10,0.5,-1,-1,0.25,1\n0,-0.5,-2,1,0,-1\n",
        "log.csv",
        PD_OBS,
        TWO_ACT,
        TWO_BOUNDS,
    )
    .unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.row(0), [1.0, 0.25, 0.5]);
    assert_eq!(ds.commands.as_deref(), Some(&[-1.0, 10.0, 1.0, 0.0][..]));
    assert_eq!(
        ds.command_columns().unwrap(),
        vec![vec![-1.0, 1.0], vec![10.0, 0.0]]
    );
    assert_eq!(ds.episodes, [0, 0]);
    assert_eq!(ds.steps, [0, 1]);
    assert_eq!(
        ds.header(),
        [
            "episode",
            "step",
            "cos_theta",
            "sin_theta",
            "theta_dot",
            "left",
            "right"
        ]
    );
}

#[test]
fn rejections_name_line_and_column() {
    let h = "episode,step,cos_theta,sin_theta,theta_dot,torque\n";
    let cases: &[(&str, &str)] = &[
        ("", "log.csv: the file is empty"),
        (h, "log.csv: no data rows after the header"),
        (
            "0,0,1,0,0,1\n",
            "log.csv:1: no header: the first line must name the columns (episode, step, cos_theta, sin_theta, theta_dot, torque)",
        ),
        (
            &format!("{h}0,0,1,0,0,1\n0,1,1,0,0\n"),
            "log.csv:3: 5 cells, but the header has 6",
        ),
        (
            &format!("{h}0,0,1,0,0,1\n0,1,1,0,0,strong\n"),
            "log.csv:3: column torque: not a number: \"strong\"",
        ),
        (
            &format!("{h}0,0,1,0,0,nan\n"),
            "log.csv:2: column torque: not a finite number: \"nan\"",
        ),
        (
            &format!("{h}0,0,1,0,0,-inf\n"),
            "log.csv:2: column torque: not a finite number: \"-inf\"",
        ),
        (
            &format!("{h}0,0,1,0,0,2\n0,1,1,0,0,2.5\n"),
            "log.csv:3: column torque: the command 2.5 is outside the bounds [-2, 2]",
        ),
        (
            &format!("{h}0,0,1,0,0,-2.0000000000000004\n"),
            "log.csv:2: column torque: the command -2.0000000000000004 is outside the bounds [-2, 2]",
        ),
        (
            &format!("{h}0,0,1,x,0,1\n"),
            "log.csv:2: column sin_theta: not a number: \"x\"",
        ),
        (
            &format!("{h}0,-1,1,0,0,1\n"),
            "log.csv:2: column step: not a non-negative integer: \"-1\"",
        ),
        (
            "cos_theta,sin_theta,theta_dot\n1,0,0\n",
            "log.csv:1: missing column(s) torque; the environment's observations are cos_theta, sin_theta, theta_dot and its command columns are torque",
        ),
        (
            "cos_theta,sin_theta,theta_dot,action\n1,0,0,1\n",
            "log.csv:1: column action: a log of continuous actions has no `action` column: the command goes in the column(s) torque (one number per action name, within its bounds)",
        ),
        (
            "cos_theta,sin_theta,theta_dot,torque,action\n1,0,0,1,1\n",
            "log.csv:1: column action: a log of continuous actions has no `action` column: the command goes in the column(s) torque (one number per action name, within its bounds)",
        ),
        (
            "cos_theta,sin_theta,theta_dot,torque,score_torque\n1,0,0,1,1\n",
            "log.csv:1: unknown column(s) score_torque; the environment's observations are cos_theta, sin_theta, theta_dot and its command columns are torque",
        ),
        (
            "cos,sin_theta,theta_dot\n1,0,0\n",
            "log.csv:1: missing column(s) cos_theta, torque; unknown column(s) cos; the environment's observations are cos_theta, sin_theta, theta_dot and its command columns are torque",
        ),
        (
            "torque,cos_theta,sin_theta,theta_dot,torque\n1,1,0,0,1\n",
            "log.csv:1: column torque: the column appears twice",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(parse(text).unwrap_err(), *expected, "input: {text:?}");
    }
    // The first bad command column is named, in the environment's order.
    let e = parse_continuous_dataset(
        b"cos_theta,sin_theta,theta_dot,right,left\n1,0,0,11,-3\n",
        "log.csv",
        PD_OBS,
        TWO_ACT,
        TWO_BOUNDS,
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        e,
        "log.csv:2: column left: the command -3 is outside the bounds [-1, 1]"
    );
    let missing = read_continuous_dataset(
        std::path::Path::new("/nonexistent/x.csv"),
        PD_OBS,
        PD_ACT,
        PD_BOUNDS,
    )
    .unwrap_err()
    .to_string();
    assert!(
        missing.starts_with("/nonexistent/x.csv: cannot read:"),
        "{missing}"
    );
}

#[test]
fn read_env_dataset_picks_the_reader_and_refuses_an_action_map() {
    let dir = temp("env");
    let path = dir.join("log.csv");
    std::fs::write(&path, "position,velocity,force\n-0.5,0,1\n-0.49,0.01,-1\n").unwrap();
    let mc = spec("mountaincar-continuous");
    let ds = read_env_dataset(&path, &mc, None).unwrap();
    assert_eq!(ds.commands.as_deref(), Some(&[1.0, -1.0][..]));
    let map = ActionMap::parse("0,1", 2).unwrap();
    let e = read_env_dataset(&path, &mc, Some(&map))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "{}: an action map (0:0,1:1) translates discrete action labels, but \
             `mountaincar-continuous` has continuous actions (force): its data has a command \
             column per action instead",
            path.display()
        )
    );
    // The same file for discrete MountainCar: the discrete reader and its message.
    let e = read_env_dataset(&path, &spec("mountaincar"), None)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "{}:1: missing column(s) action; unknown column(s) force; the environment's \
             observations are position, velocity and the action column is `action`",
            path.display()
        )
    );
    std::fs::write(&path, "position,velocity,force\n-0.5,0,1.5\n").unwrap();
    let e = read_env_dataset(&path, &mc, None).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}:2: column force: the command 1.5 is outside the bounds [-1, 1]",
            path.display()
        )
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[should_panic(expected = "push_command on a dataset of discrete actions")]
fn push_command_needs_a_continuous_dataset() {
    Dataset::new(PD_OBS, &["a", "b"], false).push_command(0, 0, &[0.0; 3], &[0.0, 0.0]);
}

#[test]
#[should_panic(expected = "push on a dataset of continuous commands")]
fn push_needs_a_discrete_dataset() {
    Dataset::new_continuous(PD_OBS, PD_ACT).push(0, 0, &[0.0; 3], 0, None);
}
