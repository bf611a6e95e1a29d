//! Logging: `log` records go to stderr through env_logger (filter from
//! `RUST_LOG`, or `--ros-args --log-level`), and the node's own records
//! (target `compliant_pivot*`) also to `/rosout` once the node exists.
//! RustDDS is kept at `error` and ros2-client at `warn` unless `RUST_LOG`
//! names them: at `info` they log every entity they create, and RustDDS warns
//! on every heartbeat to a peer it cannot reach.
//!
//! When stderr is a pipe it is made non-blocking: a parent that never reads
//! the pipe (a test harness, a launcher) must not stall the control loop
//! once the pipe is full; log lines are lost instead.

use crate::args::LogLevel;
use log::{Level, LevelFilter, Log, Metadata, Record};
use ros2_client::log::LogLevel as RosLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use std::cell::Cell;
use std::sync::{Mutex, OnceLock};

struct NodeLogger {
    stderr: Option<env_logger::Logger>,
    filter: LevelFilter,
    rosout: Mutex<Option<(NodeLoggingHandle, String)>>,
}

static LOGGER: OnceLock<NodeLogger> = OnceLock::new();

thread_local! {
    static IN_LOG: Cell<bool> = const { Cell::new(false) };
}

impl Log for NodeLogger {
    fn enabled(&self, m: &Metadata) -> bool {
        match &self.stderr {
            Some(l) => l.enabled(m),
            None => m.level() <= self.filter && m.target().starts_with("compliant_pivot"),
        }
    }

    fn log(&self, record: &Record) {
        if let Some(l) = &self.stderr
            && l.matches(record)
        {
            l.log(record);
        }
        let ours = record.target().starts_with("compliant_pivot");
        // Everything the node's logger lets through, DEBUG included, as rcl does.
        if !ours || record.level() > self.filter {
            return;
        }
        // Publishing may log inside RustDDS; never recurse into /rosout.
        if IN_LOG.with(|f| f.replace(true)) {
            return;
        }
        if let Ok(guard) = self.rosout.lock()
            && let Some((h, name)) = &*guard
        {
            let level = match record.level() {
                Level::Error => RosLevel::Error,
                Level::Warn => RosLevel::Warn,
                Level::Info => RosLevel::Info,
                _ => RosLevel::Debug,
            };
            h.rosout_raw(
                ros2_client::builtin_interfaces::Time::now(),
                level,
                name,
                &record.args().to_string(),
                record.file().unwrap_or(""),
                record.module_path().unwrap_or(""),
                record.line().unwrap_or(0),
            );
        }
        IN_LOG.with(|f| f.set(false));
    }

    fn flush(&self) {
        if let Some(l) = &self.stderr {
            l.flush();
        }
    }
}

/// The name of the node's logger, as rcl names it: the namespace and the node
/// name joined with dots (`left_arm.compliant_pivot`).
pub fn logger_name(namespace: &str, node: &str) -> String {
    let ns = namespace.trim_matches('/').replace('/', ".");
    if ns.is_empty() {
        node.to_string()
    } else {
        format!("{ns}.{node}")
    }
}

/// Install the logger at `level` (the node's logger's level from
/// `--log-level`); `RUST_LOG` still wins for stderr when set.
pub fn init(level: LogLevel, stdout_logs: bool) {
    nonblocking_stderr_pipe();
    let base = match level {
        LogLevel::Debug => "debug",
        LogLevel::Warn => "warn",
        LogLevel::Error | LogLevel::Fatal => "error",
        LogLevel::Info | LogLevel::Unset => "info",
    };
    let mut builder = env_logger::Builder::new();
    builder.parse_filters(&format!("{base},rustdds=error,ros2_client=warn"));
    if let Ok(env) = std::env::var("RUST_LOG") {
        builder.parse_filters(&env);
    }
    builder.format_timestamp_micros();
    let stderr_logger = builder.build();
    let filter = match base {
        "debug" => LevelFilter::Debug,
        "warn" => LevelFilter::Warn,
        "error" => LevelFilter::Error,
        _ => LevelFilter::Info,
    };
    let max = stderr_logger.filter().max(filter);
    let logger = LOGGER.get_or_init(|| NodeLogger {
        stderr: if stdout_logs {
            Some(stderr_logger)
        } else {
            None
        },
        filter,
        rosout: Mutex::new(None),
    });
    if log::set_logger(logger).is_ok() {
        log::set_max_level(max);
    }
}

/// From now on the node's records also go to `/rosout` under `name`.
pub fn attach_rosout(handle: NodeLoggingHandle, name: &str) {
    if let Some(l) = LOGGER.get()
        && let Ok(mut g) = l.rosout.lock()
    {
        *g = Some((handle, name.to_string()));
    }
}

/// Stop logging to `/rosout` (before the node is dropped, so the logger holds
/// no endpoint of it).
pub fn detach_rosout() {
    if let Some(l) = LOGGER.get()
        && let Ok(mut g) = l.rosout.lock()
    {
        *g = None;
    }
}

fn nonblocking_stderr_pipe() {
    // SAFETY: fstat/fcntl on fd 2 with valid arguments.
    unsafe {
        let mut st: libc::stat = std::mem::zeroed();
        if libc::fstat(2, &mut st) == 0 && (st.st_mode & libc::S_IFMT) == libc::S_IFIFO {
            let flags = libc::fcntl(2, libc::F_GETFL);
            if flags >= 0 {
                libc::fcntl(2, libc::F_SETFL, flags | libc::O_NONBLOCK);
            }
        }
    }
}

/// A repeated warning is logged at most this often.
const WARN_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// Log a repeated warning at most once per [`WARN_EVERY`] per key.
#[derive(Default)]
pub struct Throttle(std::collections::HashMap<&'static str, std::time::Instant>);

impl Throttle {
    pub fn ready(&mut self, key: &'static str, now: std::time::Instant) -> bool {
        match self.0.get(key) {
            Some(t) if now.saturating_duration_since(*t) < WARN_EVERY => false,
            _ => {
                self.0.insert(key, now);
                true
            }
        }
    }
}
