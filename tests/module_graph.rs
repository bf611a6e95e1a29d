//! No import circle among the top-level modules of the node (`src/`), of its
//! ROS 2 plumbing (`src/ros/`) or of the library (`core/src/`): a module `m`
//! (`m.rs`, or `m/` with its submodules) uses `n` when its code (comments
//! left out) names `crate::n`. A circle means two files that cannot be read,
//! tested or moved apart.
//!
//! And the layers (docs/architecture.md), each importing only from below:
//! the math (`core/`, no ROS), the ROS 2 plumbing (`src/ros/`: neither the
//! node's modules nor the estimator), the node core (every other module of
//! `src/`), and on top the drivers ([`DRIVERS`]) and the benchmark
//! instrumentation (`src/instrument/`). `cargo test --test module_graph --
//! --nocapture` prints the arrows.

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

/// The modules that run the node (live, replayed, headless) and its start-up:
/// no other module imports them.
const DRIVERS: &[&str] = &["cli", "event_loop", "headless", "replay"];

/// All that the ROS 2 plumbing may name of the library: the typed value a
/// parameter holds (rcl_interfaces' ParameterValue, as the engine types it)
/// and the nesting of our parameter names (`a: {b: 1}` is `a.b`).
const ROS_MAY_USE_OF_CORE: &[&str] = &[
    "compliant_pivot_core::params::ParamValue",
    "compliant_pivot_core::params::map::flatten",
];

