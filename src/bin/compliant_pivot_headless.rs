//! `compliant_pivot_headless RUN.yaml [--ros-args ...]`: one run of the
//! paper's protocol, the node's core against the mock's physics in one
//! process (src/headless); its record as JSON on stdout. The `--ros-args`
//! are the node's (parameter files, `-p`), applied as the node applies them.

use compliant_pivot::cli::build_config;
use compliant_pivot::headless::{self, RunSpec};
use compliant_pivot::ros::args::{self, Names};
use std::process::ExitCode;

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().collect();
    match run(&argv) {
        Ok(json) => {
            println!("{json}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("compliant_pivot_headless: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(argv: &[String]) -> Result<String, String> {
    let (own, ros) = args::split_args(argv.get(1..).unwrap_or(&[]))?;
    let [path] = own.as_slice() else {
        return Err("usage: compliant_pivot_headless RUN.yaml [--ros-args ...]".into());
    };
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let spec: RunSpec = serde_yaml::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    let (node, ns) = ros.identity("compliant_pivot", "/");
    let names = Names::new(&node, &ns, &ros)?;
    let (cfg, _warnings) = build_config(&ros, &names)?;
    let rec = headless::run(&spec, cfg)?;
    serde_json::to_string(&rec).map_err(|e| e.to_string())
}
