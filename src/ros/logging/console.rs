//! Console lines as rcutils prints them, and the environment variables it
//! reads for them.
//!
//! From rcutils' `src/logging.c` and `src/time.c` (branch `jazzy`, 6.7.x;
//! `rolling` 6.9.3, which Kilted's 6.9.x releases are cut from, has the same
//! two files), `rcutils_logging_initialize_with_allocator` and
//! `rcutils_logging_console_output_handler`:
//!
//! - the format is `RCUTILS_CONSOLE_OUTPUT_FORMAT`, or when unset or empty
//!   `[{severity}] [{time}] [{name}]: {message}`; its first 2047 bytes are
//!   used; the escapes `\a \b \n \r \t \x1b` written as two (four) characters
//!   become the character (`create_format_string`);
//! - the tokens (`tokens[]`): `{severity}`, `{name}`, `{message}`,
//!   `{function_name}`, `{file_name}`, `{line_number}`, `{time}` (seconds, at
//!   least ten digits, a dot, nine digits: `"%.10" PRId64 ".%.9" PRId64`),
//!   `{time_as_nanoseconds}` (`"%.19" PRId64`), `{date_time_with_ms}`
//!   (local time, `%Y-%m-%d %H:%M:%S.mmm`); anything else in braces is
//!   copied as it is, and the scan goes on after its `{`
//!   (`parse_and_create_handlers_list`): `{foo}` stays `{foo}`, `{x{name}}` is
//!   `{x` + the name + `}`;
//! - the line goes to stderr for every severity, or to stdout with
//!   `RCUTILS_LOGGING_USE_STDOUT=1` (so since Foxy; in Eloquent INFO and
//!   DEBUG went to stdout); one `fprintf("%s\n")` a line;
//! - colour: `RCUTILS_COLORIZED_OUTPUT=1` always, `0` never, unset or empty
//!   when that stream is a terminal (`isatty`); the whole line is prefixed
//!   with its severity's colour (DEBUG green, INFO `\x1b[0m`, WARN yellow,
//!   ERROR and FATAL red) and ends with `\x1b[0m`;
//! - `RCUTILS_LOGGING_BUFFERED_STREAM`: `0` unbuffered, `1` line buffered,
//!   unset the stream's default (`setvbuf`);
//! - a value other than empty, `0` or `1` fails rcutils' initialisation
//!   ("Warning: unexpected value [2] specified for ..."), and then rclpy
//!   prints that error at every call and no log line at all (seen with
//!   rcutils 6.9.8, Kilted).
//!
//! Here, deliberately different: an invalid value is one warning and the
//! default; `{date_time_with_ms}` has the true milliseconds, zero-padded
//! (rcutils prints the first three digits of the nanoseconds unpadded:
//! 12.050 s as `12.500`, 12.000000007 s as `12.7`); an unknown escape
//! (`\q`) is copied as it is (rcutils 6.9.8 garbles the format after one);
//! and every line is one `write(2)` with no buffer of ours, which is what
//! both `RCUTILS_LOGGING_BUFFERED_STREAM` modes amount to for whole lines
//! (a piped stdout is not block-buffered as C's default would be).

use log::Level;

/// rcutils' default format (`g_rcutils_logging_default_output_format`).
pub const DEFAULT_FORMAT: &str = "[{severity}] [{time}] [{name}]: {message}";

/// rcutils keeps this many bytes of the format (`RCUTILS_LOGGING_MAX_OUTPUT_FORMAT_LEN` - 1).
const MAX_FORMAT_LEN: usize = 2047;

const RESET: &str = "\x1b[0m";

#[derive(Clone, Debug, PartialEq, Eq)]
enum Part {
    Text(String),
    Severity,
    Name,
    Message,
    FunctionName,
    FileName,
    LineNumber,
    Time,
    TimeAsNanoseconds,
    DateTimeWithMs,
}

/// A parsed `RCUTILS_CONSOLE_OUTPUT_FORMAT`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Format(Vec<Part>);

