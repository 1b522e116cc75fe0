//! The host's house rules, checked on its source: no import cycle among the top-level modules of
//! `host/src`, no file importing from a layer above its own, every file with a module doc that
//! says what it owns, and no file over [`MAX_LINES`] lines.
//!
//! Layers, lowest first (the order of `host/src/lib.rs`'s docs): utilities → data and replay →
//! forecasters → planners → closed loop → evaluation → reports and figures → CLI. A module sees
//! its own layer and the ones below. The imports are read from the source text: every path that
//! starts with `crate::` (also inside `use crate::{…}` groups), `super::`, or, in a `mod.rs`,
//! names one of its own child modules; comments are skipped. Adding a file means adding it to
//! [`LAYERS`], which is the point: its place must be decided.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Longest file allowed (the aim is about 700 lines).
const MAX_LINES: usize = 800;

/// Each module file's layer, by its module path (`eval::report` is `src/eval/report.rs`).
const LAYERS: &[(&str, usize, &str)] = &[
    ("output", 0, "utilities"),
    ("seeds", 0, "utilities"),
    ("stats", 0, "utilities"),
    ("scoring", 0, "utilities"),
    ("scoring::check", 0, "utilities"),
    ("kdtree", 0, "utilities"),
    ("motion", 0, "utilities"),
    ("nn", 0, "utilities"),
    ("data", 1, "data and replay"),
    ("paper", 1, "data and replay"),
    ("replay", 1, "data and replay"),
    ("scene", 1, "data and replay"),
    ("crowd", 1, "data and replay"),
    ("crowd::orca", 1, "data and replay"),
    ("crowd::social_force", 1, "data and replay"),
    ("crowd::scenario", 1, "data and replay"),
    ("predict", 2, "forecasters"),
    ("predict::file", 2, "forecasters"),
    ("learned", 2, "forecasters"),
    ("learned::features", 2, "forecasters"),
    ("learned::model", 2, "forecasters"),
    ("neural", 2, "forecasters"),
    ("neural::features", 2, "forecasters"),
    ("neural::network", 2, "forecasters"),
    ("neural::train", 2, "forecasters"),
    ("neural::file", 2, "forecasters"),
    ("forecasters", 2, "forecasters"),
    ("planners", 3, "planners"),
    ("planners::cost", 3, "planners"),
    ("planners::drcc", 3, "planners"),
    ("planners::bic", 3, "planners"),
    ("planners::entropic", 3, "planners"),
    ("planners::exhaustive", 3, "planners"),
    ("planners::rssac", 3, "planners"),
    ("planners::sarl", 3, "planners"),
    ("planners::sarl::network", 3, "planners"),
    ("planners::sarl::env", 3, "planners"),
    ("planners::sarl::train", 3, "planners"),
    ("sim", 4, "closed loop"),
    ("eval", 5, "evaluation"),
    ("eval::run", 5, "evaluation"),
    ("eval::summary", 5, "evaluation"),
    ("eval::merge", 5, "evaluation"),
    ("forecast_eval", 5, "evaluation"),
    ("forecast_eval::neural", 5, "evaluation"),
    ("demo", 5, "evaluation"),
    ("eval::report", 6, "reports and figures"),
    ("eval::motion_report", 6, "reports and figures"),
    ("eval::episode_report", 6, "reports and figures"),
    ("eval::paper_report", 6, "reports and figures"),
    ("forecast_eval::report", 6, "reports and figures"),
    ("plot", 6, "reports and figures"),
    ("plot::demo", 6, "reports and figures"),
    ("plot::lines", 6, "reports and figures"),
    ("plot::table1", 6, "reports and figures"),
    ("cli", 7, "CLI"),
    ("cli::args", 7, "CLI"),
    ("cli::commands", 7, "CLI"),
    ("cli::crowdnav", 7, "CLI"),
    ("cli::neural", 7, "CLI"),
    ("<lib>", 7, "CLI"),
    ("<main>", 7, "CLI"),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir` with its module path (`a/b.rs` and `a/b/mod.rs` are `a::b`).
fn module_files(dir: &Path, prefix: &[String], out: &mut Vec<(Vec<String>, PathBuf)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("host/src is readable")
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            let mut pre = prefix.to_vec();
            pre.push(name);
            module_files(&p, &pre, out);
        } else if let Some(stem) = name.strip_suffix(".rs") {
            let mut path = prefix.to_vec();
            match (stem, prefix.is_empty()) {
                ("mod", _) => {}
                ("lib" | "main", true) => path.push(format!("<{stem}>")),
                _ => path.push(stem.to_string()),
            }
            out.push((path, p));
        }
    }
}

/// The source without comments (line comments, doc comments, block comments), strings kept.
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let (mut chars, mut in_str) = (text.chars().peekable(), false);
    while let Some(c) = chars.next() {
        if in_str {
            out.push(c);
            if c == '\\' {
                if let Some(n) = chars.next() {
                    out.push(n);
                }
            } else if c == '"' {
                in_str = false;
            }
        } else if c == '"' {
            in_str = true;
            out.push(c);
        } else if c == '/' && chars.peek() == Some(&'/') {
            for n in chars.by_ref() {
                if n == '\n' {
                    out.push('\n');
                    break;
                }
            }
        } else if c == '/' && chars.peek() == Some(&'*') {
            chars.next();
            let mut prev = ' ';
            for n in chars.by_ref() {
                if prev == '*' && n == '/' {
                    break;
                }
                prev = n;
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// The module paths a path expression `head::rest` refers to, resolved against `modules`: the
/// longest prefix that is a module file. `rest` may be a `{…}` group.
fn targets(
    base: &[String],
    rest: &str,
    modules: &BTreeSet<Vec<String>>,
    out: &mut Vec<Vec<String>>,
) {
    let rest = rest.trim_start();
    if let Some(group) = rest.strip_prefix('{') {
        // Split the group at its top-level commas.
        let (mut depth, mut item) = (0usize, String::new());
        for c in group.chars() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => break,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    targets(base, &item, modules, out);
                    item.clear();
                    continue;
                }
                _ => {}
            }
            item.push(c);
        }
        targets(base, &item, modules, out);
        return;
    }
    let mut path = base.to_vec();
    let mut best = modules.contains(&path).then(|| path.clone());
    let mut tail = rest;
    loop {
        let ident: String = tail
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if ident.is_empty() || ident == "self" {
            break;
        }
        path.push(ident.clone());
        if modules.contains(&path) {
            best = Some(path.clone());
        }
        tail = &tail[ident.len()..];
        match tail.strip_prefix("::") {
            Some(t) if t.starts_with('{') => {
                targets(&path, t, modules, out);
                break;
            }
            Some(t) => tail = t,
            None => break,
        }
    }
    out.extend(best);
}

/// What each module file imports from the crate's other module files.
fn imports(files: &[(Vec<String>, PathBuf)]) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|(m, _)| m.clone()).collect();
    let mut graph = BTreeMap::new();
    for (module, path) in files {
        let text = strip_comments(&std::fs::read_to_string(path).unwrap());
        // A file's own tests may use anything.
        let text = text.split("#[cfg(test)]").next().unwrap_or("");
        let is_mod_rs = path.file_name().is_some_and(|n| n == "mod.rs");
        // `super::` from `a/b.rs` is `a`; from `a/b/mod.rs` it is also `a`.
        let parent: Vec<String> = module[..module.len().saturating_sub(1)].to_vec();
        let mut out = Vec::new();
        for (i, _) in text.match_indices("crate::") {
            let before = text[..i].chars().last();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
                continue; // e.g. `drcc_core::…` is another crate
            }
            targets(&[], &text[i + "crate::".len()..], &modules, &mut out);
        }
        for (i, _) in text.match_indices("super::") {
            if text[..i].ends_with("::") {
                continue;
            }
            targets(&parent, &text[i + "super::".len()..], &modules, &mut out);
        }
        if is_mod_rs {
            // `use child::…` / `pub use child::…` of the module's own children.
            for line in text.lines() {
                let l = line.trim_start();
                let l = l.strip_prefix("pub ").unwrap_or(l);
                if let Some(rest) = l.strip_prefix("use ") {
                    let mut path = module.clone();
                    let ident: String = rest
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    path.push(ident);
                    if modules.contains(&path) {
                        out.push(path);
                    }
                }
            }
        }
        let set: BTreeSet<Vec<String>> = out.into_iter().filter(|t| t != module).collect();
        graph.insert(module.clone(), set);
    }
    graph
}

fn name(m: &[String]) -> String {
    m.join("::")
}

fn layer_of(m: &[String]) -> Option<(usize, &'static str)> {
    LAYERS
        .iter()
        .find(|(n, _, _)| *n == name(m))
        .map(|(_, l, what)| (*l, *what))
}

/// Cycles among top-level modules (edges between files of one top-level module are its own
/// business): the strongly connected components with more than one module.
fn top_level_cycles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<String>> {
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, to) in graph {
        let f = from[0].clone();
        let e = edges.entry(f.clone()).or_default();
        for t in to {
            if t[0] != f {
                e.insert(t[0].clone());
            }
        }
    }
    // Reachability by repeated search: the graph has a few dozen nodes.
    let reach = |a: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![a.to_string()];
        while let Some(n) = stack.pop() {
            for m in edges.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    stack.push(m.clone());
                }
            }
        }
        seen
    };
    let mut cycles: Vec<Vec<String>> = Vec::new();
    for a in edges.keys() {
        let ra = reach(a);
        let comp: Vec<String> = edges
            .keys()
            .filter(|b| *b == a || (ra.contains(*b) && reach(b).contains(a)))
            .cloned()
            .collect();
        if comp.len() > 1 && !cycles.contains(&comp) {
            cycles.push(comp);
        }
    }
    cycles
}

fn host_files() -> Vec<(Vec<String>, PathBuf)> {
    let mut files = Vec::new();
    module_files(&src(), &[], &mut files);
    files
}

#[test]
fn every_module_has_a_layer_and_imports_only_its_own_layer_or_below() {
    let files = host_files();
    let graph = imports(&files);
    let mut problems = Vec::new();
    for (module, targets) in &graph {
        let Some((layer, what)) = layer_of(module) else {
            problems.push(format!(
                "{} has no layer: add it to LAYERS in host/tests/architecture.rs",
                name(module)
            ));
            continue;
        };
        for t in targets {
            match layer_of(t) {
                Some((l, w)) if l > layer => problems.push(format!(
                    "{} ({what}) imports {} ({w}), a layer above it",
                    name(module),
                    name(t)
                )),
                _ => {}
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_top_level_modules_import_each_other_in_no_cycle() {
    let cycles = top_level_cycles(&imports(&host_files()));
    assert!(
        cycles.is_empty(),
        "import cycles: {}",
        cycles
            .iter()
            .map(|c| c.join(" <-> "))
            .collect::<Vec<_>>()
            .join("; ")
    );
}

#[test]
fn every_file_says_what_it_owns_and_stays_short() {
    let mut problems = Vec::new();
    for (module, path) in host_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        if !text.trim_start().starts_with("//!") {
            problems.push(format!("{}: no module doc", name(&module)));
        }
        let lines = text.lines().count();
        if lines > MAX_LINES {
            problems.push(format!(
                "{}: {lines} lines (at most {MAX_LINES})",
                name(&module)
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The checker itself, on made-up sources: it must see an upward import, a cycle, grouped and
/// relative imports, and nothing in comments or other crates' paths.
#[test]
fn the_checker_sees_what_it_must_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let w = |rel: &str, text: &str| {
        let p = dir.path().join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    };
    w(
        "data.rs",
        "//! d\nuse crate::{sim::{self, Trace}, seeds};\n",
    );
    w(
        "sim.rs",
        "//! s\n// use crate::eval;\nfn f() { drcc_core::crate::x(); crate::data::load(); }\n",
    );
    w("seeds.rs", "//! s\n/// [`crate::sim`]\n");
    w(
        "eval/mod.rs",
        "//! e\npub mod report;\npub use report::markdown;\n",
    );
    w(
        "eval/report.rs",
        "//! r\nuse super::EvalFile;\n#[cfg(test)]\nuse crate::cli;\n",
    );
    w("cli.rs", "//! c\n");
    let mut files = Vec::new();
    module_files(dir.path(), &[], &mut files);
    let g = imports(&files);
    let m = |s: &str| -> Vec<String> { s.split("::").map(String::from).collect() };
    let set = |v: &[&str]| -> BTreeSet<Vec<String>> { v.iter().map(|s| m(s)).collect() };
    assert_eq!(g[&m("data")], set(&["sim", "seeds"]));
    assert_eq!(
        g[&m("sim")],
        set(&["data"]),
        "comments and other crates are not imports"
    );
    assert_eq!(g[&m("seeds")], set(&[]), "a doc link is not an import");
    assert_eq!(
        g[&m("eval")],
        set(&["eval::report"]),
        "a mod.rs's use of its child"
    );
    assert_eq!(
        g[&m("eval::report")],
        set(&["eval"]),
        "super, and not the tests' imports"
    );
    assert_eq!(
        top_level_cycles(&g),
        vec![vec!["data".to_string(), "sim".to_string()]]
    );
    // eval (evaluation) re-exporting eval::report (reports) is an upward import.
    assert!(layer_of(&m("eval")).unwrap().0 < layer_of(&m("eval::report")).unwrap().0);
}
