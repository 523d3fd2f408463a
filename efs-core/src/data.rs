//! Reading observation tables from CSV.
//!
//! A table either has a header naming its columns (extra columns are ignored, so a behaviour
//! dataset can be fed as is) or no header, in which case every row must hold exactly the
//! policy's observations in order. Cells are decimal numbers; `nan`, `inf` and `-inf` are
//! accepted, because evaluating a controller at those inputs is a legitimate test.

use std::path::Path;

/// A CSV problem, naming the file and, where it applies, the line and column.
#[derive(Debug, thiserror::Error)]
#[error("{path}{}: {message}", location(*.line, .column.as_deref()))]
pub struct DataError {
    /// The file.
    pub path: String,
    /// 1-based line, when known.
    pub line: Option<u64>,
    /// Column name or number, when known.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

fn location(line: Option<u64>, column: Option<&str>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(":{l}: column {c}"),
        (Some(l), None) => format!(":{l}"),
        (None, Some(c)) => format!(": column {c}"),
        (None, None) => String::new(),
    }
}

/// Parses one numeric cell: a decimal number, `nan`, `inf` or `-inf` (any case).
pub fn parse_cell(cell: &str) -> Option<f64> {
    let t = cell.trim();
    match t.to_ascii_lowercase().as_str() {
        "nan" | "+nan" | "-nan" => Some(f64::NAN),
        "inf" | "+inf" | "infinity" | "+infinity" => Some(f64::INFINITY),
        "-inf" | "-infinity" => Some(f64::NEG_INFINITY),
        // Rust's parser also accepts "infinity"/"nan" spellings handled above; anything else
        // must look like a number.
        _ if t
            .bytes()
            .all(|b| b.is_ascii_digit() || b"+-.eE".contains(&b))
            && !t.is_empty() =>
        {
            t.parse().ok()
        }
        _ => None,
    }
}

/// Reads the observation rows of a CSV file for a policy with observations `names`.
/// Returns one row per record, each of length `names.len()`.
pub fn read_observations(path: &Path, names: &[String]) -> Result<Vec<Vec<f64>>, DataError> {
    let err = |line: Option<u64>, column: Option<String>, message: String| DataError {
        path: path.display().to_string(),
        line,
        column,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| err(None, None, format!("cannot read: {e}")))?;
    let mut records = reader.records();
    let Some(first) = records.next() else {
        return Err(err(None, None, "the file is empty".into()));
    };
    let first = first.map_err(|e| err(e.position().map(|p| p.line()), None, e.to_string()))?;
    let headerless = first.iter().all(|c| parse_cell(c).is_some());
    // Which file column feeds each observation, and the names used in messages.
    let (columns, labels): (Vec<usize>, Vec<String>) = if headerless {
        if first.len() != names.len() {
            return Err(err(
                Some(1),
                None,
                format!(
                    "no header and {} columns, but the policy has {} observations ({}); \
                     add a header naming the columns",
                    first.len(),
                    names.len(),
                    names.join(", ")
                ),
            ));
        }
        (
            (0..names.len()).collect(),
            (1..=names.len()).map(|i| i.to_string()).collect(),
        )
    } else {
        let header: Vec<&str> = first.iter().collect();
        let mut cols = Vec::with_capacity(names.len());
        let mut missing = Vec::new();
        for (k, name) in names.iter().enumerate() {
            let alias = format!("x{k}");
            match header
                .iter()
                .position(|h| h == name)
                .or_else(|| header.iter().position(|h| *h == alias))
            {
                Some(c) => cols.push(c),
                None => missing.push(name.as_str()),
            }
        }
        if !missing.is_empty() {
            return Err(err(
                Some(1),
                None,
                format!(
                    "the header lacks the observation column(s) {}; it has: {}",
                    missing.join(", "),
                    header.join(", ")
                ),
            ));
        }
        let labels = cols.iter().map(|&c| header[c].to_owned()).collect();
        (cols, labels)
    };
    let width = first.len();
    let mut rows = Vec::new();
    let mut push = |record: &csv::StringRecord, line: u64| -> Result<(), DataError> {
        if record.len() != width {
            return Err(err(
                Some(line),
                None,
                format!("{} cells, but the first line has {width}", record.len()),
            ));
        }
        let mut row = Vec::with_capacity(columns.len());
        for (&c, label) in columns.iter().zip(&labels) {
            let cell = &record[c];
            let v = parse_cell(cell).ok_or_else(|| {
                err(
                    Some(line),
                    Some(label.clone()),
                    format!("not a number: {cell:?}"),
                )
            })?;
            row.push(v);
        }
        rows.push(row);
        Ok(())
    };
    if headerless {
        push(&first, 1)?;
    }
    for record in records {
        let record =
            record.map_err(|e| err(e.position().map(|p| p.line()), None, e.to_string()))?;
        let line = record.position().map_or(0, |p| p.line());
        push(&record, line)?;
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| (*s).to_owned()).collect()
    }

    fn read(text: &str, n: &[&str]) -> Result<Vec<Vec<f64>>, DataError> {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("efs-data-{}-{id}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("obs.csv");
        std::fs::write(&p, text).unwrap();
        let r = read_observations(&p, &names(n));
        std::fs::remove_dir_all(&dir).unwrap();
        r
    }

    #[test]
    fn header_selects_columns_by_name() {
        let rows = read(
            "episode,b,a,x2\n0,2.5,1.5,nan\n1,-inf,0,1e-7\n",
            &["a", "b", "c"],
        )
        .unwrap();
        assert_eq!(rows[0][..2], [1.5, 2.5]);
        assert!(rows[0][2].is_nan());
        assert_eq!(rows[1], [0.0, f64::NEG_INFINITY, 1e-7]);
    }

    #[test]
    fn headerless_rows() {
        assert_eq!(
            read("1,2\n3,4\n", &["a", "b"]).unwrap(),
            [[1.0, 2.0], [3.0, 4.0]]
        );
        let e = read("1,2,3\n", &["a", "b"]).unwrap_err().to_string();
        assert!(e.ends_with("obs.csv:1: no header and 3 columns, but the policy has 2 observations (a, b); add a header naming the columns"), "{e}");
    }

    #[test]
    fn clear_errors() {
        let e = read("a,b\n1,2\n3\n", &["a", "b"]).unwrap_err().to_string();
        assert!(
            e.ends_with("obs.csv:3: 1 cells, but the first line has 2"),
            "{e}"
        );
        let e = read("a,b\n1,two\n", &["a", "b"]).unwrap_err().to_string();
        assert!(
            e.ends_with("obs.csv:2: column b: not a number: \"two\""),
            "{e}"
        );
        let e = read("a,q\n1,2\n", &["a", "b"]).unwrap_err().to_string();
        assert!(
            e.ends_with("obs.csv:1: the header lacks the observation column(s) b; it has: a, q"),
            "{e}"
        );
        let e = read("", &["a"]).unwrap_err().to_string();
        assert!(e.ends_with("obs.csv: the file is empty"), "{e}");
        assert_eq!(parse_cell("0x10"), None);
        assert_eq!(parse_cell("1_000"), None);
    }
}
