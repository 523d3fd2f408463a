//! The printed formula: a policy with every number rounded to a few significant digits, as
//! `efs-codegen show --digits D` prints it and as a reader would type it in.
//!
//! [`print`] is the single source of both the text and the numbers: it rounds every
//! intercept, coefficient and constant of a policy to `D` significant digits (the decimal
//! [`decimal`] prints, read back to the nearest `f64`), rebuilds the DAG with the rounded
//! constants (two nodes that become equal are stored once), and prints the heads of that
//! rounded policy. So the text `show` prints reads back to exactly the numbers of
//! [`Printed::policy`], the controller `derive` checks against the shipped one; what is shown
//! and what is checked cannot drift apart.
//!
//! A head lists distinct nodes and rounding may make two of its features equal (`x + 0.12341`
//! and `x + 0.12342` both read `x + 0.1234` at 4 digits). Merging them would change the
//! summation order, so such features keep their constants unrounded and are printed with
//! them ([`Printed::kept`]), as [`crate::rewrite`] keeps features it cannot merge (with the
//! same procedure). Their intercepts and coefficients are rounded all the same.

use std::fmt;
use std::str::FromStr;

use crate::dag::{Dag, Node, NodeId};
use crate::infix::{self, VarNames};
use crate::policy::ValidPolicy;
use crate::rewrite;

/// A number of significant digits, 1 to 17 (17 digits tell every `f64` apart, so
/// rounding to 17 digits changes no number).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Digits(u8);

impl Digits {
    /// The fewest digits.
    pub const MIN: u32 = 1;
    /// The most digits: every `f64` reads back from its 17-digit decimal.
    pub const MAX: u32 = 17;
    /// `show`'s and `derive`'s default.
    pub const DEFAULT: Digits = Digits(4);

    /// `d` significant digits, if `d` is within [`Digits::MIN`]`..=`[`Digits::MAX`].
    pub fn new(d: u32) -> Result<Digits, DigitsError> {
        if (Digits::MIN..=Digits::MAX).contains(&d) {
            Ok(Digits(d as u8))
        } else {
            Err(DigitsError(d.to_string()))
        }
    }

    /// The number of digits.
    pub fn get(self) -> u32 {
        u32::from(self.0)
    }
}

impl Default for Digits {
    fn default() -> Digits {
        Digits::DEFAULT
    }
}

impl fmt::Display for Digits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A number of significant digits outside 1..=17.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "the number of significant digits must be a whole number from {min} to {max}, not `{0}`",
    min = Digits::MIN,
    max = Digits::MAX
)]
pub struct DigitsError(String);

impl FromStr for Digits {
    type Err = DigitsError;

    fn from_str(s: &str) -> Result<Digits, DigitsError> {
        s.trim()
            .parse::<u32>()
            .ok()
            .and_then(|d| Digits::new(d).ok())
            .ok_or_else(|| DigitsError(s.to_owned()))
    }
}

/// `x` to `digits` significant digits, as `show` prints intercepts and coefficients:
/// positional (`0.0001235`, `12.35`, `-0.000`) when the decimal exponent is from −4 to
/// `digits` − 1, else scientific (`1.235e-5`, `4.000e6`), trailing zeros kept so that every
/// number shows exactly `digits` digits. The decimal is the nearest one to `x` (ties to even,
/// on `x`'s exact binary value), except where that one would read back as infinite (beyond
/// `f64::MAX`): there the last digit is rounded toward zero instead. Non-finite `x` prints as
/// [`infix::literal`] does. The text is a number literal of the infix syntax (and of C and
/// Python; of Rust too, except a one-digit integer such as `2`).
pub fn decimal(x: f64, digits: Digits) -> String {
    if !x.is_finite() {
        return infix::literal(x);
    }
    let d = digits.get() as usize;
    let mut sci = format!("{x:.*e}", d - 1);
    if !matches!(sci.parse::<f64>(), Ok(v) if v.is_finite()) {
        sci = toward_zero_below_max(x, d);
    }
    let exponent: i32 = match sci.split_once('e').map(|(_, e)| e.parse()) {
        Some(Ok(e)) => e,
        // Rust's `{:e}` always writes an integer exponent.
        _ => return sci,
    };
    if (-4..d as i32).contains(&exponent) {
        // The same decimal position as the scientific form, so the same rounding.
        format!("{x:.*}", (d as i32 - 1 - exponent) as usize)
    } else {
        sci
    }
}

/// The `d`-digit decimal of `f64::MAX`'s magnitude rounded toward zero, with `x`'s sign:
/// the largest `d`-digit decimal that reads back finite.
fn toward_zero_below_max(x: f64, d: usize) -> String {
    // `f64::MAX` is 1.797693134862315708...e308, so its first d digits are those of the
    // 17-digit form, truncated.
    let digits = "17976931348623157";
    let sign = if x.is_sign_negative() { "-" } else { "" };
    let (lead, rest) = digits[..d].split_at(1);
    if rest.is_empty() {
        format!("{sign}{lead}e308")
    } else {
        format!("{sign}{lead}.{rest}e308")
    }
}

/// `x` rounded to `digits` significant digits: the number [`decimal`] prints, read back to
/// the nearest `f64`. Finite `x` gives a finite number of the same sign (zero stays zero,
/// `-0.0` stays `-0.0`); non-finite `x` is returned as it is.
pub fn round(x: f64, digits: Digits) -> f64 {
    if !x.is_finite() {
        return x;
    }
    decimal(x, digits)
        .parse()
        .expect("decimal() prints a number literal")
}

