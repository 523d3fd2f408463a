//! Infix syntax for expressions: a printer with minimal, precedence-driven parentheses and a
//! parser for the same syntax, so that `parse(print(e)) == e` node for node.
//!
//! ```text
//! expr    := term (("+" | "-") term)*
//! term    := unary (("*" | "/" | "%") unary)*
//! unary   := "-" number | "-" unary | primary
//! primary := number | "inf" | "nan" | name | op "(" expr ("," expr)? ")" | "(" expr ")"
//! ```
//! Binary operators are left-associative (`a - b - c` is `(a - b) - c`), `%` binds like `*`
//! (as in Python and C), and a `-` directly before a number is part of the literal: `-1.5` is
//! the constant −1.5, while `-(1.5)` negates the constant 1.5. Every operator may also be
//! written as a call (`add(a, b)`, `neg(a)`). Variables are `x0`, `x1`, ... or the names given
//! to the parser. Floating-point addition is not associative, so the printer keeps the
//! parentheses of `a + (b + c)`.

use std::fmt::Write as _;

use crate::dag::{Dag, Node, NodeId};
use crate::ops::{Notation, Op, Precedence};

/// Deepest nesting the parser accepts (a guard against stack exhaustion on hostile input).
pub const MAX_PARSE_DEPTH: usize = 500;

/// Formats a number as the shortest decimal that reads back to the same `f64`, always with a
/// `.` or an exponent so that it is a floating-point literal in Rust, C and Python
/// (`1.0`, `0.1`, `1e-7`, `-0.0`, `1.5e300`). Non-finite values print as `inf`, `-inf`, `NaN`.
pub fn literal(x: f64) -> String {
    // Rust's `Debug` for f64 is the shortest round-trip representation and switches to
    // exponent notation for very large and very small magnitudes.
    format!("{x:?}")
}

/// The IEEE-754 bit pattern of `x` as `0x` and 16 hex digits, the exact form `eval --exact`
/// and the generated Python print. Every NaN prints as `0x7ff8000000000000`: a NaN's sign and
/// payload depend on the CPU and the language runtime, never on the policy, and no operator
/// lets them influence a number or a chosen action.
pub fn hex_bits(x: f64) -> String {
    let bits = if x.is_nan() {
        0x7ff8_0000_0000_0000
    } else {
        x.to_bits()
    };
    format!("0x{bits:016x}")
}

/// [`literal`] for binary32: the shortest decimal that reads back to the same `f32` (as
/// Rust's `f32` and C's `float` parse it), always with a `.` or an exponent.
pub fn literal_f32(x: f32) -> String {
    format!("{x:?}")
}

/// The binary32 bit pattern of `x` as `0x` and 8 hex digits, the exact form of
/// `eval --exact --precision f32`. Every NaN prints as `0x7fc00000`.
pub fn hex_bits_f32(x: f32) -> String {
    let bits = if x.is_nan() { 0x7fc0_0000 } else { x.to_bits() };
    format!("0x{bits:08x}")
}

/// Names for the input variables of a printed expression.
#[derive(Debug, Clone, Copy)]
pub enum VarNames<'a> {
    /// `x0`, `x1`, ...
    Indexed,
    /// The given names, by input index (`x<k>` for an index past the end).
    Named(&'a [String]),
}

impl VarNames<'_> {
    fn write(&self, k: usize, out: &mut String) {
        match self {
            VarNames::Named(names) if k < names.len() => out.push_str(&names[k]),
            _ => {
                let _ = write!(out, "x{k}");
            }
        }
    }
}

fn is_negative_literal(node: &Node) -> bool {
    matches!(node, Node::Const(c) if c.is_sign_negative() && !c.is_nan())
}

fn precedence(dag: &Dag, id: NodeId) -> Precedence {
    let node = dag.node(id);
    if is_negative_literal(node) {
        return Precedence::Prefix;
    }
    match node.op().map(|op| op.info().notation) {
        Some(Notation::Infix(p)) => p,
        Some(Notation::Prefix) => Precedence::Prefix,
        Some(Notation::Call) | None => Precedence::Atom,
    }
}

