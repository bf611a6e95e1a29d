//! The replay's command line and output files: `compliant_pivot_replay`'s
//! arguments, the MCAP and CSV sinks fed cycle by cycle, and the exit status.

use super::*;
/// The output files of a replay, fed cycle by cycle.
pub struct Sinks {
    mcap: Option<(writer::McapOut, [u16; 4])>,
    csv: Option<writer::CsvOut>,
    cfg: Config,
    pub states: u64,
}

impl Sinks {
    pub fn new(
        cfg: &Config,
        out: Option<&std::path::Path>,
        compression: &str,
        csv: Option<&std::path::Path>,
        topics: &OutputTopics,
    ) -> Result<Sinks, ReplayError> {
        let mcap = match out {
            Some(p) => {
                let mut w = writer::McapOut::create(p, compression)?;
                // The node publishes all four with output_qos() (endpoints.rs).
                let qos = crate::ros::context::output_qos();
                let ids = [
                    w.channel(&topics.state, "compliant_pivot_msgs/ContactState", &qos)?,
                    w.channel(&topics.cmd_twist, "geometry_msgs/TwistStamped", &qos)?,
                    w.channel(
                        &topics.object_pose,
                        "geometry_msgs/PoseWithCovarianceStamped",
                        &qos,
                    )?,
                    w.channel(&topics.contact_wrench, "geometry_msgs/WrenchStamped", &qos)?,
                ];
                Some((w, ids))
            }
            None => None,
        };
        let csv = csv.map(writer::CsvOut::create).transpose()?;
        Ok(Sinks {
            mcap,
            csv,
            cfg: cfg.clone(),
            states: 0,
        })
    }

    pub fn write(&mut self, c: Cycle) -> Result<(), ReplayError> {
        let cfg = &self.cfg;
        let state = convert::contact_state(&c.output.report, c.stamp, &cfg.frames.surface);
        if let Some((w, ids)) = &mut self.mcap {
            let (twist, _) = outputs::twist_stamped(cfg, c.output, c.stamp);
            let (pose, wrench) = outputs::estimate_messages(cfg, c.output, &c.poses, c.stamp);
            w.write(ids[0], c.log_time, &state)?;
            w.write(ids[1], c.log_time, &twist)?;
            w.write(ids[2], c.log_time, &pose)?;
            w.write(ids[3], c.log_time, &wrench)?;
        }
        if let Some(csv) = &mut self.csv {
            csv.write(&state)?;
        }
        self.states += 1;
        Ok(())
    }

    pub fn finish(self) -> Result<(), ReplayError> {
        if let Some((w, _)) = self.mcap {
            w.finish()?;
        }
        if let Some(csv) = self.csv {
            csv.finish()?;
        }
        Ok(())
    }
}

/// compliant_pivot_replay: run the node's estimator and controller on a
/// rosbag2 MCAP recording, faster than real time, and write its outputs.
///
/// The node's parameters and names follow `--ros-args` as for the node
/// (--params-file, -p name:=value, -r __ns:=/ns, -r __node:=name, -r from:=to);
/// the input topics default to the node's resolved names.
#[derive(Parser, Debug)]
#[command(name = "compliant_pivot_replay", version)]
struct ReplayCli {
    /// The recording (rosbag2 MCAP: schemas ros2msg, messages cdr).
    file: PathBuf,
    /// Write the outputs (~/state, ~/cmd_twist, ~/object_pose, ~/contact_wrench) to this MCAP file.
    #[arg(long, value_name = "OUT.mcap")]
    out: Option<PathBuf>,
    /// Chunk compression of --out: none, lz4 or zstd.
    #[arg(long, value_name = "C", default_value = COMPRESSION)]
    compression: String,
    /// Write every ContactState to this CSV file (stamp and every numeric field).
    #[arg(long, value_name = "OUT.csv")]
    csv: Option<PathBuf>,
    /// The wrench topic in the recording [default: the node's ~/wrench].
    #[arg(long, value_name = "T")]
    wrench_topic: Option<String>,
    /// The end-effector pose topic [default: the node's ~/ee_pose].
    #[arg(long, value_name = "T")]
    ee_pose_topic: Option<String>,
    /// The surface pose topic [default: the node's ~/surface_pose].
    #[arg(long, value_name = "T")]
    surface_pose_topic: Option<String>,
    /// Messages are taken in log-time order; those written up to this many
    /// seconds after a later one are put back in order (0: file order).
    #[arg(long, value_name = "S", default_value_t = REORDER_WINDOW)]
    reorder_window: f64,
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("compliant_pivot_replay: error: {msg}");
    ExitCode::from(1)
}

