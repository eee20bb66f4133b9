//! iceoryx2's own log messages through the process's logger: one short line
//! each, `BINARY: iceoryx2 LEVEL: MESSAGE (in ORIGIN)`, filtered by
//! `ACTIVE_PERCEPTION_LOG` under the target `iceoryx2`. Its default console
//! logger printed the origin as the `Debug` form of the object that spoke
//! (a node, a service, a port): kilobytes per warning.

use iceoryx2_log::{Log, LogLevel};

/// The most characters of a message kept (the rest is cut, said).
const MAX_MESSAGE: usize = 400;

/// The most characters of an origin kept: its type name, or a short label.
const MAX_ORIGIN: usize = 60;

/// The log target of iceoryx2's messages.
pub(crate) const TARGET: &str = "iceoryx2";

struct Adapter {
    binary: &'static str,
}

impl Log for Adapter {
    fn log(&self, level: LogLevel, origin: core::fmt::Arguments, message: core::fmt::Arguments) {
        let level = match level {
            LogLevel::Trace => log::Level::Trace,
            LogLevel::Debug => log::Level::Debug,
            LogLevel::Info => log::Level::Info,
            LogLevel::Warn => log::Level::Warn,
            LogLevel::Error | LogLevel::Fatal => log::Level::Error,
        };
        if log::log_enabled!(target: TARGET, level) {
            let line = line(
                self.binary,
                level,
                &origin.to_string(),
                &message.to_string(),
            );
            log::log!(target: TARGET, level, "{line}");
        }
    }
}

/// Routes iceoryx2's messages to the `log` logger as `binary`'s, at the
/// level that `filter` gives the target `iceoryx2`. Once per process, before
/// iceoryx2 logs anything (later calls change nothing).
pub(crate) fn install(binary: &str, filter: &cmdline::logging::Filter) {
    let level = match filter.level_for(TARGET) {
        log::LevelFilter::Off | log::LevelFilter::Error => LogLevel::Error,
        log::LevelFilter::Warn => LogLevel::Warn,
        log::LevelFilter::Info => LogLevel::Info,
        log::LevelFilter::Debug => LogLevel::Debug,
        log::LevelFilter::Trace => LogLevel::Trace,
    };
    let adapter: &'static Adapter = Box::leak(Box::new(Adapter {
        binary: Box::leak(binary.to_owned().into_boxed_str()),
    }));
    if iceoryx2_log::set_logger(adapter) {
        iceoryx2_log::set_log_level(level);
    }
}

/// The line of one message: the origin shortened to its type name (what
/// precedes its `Debug` form's first brace or parenthesis), both cut.
fn line(binary: &str, level: log::Level, origin: &str, message: &str) -> String {
    let name = origin
        .split(['{', '(', '\n'])
        .next()
        .unwrap_or_default()
        .trim()
        .trim_matches('"');
    let level = level.as_str().to_ascii_lowercase();
    let message = cut(message.trim(), MAX_MESSAGE);
    match cut(name, MAX_ORIGIN) {
        name if name.is_empty() => format!("{binary}: iceoryx2 {level}: {message}"),
        name => format!("{binary}: iceoryx2 {level}: {message} (in {name})"),
    }
}

/// `text` up to `max` characters, the rest said as cut.
fn cut(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        None => text.to_owned(),
        Some((at, _)) => format!("{}... ({} bytes)", &text[..at], text.len()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_debug_dump_of_an_origin_becomes_its_type_name() {
        let dump = format!(
            "Node {{ name: \"x\", config: Config {{ {} }} }}",
            "a: 1, ".repeat(2000)
        );
        let said = line(
            "orchestrator",
            log::Level::Warn,
            &dump,
            "Unable to remove the stale resources of a dead node.",
        );
        assert_eq!(
            said,
            "orchestrator: iceoryx2 warn: Unable to remove the stale resources of a dead node. (in Node)"
        );
    }

    #[test]
    fn long_messages_are_cut_and_plain_origins_kept() {
        let said = line(
            "robot",
            log::Level::Error,
            "\"Custom::Origin\"",
            &"m".repeat(5000),
        );
        assert!(said.starts_with("robot: iceoryx2 error: mmmm"), "{said}");
        assert!(
            said.ends_with("... (5000 bytes) (in Custom::Origin)"),
            "{said}"
        );
        assert!(said.len() < 500, "{}", said.len());
        assert_eq!(
            line("uav-swarm", log::Level::Info, "", "hello"),
            "uav-swarm: iceoryx2 info: hello"
        );
    }
}
