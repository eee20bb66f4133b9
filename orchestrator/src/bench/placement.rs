//! The CPU placement of the benchmark's processes.

use std::fmt;
use std::str::FromStr;

/// Where the benchmark's processes run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Placement {
    /// Wherever the scheduler puts them.
    #[default]
    Unpinned,
    /// Both processes on one CPU.
    SameCore,
    /// The two processes on two different CPUs.
    CrossCore,
}

impl fmt::Display for Placement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Placement::Unpinned => "unpinned",
            Placement::SameCore => "same-core",
            Placement::CrossCore => "cross-core",
        })
    }
}

impl FromStr for Placement {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "unpinned" => Ok(Placement::Unpinned),
            "same-core" => Ok(Placement::SameCore),
            "cross-core" => Ok(Placement::CrossCore),
            _ => Err(format!(
                "unknown placement '{s}': use same-core or cross-core (default: unpinned)"
            )),
        }
    }
}

impl Placement {
    /// The CPUs of the measuring process and of its peer (`None`: not
    /// pinned), chosen among the CPUs this process may use.
    pub fn cpus(self) -> anyhow::Result<(Option<usize>, Option<usize>)> {
        if self == Placement::Unpinned {
            return Ok((None, None));
        }
        let allowed = allowed_cpus()?;
        match (self, allowed.as_slice()) {
            (_, []) => anyhow::bail!("this process may run on no CPU (sched_getaffinity)"),
            (Placement::SameCore, [first, ..]) => Ok((Some(*first), Some(*first))),
            (Placement::CrossCore, [first, second, ..]) => Ok((Some(*first), Some(*second))),
            (Placement::CrossCore, [_]) => anyhow::bail!(
                "--pin cross-core needs two CPUs, but this process may run on one only"
            ),
            (Placement::Unpinned, _) => Ok((None, None)),
        }
    }
}

pub use ipc::os::{allowed_cpus, pin_to};

/// Pins the calling process for as long as the guard lives, then restores
/// the CPUs it had.
pub struct PinGuard {
    previous: Option<Vec<usize>>,
}

impl PinGuard {
    /// Pins to `cpu` (`None`: leaves the process as it is).
    pub fn pin(cpu: Option<usize>) -> anyhow::Result<PinGuard> {
        let Some(cpu) = cpu else {
            return Ok(PinGuard { previous: None });
        };
        let previous = allowed_cpus()?;
        pin_to(&[cpu]).map_err(|e| anyhow::anyhow!("pinning the benchmark to CPU {cpu}: {e}"))?;
        Ok(PinGuard {
            previous: Some(previous),
        })
    }
}

impl Drop for PinGuard {
    fn drop(&mut self) {
        if let Some(previous) = &self.previous {
            let _ = pin_to(previous);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placements_parse() {
        assert_eq!("same-core".parse(), Ok(Placement::SameCore));
        assert_eq!("cross-core".parse(), Ok(Placement::CrossCore));
        assert!("numa".parse::<Placement>().is_err());
        assert_eq!(Placement::Unpinned.cpus().unwrap(), (None, None));
        let (a, b) = Placement::SameCore.cpus().unwrap();
        assert!(a.is_some() && a == b);
        assert!(!allowed_cpus().unwrap().is_empty());
    }
}
