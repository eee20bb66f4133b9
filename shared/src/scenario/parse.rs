//! A [`Scenario`] from and to TOML: the file's size cap before it is read,
//! parse errors cut to a few lines, and the one-line summary.

use std::fmt;
use std::path::Path;

use super::{Scenario, ScenarioError};
use crate::limits;

impl Scenario {
    /// Parses and validates a scenario from TOML text of at most
    /// [`limits::MAX_SCENARIO_BYTES`].
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        if text.len() as u64 > limits::MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                what: "the scenario text".to_owned(),
                size: text.len() as u64,
            });
        }
        let scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(short_lines(&e.to_string())))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads, parses and validates a scenario file of at most
    /// [`limits::MAX_SCENARIO_BYTES`] (checked before it is read in full).
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text =
            limits::read_text_capped(path, limits::MAX_SCENARIO_BYTES).map_err(|e| match e {
                limits::CappedRead::Io(source) => ScenarioError::Io {
                    path: path.display().to_string(),
                    source,
                },
                limits::CappedRead::TooLarge(size) => ScenarioError::TooLarge {
                    what: format!("scenario file {}", path.display()),
                    size,
                },
            })?;
        Scenario::from_toml_str(&text)
    }

    /// [`Scenario::load`] for a command line: an error that does not name
    /// the file (all but [`ScenarioError::Io`] and
    /// [`ScenarioError::TooLarge`]) is said as `PATH is not a valid
    /// scenario: ...`.
    pub fn load_named(path: impl AsRef<Path>) -> anyhow::Result<Scenario> {
        let path = path.as_ref();
        Scenario::load(path).map_err(|err| match err {
            ScenarioError::Io { .. } | ScenarioError::TooLarge { .. } => err.into(),
            _ => anyhow::Error::new(err)
                .context(format!("{} is not a valid scenario", path.display())),
        })
    }

    /// The scenario as TOML text; [`Scenario::from_toml_str`] reads it back
    /// to an equal scenario.
    pub fn to_toml(&self) -> String {
        // Every field is a number, string, bool, table or array of them, so
        // serialization cannot fail; fall back to an explanatory comment all
        // the same rather than panic.
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialize the scenario: {e}\n"))
    }

    /// A one-line summary, e.g. `8 x 8 map, 10 obstacles, 12 UAVs on 3 rings,
    /// budget 2, horizon 40`.
    pub fn summary(&self) -> String {
        format!(
            "{} x {} map, {} obstacles, {} UAVs on {} rings, budget {}, horizon {}",
            self.map.width,
            self.map.height,
            self.map.obstacles.len(),
            self.uavs.len(),
            self.rings.len(),
            self.budget,
            self.horizon
        )
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.summary())
    }
}

/// `message` with every line cut to at most 160 characters (toml's errors
/// quote the offending line, which may be megabytes long).
pub(crate) fn short_lines(message: &str) -> String {
    let lines: Vec<String> = message
        .lines()
        .map(|line| match line.char_indices().nth(160) {
            None => line.to_owned(),
            Some((end, _)) => format!("{}... ({} bytes)", &line[..end], line.len()),
        })
        .collect();
    lines.join("\n")
}