/// What a line says besides the time.
pub struct Fields<'a> {
    pub level: Level,
    pub name: &'a str,
    pub message: &'a str,
    /// rcutils' function name; a Rust record has its module path.
    pub function_name: &'a str,
    pub file_name: &'a str,
    pub line_number: Option<u32>,
}

/// rcutils' severity names; `log`'s TRACE is below DEBUG, which rcl has not.
pub fn severity(level: Level) -> &'static str {
    match level {
        Level::Error => "ERROR",
        Level::Warn => "WARN",
        Level::Info => "INFO",
        Level::Debug | Level::Trace => "DEBUG",
    }
}

fn colour(level: Level) -> &'static str {
    match level {
        Level::Error => "\x1b[31m",
        Level::Warn => "\x1b[33m",
        Level::Info => RESET,
        Level::Debug | Level::Trace => "\x1b[32m",
    }
}

/// Decode the escapes rcutils decodes; any other backslash stays, with the
/// character after it (`\\n` is not a newline).
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('\\') {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let (c, skip) = if after.starts_with("x1b") {
            (Some('\x1b'), 4)
        } else {
            match after.chars().next() {
                Some('a') => (Some('\x07'), 2),
                Some('b') => (Some('\x08'), 2),
                Some('n') => (Some('\n'), 2),
                Some('r') => (Some('\r'), 2),
                Some('t') => (Some('\t'), 2),
                // Copied with the character after it, as rcutils skips both.
                Some(c) => (None, 1 + c.len_utf8()),
                None => (None, 1),
            }
        };
        match c {
            Some(c) => out.push(c),
            None => out.push_str(&rest[i..i + skip]),
        }
        rest = &rest[i + skip..];
    }
    out.push_str(rest);
    out
}

fn token(name: &str) -> Option<Part> {
    Some(match name {
        "severity" => Part::Severity,
        "name" => Part::Name,
        "message" => Part::Message,
        "function_name" => Part::FunctionName,
        "file_name" => Part::FileName,
        "line_number" => Part::LineNumber,
        "time" => Part::Time,
        "time_as_nanoseconds" => Part::TimeAsNanoseconds,
        "date_time_with_ms" => Part::DateTimeWithMs,
        _ => return None,
    })
}

impl Format {
    /// Parse a format as rcutils does; empty is the default.
    pub fn parse(format: &str) -> Format {
        let format = if format.is_empty() {
            DEFAULT_FORMAT
        } else {
            let mut end = format.len().min(MAX_FORMAT_LEN);
            while !format.is_char_boundary(end) {
                end -= 1;
            }
            &format[..end]
        };
        let s = unescape(format);
        let mut parts = Vec::new();
        let mut text = String::new();
        let mut i = 0;
        while i < s.len() {
            let rest = &s[i..];
            if !rest.starts_with('{') {
                let n = rest.find('{').unwrap_or(rest.len());
                text.push_str(&rest[..n]);
                i += n;
                continue;
            }
            let Some(close) = rest.find('}') else {
                text.push_str(rest);
                break;
            };
            match token(&rest[1..close]) {
                Some(p) => {
                    if !text.is_empty() {
                        parts.push(Part::Text(std::mem::take(&mut text)));
                    }
                    parts.push(p);
                    i += close + 1;
                }
                None => {
                    text.push('{');
                    i += 1;
                }
            }
        }
        if !text.is_empty() {
            parts.push(Part::Text(text));
        }
        Format(parts)
    }

    /// Whether a line needs the local time's offset from UTC.
    pub fn uses_local_time(&self) -> bool {
        self.0.contains(&Part::DateTimeWithMs)
    }

