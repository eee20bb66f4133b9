//! The log filter of every binary: which records of the [`log`] facade are
//! printed, from one environment variable, [`VARIABLE`]
//! (`ACTIVE_PERCEPTION_LOG`), read once at start-up. The children of a run
//! inherit it, so one setting covers the orchestrator, the robot and the
//! UAVs.
//!
//! Grammar (spaces around the parts are ignored, empty entries skipped):
//!
//! ```text
//! FILTER := ENTRY ( "," ENTRY )*
//! ENTRY  := LEVEL | TARGET "=" LEVEL
//! LEVEL  := off | error | warn | info | debug | trace      (any case)
//! TARGET := a module path: robot, orchestrator::run::swarm, uav_swarm
//!           (a `-` reads as `_`: uav-swarm is uav_swarm)
//! ```
//!
//! A lone `LEVEL` is the level of every target no entry names (the last one
//! wins); `TARGET=LEVEL` sets the level of the records whose target (the
//! module path that `log` gives them) is `TARGET` or lies under it
//! (`orchestrator::run` covers `orchestrator::run::swarm`, not
//! `orchestrator::runner`). The longest matching `TARGET` wins. Unset or
//! empty: [`DEFAULT`] (`info`), which prints every line the binaries print.
//! Example: `ACTIVE_PERCEPTION_LOG=warn,orchestrator::run::swarm=info`.
//!
//! The logger that applies it, one write per line to stderr, is
//! `ipc::os::init_logging`; here only the parsing and matching.

use log::LevelFilter;

/// The environment variable of the filter.
pub const VARIABLE: &str = "ACTIVE_PERCEPTION_LOG";

/// The level when [`VARIABLE`] is unset or empty.
pub const DEFAULT: LevelFilter = LevelFilter::Info;

/// What an error message lists as allowed.
const ALLOWED: &str = "allowed: a level (off, error, warn, info, debug, trace) or TARGET=LEVEL, \
     comma-separated, e.g. `warn` or `info,robot=debug`";

/// A parsed filter: a default level and per-target levels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Filter {
    default: LevelFilter,
    /// (module path, level), one entry per path (a later entry replaced an
    /// earlier one).
    targets: Vec<(String, LevelFilter)>,
}

impl Default for Filter {
    fn default() -> Filter {
        Filter {
            default: DEFAULT,
            targets: Vec::new(),
        }
    }
}

/// A bad filter: the part at fault and what was wrong with it. It shows as
/// `ACTIVE_PERCEPTION_LOG: <what is wrong> (allowed: ...)`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{VARIABLE}: {problem} ({ALLOWED})")]
pub struct FilterError {
    problem: String,
}

impl FilterError {
    fn new(problem: String) -> FilterError {
        FilterError { problem }
    }

    /// The variable's value was not valid UTF-8.
    pub fn not_unicode() -> FilterError {
        FilterError::new("the value is not valid UTF-8".to_owned())
    }
}

/// `part` quoted for an error message, cut if long.
fn quoted(part: &str) -> String {
    format!("`{}`", shared::limits::echo(part))
}

fn parse_level(text: &str) -> Result<LevelFilter, FilterError> {
    if text.is_empty() {
        return Err(FilterError::new("a level is missing after `=`".to_owned()));
    }
    text.parse::<LevelFilter>()
        .map_err(|_| FilterError::new(format!("{} is not a level", quoted(text))))
}

/// `text` as a module path (`-` read as `_`), if it is one.
fn parse_target(text: &str) -> Result<String, FilterError> {
    let path = text.replace('-', "_");
    let ok = !path.is_empty()
        && path.split("::").all(|segment| {
            !segment.is_empty()
                && segment
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
        });
    if ok {
        Ok(path)
    } else {
        Err(FilterError::new(format!(
            "{} is not a target (a module path such as `robot` or `orchestrator::run`)",
            quoted(text)
        )))
    }
}

