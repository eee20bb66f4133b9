//! A scenario's UAV as `uav-swarm` arguments: the one place the run and
//! `uav-swarm launch` build a UAV's command line.

use super::{Patrol, Scenario, ScenarioError, Uav};
use crate::limits::echo;

impl Uav {
    /// The `uav-swarm` arguments that make a process this UAV of `scenario`:
    /// `--id`, `--cost`, its sensor (`--fov`, `--hit`, `--in-view-other`)
    /// and its patrol spelled out (`--ring-cells` and `--phase`, or
    /// `--cell`), so that the process needs no scenario file. Numbers are
    /// written with `{}`, the shortest text that parses back to the same
    /// value. The run's own flags (`--namespace`, `--wait`) are the caller's.
    /// Only fails for a ring the scenario does not define, which
    /// [`Scenario::validate`] rules out.
    pub fn command_line(&self, scenario: &Scenario) -> Result<Vec<String>, ScenarioError> {
        let sensor = self.sensor(scenario);
        let mut args = vec![
            "--id".to_owned(),
            self.id.to_string(),
            "--cost".to_owned(),
            self.cost.to_string(),
            "--fov".to_owned(),
            sensor.fov.to_string(),
            "--hit".to_owned(),
            sensor.hit.to_string(),
            "--in-view-other".to_owned(),
            sensor.in_view_other.to_string(),
        ];
        match &self.patrol {
            Patrol::Ring { ring, phase } => {
                let Some(r) = scenario.rings.iter().find(|r| &r.name == ring) else {
                    return Err(ScenarioError::invalid(
                        format!("UAV {}", self.id),
                        format!("no ring is named {:?}", echo(ring)),
                    ));
                };
                let cells: Vec<String> = r.cells.iter().map(usize::to_string).collect();
                args.extend([
                    "--ring-cells".to_owned(),
                    cells.join(","),
                    "--phase".to_owned(),
                    phase.to_string(),
                ]);
            }
            Patrol::Fixed { cell } => args.extend(["--cell".to_owned(), cell.to_string()]),
        }
        Ok(args)
    }
}
