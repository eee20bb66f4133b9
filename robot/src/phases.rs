//! One step's phases (`StepPhases`) and the `--phase-times` file they are
//! written to (for `orchestrator bench`).

use std::time::Duration;

use anyhow::Context;

/// One step's phases, in nanoseconds (`--phase-times`).
#[derive(Clone, Copy, Debug, Default)]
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
    /// From this step's `Act` to the next one's (0 for the last step).
    pub period: u64,
    /// UAVs asked.
    pub asked: u32,
}

pub fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Writes the recorded phases, one step a line.
pub fn write_phases(path: &std::path::Path, phases: &[StepPhases]) -> anyhow::Result<()> {
    use std::io::Write;
    let file = std::fs::File::create(path)
        .with_context(|| format!("creating the phase-times file {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    let mut write = || -> std::io::Result<()> {
        writeln!(
            out,
            "# act_ns select_ns perceive_ns update_ns step_ns period_ns asked"
        )?;
        for p in phases {
            writeln!(
                out,
                "{} {} {} {} {} {} {}",
                p.act, p.select, p.perceive, p.update, p.step, p.period, p.asked
            )?;
        }
        out.flush()
    };
    write().with_context(|| format!("writing the phase-times file {}", path.display()))
}
