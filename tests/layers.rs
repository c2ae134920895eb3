//! The crate's layers, checked on its sources: the library does not use the
//! command line's crates, and no import circle joins the modules of the
//! library or of the command line. The graph: every `crate::…` path (with
//! one level of `{…}` groups) and `super::…` path of a file, outside
//! comments and `#[cfg(test)] mod … { }` blocks (unit tests may use
//! `testkit`, which sits above every layer), resolved to the longest module
//! it names; a parent module declaring its children is not an import.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

fn library_files() -> BTreeMap<Module, String> {
    source_files(false)
}

/// The binary's files (`src/main.rs`, the crate root, and `src/cli/`) when
/// `binary`, else the library's.
fn source_files(binary: bool) -> BTreeMap<Module, String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = BTreeMap::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p: PathBuf = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = p.strip_prefix(&src).unwrap();
            let parts: Vec<String> = rel
                .with_extension("")
                .iter()
                .map(|s| s.to_string_lossy().into_owned())
                .collect();
            let in_binary = parts == ["main"] || parts[0] == "cli";
            if in_binary != binary {
                continue;
            }
            let mut module = parts;
            if module == ["main"] {
                module.pop();
            }
            if matches!(module.last().map(String::as_str), Some("mod" | "lib")) {
                module.pop();
            }
            out.insert(module, std::fs::read_to_string(&p).unwrap());
        }
    }
    out
}

/// The text without comments and without `#[cfg(test)] mod name { … }` blocks.
fn code_of(text: &str) -> String {
    let mut no_comments = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("/*") {
        no_comments.push_str(&rest[..i]);
        rest = rest[i..].find("*/").map_or("", |j| &rest[i + j + 2..]);
    }
    no_comments.push_str(rest);
    let code: String = no_comments
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let mut out = String::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..i]);
        let after = rest[i + "#[cfg(test)]".len()..].trim_start();
        let is_mod = after.starts_with("mod ") || after.starts_with("pub mod ");
        let open = after.find('{');
        match (is_mod, open) {
            (true, Some(o)) if !after[..o].contains(';') => {
                let body = &after[o + 1..];
                let mut depth = 1;
                let mut end = body.len();
                for (k, ch) in body.char_indices() {
                    depth += match ch {
                        '{' => 1,
                        '}' => -1,
                        _ => 0,
                    };
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                }
                rest = &body[end..];
            }
            _ => {
                out.push_str("#[cfg(test)]");
                rest = &rest[i + "#[cfg(test)]".len()..];
            }
        }
    }
    out.push_str(rest);
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The `a::b::c` path that starts at byte `at` of `s`, and what follows it.
fn path_at(s: &str, at: usize) -> (Vec<String>, &str) {
    let mut parts = Vec::new();
    let mut rest = &s[at..];
    loop {
        let n = rest.find(|c: char| !is_ident(c)).unwrap_or(rest.len());
        if n == 0 {
            break;
        }
        parts.push(rest[..n].to_string());
        rest = &rest[n..];
        match rest.strip_prefix("::") {
            Some(r) if r.starts_with(is_ident) => rest = r,
            _ => break,
        }
    }
    (parts, rest)
}

fn resolve(modules: &BTreeSet<Module>, parts: &[String]) -> Option<Module> {
    (1..=parts.len())
        .rev()
        .map(|k| parts[..k].to_vec())
        .find(|m| modules.contains(m))
}

fn references(modules: &BTreeSet<Module>, module: &Module, code: &str) -> BTreeSet<Module> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        if i > 0 && code[..i].ends_with(is_ident) {
            continue;
        }
        let (base, rest) = path_at(code, i + "crate::".len());
        out.extend(resolve(modules, &base));
        let group = rest.strip_prefix("::{").or_else(|| {
            (base.is_empty())
                .then(|| &code[i + "crate::".len()..])
                .and_then(|r| r.strip_prefix('{'))
        });
        if let Some(g) = group {
            let g = &g[..g.find('}').unwrap_or(g.len())];
            for item in g.split(',') {
                let item = item.split(" as ").next().unwrap().trim();
                let mut parts = base.clone();
                parts.extend(
                    item.split("::")
                        .map(str::trim)
                        .filter(|p| !p.is_empty() && *p != "self")
                        .map(String::from),
                );
                out.extend(resolve(modules, &parts));
            }
        }
    }
    for (i, _) in code.match_indices("super::") {
        if i > 0 && (code[..i].ends_with(is_ident) || code[..i].ends_with("super::")) {
            continue;
        }
        let mut ups = 0;
        let mut at = i;
        while code[at..].starts_with("super::") {
            ups += 1;
            at += "super::".len();
        }
        let mut parts: Vec<String> = module[..module.len().saturating_sub(ups)].to_vec();
        parts.extend(path_at(code, at).0);
        out.extend(resolve(modules, &parts));
    }
    out.remove(module);
    out.remove(&Vec::new());
    out
}