/// Prints the expression rooted at `id` in infix syntax.
pub fn to_infix(dag: &Dag, id: NodeId, names: VarNames<'_>) -> String {
    let mut out = String::new();
    write_infix(dag, id, names, &mut out);
    out
}

/// Prints the expression rooted at `id` as the right operand of a multiplication (a
/// coefficient times a feature): parenthesised unless it binds tighter than `*`, so that
/// `c * (a - b)` and `c * (a % b)` never read as `c * a - b` or `(c * a) % b`.
pub fn to_infix_factor(dag: &Dag, id: NodeId, names: VarNames<'_>) -> String {
    let text = to_infix(dag, id, names);
    if precedence(dag, id) <= Precedence::Multiplicative {
        format!("({text})")
    } else {
        text
    }
}

/// Appends the expression rooted at `id` to `out` in infix syntax.
pub fn write_infix(dag: &Dag, id: NodeId, names: VarNames<'_>, out: &mut String) {
    let wrap = |child: NodeId, parens: bool, out: &mut String| {
        if parens {
            out.push('(');
        }
        write_infix(dag, child, names, out);
        if parens {
            out.push(')');
        }
    };
    match *dag.node(id) {
        Node::Input(k) => names.write(k as usize, out),
        Node::Const(c) => out.push_str(&literal(c)),
        Node::Unary(op, a) => match op.info().notation {
            Notation::Prefix => {
                out.push_str(op.info().symbol);
                // `-1.5` would read back as a literal, so a negated literal keeps parentheses.
                let parens = matches!(dag.node(a), Node::Const(_))
                    || precedence(dag, a) < Precedence::Prefix;
                wrap(a, parens, out);
            }
            _ => {
                out.push_str(op.name());
                wrap(a, true, out);
            }
        },
        Node::Binary(op, a, b) => match op.info().notation {
            Notation::Infix(p) => {
                wrap(a, precedence(dag, a) < p, out);
                out.push(' ');
                out.push_str(op.info().symbol);
                out.push(' ');
                wrap(b, precedence(dag, b) <= p, out);
            }
            _ => {
                out.push_str(op.name());
                out.push('(');
                write_infix(dag, a, names, out);
                out.push_str(", ");
                write_infix(dag, b, names, out);
                out.push(')');
            }
        },
    }
}

/// A syntax error, with the byte offset (column - 1) where it was found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("column {}: {message}", .offset + 1)]
pub struct ParseError {
    /// Byte offset in the input.
    pub offset: usize,
    /// What is wrong.
    pub message: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Sym(char),
    End,
}

struct Parser<'a, 'd> {
    src: &'a str,
    pos: usize,
    tok: Tok,
    tok_start: usize,
    dag: &'d mut Dag,
    names: &'a [String],
    depth: usize,
}

/// Parses `src` into `dag` (reusing equal nodes already there) and returns the root.
/// Variables are `x<k>` or one of `names` (by position).
pub fn parse_into(dag: &mut Dag, src: &str, names: &[String]) -> Result<NodeId, ParseError> {
    let mut p = Parser {
        src,
        pos: 0,
        tok: Tok::End,
        tok_start: 0,
        dag,
        names,
        depth: 0,
    };
    p.advance()?;
    let root = p.expr()?;
    if p.tok != Tok::End {
        return Err(p.error(format!("unexpected {}", p.describe())));
    }
    Ok(root)
}

/// Parses `src` into a fresh DAG with variables `x0`, `x1`, ...
pub fn parse(src: &str) -> Result<(Dag, NodeId), ParseError> {
    let mut dag = Dag::new();
    let root = parse_into(&mut dag, src, &[])?;
    Ok((dag, root))
}

impl Parser<'_, '_> {
    fn error(&self, message: String) -> ParseError {
        ParseError {
            offset: self.tok_start,
            message,
        }
    }

    fn describe(&self) -> String {
        match &self.tok {
            Tok::Num(_) | Tok::Ident(_) | Tok::Sym(_) => {
                format!("`{}`", &self.src[self.tok_start..self.pos])
            }
            Tok::End => "end of input".to_owned(),
        }
    }