/// The code of `files`, comments left out (a doc link is not an import).
fn code(files: &[PathBuf]) -> String {
    files
        .iter()
        .flat_map(|f| {
            let t = fs::read_to_string(f).unwrap();
            t.lines()
                .filter(|l| !l.trim_start().starts_with("//"))
                .map(|l| format!("{l}\n"))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The modules directly under `dir` (`x.rs` or `x/`), each with its files.
fn modules(dir: &Path) -> BTreeMap<String, Vec<PathBuf>> {
    let mut modules = BTreeMap::new();
    for e in fs::read_dir(dir).unwrap().flatten() {
        let path = e.path();
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        if ["lib", "main", "bin", "mod"].contains(&stem.as_str()) {
            continue;
        }
        if path.is_dir() || path.extension().is_some_and(|x| x == "rs") {
            modules
                .entry(stem)
                .or_insert_with(Vec::new)
                .extend(rust_files(&path));
        }
    }
    modules
}

/// The modules directly under `dir` and the others each one names as
/// `{prefix}x` (`crate::` at a crate's root, `crate::ros::` in `src/ros/`).
fn graph_in(dir: &Path, prefix: &str) -> Graph {
    let modules = modules(dir);
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    modules
        .iter()
        .map(|(m, files)| {
            let text = code(files);
            let uses = names
                .iter()
                .filter(|n| *n != m && names_path(&text, &format!("{prefix}{n}")))
                .cloned()
                .collect();
            (m.clone(), uses)
        })
        .collect()
}

/// The top-level modules of `src` and the others each one names as `crate::x`.
fn graph(src: &Path) -> Graph {
    graph_in(src, "crate::")
}

/// `text` holds `crate::n` followed by a non-identifier character.
fn names_module(text: &str, n: &str) -> bool {
    names_path(text, &format!("crate::{n}"))
}

/// `text` holds the path `pat` followed by a non-identifier character.
fn names_path(text: &str, pat: &str) -> bool {
    text.match_indices(pat).any(|(i, _)| {
        text[i + pat.len()..]
            .chars()
            .next()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'))
    })
}

/// What of the library `text` names beyond `allowed` (each `compliant_pivot_core::...` path, as written).
fn core_paths_beyond(text: &str, allowed: &[&str]) -> Vec<String> {
    let pat = "compliant_pivot_core";
    text.match_indices(pat)
        .map(|(i, _)| {
            let path: String = text[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            path.trim_end_matches(':').to_string()
        })
        .filter(|p| !allowed.contains(&p.as_str()))
        .collect()
}

/// The arrows of `g`, one line a module.
fn arrows(g: &Graph) -> String {
    g.iter()
        .map(|(m, uses)| {
            let uses: Vec<&str> = uses.iter().map(String::as_str).collect();
            format!("  {m} -> {}\n", uses.join(", "))
        })
        .collect()
}

/// Every way the node's modules break the layers: plumbing that names the
/// node or the library beyond [`ROS_MAY_USE_OF_CORE`], node-core modules
/// that name a driver or the instrumentation.
fn layer_breaks(src: &Path) -> Vec<String> {
    let g = graph(src);
    let mut breaks = Vec::new();
    for n in &g["ros"] {
        breaks.push(format!("ros -> {n}: the plumbing names a node module"));
    }
    for p in core_paths_beyond(&code(&rust_files(&src.join("ros"))), ROS_MAY_USE_OF_CORE) {
        breaks.push(format!("ros -> {p}: the plumbing names the library"));
    }
    let above: Vec<&str> = DRIVERS.iter().copied().chain(["instrument"]).collect();
    for (m, uses) in &g {
        if above.contains(&m.as_str()) {
            continue;
        }
        for n in uses.iter().filter(|n| above.contains(&n.as_str())) {
            breaks.push(format!(
                "{m} -> {n}: the node core names a driver or the instrumentation"
            ));
        }
    }
    breaks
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
fn the_layer_check_sees_the_library_named_beyond_what_is_allowed() {
    let allowed = ["compliant_pivot_core::params::ParamValue"];
    assert!(
        core_paths_beyond("use compliant_pivot_core::params::ParamValue;", &allowed).is_empty()
    );
    assert_eq!(
        core_paths_beyond("use compliant_pivot_core::engine::Engine;", &allowed),
        ["compliant_pivot_core::engine::Engine"]
    );
    assert_eq!(
        core_paths_beyond(
            "use compliant_pivot_core::params::{ParamValue, Config};",
            &allowed
        ),
        ["compliant_pivot_core::params"]
    );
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

#[test]
fn no_module_of_the_ros_plumbing_imports_itself_in_a_circle() {
    let ros = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/ros");
    let g = graph_in(&ros, "crate::ros::");
    assert!(g.len() > 5, "{}: {} modules", ros.display(), g.len());
    assert!(
        g.values().any(|u| !u.is_empty()),
        "src/ros: no imports seen"
    );
    println!("src/ros/ (crate::ros::x):\n{}", arrows(&g));
    assert_eq!(circle(&g), None, "src/ros");
}

#[test]
fn each_layer_imports_only_from_below() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let g = graph(&src);
    for m in DRIVERS.iter().chain(&["ros", "instrument"]) {
        assert!(
            g.contains_key(*m),
            "src/{m} is gone: update the layers here"
        );
    }
    println!("src/ (crate::x):\n{}", arrows(&g));
    let breaks = layer_breaks(&src);
    assert!(breaks.is_empty(), "layers broken:\n{}", breaks.join("\n"));
}

#[test]
fn the_library_imports_no_ros() {
    let core = Path::new(env!("CARGO_MANIFEST_DIR")).join("core");
    let manifest = fs::read_to_string(core.join("Cargo.toml")).unwrap();
    for dep in [
        "ros2-client",
        "ros2_client",
        "rustdds",
        "compliant_pivot ",
        "compliant_pivot=",
    ] {
        assert!(!manifest.contains(dep), "core/Cargo.toml names {dep}");
    }
    for dir in ["src", "tests", "examples", "benches"] {
        let dir = core.join(dir);
        if !dir.exists() {
            continue;
        }
        let text = code(&rust_files(&dir));
        for ros in ["ros2_client", "rustdds", "compliant_pivot::"] {
            assert!(!text.contains(ros), "{} names {ros}", dir.display());
        }
    }
}
