//! The simple rule teachers whose behaviour the evolution benches and `tests/gp_report.rs`
//! learn: the running time depends on the rows, the actions and what evolves, not on who
//! acted.

pub type Teacher = fn(&[f64]) -> usize;

fn cartpole(o: &[f64]) -> usize {
    usize::from(0.1 * o[0] + 0.5 * o[1] + 3.0 * o[2] + o[3] > 0.0)
}
fn acrobot(o: &[f64]) -> usize {
    if o[5] > 0.0 { 2 } else { 0 }
}
fn mountaincar(o: &[f64]) -> usize {
    if o[1] >= 0.0 { 2 } else { 0 }
}
/// A varied Industrial Benchmark behaviour: the action depends on the observation.
fn ib(o: &[f64]) -> usize {
    ((o[1] * 7.0 + o[2] * 3.0 + o[3]) as i64).rem_euclid(27) as usize
}

/// The four environments with their teachers.
pub const TEACHERS: [(&str, Teacher); 4] = [
    ("cartpole", cartpole),
    ("acrobot", acrobot),
    ("mountaincar", mountaincar),
    ("industrial-benchmark", ib),
];