    /// The line (with its newline) for `f` at `time_ns` since the epoch;
    /// `utc_offset_s` is the local time's offset then (for
    /// `{date_time_with_ms}`); coloured as rcutils colours it when `colour`.
    pub fn line(&self, f: &Fields, time_ns: i64, utc_offset_s: i64, colour_on: bool) -> String {
        use std::fmt::Write;
        let mut out = String::with_capacity(64 + f.message.len());
        if colour_on {
            out.push_str(colour(f.level));
        }
        let (sign, abs) = (if time_ns < 0 { "-" } else { "" }, time_ns.unsigned_abs());
        for p in &self.0 {
            match p {
                Part::Text(t) => out.push_str(t),
                Part::Severity => out.push_str(severity(f.level)),
                Part::Name => out.push_str(f.name),
                Part::Message => out.push_str(f.message),
                Part::FunctionName => out.push_str(f.function_name),
                Part::FileName => out.push_str(f.file_name),
                Part::LineNumber => {
                    if let Some(n) = f.line_number {
                        let _ = write!(out, "{n}");
                    }
                }
                Part::Time => {
                    let (s, ns) = (abs / 1_000_000_000, abs % 1_000_000_000);
                    let _ = write!(out, "{sign}{s:010}.{ns:09}");
                }
                Part::TimeAsNanoseconds => {
                    let _ = write!(out, "{sign}{abs:019}");
                }
                Part::DateTimeWithMs => {
                    // rcutils takes the absolute value here too.
                    let local = (abs / 1_000_000_000) as i64 + utc_offset_s;
                    let (days, secs) = (local.div_euclid(86_400), local.rem_euclid(86_400));
                    let (y, m, d) = civil_from_days(days);
                    let (hh, mm, ss) = (secs / 3600, secs / 60 % 60, secs % 60);
                    let ms = abs % 1_000_000_000 / 1_000_000;
                    let _ = write!(out, "{y:04}-{m:02}-{d:02} {hh:02}:{mm:02}:{ss:02}.{ms:03}");
                }
            }
        }
        if colour_on {
            out.push_str(RESET);
        }
        out.push('\n');
        out
    }
}

/// Days since 1970-01-01 to (year, month, day) of the proleptic Gregorian
/// calendar (Howard Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// A `0`/`1` environment variable as rcutils reads it
/// (`rcutils_get_env_var_zero_or_one`): `None` when unset or empty; an
/// other value is the warning rcutils gives, and `None`.
pub fn zero_or_one(
    name: &str,
    value: Option<&str>,
    zero: &str,
    one: &str,
    warnings: &mut Vec<String>,
) -> Option<bool> {
    match value {
        None | Some("") => None,
        Some("0") => Some(false),
        Some("1") => Some(true),
        Some(v) => {
            warnings.push(format!(
                "Warning: unexpected value [{v}] specified for {name}. \
                 Valid values are 0 ({zero}) or 1 ({one}); using the default."
            ));
            None
        }
    }
}

/// How the console is configured from rcutils' environment variables.
#[derive(Debug, PartialEq, Eq)]
pub struct Console {
    pub format: Format,
    /// `Some(on)` when forced, `None` for "when the stream is a terminal".
    pub colour: Option<bool>,
    /// Lines go to stdout, not stderr.
    pub stdout: bool,
}

impl Console {
    /// From the environment (`get`), with the warnings rcutils would give.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> (Console, Vec<String>) {
        let mut warnings = Vec::new();
        if get("RCUTILS_CONSOLE_STDOUT_LINE_BUFFERED").is_some_and(|v| !v.is_empty()) {
            warnings.push(
                "RCUTILS_CONSOLE_STDOUT_LINE_BUFFERED is now ignored. Please set \
                 RCUTILS_LOGGING_USE_STDOUT and RCUTILS_LOGGING_BUFFERED_STREAM to control \
                 the stream and the buffering of log messages."
                    .to_string(),
            );
        }
        let var = |name: &str, zero: &str, one: &str, w: &mut Vec<String>| {
            zero_or_one(name, get(name).as_deref(), zero, one, w)
        };
        let stdout = var(
            "RCUTILS_LOGGING_USE_STDOUT",
            "use stderr",
            "use stdout",
            &mut warnings,
        )
        .unwrap_or(false);
        // Validated only: each line is one write(2) in either mode.
        var(
            "RCUTILS_LOGGING_BUFFERED_STREAM",
            "not buffered",
            "buffered",
            &mut warnings,
        );
        let colour = var(
            "RCUTILS_COLORIZED_OUTPUT",
            "force no color",
            "force color",
            &mut warnings,
        );
        let format = Format::parse(&get("RCUTILS_CONSOLE_OUTPUT_FORMAT").unwrap_or_default());
        (
            Console {
                format,
                colour,
                stdout,
            },
            warnings,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: i64 = 1_766_562_612_123_456_789; // 2025-12-24 07:50:12.123456789 UTC

    fn fields(level: Level, message: &str) -> Fields<'_> {
        Fields {
            level,
            name: "left_arm.compliant_pivot",
            message,
            function_name: "compliant_pivot::event_loop",
            file_name: "src/event_loop/mod.rs",
            line_number: Some(42),
        }
    }

