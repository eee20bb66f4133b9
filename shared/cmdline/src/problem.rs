//! The problem flags, declared once and flattened into every binary's
//! command line: `--scenario FILE`, or `--pomdp FILE --sources FILE`, or
//! neither (the paper's). They give a [`ProblemSpec`], and back: the flags
//! that hand the same problem to a child process.

use std::ffi::OsString;
use std::path::PathBuf;

use shared::problem::{Problem, ProblemSpec};

/// `--scenario`, `--pomdp` and `--sources`. Every process of a run must be
/// given the orchestrator's.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct ProblemArgs {
    /// Scenario file (TOML; docs/scenario.md); default: the paper's
    /// experiment.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["pomdp", "sources"])]
    pub scenario: Option<PathBuf>,
    /// A model in Cassandra's `.pomdp` format instead of a grid scenario
    /// (with `--sources`; docs/pomdp-format.md).
    #[arg(long, value_name = "FILE", requires = "sources")]
    pub pomdp: Option<PathBuf>,
    /// The information sources of `--pomdp`'s model, with the run's horizon,
    /// budget and planning (TOML; docs/sources.md).
    #[arg(long, value_name = "FILE", requires = "pomdp")]
    pub sources: Option<PathBuf>,
}

impl ProblemArgs {
    /// The flags of `spec`.
    pub fn of(spec: &ProblemSpec) -> ProblemArgs {
        match spec {
            ProblemSpec::Paper => ProblemArgs::default(),
            ProblemSpec::Scenario(path) => ProblemArgs {
                scenario: Some(path.clone()),
                ..ProblemArgs::default()
            },
            ProblemSpec::File { pomdp, sources } => ProblemArgs {
                pomdp: Some(pomdp.clone()),
                sources: Some(sources.clone()),
                ..ProblemArgs::default()
            },
        }
    }

    /// Where the problem comes from. clap refuses the combinations that
    /// name no problem; flags built by hand are checked here the same way.
    pub fn spec(&self) -> anyhow::Result<ProblemSpec> {
        match (&self.scenario, &self.pomdp, &self.sources) {
            (Some(_), Some(_), _) | (Some(_), _, Some(_)) => anyhow::bail!(
                "--scenario (a grid) and --pomdp/--sources (a model file) cannot be used together: give one or the other"
            ),
            (None, Some(pomdp), Some(sources)) => Ok(ProblemSpec::File {
                pomdp: pomdp.clone(),
                sources: sources.clone(),
            }),
            (None, Some(_), None) => anyhow::bail!(
                "--pomdp needs --sources: the information sources of the model (docs/sources.md; e.g. models/tiger-posts.toml for models/tiger.pomdp)"
            ),
            (None, None, Some(_)) => {
                anyhow::bail!("--sources needs --pomdp: the model the sources observe")
            }
            (Some(path), None, None) => Ok(ProblemSpec::Scenario(path.clone())),
            (None, None, None) => Ok(ProblemSpec::Paper),
        }
    }

    /// Loads the problem the flags name.
    pub fn load(&self) -> anyhow::Result<Problem> {
        Ok(self.spec()?.load()?)
    }

    /// The command-line flags that give this problem to another process.
    pub fn flags(&self) -> Vec<OsString> {
        let mut out = Vec::new();
        for (flag, path) in [
            ("--scenario", &self.scenario),
            ("--pomdp", &self.pomdp),
            ("--sources", &self.sources),
        ] {
            if let Some(path) = path {
                out.push(flag.into());
                out.push(path.clone().into_os_string());
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spec_goes_to_flags_and_back() {
        let specs = [
            ProblemSpec::Paper,
            ProblemSpec::Scenario("a.toml".into()),
            ProblemSpec::File {
                pomdp: "m.pomdp".into(),
                sources: "s.toml".into(),
            },
        ];
        for spec in specs {
            let args = ProblemArgs::of(&spec);
            assert_eq!(args.spec().unwrap(), spec);
            let flags = args.flags();
            let named = flags
                .iter()
                .filter(|f| f.to_string_lossy().starts_with("--"));
            assert_eq!(named.count() * 2, flags.len());
        }
    }

    #[test]
    fn a_half_model_is_refused_naming_the_missing_flag() {
        let half = ProblemArgs {
            pomdp: Some("m.pomdp".into()),
            ..ProblemArgs::default()
        };
        let e = half.spec().unwrap_err().to_string();
        assert!(e.contains("--pomdp needs --sources"), "{e}");
        let both = ProblemArgs {
            scenario: Some("a.toml".into()),
            sources: Some("s.toml".into()),
            ..ProblemArgs::default()
        };
        let e = both.spec().unwrap_err().to_string();
        assert!(e.contains("cannot be used together"), "{e}");
    }
}
