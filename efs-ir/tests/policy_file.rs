//! The policy file: byte-identical round trips, and one test per way of being invalid, each
//! with its own message naming the file.

use std::path::Path;

use efs_ir::policy::{Policy, parse_policy};
use serde_json::{Value, json};

const BASE: &str = r#"{
  "format_version": 1,
  "env": "cartpole",
  "observations": ["x", "x_dot", "theta", "theta_dot"],
  "actions": ["push_left", "push_right"],
  "operators": ["add", "mul", "sin"],
  "nodes": [
    {"input": 0},
    {"input": 2},
    {"op": "sin", "args": [1]},
    {"const": 0.5},
    {"op": "mul", "args": [3, 2]},
    {"op": "add", "args": [0, 4]}
  ],
  "heads": [
    {"intercept": 0.0, "features": [], "coefficients": []},
    {"intercept": -0.25, "features": [5, 1], "coefficients": [1.5, 3.0]}
  ],
  "provenance": {"seed": 7, "reward": 500.0, "episodes": 100, "tool_version": "0.1.0"}
}
"#;

fn base() -> Value {
    serde_json::from_str(BASE).unwrap()
}

/// The error message for `text`, with the file name `bad.json`.
#[track_caller]
fn rejection(text: &str) -> String {
    match parse_policy(text, Path::new("bad.json")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// Applies `edit` to the base policy and returns the rejection message.
#[track_caller]
fn reject_edit(edit: impl FnOnce(&mut Value)) -> String {
    let mut v = base();
    edit(&mut v);
    rejection(&serde_json::to_string_pretty(&v).unwrap())
}

#[test]
fn round_trip_is_byte_identical() {
    let p = parse_policy(BASE, Path::new("base.json")).unwrap();
    assert_eq!(p.to_json(), BASE, "the base text is already canonical");
    let again = parse_policy(&p.to_json(), Path::new("again.json")).unwrap();
    assert_eq!(again.to_json(), BASE);
    assert_eq!(again, p);
    assert_eq!(p.digest(), again.digest());
    // A non-canonical layout of the same policy gives the same canonical bytes.
    let compact = serde_json::to_string(&base()).unwrap();
    assert_eq!(
        parse_policy(&compact, Path::new("c.json"))
            .unwrap()
            .to_json(),
        BASE
    );
}

#[test]
fn floats_round_trip_exactly() {
    let tricky = [
        0.1,
        1.0 / 3.0,
        -0.0,
        5e-324,
        1.7976931348623157e308,
        2.2250738585072014e-308,
        1e-7,
        123456789.125,
    ];
    for &c in &tricky {
        let text = reject_or_accept_const(c);
        let p = parse_policy(&text, Path::new("f.json")).unwrap();
        let Value::Object(root) = serde_json::from_str::<Value>(&p.to_json()).unwrap() else {
            panic!()
        };
        let got = root["nodes"][3]["const"].as_f64().unwrap();
        assert_eq!(got.to_bits(), c.to_bits(), "{c:e}");
        assert_eq!(
            p.to_json(),
            parse_policy(&p.to_json(), Path::new("g.json"))
                .unwrap()
                .to_json()
        );
    }
}

fn reject_or_accept_const(c: f64) -> String {
    let mut v = base();
    v["nodes"][3] = json!({"const": c});
    serde_json::to_string(&v).unwrap()
}

#[test]
fn interpreter_follows_the_formula() {
    let p = parse_policy(BASE, Path::new("base.json")).unwrap();
    let obs = [0.2, 9.0, -0.3, 9.0];
    let want = -0.25 + 1.5 * (0.2 + 0.5 * (-0.3f64).sin()) + 3.0 * -0.3;
    let s = p.scores(&obs);
    assert_eq!(s[0].to_bits(), 0.0f64.to_bits());
    assert_eq!(s[1].to_bits(), want.to_bits());
    assert_eq!(p.act(&obs), usize::from(want > 0.0));
    let cols: Vec<Vec<f64>> = obs.iter().map(|&x| vec![x, -x]).collect();
    let refs: Vec<&[f64]> = cols.iter().map(Vec::as_slice).collect();
    let batch = p.scores_batch(&refs);
    assert_eq!(batch[1][0].to_bits(), want.to_bits());
    let neg: Vec<f64> = obs.iter().map(|x| -x).collect();
    assert_eq!(batch[1][1].to_bits(), p.scores(&neg)[1].to_bits());
}

#[test]
fn malformed_json_names_line_and_column() {
    let text = BASE.replace("\"env\": \"cartpole\",", "\"env\": \"cartpole\"");
    assert_eq!(
        rejection(&text),
        "bad.json: line 4, column 3: malformed JSON: expected `,` or `}`"
    );
    assert_eq!(
        rejection(""),
        "bad.json: line 1, column 0: unexpected end of file: EOF while parsing a value"
    );
    assert!(rejection("{\"format_version\": 1,").contains("unexpected end of file"));
    assert!(
        rejection("[1, 2]")
            .starts_with("bad.json: line 1, column 5: invalid policy: invalid type: integer `2`")
    );
}

#[test]
fn unknown_operator() {
    let m = reject_edit(|v| v["nodes"][2]["op"] = json!("tan"));
    assert!(
        m.starts_with("bad.json: line 27, column 17: invalid policy: "),
        "{m}"
    );
    assert!(
        m.contains("unknown operator `tan` (known: add, sub, mul, div, mod, max, min, neg,"),
        "{m}"
    );
    let m = reject_edit(|v| v["operators"][0] = json!("pow"));
    assert!(m.contains("unknown operator `pow`"), "{m}");
}

#[test]
fn wrong_arity() {
    let m = reject_edit(|v| v["nodes"][2]["args"] = json!([1, 0]));
    assert!(
        m.contains("operator `sin` takes 1 argument(s), got 2"),
        "{m}"
    );
    let m = reject_edit(|v| v["nodes"][4]["args"] = json!([3]));
    assert!(
        m.contains("operator `mul` takes 2 argument(s), got 1"),
        "{m}"
    );
    let m = reject_edit(|v| v["nodes"][4] = json!({"op": "mul"}));
    assert!(m.contains("operator node `mul` has no `args`"), "{m}");
}

#[test]
fn malformed_nodes() {
    let m = reject_edit(|v| v["nodes"][0] = json!({"input": 0, "const": 1.0}));
    assert!(m.contains("a node must be exactly one of"), "{m}");
    let m = reject_edit(|v| v["nodes"][0] = json!({"variable": 0}));
    assert!(m.contains("unknown field `variable`"), "{m}");
    let m = reject_edit(|v| v["nodes"][0] = json!({"input": -1}));
    assert!(m.contains("invalid value: integer `-1`"), "{m}");
}

#[test]
fn forward_reference_or_cycle() {
    let m = reject_edit(|v| v["nodes"][2]["args"] = json!([4]));
    assert_eq!(
        m,
        "bad.json: invalid policy: node 2: argument 4 does not refer to an earlier node \
         (children must come before parents; this is a forward reference or a cycle)"
    );
    let m = reject_edit(|v| v["nodes"][2]["args"] = json!([2]));
    assert!(
        m.contains("node 2: argument 2 does not refer to an earlier node"),
        "{m}"
    );
    let m = reject_edit(|v| v["nodes"][2]["args"] = json!([4000000000u64]));
    assert!(m.contains("argument 4000000000 does not refer"), "{m}");
}

#[test]
fn duplicate_node() {
    let m = reject_edit(|v| v["nodes"][3] = json!({"input": 2}));
    assert_eq!(
        m,
        "bad.json: invalid policy: node 3 is identical to node 1: each subexpression must be stored once"
    );
}

#[test]
fn input_out_of_range() {
    let m = reject_edit(|v| v["nodes"][1] = json!({"input": 4}));
    assert_eq!(
        m,
        "bad.json: invalid policy: node 1: input index 4 is out of range (the policy has 4 observations)"
    );
}

#[test]
fn coefficient_count_mismatch() {
    let m = reject_edit(|v| v["heads"][1]["coefficients"] = json!([1.5]));
    assert_eq!(
        m,
        "bad.json: invalid policy: head 1 (push_right): 2 features but 1 coefficients"
    );
}

#[test]
fn head_count_and_features() {
    let m = reject_edit(|v| {
        v["heads"]
            .as_array_mut()
            .unwrap()
            .pop()
            .map(|_| ())
            .unwrap()
    });
    assert_eq!(
        m,
        "bad.json: invalid policy: the policy has 2 actions but 1 heads"
    );
    let m = reject_edit(|v| v["heads"][1]["features"] = json!([5, 6]));
    assert_eq!(
        m,
        "bad.json: invalid policy: head 1 (push_right): feature node 6 does not exist (the DAG has 6 nodes)"
    );
    let m = reject_edit(|v| v["heads"][1]["features"] = json!([5, 5]));
    assert_eq!(
        m,
        "bad.json: invalid policy: head 1 (push_right): feature node 5 is listed twice"
    );
}

#[test]
fn non_finite_numbers() {
    // JSON has no NaN or infinity literals; an overflowing literal is caught by the parser...
    let text = BASE.replace("{\"const\": 0.5}", "{\"const\": 1e999}");
    assert!(
        rejection(&text).contains("number out of range"),
        "{}",
        rejection(&text)
    );
    let text = BASE.replace("{\"const\": 0.5}", "{\"const\": NaN}");
    assert!(
        rejection(&text).contains("malformed JSON"),
        "{}",
        rejection(&text)
    );
    // ...and policies built in code are checked by validation.
    let mut p: Policy = serde_json::from_str(BASE).unwrap();
    p.nodes[3] = efs_ir::dag::Node::Const(f64::INFINITY);
    assert_eq!(
        p.clone().validate().unwrap_err().to_string(),
        "node 3: constant inf is not a finite number"
    );
    let mut q: Policy = serde_json::from_str(BASE).unwrap();
    q.heads[1].coefficients[0] = f64::NAN;
    assert_eq!(
        q.validate().unwrap_err().to_string(),
        "head 1 (push_right): coefficient of node 5: NaN is not a finite number"
    );
    let mut r: Policy = serde_json::from_str(BASE).unwrap();
    r.heads[0].intercept = f64::NEG_INFINITY;
    assert_eq!(
        r.validate().unwrap_err().to_string(),
        "head 0 (push_left): intercept -inf is not a finite number"
    );
}

#[test]
fn names_must_be_plain_identifiers() {
    for bad in ["", "1x", "x-dot", "θ", "x dot", "a\"b", "*/", "x\ny"] {
        let m = reject_edit(|v| v["observations"][1] = json!(bad));
        assert!(
            m.contains("is not a plain ASCII identifier"),
            "{bad:?}: {m}"
        );
    }
    let m = reject_edit(|v| v["actions"][0] = json!("push left"));
    assert_eq!(
        m,
        "bad.json: invalid policy: action name \"push left\" is not a plain ASCII identifier \
         ([A-Za-z_][A-Za-z0-9_]*, at most 64 characters)"
    );
    let m = reject_edit(|v| v["observations"][1] = json!("sin"));
    assert!(m.contains("observation name \"sin\" is reserved"), "{m}");
    let m = reject_edit(|v| v["observations"][1] = json!("x3"));
    assert!(
        m.contains("`x3` denotes observation 3, but this is observation 1"),
        "{m}"
    );
    let m = reject_edit(|v| v["env"] = json!("Cart Pole"));
    assert!(
        m.contains("environment id \"Cart Pole\" is not a lower-case name"),
        "{m}"
    );
}

#[test]
fn duplicate_names() {
    let m = reject_edit(|v| v["observations"][3] = json!("x"));
    assert_eq!(
        m,
        "bad.json: invalid policy: duplicate observation name \"x\""
    );
    let m = reject_edit(|v| v["actions"][1] = json!("push_left"));
    assert_eq!(
        m,
        "bad.json: invalid policy: duplicate action name \"push_left\""
    );
    let m = reject_edit(|v| v["operators"] = json!(["add", "mul", "sin", "mul"]));
    assert_eq!(
        m,
        "bad.json: invalid policy: operator `mul` is listed twice in the operator set"
    );
}

#[test]
fn unsupported_format_version() {
    let m = reject_edit(|v| v["format_version"] = json!(3));
    assert_eq!(
        m,
        "bad.json: invalid policy: unsupported format_version 3 (this build reads versions 1 \
         and 2)"
    );
}

#[test]
fn operator_outside_the_set() {
    let m = reject_edit(|v| v["operators"] = json!(["add", "mul"]));
    assert_eq!(
        m,
        "bad.json: invalid policy: node 2: operator `sin` is not in the policy's operator set"
    );
}

#[test]
fn empty_and_unknown_fields() {
    let m = reject_edit(|v| v["actions"] = json!([]));
    assert!(m.contains("a policy needs at least one action"), "{m}");
    let m = reject_edit(|v| v["extra"] = json!(1));
    assert!(m.contains("unknown field `extra`"), "{m}");
    let m = reject_edit(|v| {
        v.as_object_mut().unwrap().remove("heads");
    });
    assert!(m.contains("missing field `heads`"), "{m}");
}

#[test]
fn too_deep_or_too_large() {
    let mut v = base();
    let nodes = v["nodes"].as_array_mut().unwrap();
    for i in 0..300 {
        nodes.push(json!({"op": "sin", "args": [5 + i]}));
    }
    let m = rejection(&serde_json::to_string(&v).unwrap());
    assert!(
        m.contains("expression depth 257 exceeds the limit of 256"),
        "{m}"
    );
    let mut v = base();
    let nodes = v["nodes"].as_array_mut().unwrap();
    for i in 0..40 {
        nodes.push(json!({"op": "add", "args": [5 + i, 5 + i]}));
    }
    v["heads"][1]["features"] = json!([45]);
    v["heads"][1]["coefficients"] = json!([1.0]);
    let m = rejection(&serde_json::to_string(&v).unwrap());
    assert!(m.contains("node 45: expression size"), "{m}");
}

#[test]
fn missing_file_and_bad_utf8() {
    let e = efs_ir::policy::load_policy(Path::new("/nonexistent/p.json"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/p.json: cannot read:"), "{e}");
    let dir = std::env::temp_dir().join(format!("efs-policy-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("p.json");
    std::fs::write(&p, b"{\"env\": \"\xff\"}").unwrap();
    let e = efs_ir::policy::load_policy(&p).unwrap_err().to_string();
    assert!(e.ends_with("p.json: not UTF-8 text (byte 9)"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
