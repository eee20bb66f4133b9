//! The robot's `--phase-times` file, which `orchestrator bench` reads: one
//! [`StepPhases`] record per step, as a line of seven numbers under a `#`
//! header. The one definition of the record and of its text, for the writer
//! (the robot) and the reader (the bench). Plain data: the timing and the
//! file are the binaries'.

use std::fmt;

/// One step's phases as the robot measured them, in nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepPhases {
    /// `Act` sent to `Moved` received.
    pub act: u64,
    /// Choosing the UAVs (candidates, the policy, the request).
    pub select: u64,
    /// `Perceive` sent to `Readings` received (0 if nobody was asked).
    pub perceive: u64,
    /// Equation (1), the roster, equation (4) and the entropy.
    pub update: u64,
    /// `Act` sent to the end of the step's updates.
    pub step: u64,
    /// From this step's `Act` to the next one's (0 for the run's last step).
    pub period: u64,
    /// UAVs asked.
    pub asked: u32,
}

/// The file's first line.
pub const HEADER: &str = "# act_ns select_ns perceive_ns update_ns step_ns period_ns asked";

impl StepPhases {
    /// The step minus the robot's own computation: what the processes
    /// waited for each other.
    pub fn ipc(&self) -> u64 {
        self.step.saturating_sub(self.select + self.update)
    }
}

/// The record's line (without its newline).
impl fmt::Display for StepPhases {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {} {} {} {} {} {}",
            self.act, self.select, self.perceive, self.update, self.step, self.period, self.asked
        )
    }
}

/// A line of a phase file that is not a record.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("phase file line {line}: expected 7 whole numbers, got {text:?}")]
pub struct PhaseFileError {
    /// The line's number (from 1).
    pub line: usize,
    /// The line, cut to 80 characters.
    pub text: String,
}

/// The records of a phase file (comment and blank lines skipped).
pub fn parse(text: &str) -> Result<Vec<StepPhases>, PhaseFileError> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let bad = || PhaseFileError {
            line: n + 1,
            text: line.chars().take(80).collect(),
        };
        let v: Vec<u64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        let [act, select, perceive, update, step, period, asked] = v[..] else {
            return Err(bad());
        };
        out.push(StepPhases {
            act,
            select,
            perceive,
            update,
            step,
            period,
            asked: u32::try_from(asked).map_err(|_| bad())?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_through_their_lines() {
        let p = StepPhases {
            act: 1000,
            select: 2000,
            perceive: 3000,
            update: 4000,
            step: 11000,
            period: 20000,
            asked: 2,
        };
        let text = format!("{HEADER}\n{p}\n\n{}\n", StepPhases::default());
        assert_eq!(
            text,
            "# act_ns select_ns perceive_ns update_ns step_ns period_ns asked\n\
             1000 2000 3000 4000 11000 20000 2\n\n0 0 0 0 0 0 0\n"
        );
        assert_eq!(parse(&text), Ok(vec![p, StepPhases::default()]));
        assert_eq!(p.ipc(), 5000);
    }

    #[test]
    fn bad_lines_are_named() {
        let err = |text: &str| parse(text).unwrap_err().to_string();
        assert_eq!(
            err("# h\n1 2 3"),
            "phase file line 2: expected 7 whole numbers, got \"1 2 3\""
        );
        assert!(err("a b c d e f g").starts_with("phase file line 1:"));
        assert!(err("1 2 3 4 5 6 4294967296").contains("line 1"));
        assert!(err("1 2 3 4 5 6 7 8").contains("line 1"));
    }
}
