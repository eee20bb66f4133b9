//! One step's phases (`StepPhases`) and the `--phase-times` file they are
//! written to (for `orchestrator bench`).

use std::time::Duration;

use anyhow::Context;

pub use shared::phases::StepPhases;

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
        writeln!(out, "{}", shared::phases::HEADER)?;
        for p in phases {
            writeln!(out, "{p}")?;
        }
        out.flush()
    };
    write().with_context(|| format!("writing the phase-times file {}", path.display()))
}