    fn line(format: &str, level: Level, t: i64) -> String {
        Format::parse(format).line(&fields(level, "hello"), t, 0, false)
    }

    #[test]
    fn the_default_format_is_rcutils_default() {
        let want = "[INFO] [1766562612.123456789] [left_arm.compliant_pivot]: hello\n";
        assert_eq!(line(DEFAULT_FORMAT, Level::Info, T), want);
        assert_eq!(line("", Level::Info, T), want);
        assert_eq!(
            line("", Level::Warn, T),
            "[WARN] [1766562612.123456789] [left_arm.compliant_pivot]: hello\n"
        );
        assert!(line("", Level::Trace, T).starts_with("[DEBUG] "));
        assert!(line("", Level::Error, T).starts_with("[ERROR] "));
    }

    #[test]
    fn every_token_expands() {
        let f = "{severity}|{name}|{message}|{function_name}|{file_name}|{line_number}|\
                 {time}|{time_as_nanoseconds}|{date_time_with_ms}";
        assert_eq!(
            line(f, Level::Debug, T),
            "DEBUG|left_arm.compliant_pivot|hello|compliant_pivot::event_loop|\
             src/event_loop/mod.rs|42|1766562612.123456789|1766562612123456789|\
             2025-12-24 07:50:12.123\n"
        );
        // The local time: an hour east of UTC.
        let l = Format::parse("{date_time_with_ms}").line(&fields(Level::Info, ""), T, 3600, false);
        assert_eq!(l, "2025-12-24 08:50:12.123\n");
        // A record without a line number: empty, as rcutils without a location.
        let mut no_line = fields(Level::Info, "m");
        no_line.line_number = None;
        assert_eq!(
            Format::parse("<{line_number}>").line(&no_line, T, 0, false),
            "<>\n"
        );
    }

    #[test]
    fn times_are_padded_as_rcutils_pads_them() {
        // Checked against librcutils 6.9.8's rcutils_time_point_value_as_*_string.
        assert_eq!(line("{time}", Level::Info, 5_123), "0000000000.000005123\n");
        assert_eq!(
            line("{time}", Level::Info, -1_500_000_000),
            "-0000000001.500000000\n"
        );
        assert_eq!(
            line("{time_as_nanoseconds}", Level::Info, 5_123),
            "0000000000000005123\n"
        );
        assert_eq!(
            line("{time_as_nanoseconds}", Level::Info, -1_500_000_000),
            "-0000000001500000000\n"
        );
        // Milliseconds zero-padded (rcutils would print .500 here).
        assert_eq!(
            line(
                "{date_time_with_ms}",
                Level::Info,
                1_766_562_612_050_000_000
            ),
            "2025-12-24 07:50:12.050\n"
        );
        assert_eq!(
            line("{date_time_with_ms}", Level::Info, 951_782_400_000_000_000),
            "2000-02-29 00:00:00.000\n"
        );
    }

