//! Deterministic, diff-friendly JSON output, and atomic file writes.
//!
//! `serde_json`'s pretty printer puts every array element on its own line, which makes a
//! policy file of a few dozen nodes hundreds of lines long. This printer writes a container on
//! one line when it holds only scalars (or arrays of scalars) and fits in [`INLINE_WIDTH`]
//! characters, and otherwise one member per line. Key order is the serialisation order
//! (`serde_json`'s `preserve_order`), numbers are `serde_json`'s shortest round-trip form, so the
//! same value always gives the same bytes.

use std::io::Write as _;
use std::path::Path;

use serde_json::Value;

/// Longest container written on a single line.
pub const INLINE_WIDTH: usize = 96;

/// Renders `value` as pretty JSON with a trailing newline.
pub fn to_pretty_string(value: &Value) -> String {
    let mut out = String::new();
    write_value(value, 0, &mut out);
    out.push('\n');
    out
}

fn is_flat(value: &Value, nesting: usize) -> bool {
    match value {
        Value::Array(items) => nesting < 2 && items.iter().all(|v| is_flat(v, nesting + 1)),
        Value::Object(map) => nesting < 1 && map.values().all(|v| is_flat(v, nesting + 1)),
        _ => true,
    }
}

fn inline(value: &Value) -> String {
    match value {
        Value::Array(items) => {
            let parts: Vec<String> = items.iter().map(inline).collect();
            format!("[{}]", parts.join(", "))
        }
        Value::Object(map) => {
            let parts: Vec<String> = map
                .iter()
                .map(|(k, v)| format!("{}: {}", Value::String(k.clone()), inline(v)))
                .collect();
            format!("{{{}}}", parts.join(", "))
        }
        scalar => scalar.to_string(),
    }
}

fn write_value(value: &Value, indent: usize, out: &mut String) {
    let (open, close, empty) = match value {
        Value::Array(a) => ('[', ']', a.is_empty()),
        Value::Object(m) => ('{', '}', m.is_empty()),
        scalar => {
            out.push_str(&scalar.to_string());
            return;
        }
    };
    if empty || is_flat(value, 0) {
        let line = inline(value);
        if empty || line.len() + indent <= INLINE_WIDTH {
            out.push_str(&line);
            return;
        }
    }
    let pad = "  ".repeat(indent + 1);
    out.push(open);
    out.push('\n');
    let mut first = true;
    let mut member = |key: Option<&str>, v: &Value, out: &mut String| {
        if !first {
            out.push_str(",\n");
        }
        first = false;
        out.push_str(&pad);
        if let Some(k) = key {
            out.push_str(&Value::String(k.to_owned()).to_string());
            out.push_str(": ");
        }
        write_value(v, indent + 1, out);
    };
    match value {
        Value::Array(items) => items.iter().for_each(|v| member(None, v, out)),
        Value::Object(map) => map.iter().for_each(|(k, v)| member(Some(k), v, out)),
        _ => unreachable!("scalars returned above"),
    }
    out.push('\n');
    out.push_str(&"  ".repeat(indent));
    out.push(close);
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, flushed, then
/// renamed over the target, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn layout() {
        let v = json!({
            "a": 1,
            "nodes": [{"input": 0}, {"op": "add", "args": [0, 1]}],
            "list": [1.5, -0.0, 1e-7],
            "empty": [],
            "long": (0..40).collect::<Vec<_>>(),
        });
        let s = to_pretty_string(&v);
        let want = "{\n  \"a\": 1,\n  \"nodes\": [\n    {\"input\": 0},\n    {\"op\": \"add\", \"args\": [0, 1]}\n  ],\n  \"list\": [1.5, -0.0, 1e-7],\n  \"empty\": [],\n  \"long\": [\n";
        assert!(s.starts_with(want), "{s}");
        assert!(s.ends_with("    39\n  ]\n}\n"), "{s}");
        let back: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back, v);
    }

    #[test]
    fn strings_are_escaped() {
        let v = json!({"k\"ey": "line\nbreak \u{2028} \\"});
        let s = to_pretty_string(&v);
        assert_eq!(s, "{\"k\\\"ey\": \"line\\nbreak \u{2028} \\\\\"}\n");
        assert_eq!(serde_json::from_str::<Value>(&s).unwrap(), v);
    }

    #[test]
    fn atomic_write_replaces() {
        let dir = std::env::temp_dir().join(format!("efs-json-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            1,
            "no temporary left behind"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
