//! The module graph of `src/` has no import cycles beyond the one docs/architecture.md names:
//! every `crate::` and `super::` path of every file (test modules aside) is an edge from the
//! file's module to the deepest module the path names, and the strongly connected components
//! of that graph are found. No GPU.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The modules lib.rs re-exports at the crate's root (`pub use output::{checkpoint, ...};`),
/// as (name at the root, module path), read from lib.rs itself.
fn root_aliases(lib: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in lib.lines() {
        let Some(rest) = line.strip_prefix("pub use ").and_then(|r| r.strip_suffix("};")) else { continue };
        let Some((parent, names)) = rest.split_once("::{") else { continue };
        for name in names.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            out.push((name.to_string(), format!("{parent}::{name}")));
        }
    }
    out
}

/// The one cycle docs/architecture.md describes (an effect's file owns its scene keys).
const KNOWN_CYCLE: &[&str] = &["scene", "sim::effects", "sim::plan", "sim::setup"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// `src/sim/effects/mod.rs` -> `sim::effects`; `src/lib.rs` -> ``.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts.join("::")
}

/// The identifiers of a path that starts at `at` in `text` (`a::b::C`).
fn path_at(text: &str, at: usize) -> Vec<&str> {
    let end = text[at..].find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')).map_or(text.len(), |e| at + e);
    text[at..end].split("::").filter(|s| !s.is_empty()).collect()
}

/// The module graph: each module's edges to the modules its paths name.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.retain(|f| f.file_name().is_some_and(|n| n != "main.rs"));
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(&src, f)).collect();
    let aliases = root_aliases(&std::fs::read_to_string(src.join("lib.rs")).unwrap());
    // The deepest known module a path names, after the root's re-exports.
    let resolve = |parts: &[&str]| -> Option<String> {
        let mut parts: Vec<String> = parts.iter().map(|s| s.to_string()).collect();
        if let Some((_, to)) = aliases.iter().find(|(from, _)| parts.first() == Some(from)) {
            parts.splice(0..1, to.split("::").map(String::from));
        }
        (1..=parts.len()).rev().map(|k| parts[..k].join("::")).find(|m| modules.contains(m))
    };
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module_of(&src, f);
        let text = std::fs::read_to_string(f).unwrap();
        // Unit-test modules may reach anywhere.
        let text = text.split("#[cfg(test)]").next().unwrap_or_default();
        let parent: Vec<&str> = m.split("::").filter(|s| !s.is_empty()).collect();
        let parent = &parent[..parent.len().saturating_sub(1)];
        let mut targets = BTreeSet::new();
        for (at, _) in text.match_indices("crate::") {
            targets.extend(resolve(&path_at(text, at + "crate::".len())));
        }
        for (at, _) in text.match_indices("super::") {
            let mut p: Vec<&str> = parent.to_vec();
            p.extend(path_at(text, at + "super::".len()).into_iter().filter(|s| *s != "super"));
            targets.extend(resolve(&p));
        }
        // A module's own ancestors and descendants are its structure, not imports.
        let edges_of = edges.entry(m.clone()).or_default();
        for t in targets {
            let related = t == m || m.starts_with(&format!("{t}::")) || t.starts_with(&format!("{m}::"));
            if !related && !t.is_empty() {
                edges_of.insert(t);
            }
        }
    }
    edges
}

/// Strongly connected components with more than one module (Tarjan).
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<BTreeSet<String>> {
    struct S<'a> {
        edges: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        out: Vec<BTreeSet<String>>,
    }
    fn visit<'a>(s: &mut S<'a>, v: &'a str) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on.insert(v);
        for w in s.edges.get(v).into_iter().flatten() {
            if !s.index.contains_key(w.as_str()) {
                visit(s, w);
                let lw = s.low[w.as_str()];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on.contains(w.as_str()) {
                let iw = s.index[w.as_str()];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = BTreeSet::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                comp.insert(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                s.out.push(comp);
            }
        }
    }
    let mut s = S {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn the_module_graph_has_only_the_documented_cycle() {
    let edges = graph();
    // The graph sees the imports at all: the run loop uses the simulation, and the report,
    // named at the root as `crate::run`, the run loop.
    assert!(edges["running::run"].contains("sim"), "{:?}", edges["running::run"]);
    assert!(edges["output::report"].contains("running::run"), "{:?}", edges["output::report"]);
    let known: BTreeSet<String> = KNOWN_CYCLE.iter().map(|s| s.to_string()).collect();
    let found = cycles(&edges);
    let others: Vec<_> = found.iter().filter(|c| **c != known).collect();
    let detail = |c: &BTreeSet<String>| {
        let mut lines = Vec::new();
        for a in c {
            for b in edges[a].iter().filter(|b| c.contains(*b)) {
                lines.push(format!("  {a} -> {b}"));
            }
        }
        lines.join("\n")
    };
    assert!(
        others.is_empty(),
        "import cycles beyond the documented one:\n{}",
        others.iter().map(|c| format!("{c:?}\n{}", detail(c))).collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn a_new_import_cycle_is_found() {
    // The record sits below everything; an edge from it back to the run loop closes a cycle.
    let mut edges = graph();
    edges.get_mut("record").unwrap().insert("running::run".into());
    let found = cycles(&edges);
    assert!(found.iter().any(|c| c.contains("record") && c.contains("running::run")), "{found:?}");
}
