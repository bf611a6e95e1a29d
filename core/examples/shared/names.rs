//! Short names of the core's typed results for the examples' tables
//! (included by `faults/` and `robustness/` with `#[path]`).

/// The variants' names of a Debug string: "Workspace(Height(0.01))" is "Workspace/Height".
pub fn variants(debug: String) -> String {
    let s: String = debug
        .chars()
        .take_while(|c| c.is_alphabetic() || *c == '(' || *c == '_')
        .collect();
    s.trim_end_matches('(').replace('(', "/")
}