    fn advance(&mut self) -> Result<(), ParseError> {
        let bytes = self.src.as_bytes();
        while self.pos < bytes.len() && bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        self.tok_start = self.pos;
        let Some(&c) = bytes.get(self.pos) else {
            self.tok = Tok::End;
            return Ok(());
        };
        if c.is_ascii_digit()
            || (c == b'.' && bytes.get(self.pos + 1).is_some_and(u8::is_ascii_digit))
        {
            let mut end = self.pos;
            while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
                end += 1;
            }
            if end < bytes.len() && (bytes[end] == b'e' || bytes[end] == b'E') {
                let mut e = end + 1;
                if e < bytes.len() && (bytes[e] == b'+' || bytes[e] == b'-') {
                    e += 1;
                }
                if e < bytes.len() && bytes[e].is_ascii_digit() {
                    while e < bytes.len() && bytes[e].is_ascii_digit() {
                        e += 1;
                    }
                    end = e;
                }
            }
            let text = &self.src[self.pos..end];
            let value = text.parse::<f64>().map_err(|_| ParseError {
                offset: self.pos,
                message: format!("bad number `{text}`"),
            })?;
            self.pos = end;
            self.tok = Tok::Num(value);
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let mut end = self.pos;
            while end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'_') {
                end += 1;
            }
            self.tok = Tok::Ident(self.src[self.pos..end].to_owned());
            self.pos = end;
        } else if b"+-*/%(),".contains(&c) {
            self.pos += 1;
            self.tok = Tok::Sym(c as char);
        } else {
            let ch = self.src[self.pos..].chars().next().unwrap_or('?');
            return Err(ParseError {
                offset: self.pos,
                message: format!("unexpected character `{ch}`"),
            });
        }
        Ok(())
    }

    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_PARSE_DEPTH {
            return Err(self.error(format!(
                "expression nested deeper than {MAX_PARSE_DEPTH} levels"
            )));
        }
        Ok(())
    }

    fn expr(&mut self) -> Result<NodeId, ParseError> {
        self.enter()?;
        let mut lhs = self.term()?;
        while let Tok::Sym(c @ ('+' | '-')) = self.tok {
            self.advance()?;
            let rhs = self.term()?;
            lhs = self
                .dag
                .binary(if c == '+' { Op::Add } else { Op::Sub }, lhs, rhs);
        }
        self.depth -= 1;
        Ok(lhs)
    }

    fn term(&mut self) -> Result<NodeId, ParseError> {
        let mut lhs = self.unary()?;
        while let Tok::Sym(c @ ('*' | '/' | '%')) = self.tok {
            self.advance()?;
            let rhs = self.unary()?;
            let op = match c {
                '*' => Op::Mul,
                '/' => Op::Div,
                _ => Op::Mod,
            };
            lhs = self.dag.binary(op, lhs, rhs);
        }
        Ok(lhs)
    }

    fn unary(&mut self) -> Result<NodeId, ParseError> {
        if self.tok != Tok::Sym('-') {
            return self.primary();
        }
        self.enter()?;
        self.advance()?;
        let id = match &self.tok {
            Tok::Num(v) => {
                let v = -*v;
                self.advance()?;
                self.dag.constant(v)
            }
            Tok::Ident(w) if special_literal(w).is_some() => {
                let v = -special_literal(w).unwrap_or(0.0);
                self.advance()?;
                self.dag.constant(v)
            }
            _ => {
                let a = self.unary()?;
                self.dag.unary(Op::Neg, a)
            }
        };
        self.depth -= 1;
        Ok(id)
    }

    fn primary(&mut self) -> Result<NodeId, ParseError> {
        match self.tok.clone() {
            Tok::Num(v) => {
                self.advance()?;
                Ok(self.dag.constant(v))
            }
            Tok::Sym('(') => {
                self.advance()?;
                let e = self.expr()?;
                self.expect(')')?;
                Ok(e)
            }
            Tok::Ident(word) => {
                let start = self.tok_start;
                self.advance()?;
                if self.tok == Tok::Sym('(') {
                    let op = Op::from_name(&word).ok_or_else(|| ParseError {
                        offset: start,
                        message: format!(
                            "unknown operator `{word}` (known: {})",
                            crate::ops::all_names()
                        ),
                    })?;
                    self.advance()?;
                    let mut args = vec![self.expr()?];
                    while self.tok == Tok::Sym(',') {
                        self.advance()?;
                        args.push(self.expr()?);
                    }
                    self.expect(')')?;
                    if args.len() != op.arity() {
                        return Err(ParseError {
                            offset: start,
                            message: format!(
                                "`{word}` takes {} argument(s), got {}",
                                op.arity(),
                                args.len()
                            ),
                        });
                    }
                    return Ok(self.dag.apply(op, &args));
                }
                if let Some(v) = special_literal(&word) {
                    return Ok(self.dag.constant(v));
                }
                if let Some(k) = self.names.iter().position(|n| *n == word) {
                    return Ok(self.dag.input(k));
                }
                if let Some(k) = indexed_var(&word) {
                    return Ok(self.dag.input(k));
                }
                Err(ParseError {
                    offset: start,
                    message: format!("unknown variable `{word}`"),
                })
            }
            _ => Err(self.error(format!("expected an expression, found {}", self.describe()))),
        }
    }

    fn expect(&mut self, c: char) -> Result<(), ParseError> {
        if self.tok == Tok::Sym(c) {
            self.advance()
        } else {
            Err(self.error(format!("expected `{c}`, found {}", self.describe())))
        }
    }
}

