//! `efs_ir::printed`: the numbers `show --digits D` prints are the numbers of the rounded
//! policy, and the printed formula evaluates to the rounded policy's scores.

use efs_ir::dag::Node;
use efs_ir::eval::eval_row;
use efs_ir::infix::parse_into;
use efs_ir::policy::{PolicyBuilder, ValidPolicy};
use efs_ir::printed::{Digits, decimal, print, round};

fn d(n: u32) -> Digits {
    Digits::new(n).unwrap()
}

/// SplitMix64, for deterministic test values.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Finite values of every magnitude: random bit patterns (subnormals and huge ones
/// included), random decimals of a few digits (where rounding ties live), and boundaries.
fn values() -> Vec<f64> {
    let mut s = 7;
    let mut v = vec![
        0.0,
        -0.0,
        5e-324,
        -5e-324,
        2.2250738585072014e-308,
        f64::MAX,
        -f64::MAX,
        1.7976e308,
        1.0,
        0.1,
        0.5,
        2.5,
        -9.9996,
        0.00012345678,
        1234.5,
        4.0e6,
    ];
    while v.len() < 3000 {
        let x = f64::from_bits(splitmix(&mut s));
        if x.is_finite() {
            v.push(x);
        }
        let digits = splitmix(&mut s) % 100_000;
        let exp = (splitmix(&mut s) % 41) as i32 - 20;
        v.push(digits as f64 * 10f64.powi(exp));
    }
    v
}

/// The significant digits of a printed number: its digits without sign, point, exponent
/// and leading zeros.
fn significant(text: &str) -> usize {
    let mantissa = text.split('e').next().unwrap();
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let trimmed = digits.trim_start_matches('0');
    if trimmed.is_empty() {
        // Zero: all its digits count ("0.000" has 4).
        digits.len()
    } else {
        trimmed.len()
    }
}

#[test]
fn the_examples_of_the_issue() {
    assert_eq!(decimal(0.00012345678, d(4)), "0.0001235");
    assert_eq!(round(0.00012345678, d(4)), 0.0001235);
    assert_eq!(decimal(-0.00012345678, d(4)), "-0.0001235");
    assert_eq!(decimal(0.00012345678, d(2)), "0.00012");
    assert_eq!(decimal(0.00012345678, d(17)), "0.00012345678000000001");
    assert_eq!(decimal(4.2e6, d(4)), "4.200e6");
    assert_eq!(
        decimal(-1234.5, d(4)),
        "-1234",
        "ties to even on the exact value"
    );
    assert_eq!(decimal(1235.5, d(4)), "1236");
}

#[test]
fn negative_zero_keeps_its_sign() {
    for n in [1, 4, 17] {
        let r = round(-0.0, d(n));
        assert_eq!(r.to_bits(), (-0.0f64).to_bits(), "{n} digits");
        assert_eq!(round(0.0, d(n)).to_bits(), 0);
    }
    assert_eq!(decimal(-0.0, d(4)), "-0.000");
    assert_eq!(decimal(0.0, d(1)), "0");
}

#[test]
fn huge_and_tiny_magnitudes() {
    // The nearest 4-digit decimal of f64::MAX, 1.798e308, would read back infinite: the
    // last digit goes toward zero instead, so the rounded number is finite.
    assert_eq!(decimal(f64::MAX, d(4)), "1.797e308");
    assert_eq!(decimal(-f64::MAX, d(4)), "-1.797e308");
    assert_eq!(round(f64::MAX, d(4)), 1.797e308);
    assert_eq!(decimal(f64::MAX, d(1)), "1e308");
    assert_eq!(round(f64::MAX, d(17)), f64::MAX);
    assert_eq!(decimal(1.5e300, d(4)), "1.500e300");
    // Subnormals: the decimal reads back to a subnormal of the same sign, never to zero.
    assert_eq!(decimal(5e-324, d(4)), "4.941e-324");
    assert_eq!(round(5e-324, d(4)), 5e-324);
    assert_eq!(round(-5e-324, d(1)), -5e-324);
    assert_eq!(decimal(1e-310, d(3)), "1.00e-310");
    assert_eq!(round(1e-310, d(3)).to_bits(), 1e-310f64.to_bits());
    assert_eq!(
        decimal(1.23456e-5, d(4)),
        "1.235e-5",
        "below 1e-4: scientific"
    );
    assert_eq!(
        decimal(12345.0, d(4)),
        "1.234e4",
        "five digits before the point"
    );
    assert_eq!(decimal(12345.0, d(5)), "12345");
}

