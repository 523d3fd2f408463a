//! No input makes the policy loader panic: arbitrary bytes, and valid files mutated byte by
//! byte and value by value. Whatever is accepted round-trips byte for byte and evaluates.
//! (The same check runs under libFuzzer in `fuzz/`; this is the part that runs in CI.)

use std::path::Path;

use efs_ir::policy::parse_policy;
use proptest::prelude::*;
use serde_json::Value;

const VALID: &[&str] = &[
    include_str!("../../examples/policies/all_ops.json"),
    include_str!("../../examples/policies/cartpole_linear.json"),
];

/// Loads `bytes` as a policy; on success checks the round trip and runs the interpreter.
fn exercise(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    if let Ok(p) = parse_policy(text, Path::new("fuzz.json")) {
        let canonical = p.to_json();
        let again =
            parse_policy(&canonical, Path::new("again.json")).expect("canonical output reloads");
        assert_eq!(again.to_json(), canonical, "round trip is byte-identical");
        for obs in [
            vec![0.0; p.n_obs()],
            vec![f64::NAN; p.n_obs()],
            vec![-1e300; p.n_obs()],
        ] {
            let a = p.act(&obs);
            assert!(a < p.n_actions());
        }
        for id in p.live_nodes() {
            let _ = p.formula(*id);
        }
    }
}

/// A byte-level edit of a valid file.
#[derive(Debug, Clone)]
enum Edit {
    Set(usize, u8),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Insert(usize, &'static str),
}

fn edit_strategy() -> impl Strategy<Value = Edit> {
    let pos = 0..4000usize;
    prop_oneof![
        (pos.clone(), any::<u8>()).prop_map(|(p, b)| Edit::Set(p, b)),
        (pos.clone(), 1..40usize).prop_map(|(p, n)| Edit::Delete(p, n)),
        (pos.clone(), 1..80usize).prop_map(|(p, n)| Edit::Duplicate(p, n)),
        (
            pos,
            prop::sample::select(vec![
                "-",
                "9",
                "0",
                "1e308",
                "1e999",
                "-0.0",
                "4294967296",
                ",",
                "]",
                "[",
                "{",
                "}",
                "\"",
                "\\",
                "\"op\": \"mod\", ",
                "null",
                "NaN",
                "\u{2028}",
                "\"sin\"",
                "[0, 0]",
            ])
        )
            .prop_map(|(p, s)| Edit::Insert(p, s)),
    ]
}

fn apply(base: &str, edits: &[Edit]) -> Vec<u8> {
    let mut b = base.as_bytes().to_vec();
    for e in edits {
        let len = b.len().max(1);
        match *e {
            Edit::Set(p, x) => {
                if let Some(slot) = b.get_mut(p % len) {
                    *slot = x;
                }
            }
            Edit::Delete(p, n) => {
                let p = p % len;
                let end = (p + n).min(b.len());
                b.drain(p.min(end)..end);
            }
            Edit::Duplicate(p, n) => {
                let p = p % len;
                let end = (p + n).min(b.len());
                let chunk: Vec<u8> = b[p.min(end)..end].to_vec();
                b.splice(end..end, chunk);
            }
            Edit::Insert(p, s) => {
                let p = (p % len).min(b.len());
                b.splice(p..p, s.bytes());
            }
        }
    }
    b
}

/// Replaces numbers inside the JSON tree with hostile ones, keeping the syntax valid so the
/// mutations reach validation rather than the JSON parser.
fn mutate_values(v: &mut Value, picks: &mut impl Iterator<Item = (u8, i64)>) {
    match v {
        Value::Number(_) => {
            if let Some((kind, n)) = picks.next() {
                *v = match kind % 6 {
                    0 => Value::from(n),
                    1 => Value::from(n.unsigned_abs() % 64),
                    2 => Value::from(-(n.abs() % 3) - 1),
                    3 => serde_json::json!(n as f64 * 1e-7),
                    4 => Value::from(u64::MAX - n.unsigned_abs() % 2),
                    _ => v.clone(),
                };
            }
        }
        Value::String(s) => {
            if let Some((kind, _)) = picks.next() {
                match kind % 9 {
                    0 => *s = "sin".into(),
                    1 => *s = "x0".into(),
                    2 => s.push_str("*/"),
                    3 => s.clear(),
                    _ => {}
                }
            }
        }
        Value::Array(items) => {
            if let Some((kind, n)) = picks.next() {
                match kind % 11 {
                    0 if !items.is_empty() => {
                        items.remove(n.unsigned_abs() as usize % items.len());
                    }
                    1 if !items.is_empty() => {
                        let x = items[n.unsigned_abs() as usize % items.len()].clone();
                        items.push(x);
                    }
                    2 => items.reverse(),
                    _ => {}
                }
            }
            items.iter_mut().for_each(|x| mutate_values(x, picks));
        }
        Value::Object(map) => map.values_mut().for_each(|x| mutate_values(x, picks)),
        _ => {}
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        exercise(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(which in 0..VALID.len(), edits in prop::collection::vec(edit_strategy(), 1..6)) {
        exercise(&apply(VALID[which], &edits));
    }

    #[test]
    fn mutated_values_never_panic(which in 0..VALID.len(), picks in prop::collection::vec((any::<u8>(), any::<i64>()), 1..200)) {
        let mut v: Value = serde_json::from_str(VALID[which]).unwrap();
        let mut it = picks.into_iter();
        mutate_values(&mut v, &mut it);
        exercise(serde_json::to_string(&v).unwrap().as_bytes());
    }
}

#[test]
fn mutations_reach_validation() {
    // Guards the value mutator against only producing JSON errors: several distinct
    // validation failures must show up in a fixed sample.
    let mut kinds = std::collections::BTreeSet::new();
    for seed in 0..400i64 {
        let mut v: Value = serde_json::from_str(VALID[0]).unwrap();
        // Mostly "leave as is" (kinds 5, 4..8, 3..10 of each mutator), a few edits per file.
        let mut picks = (0..200).map(|i: i64| {
            let r = (seed * 7919 + i * 104_729) % 1009;
            let kind = if r % 13 == 0 { (r % 251) as u8 } else { 5 };
            (kind, seed * 1_000_003 + i * 17)
        });
        mutate_values(&mut v, &mut picks);
        if let Err(e) = parse_policy(&serde_json::to_string(&v).unwrap(), Path::new("m.json")) {
            let msg = e.to_string();
            let tail = msg.rsplit("invalid policy: ").next().unwrap_or("");
            // The message's words without numbers identify the kind of failure.
            let kind: Vec<&str> = tail
                .split_whitespace()
                .filter(|w| !w.chars().any(|c| c.is_ascii_digit()))
                .take(4)
                .collect();
            kinds.insert(kind.join(" "));
        }
    }
    assert!(kinds.len() >= 5, "mutations only produced {kinds:?}");
}