/// The executable: exit 0 on success, 1 on an error (named), 2 on usage errors.
pub fn main_with_args(argv: Vec<String>) -> ExitCode {
    let (cli, ros) = match parse(&argv) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let (cfg, inputs, resolved) = match configure(&cli, &ros) {
        Ok(x) => x,
        Err(e) => return fail(e),
    };
    let file = match std::fs::File::open(&cli.file) {
        Ok(f) => f,
        Err(e) => return fail(format!("{}: {e}", cli.file.display())),
    };
    let mut sinks = match Sinks::new(
        &cfg,
        cli.out.as_deref(),
        &cli.compression,
        cli.csv.as_deref(),
        &OutputTopics::of(&resolved),
    ) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    let started = std::time::Instant::now();
    let src = std::io::BufReader::with_capacity(1 << 20, file);
    let result = replay(src, cfg, inputs, cli.reorder_window, &mut |c| {
        sinks.write(c)
    });
    let states = sinks.states;
    let finished = result.and_then(|s| sinks.finish().map(|_| s));
    match finished {
        Ok(s) => {
            print_summary(&cli, &s, states, started.elapsed().as_secs_f64());
            ExitCode::SUCCESS
        }
        Err(e) => {
            // No half-written outputs are left behind.
            for p in [&cli.out, &cli.csv].into_iter().flatten() {
                let _ = std::fs::remove_file(p);
            }
            fail(format!("{}: {e}", cli.file.display()))
        }
    }
}

/// The replay's own arguments and the `--ros-args`; `Err`: the exit code
/// of a usage error (2), or of `--help` and `--version` (0).
fn parse(argv: &[String]) -> Result<(ReplayCli, args::RosArgs), ExitCode> {
    let (own, ros) = args::split_args(argv.get(1..).unwrap_or(&[])).map_err(fail)?;
    let program = argv
        .first()
        .cloned()
        .unwrap_or_else(|| "compliant_pivot_replay".into());
    match ReplayCli::command()
        .try_get_matches_from(std::iter::once(program).chain(own))
        .and_then(|m| ReplayCli::from_arg_matches(&m))
    {
        Ok(c) => Ok((c, ros)),
        Err(e) => {
            let _ = e.print();
            Err(ExitCode::from(if e.use_stderr() { 2 } else { 0 }))
        }
    }
}

/// The node's configuration and names from the `--ros-args` (its warnings
/// printed), and the input topics with the command line's overrides.
fn configure(
    cli: &ReplayCli,
    ros: &args::RosArgs,
) -> Result<(Config, InputTopics, Topics), ReplayError> {
    let (node, ns) = ros.identity(DEFAULT_NODE_NAME, DEFAULT_NAMESPACE);
    let names = Names::new(&node, &ns, ros).map_err(ReplayError::Params)?;
    let (cfg, warnings) = build_config(ros, &names).map_err(ReplayError::Params)?;
    cfg.validate()
        .map_err(|e| ReplayError::Params(e.to_string()))?;
    for w in warnings {
        eprintln!("compliant_pivot_replay: warning: {w}");
    }
    let resolved = Topics::resolve(&names).map_err(ReplayError::Params)?;
    let mut inputs = InputTopics::of(&resolved);
    for (over, slot) in [
        (&cli.wrench_topic, &mut inputs.wrench),
        (&cli.ee_pose_topic, &mut inputs.ee_pose),
        (&cli.surface_pose_topic, &mut inputs.surface_pose),
    ] {
        if let Some(t) = over {
            *slot = t.clone();
        }
    }
    Ok((cfg, inputs, resolved))
}

/// The inputs' recorded QoS, then the summary, which stays the last line
/// (compare_replay.py reads it).
fn print_summary(cli: &ReplayCli, s: &Summary, states: u64, wall: f64) {
    let span = s.duration();
    let qos: Vec<String> = s
        .input_qos
        .iter()
        .map(|(t, q)| format!("{t} {q}"))
        .collect();
    eprintln!(
        "compliant_pivot_replay: recorded QoS of the inputs: {}",
        qos.join("; ")
    );
    eprintln!(
        "compliant_pivot_replay: {}: {} messages, {} wrenches ({} samples, {} waiting, {} before /clock), {} poses ({} refused), {} faults, {} out of log order; {} states written; {:.3} s of recording in {:.3} s ({:.0}x real time)",
        cli.file.display(),
        s.messages,
        s.wrenches,
        s.samples,
        s.waiting,
        s.before_clock,
        s.poses,
        s.rejected_poses,
        s.faults,
        s.out_of_order,
        states,
        span,
        wall,
        if wall > 0.0 { span / wall } else { 0.0 }
    );
}