#[test]
fn every_number_shows_its_digits_and_reads_back_to_the_rounded_one() {
    for x in values() {
        for n in Digits::MIN..=Digits::MAX {
            let text = decimal(x, d(n));
            let r = round(x, d(n));
            assert!(r.is_finite(), "{x:e} to {n}: {text}");
            assert_eq!(r.is_sign_negative(), x.is_sign_negative(), "{x:e} to {n}");
            assert_eq!(significant(&text), n as usize, "{x:e} to {n}: {text}");
            assert_eq!(
                text.parse::<f64>().unwrap().to_bits(),
                r.to_bits(),
                "{text}"
            );
            // What show prints of the rounded number reads back to it: text and check
            // cannot drift apart.
            let again = decimal(r, d(n));
            assert_eq!(again.parse::<f64>().unwrap().to_bits(), r.to_bits());
            assert_eq!(round(r, d(n)).to_bits(), r.to_bits(), "idempotent");
            if n <= 15 {
                // 15 digits survive a trip through binary64, so the text is the same too.
                assert_eq!(again, text, "{x:e} to {n}");
            }
            // Within half a unit in the last printed digit (normal numbers below f64::MAX's
            // last decimal).
            if x.abs() >= f64::MIN_POSITIVE && x.abs() < 1e300 {
                let rel = ((r - x) / x).abs();
                assert!(
                    rel <= 0.5 * 10f64.powi(1 - n as i32) * 1.000001,
                    "{x:e} {n}"
                );
            }
        }
        assert_eq!(
            round(x, d(17)).to_bits(),
            x.to_bits(),
            "17 digits change nothing"
        );
    }
}

#[test]
fn digits_are_checked() {
    assert!(Digits::new(0).is_err());
    assert!(Digits::new(18).is_err());
    assert_eq!(Digits::new(17).unwrap().get(), 17);
    assert_eq!(Digits::default().get(), 4);
    assert_eq!("6".parse::<Digits>().unwrap().get(), 6);
    assert_eq!(
        "18".parse::<Digits>().unwrap_err().to_string(),
        "the number of significant digits must be a whole number from 1 to 17, not `18`"
    );
    assert!("four".parse::<Digits>().is_err());
    assert!("-1".parse::<Digits>().is_err());
}

/// A policy with awkward numbers: constants and coefficients of every size, negative zero,
/// a constant shared by two heads, and two features of one head that rounding makes equal.
fn awkward() -> ValidPolicy {
    let mut b = PolicyBuilder::new("mountaincar", &["p", "v"], &["left", "none", "right"]);
    b.head(
        0.00012345678,
        &[
            (-1234.5678, "p + 0.12341"),
            (4.0e6, "v * 3.14159265"),
            (-0.0, "max(p, -2.7182818)"),
            (2.5e-7, "p + 0.12342"),
        ],
    )
    .unwrap();
    b.head(-0.0, &[(1.0, "p * 0.123449")]).unwrap();
    b.head(
        1.7e308,
        &[(-5e-324, "v - -1e-5"), (0.5, "(p + 0.12341) % v")],
    )
    .unwrap();
    b.build().unwrap()
}

/// A few states around MountainCar's: positions in [−1.2, 0.6], velocities in ±0.07.
fn rows() -> Vec<Vec<f64>> {
    let mut s = 11;
    let mut rows = vec![vec![0.0, 0.0], vec![-0.0, 1e-9], vec![-0.5, -0.0]];
    while rows.len() < 500 {
        let u = |s: &mut u64| (splitmix(s) >> 11) as f64 / (1u64 << 53) as f64;
        rows.push(vec![-1.2 + 1.8 * u(&mut s), -0.07 + 0.14 * u(&mut s)]);
    }
    rows
}

