//! The checked-in example policies are exactly what their builders produce.

use efs_tests::{all_ops_policy, cartpole_linear_policy, check_snapshot};

#[test]
fn all_ops_example_is_current() {
    let p = all_ops_policy();
    let used: std::collections::HashSet<_> =
        p.dag().nodes().iter().filter_map(|n| n.op()).collect();
    assert_eq!(used.len(), 19, "the example must use every operator");
    check_snapshot("examples/policies/all_ops.json", &p.to_json());
}

#[test]
fn cartpole_linear_example_is_current() {
    check_snapshot(
        "examples/policies/cartpole_linear.json",
        &cartpole_linear_policy().to_json(),
    );
}