/// The modules on a cycle of `graph`, if there is one (depth-first search).
fn find_cycle(graph: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    fn visit(
        v: &Module,
        graph: &BTreeMap<Module, BTreeSet<Module>>,
        state: &mut BTreeMap<Module, u8>,
        path: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        state.insert(v.clone(), 1);
        path.push(v.clone());
        for w in graph.get(v).into_iter().flatten() {
            match state.get(w).copied().unwrap_or(0) {
                1 => {
                    let at = path.iter().position(|x| x == w).unwrap();
                    return Some(path[at..].to_vec());
                }
                0 => {
                    if let Some(c) = visit(w, graph, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(v.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in graph.keys() {
        if state.get(v).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(v, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

type Graph = BTreeMap<Module, BTreeSet<Module>>;

/// The file graph and the top-level graph of `files`.
fn graphs(files: &BTreeMap<Module, String>) -> (Graph, Graph) {
    let modules: BTreeSet<Module> = files.keys().cloned().collect();
    let is_child = |a: &Module, b: &Module| b.len() > a.len() && b[..a.len()] == a[..];
    let mut file_graph = BTreeMap::new();
    let mut top_graph: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (m, text) in files {
        let refs = references(&modules, m, &code_of(text));
        for r in &refs {
            if !m.is_empty() && m[..1] != r[..1] {
                top_graph
                    .entry(m[..1].to_vec())
                    .or_default()
                    .insert(r[..1].to_vec());
            }
        }
        let refs: BTreeSet<Module> = refs
            .into_iter()
            .filter(|r| !is_child(m, r) && !is_child(r, m))
            .collect();
        file_graph.insert(m.clone(), refs);
    }
    (file_graph, top_graph)
}

#[test]
fn no_import_circle_among_the_library_modules() {
    let (files, top) = graphs(&library_files());
    assert!(files.len() > 40, "only {} modules found", files.len());
    // The graph is not empty: energy uses the tissue, sim the integrators.
    assert!(files[&vec!["energy".to_string()]].contains(&vec!["tissue".to_string()]));
    assert!(top[&vec!["sim".to_string()]].contains(&vec!["integrate".to_string()]));
    let name = |c: Vec<Module>| {
        c.iter()
            .map(|m| m.join("::"))
            .collect::<Vec<_>>()
            .join(" -> ")
    };
    if let Some(c) = find_cycle(&top) {
        panic!("import circle among top-level modules: {}", name(c));
    }
    if let Some(c) = find_cycle(&files) {
        panic!("import circle among file modules: {}", name(c));
    }
}

#[test]
fn no_import_circle_among_the_command_line_modules() {
    let (files, _) = graphs(&source_files(true));
    let cli = |s: &str| vec!["cli".to_string(), s.to_string()];
    assert!(files.len() > 6, "only {} modules found", files.len());
    // The graph is not empty: the commands use the start of a run.
    assert!(files[&cli("commands")].contains(&cli("start")));
    if let Some(c) = find_cycle(&files) {
        let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
        panic!(
            "import circle among the command line's modules: {}",
            names.join(" -> ")
        );
    }
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let m = |s: &str| vec![s.to_string()];
    let mut g: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    g.insert(m("a"), [m("b")].into());
    g.insert(m("b"), [m("c")].into());
    g.insert(m("c"), BTreeSet::new());
    assert_eq!(find_cycle(&g), None);
    g.insert(m("c"), [m("a")].into());
    assert_eq!(find_cycle(&g).map(|c| c.len()), Some(3));
}

#[test]
fn the_library_does_not_use_the_command_line() {
    for (m, text) in library_files() {
        let code = code_of(&text);
        for needle in ["clap::", "indicatif::", "anyhow::", "anyhow!", "crate::cli"] {
            assert!(!code.contains(needle), "{}: uses {needle}", m.join("::"));
        }
    }
}