/// `inf` and `nan` (also `NaN`) are literals, not variable names.
fn special_literal(word: &str) -> Option<f64> {
    match word {
        "inf" => Some(f64::INFINITY),
        "nan" | "NaN" => Some(f64::NAN),
        _ => None,
    }
}

/// Words the parser gives a meaning of its own, which variable names must avoid.
pub fn is_reserved_word(word: &str) -> bool {
    special_literal(word).is_some() || Op::from_name(word).is_some()
}

/// `x<k>` with a decimal `k` without leading zeros: the default name of input `k`.
pub fn indexed_var(word: &str) -> Option<usize> {
    let digits = word.strip_prefix('x')?;
    if digits.is_empty() || (digits.len() > 1 && digits.starts_with('0')) {
        return None;
    }
    if !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses, prints, and checks the printed text and that it parses back to the same node.
    #[track_caller]
    fn check(src: &str, printed: &str) {
        let (mut dag, root) = parse(src).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert_eq!(
            to_infix(&dag, root, VarNames::Indexed),
            printed,
            "printing {src}"
        );
        let again = parse_into(&mut dag, printed, &[]).unwrap();
        assert_eq!(again, root, "{printed} did not read back to the same node");
    }

    #[test]
    fn precedence_and_associativity() {
        check("sqrt_abs(x0) * x1 % x2", "sqrt_abs(x0) * x1 % x2");
        check("(sqrt_abs(x0) * x1) % x2", "sqrt_abs(x0) * x1 % x2");
        check("sqrt_abs(x0) * (x1 % x2)", "sqrt_abs(x0) * (x1 % x2)");
        check("x0 - x1 - x2", "x0 - x1 - x2");
        check("x0 - (x1 - x2)", "x0 - (x1 - x2)");
        check("x0 + (x1 + x2)", "x0 + (x1 + x2)");
        check("x0 + x1 * x2", "x0 + x1 * x2");
        check("(x0 + x1) * x2", "(x0 + x1) * x2");
        check("((x0))", "x0");
        check("x0 / x1 / x2", "x0 / x1 / x2");
        check("x0 / (x1 * x2)", "x0 / (x1 * x2)");
    }

    #[test]
    fn factors_are_parenthesised_below_multiplication() {
        for (src, want) in [
            ("x0 - x1", "(x0 - x1)"),
            ("x0 % x1", "(x0 % x1)"),
            ("x0 * x1", "(x0 * x1)"),
            ("-x0", "-x0"),
            ("sin(x0 + x1)", "sin(x0 + x1)"),
            ("x0", "x0"),
        ] {
            let (dag, id) = parse(src).unwrap();
            assert_eq!(to_infix_factor(&dag, id, VarNames::Indexed), want, "{src}");
        }
    }

    #[test]
    fn negation_and_literals() {
        check("-x0", "-x0");
        check("--x0", "--x0");
        check("-(x0 + x1)", "-(x0 + x1)");
        check("-x0 * x1", "-x0 * x1");
        check("-(x0 * x1)", "-(x0 * x1)");
        check("x0 * -x1", "x0 * -x1");
        check("x0 - -1.5", "x0 - -1.5");
        check("-(1.5)", "-(1.5)");
        check("-(-1.5)", "-(-1.5)");
        check("neg(-0.0)", "-(-0.0)");
        check("-0.0 + 0.0", "-0.0 + 0.0");
        check("1e-7 * 2.5E+300", "1e-7 * 2.5e300");
        check(".5 + 3.", "0.5 + 3.0");
        check("-inf + nan", "-inf + NaN");
        check("-(inf)", "-(inf)");
        let (dag, root) = parse("-1.5").unwrap();
        assert!(matches!(dag.node(root), Node::Const(c) if *c == -1.5));
        let (dag, root) = parse("-(1.5)").unwrap();
        assert!(matches!(dag.node(root), Node::Unary(Op::Neg, _)));
    }

    #[test]
    fn calls() {
        check("max(x0, min(x1, 2.0))", "max(x0, min(x1, 2.0))");
        check("add(x0, mul(x1, x2))", "x0 + x1 * x2");
        check("neg(sin(x0))", "-sin(x0)");
        check(
            "logistic(log2(ln(log10(x0))))",
            "logistic(log2(ln(log10(x0))))",
        );
        check(
            "cube(square(cbrt(cos(abs(x0)))))",
            "cube(square(cbrt(cos(abs(x0)))))",
        );
    }

    #[test]
    fn names_and_sharing() {
        let names = vec!["theta".to_owned(), "theta_dot".to_owned()];
        let mut dag = Dag::new();
        let a = parse_into(&mut dag, "theta + 0.5 * theta_dot", &names).unwrap();
        let b = parse_into(&mut dag, "x0 + 0.5 * x1", &names).unwrap();
        assert_eq!(
            a, b,
            "names and x<k> denote the same inputs and share nodes"
        );
        assert_eq!(dag.len(), 5);
        assert_eq!(
            to_infix(&dag, a, VarNames::Named(&names)),
            "theta + 0.5 * theta_dot"
        );
    }

    #[test]
    fn errors() {
        let err = |s: &str| parse(s).unwrap_err().to_string();
        assert_eq!(
            err("x0 +"),
            "column 5: expected an expression, found end of input"
        );
        assert_eq!(err("x0 x1"), "column 4: unexpected `x1`");
        assert_eq!(
            err("sin(x0, x1)"),
            "column 1: `sin` takes 1 argument(s), got 2"
        );
        assert_eq!(err("max(x0)"), "column 1: `max` takes 2 argument(s), got 1");
        assert!(err("pow(x0, 2.0)").starts_with("column 1: unknown operator `pow`"));
        assert_eq!(err("theta"), "column 1: unknown variable `theta`");
        assert_eq!(err("x01"), "column 1: unknown variable `x01`");
        assert_eq!(err("(x0"), "column 4: expected `)`, found end of input");
        assert_eq!(err("x0 $ 1"), "column 4: unexpected character `$`");
        assert_eq!(err("x0 ^ 1"), "column 4: unexpected character `^`");
        let deep = "(".repeat(10_000) + "x0" + &")".repeat(10_000);
        assert!(err(&deep).contains("nested deeper"));
        let negs = "-".repeat(10_000) + "x0";
        assert!(err(&negs).contains("nested deeper"));
    }

    #[test]
    fn literal_format() {
        for (x, s) in [
            (1.0, "1.0"),
            (0.1, "0.1"),
            (-0.0, "-0.0"),
            (1e-7, "1e-7"),
            (123456.75, "123456.75"),
            (1e16, "1e16"),
            (f64::MAX, "1.7976931348623157e308"),
            (5e-324, "5e-324"),
        ] {
            assert_eq!(literal(x), s);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits());
        }
    }
}
