//! Logging: `log` records go to stderr as rcutils' console lines
//! (`console`: `[INFO] [1766562612.123456789] [left_arm.compliant_pivot]: ...`,
//! `RCUTILS_CONSOLE_OUTPUT_FORMAT`, `RCUTILS_COLORIZED_OUTPUT`,
//! `RCUTILS_LOGGING_USE_STDOUT`), filtered as env_logger filters (the
//! `env_filter` crate: `RUST_LOG`, or `--ros-args --log-level`); the node's
//! own records (target `compliant_pivot*`) are named by the node's logger,
//! other crates' by their target, and also go to `/rosout` once the node
//! exists. RustDDS is kept at `error` and ros2-client at `warn` unless
//! `RUST_LOG` names them: at `info` they log every entity they create, and
//! RustDDS warns on every heartbeat to a peer it cannot reach.
//!
//! When stderr (or stdout, when the lines go there) is a pipe it is made
//! non-blocking: a parent that never reads the pipe (a test harness, a
//! launcher) must not stall the control loop once the pipe is full; log lines
//! are lost instead (a line of up to `PIPE_BUF`, 4096 bytes, is written whole
//! or not at all).

mod console;

pub use console::{Console, Fields, Format};

use crate::ros::args::LogLevel;
use log::{Level, LevelFilter, Log, Metadata, Record};
use ros2_client::log::LogLevel as RosLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use std::cell::Cell;
use std::sync::{Mutex, OnceLock};

/// The console: its filter, format, file descriptor and colour.
struct Sink {
    filter: env_filter::Filter,
    format: Format,
    fd: libc::c_int,
    colour: bool,
    /// The node's logger's name, for its own records.
    name: String,
}

struct NodeLogger {
    console: Option<Sink>,
    filter: LevelFilter,
    rosout: Mutex<Option<(NodeLoggingHandle, String)>>,
}

static LOGGER: OnceLock<NodeLogger> = OnceLock::new();

thread_local! {
    static IN_LOG: Cell<bool> = const { Cell::new(false) };
}

fn ours(target: &str) -> bool {
    target.starts_with("compliant_pivot")
}

impl Sink {
    fn write(&self, record: &Record) {
        let message = record.args().to_string();
        let fields = Fields {
            level: record.level(),
            name: if ours(record.target()) {
                &self.name
            } else {
                record.target()
            },
            message: &message,
            function_name: record.module_path().unwrap_or(""),
            file_name: record.file().unwrap_or(""),
            line_number: record.line(),
        };
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        let offset = if self.format.uses_local_time() {
            utc_offset(now.div_euclid(1_000_000_000))
        } else {
            0
        };
        write_all(
            self.fd,
            self.format
                .line(&fields, now, offset, self.colour)
                .as_bytes(),
        );
    }
}

impl Log for NodeLogger {
    fn enabled(&self, m: &Metadata) -> bool {
        match &self.console {
            Some(c) => c.filter.enabled(m),
            None => m.level() <= self.filter && ours(m.target()),
        }
    }

    fn log(&self, record: &Record) {
        if let Some(c) = &self.console
            && c.filter.matches(record)
        {
            c.write(record);
        }
        // Everything the node's logger lets through, DEBUG included, as rcl does.
        if !ours(record.target()) || record.level() > self.filter {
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

    fn flush(&self) {}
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
/// `--log-level`), naming the node's records `name`
/// ([`logger_name`]); `RUST_LOG` still wins for the console when set, and
/// `console` false (`--disable-stdout-logs`) turns the console off.
pub fn init(level: LogLevel, console: bool, name: &str) {
    let base = match level {
        LogLevel::Debug => "debug",
        LogLevel::Warn => "warn",
        LogLevel::Error | LogLevel::Fatal => "error",
        LogLevel::Info | LogLevel::Unset => "info",
    };
    let mut builder = env_filter::Builder::new();
    builder.parse(&format!("{base},rustdds=error,ros2_client=warn"));
    if let Ok(env) = std::env::var("RUST_LOG") {
        builder.parse(&env);
    }
    let console_filter = builder.build();
    let filter = match base {
        "debug" => LevelFilter::Debug,
        "warn" => LevelFilter::Warn,
        "error" => LevelFilter::Error,
        _ => LevelFilter::Info,
    };
    let (config, warnings) = Console::from_env(|k| std::env::var(k).ok());
    let fd = if config.stdout { 1 } else { 2 };
    nonblocking_pipe(2);
    if fd != 2 {
        nonblocking_pipe(fd);
    }
    let max = console_filter.filter().max(filter);
    let logger = LOGGER.get_or_init(|| NodeLogger {
        console: console.then(|| Sink {
            filter: console_filter,
            format: config.format,
            fd,
            // SAFETY: isatty on a file descriptor.
            colour: config
                .colour
                .unwrap_or_else(|| unsafe { libc::isatty(fd) == 1 }),
            name: name.to_string(),
        }),
        filter,
        rosout: Mutex::new(None),
    });
    if log::set_logger(logger).is_ok() {
        log::set_max_level(max);
    }
    for w in warnings {
        log::warn!(target: "compliant_pivot", "{w}");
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

fn nonblocking_pipe(fd: libc::c_int) {
    // SAFETY: fstat/fcntl on a file descriptor with valid arguments.
    unsafe {
        let mut st: libc::stat = std::mem::zeroed();
        if libc::fstat(fd, &mut st) == 0 && (st.st_mode & libc::S_IFMT) == libc::S_IFIFO {
            let flags = libc::fcntl(fd, libc::F_GETFL);
            if flags >= 0 {
                libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK);
            }
        }
    }
}

/// Write `bytes` to `fd` with no buffer of ours; on a full non-blocking pipe
/// (or any error) the rest is dropped.
fn write_all(fd: libc::c_int, mut bytes: &[u8]) {
    while !bytes.is_empty() {
        // SAFETY: write(2) from a valid buffer of that length.
        let n = unsafe { libc::write(fd, bytes.as_ptr().cast(), bytes.len()) };
        if n > 0 {
            bytes = &bytes[n as usize..];
        } else if n < 0 && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted
        {
            continue;
        } else {
            return;
        }
    }
}

/// The local time's offset from UTC at `secs` since the epoch (localtime_r,
/// as rcutils' `{date_time_with_ms}`); 0 when unknown.
fn utc_offset(secs: i64) -> i64 {
    let t = secs as libc::time_t;
    // SAFETY: localtime_r into a zeroed tm of our own.
    unsafe {
        let mut tm: libc::tm = std::mem::zeroed();
        if libc::localtime_r(&t, &mut tm).is_null() {
            0
        } else {
            tm.tm_gmtoff as i64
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