    #[test]
    fn unknown_tokens_stay_as_written() {
        assert_eq!(line("{foo} {message}", Level::Info, T), "{foo} hello\n");
        assert_eq!(
            line("{x{name}}", Level::Info, T),
            "{xleft_arm.compliant_pivot}\n"
        );
        assert_eq!(
            line("{{name}}", Level::Info, T),
            "{left_arm.compliant_pivot}\n"
        );
        assert_eq!(line("{} {", Level::Info, T), "{} {\n");
        assert_eq!(line("x}{message", Level::Info, T), "x}{message\n");
        assert_eq!(line("{Message}", Level::Info, T), "{Message}\n");
    }

    #[test]
    fn escapes_are_decoded_as_rcutils_decodes_them() {
        assert_eq!(
            line(r"{severity}\t{message}\n\a\b\r\x1b[1m", Level::Info, T),
            "INFO\thello\n\x07\x08\r\x1b[1m\n"
        );
        assert_eq!(line(r"a\qb\\n\", Level::Info, T), "a\\qb\\\\n\\\n");
    }

    #[test]
    fn the_format_is_cut_at_rcutils_length() {
        let long = format!("{}{{message}}", "x".repeat(2040));
        assert_eq!(
            line(&long, Level::Info, T),
            format!("{}{{messag\n", "x".repeat(2040))
        );
    }

    #[test]
    fn colour_wraps_the_line_by_severity() {
        let f = Format::parse("[{severity}] {message}");
        let c = |level| f.line(&fields(level, "m"), T, 0, true);
        assert_eq!(c(Level::Info), "\x1b[0m[INFO] m\x1b[0m\n");
        assert_eq!(c(Level::Debug), "\x1b[32m[DEBUG] m\x1b[0m\n");
        assert_eq!(c(Level::Warn), "\x1b[33m[WARN] m\x1b[0m\n");
        assert_eq!(c(Level::Error), "\x1b[31m[ERROR] m\x1b[0m\n");
        assert_eq!(f.line(&fields(Level::Warn, "m"), T, 0, false), "[WARN] m\n");
    }

    #[test]
    fn the_environment_is_read_as_rcutils_reads_it() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let (c, w) = Console::from_env(env(&[]));
        assert_eq!(c.format, Format::parse(DEFAULT_FORMAT));
        assert_eq!((c.colour, c.stdout), (None, false));
        assert!(w.is_empty());
        let (c, w) = Console::from_env(env(&[
            ("RCUTILS_COLORIZED_OUTPUT", "0"),
            ("RCUTILS_LOGGING_USE_STDOUT", "1"),
            ("RCUTILS_LOGGING_BUFFERED_STREAM", "1"),
            ("RCUTILS_CONSOLE_OUTPUT_FORMAT", "{message}"),
        ]));
        assert_eq!((c.colour, c.stdout), (Some(false), true));
        assert_eq!(c.format, Format::parse("{message}"));
        assert!(w.is_empty());
        let (c, _) = Console::from_env(env(&[("RCUTILS_COLORIZED_OUTPUT", "1")]));
        assert_eq!(c.colour, Some(true));
        let (c, w) = Console::from_env(env(&[
            ("RCUTILS_COLORIZED_OUTPUT", "2"),
            ("RCUTILS_LOGGING_USE_STDOUT", "yes"),
            ("RCUTILS_LOGGING_BUFFERED_STREAM", ""),
            ("RCUTILS_CONSOLE_STDOUT_LINE_BUFFERED", "1"),
        ]));
        assert_eq!((c.colour, c.stdout), (None, false));
        assert_eq!(w.len(), 3, "{w:?}");
        assert!(
            w.iter()
                .any(|m| m.contains("unexpected value [2] specified for RCUTILS_COLORIZED_OUTPUT"))
        );
        assert!(
            w.iter()
                .any(|m| m.contains("[yes] specified for RCUTILS_LOGGING_USE_STDOUT"))
        );
        assert!(w[0].starts_with("RCUTILS_CONSOLE_STDOUT_LINE_BUFFERED is now ignored"));
    }
}