impl Filter {
    /// Parses `spec` (see the module doc); empty is the default filter.
    pub fn parse(spec: &str) -> Result<Filter, FilterError> {
        let mut filter = Filter::default();
        for entry in spec.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            match entry.split_once('=') {
                None => filter.default = parse_level(entry)?,
                Some((target, level)) => {
                    let target = parse_target(target.trim())?;
                    let level = parse_level(level.trim())?;
                    match filter.targets.iter_mut().find(|(t, _)| *t == target) {
                        Some(existing) => existing.1 = level,
                        None => filter.targets.push((target, level)),
                    }
                }
            }
        }
        Ok(filter)
    }

    /// The level of the records of `target`: that of the longest entry
    /// `target` equals or lies under (`a::b` under `a`), else the default.
    pub fn level_for(&self, target: &str) -> LevelFilter {
        self.targets
            .iter()
            .filter(|(path, _)| {
                target
                    .strip_prefix(path.as_str())
                    .is_some_and(|rest| rest.is_empty() || rest.starts_with("::"))
            })
            .max_by_key(|(path, _)| path.len())
            .map_or(self.default, |(_, level)| *level)
    }

    /// Whether a record of `level` from `target` is printed.
    pub fn enabled(&self, target: &str, level: log::Level) -> bool {
        level <= self.level_for(target)
    }

    /// The most verbose level any target may print (for
    /// [`log::set_max_level`], which skips the rest without formatting).
    pub fn max_level(&self) -> LevelFilter {
        self.targets
            .iter()
            .map(|(_, level)| *level)
            .fold(self.default, Ord::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use log::Level;

    fn parse(spec: &str) -> Filter {
        Filter::parse(spec).unwrap_or_else(|e| panic!("{spec:?}: {e}"))
    }

    fn error(spec: &str) -> String {
        match Filter::parse(spec) {
            Ok(filter) => panic!("{spec:?} parsed as {filter:?}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn unset_or_empty_is_info_everywhere() {
        for spec in ["", " ", ",", " , "] {
            assert_eq!(parse(spec), Filter::default());
        }
        let filter = Filter::default();
        assert_eq!(
            filter.level_for("orchestrator::run::swarm"),
            LevelFilter::Info
        );
        assert!(filter.enabled("robot", Level::Info));
        assert!(filter.enabled("robot", Level::Warn));
        assert!(!filter.enabled("robot", Level::Debug));
        assert_eq!(filter.max_level(), LevelFilter::Info);
    }

    #[test]
    fn a_lone_level_is_the_default_in_any_case_and_the_last_wins() {
        assert_eq!(parse("warn").level_for("robot"), LevelFilter::Warn);
        assert_eq!(parse(" WARN ").level_for("robot"), LevelFilter::Warn);
        assert_eq!(parse("Off").level_for("robot"), LevelFilter::Off);
        assert_eq!(parse("error,debug").level_for("robot"), LevelFilter::Debug);
        assert_eq!(parse("trace").max_level(), LevelFilter::Trace);
    }

    #[test]
    fn targets_match_by_module_path_prefix_and_the_longest_wins() {
        let filter = parse("warn, orchestrator=error ,orchestrator::run=debug,robot=off");
        assert_eq!(filter.level_for("orchestrator"), LevelFilter::Error);
        assert_eq!(filter.level_for("orchestrator::soak"), LevelFilter::Error);
        assert_eq!(filter.level_for("orchestrator::run"), LevelFilter::Debug);
        assert_eq!(
            filter.level_for("orchestrator::run::swarm"),
            LevelFilter::Debug
        );
        // A prefix of the text but not of the path: not covered.
        assert_eq!(filter.level_for("orchestrator_x"), LevelFilter::Warn);
        assert_eq!(filter.level_for("orchestrator::runner"), LevelFilter::Error);
        assert_eq!(filter.level_for("robotics"), LevelFilter::Warn);
        assert_eq!(filter.level_for("robot"), LevelFilter::Off);
        assert_eq!(filter.level_for("uav_swarm::uav"), LevelFilter::Warn);
        assert!(!filter.enabled("robot", Level::Error));
        assert!(filter.enabled("orchestrator::run::swarm", Level::Debug));
        assert!(!filter.enabled("orchestrator::soak", Level::Warn));
        assert_eq!(filter.max_level(), LevelFilter::Debug);
    }

    #[test]
    fn a_crate_name_with_a_dash_is_its_module_path_and_a_later_entry_replaces() {
        let filter = parse("info,uav-swarm=warn,uav_swarm=error");
        assert_eq!(filter.level_for("uav_swarm::uav"), LevelFilter::Error);
        assert_eq!(filter.targets.len(), 1);
    }

    #[test]
    fn a_bad_value_names_the_variable_the_part_and_what_is_allowed() {
        let text = error("info,robot=loud");
        assert!(
            text.starts_with("ACTIVE_PERCEPTION_LOG: `loud` is not a level"),
            "{text}"
        );
        assert!(
            text.contains("off, error, warn, info, debug, trace"),
            "{text}"
        );
        assert!(text.contains("TARGET=LEVEL"), "{text}");
        assert!(error("verbose").contains("`verbose` is not a level"));
        assert!(error("robot=").contains("a level is missing after `=`"));
        assert!(error("=warn").contains("`` is not a target"));
        assert!(error("robot/x=warn").contains("`robot/x` is not a target"));
        assert!(error("a:::b=warn").contains("`a:::b` is not a target"));
        assert!(error("robot=warn=info").contains("`warn=info` is not a level"));
        // A huge value is cut.
        let long = "x".repeat(10_000);
        let text = error(&long);
        assert!(text.len() < 400, "{text}");
        assert!(text.contains("(10000 bytes)"), "{text}");
    }
}