#[test]
fn the_printed_policy_holds_exactly_the_printed_numbers() {
    let p = awkward();
    let printed = print(&p, d(4));
    let r = &printed.policy;
    assert_eq!(r.intercept(0), 0.0001235);
    assert_eq!(r.intercept(1).to_bits(), (-0.0f64).to_bits());
    assert_eq!(r.intercept(2), 1.7e308);
    let coefs: Vec<f64> = r.heads()[0].iter().map(|&(_, c)| c).collect();
    assert_eq!(coefs[..3], [-1235.0, 4.0e6, -0.0]);
    assert_eq!(coefs[2].to_bits(), (-0.0f64).to_bits());
    assert_eq!(coefs[3], 2.5e-7);
    assert_eq!(
        r.heads()[2][0].1,
        -5e-324,
        "the tiniest coefficient stays non-zero"
    );
    let h0 = &printed.heads[0];
    assert_eq!(h0.intercept, "0.0001235");
    assert_eq!(
        (h0.terms[0].negative, h0.terms[0].magnitude.as_str()),
        (true, "1235")
    );
    // `p + 0.12341` and `p + 0.12342` both round to `p + 0.1234`: a head lists distinct
    // nodes, so both keep their constants, unrounded (and print them).
    assert_eq!(h0.terms[0].factor, "(p + 0.12341)");
    assert_eq!(
        h0.terms[1].factor, "(v * 3.142)",
        "constants are rounded too"
    );
    assert_eq!(h0.terms[1].magnitude, "4.000e6");
    assert_eq!(h0.terms[2].factor, "max(p, -2.718)");
    assert!(h0.terms[2].negative, "the sign of -0.0 is printed");
    assert_eq!(printed.kept, 2);
    assert_eq!(h0.terms[3].factor, "(p + 0.12342)");
    assert_eq!(
        printed.heads[1].formula(),
        "-0.000 + 1.000 * (p * 0.1234)",
        "0.123449 and 0.12341 both round to 0.1234, one node"
    );
    assert_eq!(
        printed.heads[2].formula(),
        "1.700e308 - 4.941e-324 * (v - -1e-5) + 0.5000 * ((p + 0.1234) % v)"
    );
    // One constant node 0.1234, shared by the heads.
    let consts: Vec<f64> = r
        .live_nodes()
        .iter()
        .filter_map(|&id| match *r.dag().node(id) {
            Node::Const(c) => Some(c),
            _ => None,
        })
        .collect();
    assert_eq!(
        consts.iter().filter(|&&c| c == 0.1234).count(),
        1,
        "{consts:?}"
    );
    assert!(
        consts.contains(&0.12341) && consts.contains(&0.12342),
        "the kept constants"
    );
    // The structure is unchanged: the same operators, the same feature sizes.
    assert_eq!(r.policy().operators, p.policy().operators);
    for (ha, hb) in p.heads().iter().zip(r.heads()) {
        for (&(fa, _), &(fb, _)) in ha.iter().zip(hb) {
            assert_eq!(p.dag().size(fa), r.dag().size(fb));
        }
    }
}

#[test]
fn the_printed_formula_is_the_rounded_controller() {
    let p = awkward();
    for n in [1, 2, 4, 6, 15, 17] {
        let printed = print(&p, d(n));
        let names = &p.policy().observations;
        for (a, head) in printed.heads.iter().enumerate() {
            let text = head.formula();
            let mut dag = efs_ir::dag::Dag::new();
            let root = parse_into(&mut dag, &text, names)
                .unwrap_or_else(|e| panic!("{n} digits: `{text}`: {e}"));
            let mut values = Vec::new();
            for row in rows() {
                eval_row(&dag, &row, &mut values);
                let typed = values[root.index()];
                let score = printed.policy.scores(&row)[a];
                assert_eq!(
                    typed.to_bits(),
                    score.to_bits(),
                    "{n} digits, head {a}, row {row:?}: `{text}`"
                );
            }
        }
    }
}

#[test]
fn rounding_then_printing_prints_the_same_text() {
    let p = awkward();
    for n in 1..=17 {
        let once = print(&p, d(n));
        let twice = print(&once.policy, d(n));
        // Rounding again changes no number ...
        assert_eq!(
            twice.policy.policy().heads,
            once.policy.policy().heads,
            "{n}"
        );
        assert_eq!(twice.policy.dag(), once.policy.dag(), "{n}");
        // ... and prints the same text (up to 15 digits, which survive binary64 exactly;
        // beyond, the text may differ in its last digit but reads back the same).
        if n <= 15 {
            assert_eq!(twice.heads, once.heads, "{n} digits");
        }
    }
    // 17 digits change no score, bit for bit.
    let exact = print(&p, d(17));
    assert_eq!(exact.kept, 0);
    for row in rows() {
        let a: Vec<u64> = p.scores(&row).iter().map(|s| s.to_bits()).collect();
        let b: Vec<u64> = exact
            .policy
            .scores(&row)
            .iter()
            .map(|s| s.to_bits())
            .collect();
        assert_eq!(a, b);
    }
}

#[test]
fn shipped_policies_print_and_read_back() {
    for id in ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../generated")
            .join(id)
            .join("policy.json");
        let p = efs_ir::policy::load_policy(&path).unwrap();
        let printed = print(&p, Digits::DEFAULT);
        assert_eq!(printed.heads.len(), p.n_actions());
        for (a, head) in printed.heads.iter().enumerate() {
            assert_eq!(head.terms.len(), p.heads()[a].len(), "{id}");
            let text = head.formula();
            let mut dag = efs_ir::dag::Dag::new();
            let root = parse_into(&mut dag, &text, &p.policy().observations).unwrap();
            let row = vec![0.01; p.n_obs()];
            let mut values = Vec::new();
            eval_row(&dag, &row, &mut values);
            assert_eq!(
                values[root.index()].to_bits(),
                printed.policy.scores(&row)[a].to_bits(),
                "{id} head {a}"
            );
        }
    }
}
