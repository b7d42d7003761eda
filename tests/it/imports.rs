//! The library's module graph has no cycle: at the level of files (a module uses another through
//! `crate::…` or `super::…`) and at the level of the top-level modules (`io`, `model`,
//! `unified`, `analysis`, `runtime`, …). A cycle is where a change in one place needs a change in
//! another that needs the first; layering (defaults → plant → runtime → transport → daemon; io →
//! model ← unified ← analysis ← spec ← cli) is what lets a newcomer change one layer safely.
//!
//! The graph is read from the sources (comments and `#[cfg(test)]` tails left out): each
//! `crate::a::b::c` or `super::x` path is resolved to the longest module prefix that is a file.
//! Library modules that import `crate::cli` are reported too: the CLI is the top layer.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn sources(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, root, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let rel = p.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
            out.insert(rel, std::fs::read_to_string(&p).unwrap());
        }
    }
}

/// `analysis/flutter.rs` → `analysis::flutter`; `runtime/mod.rs` → `runtime`; `lib.rs` → ``.
fn module_of(rel: &str) -> String {
    let mut parts: Vec<&str> = rel.trim_end_matches(".rs").split('/').collect();
    if matches!(parts.last(), Some(&"mod") | Some(&"lib") | Some(&"main")) {
        parts.pop();
    }
    parts.join("::")
}

fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or_default();
    text.lines().map(|l| l.split("//").next().unwrap_or_default()).collect::<Vec<_>>().join("\n")
}

/// Every `prefix::a::b` path (identifiers after `prefix::`, also inside `prefix::{a, b::c}`).
fn paths_after(text: &str, prefix: &str) -> Vec<String> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':';
    let mut out = Vec::new();
    for (i, _) in text.match_indices(prefix) {
        if text[..i].chars().next_back().is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &text[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let inner = group.split('}').next().unwrap_or_default();
            for item in inner.split([',', '{']) {
                let p: String = item.trim().chars().take_while(|&c| ident(c)).collect();
                if !p.is_empty() {
                    out.push(p.trim_end_matches(':').to_string());
                }
            }
        } else {
            let p: String = rest.chars().take_while(|&c| ident(c)).collect();
            out.push(p.trim_end_matches(':').to_string());
        }
    }
    out
}

/// Module graph of `src/`, truncated to `depth` path segments (`usize::MAX`: files).
fn graph(depth: usize) -> (BTreeMap<String, BTreeSet<String>>, Vec<String>) {
    let root = crate::harness::root().join("src");
    let mut files = BTreeMap::new();
    sources(&root, &root, &mut files);
    let modules: BTreeSet<String> = files.keys().map(|r| module_of(r)).collect();
    let resolve = |path: &str| -> Option<String> {
        let parts: Vec<&str> = path.split("::").collect();
        (1..=parts.len()).rev().map(|i| parts[..i].join("::")).find(|m| modules.contains(m))
    };
    let cut = |m: &str| m.split("::").take(depth).collect::<Vec<_>>().join("::");
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut uses_cli = Vec::new();
    for (rel, text) in &files {
        let m = module_of(rel);
        if m.is_empty() || m.starts_with("bin") || m == "main" {
            continue;
        }
        let text = code(text);
        let parent = m.rsplit_once("::").map(|(p, _)| p.to_string()).unwrap_or_default();
        let mut refs = paths_after(&text, "crate::");
        refs.extend(paths_after(&text, "super::").into_iter().map(|p| {
            if parent.is_empty() {
                p
            } else {
                format!("{parent}::{p}")
            }
        }));
        for r in refs {
            let Some(t) = resolve(&r) else { continue };
            if t.split("::").next() == Some("cli") && m.split("::").next() != Some("cli") {
                uses_cli.push(format!("{m} uses {t}"));
            }
            let (a, b) = (cut(&m), cut(&t));
            let nested = b.starts_with(&format!("{a}::")) || a.starts_with(&format!("{b}::"));
            if a != b && !nested {
                g.entry(a).or_default().insert(b);
            }
        }
    }
    (g, uses_cli)
}

/// Strongly connected components with more than one module (Tarjan).
fn cycles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct T<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a str) {
        let i = t.index.len();
        t.index.insert(v, i);
        t.low.insert(v, i);
        t.stack.push(v);
        t.on.insert(v);
        if let Some(ws) = t.g.get(v) {
            for w in ws {
                if !t.index.contains_key(w.as_str()) {
                    visit(t, w);
                    let lw = t.low[w.as_str()];
                    t.low.insert(v, t.low[v].min(lw));
                } else if t.on.contains(w.as_str()) {
                    let iw = t.index[w.as_str()];
                    t.low.insert(v, t.low[v].min(iw));
                }
            }
        }
        if t.low[v] == t.index[v] {
            let mut c = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                c.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if c.len() > 1 {
                c.sort();
                t.out.push(c);
            }
        }
    }
    let mut t =
        T { g, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), out: Vec::new() };
    for v in g.keys() {
        if !t.index.contains_key(v.as_str()) {
            visit(&mut t, v);
        }
    }
    t.out
}

#[test]
fn no_import_cycle_between_files_or_top_level_modules() {
    for (depth, what) in [(usize::MAX, "files"), (1, "top-level modules")] {
        let (g, _) = graph(depth);
        assert!(g.len() > 10, "read only {} {what}", g.len());
        let c = cycles(&g);
        assert!(c.is_empty(), "import cycles between {what}: {c:?}");
    }
}

#[test]
fn no_library_module_imports_the_cli() {
    let (_, uses_cli) = graph(usize::MAX);
    assert!(uses_cli.is_empty(), "library modules using crate::cli: {uses_cli:?}");
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default().insert("a".into());
    g.entry("c".into()).or_default().insert("d".into());
    assert_eq!(cycles(&g), vec![vec!["a".to_string(), "b".into(), "c".into()]]);
    assert_eq!(paths_after("use crate::{io::case, model::Case};", "crate::"), ["io::case", "model::Case"]);
}
