//! No import circle among the top-level modules of the node (`src/`) or of
//! the library (`core/src/`): a module `m` (`m.rs`, or `m/` with its
//! submodules) uses `n` when its code (comments left out) names `crate::n`. A circle means two
//! files that cannot be read, tested or moved apart.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

type Graph = BTreeMap<String, BTreeSet<String>>;

/// Every `.rs` file under `p` (or `p` itself).
fn rust_files(p: &Path) -> Vec<PathBuf> {
    if p.is_file() {
        return vec![p.to_path_buf()];
    }
    let mut out = Vec::new();
    for e in fs::read_dir(p).unwrap().flatten() {
        let path = e.path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
    out
}

/// The top-level modules of `src` and the others each one names as `crate::x`.
fn graph(src: &Path) -> Graph {
    let mut modules = BTreeMap::new();
    for e in fs::read_dir(src).unwrap().flatten() {
        let path = e.path();
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        if ["lib", "main", "bin"].contains(&stem.as_str()) {
            continue;
        }
        if path.is_dir() || path.extension().is_some_and(|x| x == "rs") {
            modules
                .entry(stem)
                .or_insert_with(Vec::new)
                .extend(rust_files(&path));
        }
    }
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    modules
        .iter()
        .map(|(m, files)| {
            // Code only: a doc link to another module is not an import.
            let text: String = files
                .iter()
                .flat_map(|f| {
                    let t = fs::read_to_string(f).unwrap();
                    t.lines()
                        .filter(|l| !l.trim_start().starts_with("//"))
                        .map(|l| format!("{l}\n"))
                        .collect::<Vec<_>>()
                })
                .collect();
            let uses = names
                .iter()
                .filter(|n| *n != m && names_module(&text, n))
                .cloned()
                .collect();
            (m.clone(), uses)
        })
        .collect()
}

/// `text` holds `crate::n` followed by a non-identifier character.
fn names_module(text: &str, n: &str) -> bool {
    let pat = format!("crate::{n}");
    text.match_indices(&pat).any(|(i, _)| {
        text[i + pat.len()..]
            .chars()
            .next()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'))
    })
}

/// One circle of `g`, if it has any (depth-first search).
fn circle(g: &Graph) -> Option<Vec<String>> {
    fn visit(
        g: &Graph,
        m: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            let mut c = path[i..].to_vec();
            c.push(m.to_string());
            return Some(c);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for n in g.get(m).into_iter().flatten() {
            if let Some(c) = visit(g, n, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    g.keys()
        .find_map(|m| visit(g, m, &mut Vec::new(), &mut done))
}

#[test]
fn the_circle_search_finds_a_circle() {
    let edge = |a: &str, bs: &[&str]| (a.to_string(), bs.iter().map(|b| b.to_string()).collect());
    let g: Graph = [
        edge("a", &["b"]),
        edge("b", &["c"]),
        edge("c", &["a"]),
        edge("d", &[]),
    ]
    .into();
    assert_eq!(circle(&g).unwrap(), ["a", "b", "c", "a"]);
    let g: Graph = [edge("a", &["b", "c"]), edge("b", &["c"]), edge("c", &[])].into();
    assert_eq!(circle(&g), None);
    assert!(names_module("use crate::tf::Buffer;", "tf"));
    assert!(!names_module("use crate::tf_static;", "tf"));
}

#[test]
fn no_module_of_the_node_or_the_library_imports_itself_in_a_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for src in [root.join("src"), root.join("core/src")] {
        let g = graph(&src);
        assert!(g.len() > 10, "{}: {} modules", src.display(), g.len());
        assert!(
            g.values().any(|u| !u.is_empty()),
            "{}: no imports seen",
            src.display()
        );
        assert_eq!(circle(&g), None, "{}", src.display());
    }
}