/// One term of a printed head: `sign magnitude * factor`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrintedTerm {
    /// The feature's node in [`Printed::policy`].
    pub feature: NodeId,
    /// Whether the coefficient is negative (its sign bit: `-0.0` too), printed as ` - `.
    pub negative: bool,
    /// The coefficient's magnitude, [`decimal`] of the rounded coefficient.
    pub magnitude: String,
    /// The feature as the factor of a product ([`infix::to_infix_factor`] with the
    /// observation names), its constants rounded.
    pub factor: String,
}

/// One head as printed: the intercept and the terms in summation order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrintedHead {
    /// [`decimal`] of the rounded intercept.
    pub intercept: String,
    /// The terms, in summation order.
    pub terms: Vec<PrintedTerm>,
}

impl PrintedHead {
    /// The score as one line of the infix syntax, `0.2500 + 1.500 * x - 0.7500 * (a - b)`:
    /// parsed with the observation names ([`infix::parse_into`]), it evaluates left to right
    /// as the interpreter computes the score (`s = s - m * v` is `s = s + (-m) * v` in
    /// IEEE-754), so the line *is* the rounded controller's score.
    pub fn formula(&self) -> String {
        let mut s = self.intercept.clone();
        for t in &self.terms {
            let sign = if t.negative { '-' } else { '+' };
            s.push_str(&format!(" {sign} {} * {}", t.magnitude, t.factor));
        }
        s
    }
}

/// A policy rounded to a number of significant digits, and its text ([`print`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Printed {
    /// The digits.
    pub digits: Digits,
    /// The rounded policy: every intercept, coefficient and constant is the number its text
    /// reads back to; the same names, operator set, provenance and head structure, over a
    /// DAG of the nodes the heads use (and every input node).
    pub policy: ValidPolicy,
    /// Each head as printed, in action order.
    pub heads: Vec<PrintedHead>,
    /// Features whose constants stay unrounded because, rounded, they would equal another
    /// feature of the same head (see the module documentation; 0 unless that happens).
    pub kept: usize,
}

/// Rounds every intercept, coefficient and constant of `policy` to `digits` significant
/// digits ([`round`]) and prints the result: see the module documentation. With 17 digits
/// every number is unchanged.
pub fn print(policy: &ValidPolicy, digits: Digits) -> Printed {
    let (rounded, kept) = round_policy(policy, digits);
    let names = VarNames::Named(&rounded.policy().observations);
    let heads = rounded
        .heads()
        .iter()
        .enumerate()
        .map(|(a, head)| PrintedHead {
            intercept: decimal(rounded.intercept(a), digits),
            terms: head
                .iter()
                .map(|&(feature, c)| PrintedTerm {
                    feature,
                    negative: c.is_sign_negative(),
                    magnitude: decimal(c.abs(), digits),
                    factor: infix::to_infix_factor(rounded.dag(), feature, names),
                })
                .collect(),
        })
        .collect();
    Printed {
        digits,
        policy: rounded,
        heads,
        kept,
    }
}

/// The rounded policy of [`print`] and the number of features kept unrounded.
fn round_policy(policy: &ValidPolicy, digits: Digits) -> (ValidPolicy, usize) {
    let dag = policy.dag();
    let mut live = vec![false; dag.len()];
    for id in policy.live_nodes() {
        live[id.index()] = true;
    }
    // Bottom-up in arena order, so children are mapped first; inputs keep their places.
    let mut new = Dag::new();
    let mut map: Vec<Option<NodeId>> = vec![None; dag.len()];
    for id in dag.ids() {
        let node = *dag.node(id);
        if !live[id.index()] && !matches!(node, Node::Input(_)) {
            continue;
        }
        let m = |c: NodeId| map[c.index()].expect("children of a live node are live, and first");
        map[id.index()] = Some(new.add(match node {
            Node::Input(_) => node,
            Node::Const(c) => Node::Const(round(c, digits)),
            Node::Unary(op, a) => Node::Unary(op, m(a)),
            Node::Binary(op, a, b) => Node::Binary(op, m(a), m(b)),
        }));
    }
    let mut copies: Vec<Option<NodeId>> = vec![None; dag.len()];
    let mut kept = 0;
    let heads: Vec<Vec<NodeId>> = policy
        .heads()
        .iter()
        .map(|head| {
            let originals: Vec<NodeId> = head.iter().map(|&(f, _)| f).collect();
            let (features, keep) =
                rewrite::distinct_features(&mut new, dag, &originals, &map, &mut copies);
            kept += keep.iter().filter(|&&k| k).count();
            features
        })
        .collect();
    let mut data = policy.policy().clone();
    for head in &mut data.heads {
        head.intercept = round(head.intercept, digits);
        for c in &mut head.coefficients {
            *c = round(*c, digits);
        }
    }
    (rewrite::compact(&new, &heads, &data), kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(n: u32) -> Digits {
        Digits::new(n).unwrap()
    }

    #[test]
    fn layout() {
        for (x, n, want) in [
            (0.00012345678, 4, "0.0001235"),
            (0.000012345678, 4, "1.235e-5"),
            (1234.4, 4, "1234"),
            (12345.0, 4, "1.234e4"),
            (9.9996, 4, "10.00"),
            (0.5, 4, "0.5000"),
            (-2.5, 1, "-2"),
            (4e6, 4, "4.000e6"),
            (0.0, 4, "0.000"),
            (-0.0, 2, "-0.0"),
            (1.0, 1, "1"),
        ] {
            assert_eq!(decimal(x, d(n)), want, "{x} to {n} digits");
        }
    }
}
