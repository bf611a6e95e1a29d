//! The ROS 2 node over ros2-client (RustDDS): start-up and command line,
//! the interface of DESIGN.md section 8, and the event loop. The node does
//! I/O, timing and safety; the math is the [`Engine`](crate::engine::Engine).
//!
//! - [`args`]: `--ros-args` parsing and name resolution (ros2-client has none);
//! - [`msg`]: the message types, hand-written serde structs;
//! - [`tf`]: a latest-transform TF buffer;
//! - [`params_srv`]: the parameter services, backed by the engine's Config;
//! - [`goals`]: `~/manipulate` goal book-keeping;
//! - [`runtime`]: the loop.

pub mod args;
pub mod convert;
pub mod goals;
pub mod logging;
pub mod msg;
pub mod params_srv;
pub mod replies;
pub mod runtime;
pub mod signal;
pub mod tf;

use crate::params::{self, Config, ParamError, ParamValue};
use args::{Names, RosArgs};
use clap::{CommandFactory, FromArgMatches, Parser};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub const DEFAULT_NODE_NAME: &str = "compliant_pivot";
pub const DEFAULT_NAMESPACE: &str = "/";

/// compliant_pivot: in-hand pivoting with a compliant grasp against a surface,
/// estimated from a wrist force/torque sensor (Almeida & Karayiannidis, IROS 2017).
///
/// ROS 2 arguments follow `--ros-args`: -r from:=to, -r __ns:=/ns, -r __node:=name,
/// -p name:=value (YAML), --params-file FILE, --log-level LEVEL.
#[derive(Parser, Debug)]
#[command(name = "compliant_pivot", version)]
struct Cli {
    /// Validate a ROS 2 parameter file for this node (its name and namespace
    /// as given by --ros-args) and exit: 0 if valid, 1 otherwise.
    #[arg(long, value_name = "FILE")]
    check_params: Option<PathBuf>,
    /// Print the parameter reference as a Markdown table and exit.
    #[arg(long)]
    print_params: bool,
}

/// The parameter list for `--help`.
pub fn params_help() -> String {
    let d = Config::default();
    let mut out = String::from(
        "Parameters (in a ROS 2 parameter file under `compliant_pivot:` or `/**:` `ros__parameters:`, \
         nested keys are dotted names; [rt] = settable at run time with `ros2 param set`):\n",
    );
    for p in params::PARAMS {
        out.push_str(&format!(
            "  {} = {}{}\n      {}\n",
            p.name,
            p.get(&d),
            if p.runtime { "  [rt]" } else { "" },
            p.doc
        ));
    }
    out.push_str(
        "  use_sim_time = false\n      Simulated time is not supported; only false is accepted.\n",
    );
    out
}

/// Apply a parameter file for `fqn` to `cfg`. `use_sim_time` (which launch
/// files add to every node) is accepted when false.
pub fn apply_params_file(cfg: &mut Config, path: &Path, fqn: &str) -> Result<(), ParamError> {
    let file = path.display().to_string();
    let file_err = |reason: String| ParamError::File {
        file: file.clone(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
    let items = params::parse_param_file(&text, fqn).map_err(file_err)?;
    let mut kept = Vec::with_capacity(items.len());
    for (k, v) in items {
        if k == "use_sim_time" {
            if v != ParamValue::Bool(false) {
                return Err(file_err(format!(
                    "parameter 'use_sim_time': value {v}: simulated time is not supported"
                )));
            }
            continue;
        }
        kept.push((k, v));
    }
    cfg.set_many(&kept).map_err(|e| file_err(e.to_string()))
}

/// The configuration the command line asks for: defaults, the parameter
/// files in order, then the `-p` overrides.
pub fn build_config(ros: &RosArgs, names: &Names) -> Result<Config, String> {
    let mut cfg = Config::default();
    for f in &ros.params_files {
        apply_params_file(&mut cfg, f, &names.fqn()).map_err(|e| e.to_string())?;
    }
    let mut overrides = Vec::new();
    for (k, v) in ros.params_for(&names.node) {
        if k == "use_sim_time" {
            if v != ParamValue::Bool(false) {
                return Err("-p use_sim_time: simulated time is not supported".into());
            }
            continue;
        }
        overrides.push((k, v));
    }
    cfg.set_many(&overrides)
        .map_err(|e| format!("-p override: {e}"))?;
    Ok(cfg)
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    // Before the logger exists too: plain stderr.
    eprintln!("compliant_pivot: error: {msg}");
    ExitCode::from(1)
}

/// The executable: parse, configure, run. Exit status 0 on a clean stop
/// (SIGINT/SIGTERM), 1 on a configuration or start-up error, 2 on usage errors.
pub fn main_with_args(argv: Vec<String>) -> ExitCode {
    let (own, ros) = match args::split_args(argv.get(1..).unwrap_or(&[])) {
        Ok(x) => x,
        Err(e) => return fail(e),
    };
    let cmd = Cli::command()
        .after_long_help(params_help())
        .after_help("Use --help for the list of parameters.");
    let matches = match cmd.try_get_matches_from(std::iter::once(argv[0].clone()).chain(own)) {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    if cli.print_params {
        print!("{}", params::reference_table());
        return ExitCode::SUCCESS;
    }
    let (node, ns) = ros.identity(DEFAULT_NODE_NAME, DEFAULT_NAMESPACE);
    let names = match Names::new(&node, &ns, &ros) {
        Ok(n) => n,
        Err(e) => return fail(e),
    };
    if let Some(file) = &cli.check_params {
        let mut cfg = Config::default();
        return match apply_params_file(&mut cfg, file, &names.fqn()) {
            Ok(()) => {
                println!("{}: valid for node {}", file.display(), names.fqn());
                ExitCode::SUCCESS
            }
            Err(e) => fail(e),
        };
    }
    let cfg = match build_config(&ros, &names) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    logging::init(ros.log_level.as_deref(), ros.stdout_logs.unwrap_or(true));
    if let Err(e) = signal::install() {
        return fail(format!("installing signal handlers: {e}"));
    }
    let rt = match runtime::Runtime::new(cfg, names, ros.rosout_logs.unwrap_or(true)) {
        Ok(rt) => rt,
        Err(e) => return fail(e),
    };
    match rt.run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}
