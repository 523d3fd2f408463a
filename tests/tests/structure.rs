//! The structure a newcomer can see: no module of a crate depends, through a chain of
//! `crate::` / `super::` paths, on a module that depends back on it, and the command line,
//! the reproduce code, the pipeline and the dataset reader have no function over 150 lines.
//!
//! Both checks read the sources as `cargo fmt` lays them out (a function ends at the first
//! `}` at its own indentation); unit-test modules (`#[cfg(test)] mod tests`) are left out of
//! the module graph, since a test may use any module of its crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use efs_tests::root;

/// Crates whose module graphs must be acyclic.
const CRATES: &[&str] = &[
    "efs-ir/src",
    "efs-env/src",
    "efs-core/src",
    "efs-teacher/src",
    "efs-codegen/src",
];

/// Where no function may exceed [`MAX_FN_LINES`].
const SHORT_FUNCTIONS: &[&str] = &[
    "efs-codegen/src",
    "efs-core/src/efs",
    "efs-core/src/dataset.rs",
];

const MAX_FN_LINES: usize = 150;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    if dir.is_file() {
        out.push(dir.to_path_buf());
        return;
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `a::b` for `src/a/b.rs` and `src/a/b/mod.rs`; `""` for the crate root.
fn module_path(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts.join("::")
}

/// The source without line comments and without the unit-test module.
fn code(text: &str) -> String {
    let body = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    body.lines()
        .map(|l| match l.find("//") {
            Some(i) if !l[..i].contains('"') => &l[..i],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The paths that follow `prefix` (`crate::` or `super::`), with `{a, b::c}` groups expanded
/// to their first segments' paths.
fn paths_after(code: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0usize;
            let mut item = String::new();
            for ch in group.chars() {
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(std::mem::take(&mut item));
                        continue;
                    }
                    _ => {}
                }
                item.push(ch);
            }
            out.push(item);
        } else {
            out.push(rest.to_owned());
        }
    }
    out.into_iter()
        .map(|p| {
            p.trim()
                .chars()
                .take_while(|&c| c.is_alphanumeric() || c == '_' || c == ':')
                .collect::<String>()
        })
        .filter(|p| !p.is_empty())
        .collect()
}

/// The longest prefix of `path` (segments joined by `::`) that is a module.
fn resolve(path: &str, modules: &BTreeSet<String>) -> Option<String> {
    let segments: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    (1..=segments.len())
        .rev()
        .map(|k| segments[..k].join("::"))
        .find(|m| modules.contains(m))
}

fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<String> = files.iter().map(|f| module_path(src, f)).collect();
    let mut graph = BTreeMap::new();
    for f in &files {
        let m = module_path(src, f);
        let code = code(&std::fs::read_to_string(f).unwrap());
        let parent = m
            .rsplit_once("::")
            .map_or(String::new(), |(p, _)| p.to_owned());
        let mut deps = BTreeSet::new();
        for p in paths_after(&code, "crate::") {
            deps.extend(resolve(&p, &modules));
        }
        for p in paths_after(&code, "super::") {
            let full = if parent.is_empty() {
                p
            } else {
                format!("{parent}::{p}")
            };
            deps.insert(resolve(&full, &modules).unwrap_or_else(|| parent.clone()));
        }
        deps.remove(&m);
        deps.remove("");
        graph.insert(m, deps);
    }
    graph
}

/// A cycle through `start`, if there is one (depth-first search back to it).
fn cycle_through(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        graph: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in graph.get(at).into_iter().flatten() {
            if next == start {
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(graph, start, next, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_owned()];
    walk(graph, start, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[test]
fn no_crate_has_a_module_cycle() {
    let mut cycles = Vec::new();
    for krate in CRATES {
        let graph = module_graph(&root().join(krate));
        assert!(graph.len() > 3, "{krate}: too few modules found: {graph:?}");
        for m in graph.keys() {
            if let Some(c) = cycle_through(&graph, m) {
                cycles.push(format!("{krate}: {} -> {m}", c.join(" -> ")));
            }
        }
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}

#[test]
fn the_module_graph_sees_real_dependencies() {
    // The checker itself: it must find edges that exist, or "no cycle" means nothing.
    let graph = module_graph(&root().join("efs-teacher/src"));
    assert!(
        graph["dqn"].contains("optim") && graph["dqn"].contains("session"),
        "{graph:?}"
    );
    assert!(graph["train"].contains("dqn"), "{graph:?}");
    let mut with_cycle = graph.clone();
    with_cycle.get_mut("optim").unwrap().insert("dqn".into());
    assert!(cycle_through(&with_cycle, "dqn").is_some());
    let paths = paths_after("use crate::{card::X, train::{a, b}};", "crate::");
    assert_eq!(paths, ["card::X", "train::"]);
}

/// `(file, function, lines)` of every function in `files`.
fn functions(files: &[PathBuf]) -> Vec<(String, String, usize)> {
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let trimmed = line.trim_start();
            let indent = &line[..line.len() - trimmed.len()];
            let after_vis = trimmed
                .strip_prefix("pub(crate) ")
                .or_else(|| trimmed.strip_prefix("pub "))
                .unwrap_or(trimmed);
            let after_qual = after_vis.strip_prefix("const ").unwrap_or(after_vis);
            let Some(sig) = after_qual.strip_prefix("fn ") else {
                continue;
            };
            if line.trim_end().ends_with(';') {
                continue;
            }
            let name: String = sig
                .chars()
                .take_while(|&c| c.is_alphanumeric() || c == '_')
                .collect();
            let close = format!("{indent}}}");
            if let Some(end) = lines[i + 1..].iter().position(|l| *l == close) {
                out.push((f.display().to_string(), name, end + 2));
            }
        }
    }
    out
}

#[test]
fn no_function_in_the_cli_reproduce_and_pipeline_code_is_over_150_lines() {
    let mut files = Vec::new();
    for p in SHORT_FUNCTIONS {
        rust_files(&root().join(p), &mut files);
    }
    let all = functions(&files);
    assert!(all.len() > 100, "only {} functions found", all.len());
    let long: Vec<String> = all
        .iter()
        .filter(|(_, _, n)| *n > MAX_FN_LINES)
        .map(|(f, name, n)| format!("{f}: {name}: {n} lines"))
        .collect();
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn function_lengths_are_measured_to_the_closing_brace() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("structure-fn");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("f.rs");
    std::fs::write(
        &file,
        "fn a() {\n    let x = 1;\n}\n\nimpl S {\n    pub fn b(&self) {\n        if x {\n        }\n    }\n}\n",
    )
    .unwrap();
    let found = functions(&[file]);
    let got: Vec<(&str, usize)> = found.iter().map(|(_, n, l)| (n.as_str(), *l)).collect();
    assert_eq!(got, [("a", 3), ("b", 4)]);
}
