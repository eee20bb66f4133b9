//! The robot's view of the swarm: the roster entries the orchestrator
//! publishes, read up to a step's epoch, and the UAVs' sources at a step.

use std::time::{Duration, Instant};

use anyhow::bail;
use shared::grid::{self, GridWorld};
use shared::ipc::{self, RosterChange};
use shared::scenario::UavSensor;

use crate::link::Link;

/// A UAV as announced.
pub struct KnownUav {
    pub cost: f64,
    pub sensor: UavSensor,
    pub patrol: ipc::PatrolWire,
}

/// A UAV source's cache key: sensor bits and cell.
pub type SourceKey = (u64, u64, usize, usize);

impl Link<'_, '_> {
    /// Reads roster entries up to `epoch` (the robot's view of the swarm at
    /// this step).
    pub fn sync_roster(&mut self, epoch: u64, grid: &GridWorld) -> anyhow::Result<()> {
        let started = Instant::now();
        while self.roster_epoch < epoch {
            let Some(sample) = self
                .ports
                .roster
                .receive()
                .map_err(|e| ipc::IpcError::from_iox("reading the roster", e))?
            else {
                // Published before the reply, so it is there; allow a moment
                // for visibility, then fail loudly rather than guess.
                if started.elapsed() > Duration::from_secs(5) {
                    bail!(
                        "roster entries {}..={epoch} did not arrive",
                        self.roster_epoch + 1
                    );
                }
                std::thread::sleep(Duration::from_micros(50));
                continue;
            };
            let entry = *sample;
            if entry.epoch != self.roster_epoch + 1 {
                bail!(
                    "roster entry {} arrived, expected {}: entries were lost",
                    entry.epoch,
                    self.roster_epoch + 1
                );
            }
            self.roster_epoch = entry.epoch;
            match RosterChange::from_code(entry.change)? {
                RosterChange::Joined | RosterChange::Resumed => {
                    let sensor = entry.sensor.to_sensor();
                    if let Some(&cell) = entry.patrol.cells().first()
                        && let Err(e) =
                            grid::uav_source_on(grid.width(), grid.height(), &sensor, cell.into())
                    {
                        log::warn!("robot: ignoring UAV {}: {e}", entry.uav_id);
                        continue;
                    }
                    self.uavs.insert(
                        entry.uav_id,
                        KnownUav {
                            cost: entry.cost,
                            sensor,
                            patrol: entry.patrol,
                        },
                    );
                }
                RosterChange::Left | RosterChange::Died | RosterChange::Suspended => {
                    self.uavs.remove(&entry.uav_id);
                }
            }
        }
        Ok(())
    }

    /// The announced UAVs at step `t`, in increasing id: ids and sources.
    pub fn candidates_at(
        &mut self,
        t: u64,
        grid: &GridWorld,
    ) -> anyhow::Result<Vec<(u32, f64, SourceKey)>> {
        let mut out = Vec::with_capacity(self.uavs.len());
        for (&id, uav) in &self.uavs {
            let Some(cell) = uav.patrol.position(t) else {
                continue;
            };
            let key = (
                uav.sensor.hit.to_bits(),
                uav.sensor.in_view_other.to_bits(),
                uav.sensor.fov,
                cell,
            );
            if let std::collections::hash_map::Entry::Vacant(slot) = self.sources.entry(key) {
                slot.insert(grid::uav_source_on(
                    grid.width(),
                    grid.height(),
                    &uav.sensor,
                    cell,
                )?);
            }
            out.push((id, uav.cost, key));
        }
        Ok(out)
    }
}
