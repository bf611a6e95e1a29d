//! The executable's start-up: the command line (clap for our own flags,
//! [`args`](crate::ros::args) for `--ros-args`), the configuration (defaults,
//! parameter files, `-p`), logging, signals, then the event loop.

use crate::event_loop;
use crate::ros::args::{self, Names, RosArgs};
use crate::ros::{logging, param_file, signal};
use clap::{CommandFactory, FromArgMatches, Parser};
use compliant_pivot_core::params::{self, Config};
use std::path::PathBuf;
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
    /// After every tare that measured the sensor's noise, write the two
    /// parameters it set (sensor.noise_covariance, sensor.noise_correlation_time)
    /// to FILE as a ROS 2 parameter file for this node (the layout of
    /// `ros2 param dump`), replaced atomically (FILE.tmp, then a rename).
    /// Start the node with `--ros-args --params-file FILE` to keep them.
    /// Default: no file is written.
    #[arg(long, value_name = "FILE")]
    noise_file: Option<PathBuf>,
}

/// The parameter list for `--help`, from the declarations.
pub fn params_help() -> String {
    let d = Config::default();
    let mut out = String::from(
        "Parameters (in a ROS 2 parameter file under `compliant_pivot:` or `/**:` `ros__parameters:`, \
         nested keys are dotted names; [rt] = settable at run time with `ros2 param set`):\n",
    );
    for p in params::PARAMS {
        out.push_str(&format!(
            "  {} = {}{}\n      {} ({})\n",
            p.name,
            p.get(&d),
            if p.runtime { "  [rt]" } else { "" },
            p.doc(),
            p.domain()
        ));
    }
    out
}

/// The configuration the command line asks for: defaults, the parameter
/// files in order (rcl's section matching), then the `-p` overrides.
/// Warnings (keys ignored under wildcard sections) are returned for the log.
pub fn build_config(ros: &RosArgs, names: &Names) -> Result<(Config, Vec<String>), String> {
    let mut cfg = Config::default();
    let mut warnings = Vec::new();
    for f in &ros.params_files {
        let applied =
            param_file::apply_file(&mut cfg, f, &names.fqn()).map_err(|e| e.to_string())?;
        warnings.extend(
            applied
                .warnings
                .into_iter()
                .map(|w| format!("{}: {w}", f.display())),
        );
    }
    cfg.set_many(&ros.params_for(&names.node))
        .map_err(|e| format!("-p override: {e}"))?;
    Ok((cfg, warnings))
}

/// `--check-params FILE`: the configuration the node would start with, as
/// rcl builds it: the `--ros-args --params-file` files, then FILE, then the
/// `-p` overrides; every error of a file at once; exit status 1 on any.
fn check_params(file: &std::path::Path, ros: &RosArgs, names: &Names) -> ExitCode {
    let (mut cfg, warnings) = match build_config(
        &RosArgs {
            params: Vec::new(),
            ..ros.clone()
        },
        names,
    ) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    for w in warnings {
        println!("warning: {w}");
    }
    let applied = match param_file::apply_file(&mut cfg, file, &names.fqn()) {
        Ok(a) => a,
        Err(e) => return fail(e),
    };
    for w in &applied.warnings {
        println!("{}: warning: {w}", file.display());
    }
    let overrides = ros.params_for(&names.node);
    if let Err(e) = cfg.set_many(&overrides) {
        return fail(format!("-p override: {e}"));
    }
    println!(
        "{}: valid for node {} ({} parameters set, {} -p overrides)",
        file.display(),
        names.fqn(),
        applied.set,
        overrides.len()
    );
    ExitCode::SUCCESS
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    // Before the logger exists too: plain stderr.
    eprintln!("compliant_pivot: error: {msg}");
    ExitCode::from(1)
}

/// The executable: parse, configure, run. Exit status 0 on a clean stop
/// (SIGINT/SIGTERM), 1 on a configuration or start-up error, 2 on usage errors.
/// The node's own flags by `parse_own`, then `--print-params`,
/// `--check-params` or the node (`run_node`).
pub fn main_with_args(argv: Vec<String>) -> ExitCode {
    let (own, ros) = match args::split_args(argv.get(1..).unwrap_or(&[])) {
        Ok(x) => x,
        Err(e) => return fail(e),
    };
    let cli = match parse_own(argv[0].clone(), own) {
        Ok(c) => c,
        Err(code) => return code,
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
        return check_params(file, &ros, &names);
    }
    run_node(&ros, names, cli.noise_file)
}

/// The node's own flags (clap), `program` its name: the exit status
/// instead when clap has printed help or the version (0) or a usage
/// error (2).
fn parse_own(program: String, own: Vec<String>) -> Result<Cli, ExitCode> {
    let cmd = Cli::command()
        .after_long_help(params_help())
        .after_help("Use --help for the list of parameters.");
    let matches = match cmd.try_get_matches_from(std::iter::once(program).chain(own)) {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return Err(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    Cli::from_arg_matches(&matches).map_err(|e| {
        let _ = e.print();
        ExitCode::from(2)
    })
}

/// The node itself: its configuration ([`build_config`]), rcl's security
/// check ([`args::security`]), logging, signal handlers, then the event
/// loop until a clean stop (0) or an error (1).
fn run_node(ros: &RosArgs, names: Names, noise_file: Option<PathBuf>) -> ExitCode {
    let (cfg, mut warnings) = match build_config(ros, &names) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    match args::security(ros.enclave.as_deref(), |k| std::env::var(k).ok()) {
        Ok(w) => warnings.extend(w),
        Err(e) => return fail(e),
    }
    let logger = logging::logger_name(&names.namespace, &names.node);
    logging::init(
        ros.log_level_for(&logger),
        ros.stdout_logs.unwrap_or(true),
        &logger,
    );
    for w in warnings {
        log::warn!(target: "compliant_pivot", "{w}");
    }
    if let Err(e) = signal::install() {
        return fail(format!("installing signal handlers: {e}"));
    }
    let rt = match event_loop::Runtime::new(cfg, names, ros.rosout_logs.unwrap_or(true)) {
        Ok(rt) => rt.with_noise_file(noise_file),
        Err(e) => return fail(e),
    };
    match rt.run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}
