//! The robot's view of the swarm: the roster entries the orchestrator
//! publishes, read up to a step's epoch, and the UAVs' sources at a step: a
//! grid UAV's built from its sensor and patrol on the map (and cached), a
//! model file's declared source taken from the problem's sources file.

use std::time::{Duration, Instant};

use anyhow::bail;
use ipc::{self, GRID_SENSOR, RosterChange};
use rustc_hash::FxHashMap;
use shared::grid;
use shared::problem::Problem;
use shared::scenario::UavSensor;
use shared::source::Source;

use crate::link::Link;

/// A UAV as announced.
pub struct KnownUav {
    /// [`GRID_SENSOR`], or a declared source's index + 1.
    pub source: u32,
    pub cost: f64,
    pub sensor: UavSensor,
    pub patrol: ipc::PatrolWire,
}

/// A grid UAV source's cache key: sensor bits and cell.
pub type SourceKey = (u64, u64, usize, usize);

/// Where a candidate's source at a step is.
#[derive(Clone, Copy, Debug)]
pub enum SourceAt {
    /// A grid UAV's, in the cache.
    Grid(SourceKey),
    /// The problem's declared source `k`.
    Declared(usize),
}

/// A UAV the robot may ask at a step.
pub struct Listed {
    pub id: u32,
    pub cost: f64,
    pub source: SourceAt,
}

impl Link<'_, '_> {
    /// Reads roster entries up to `epoch` (the robot's view of the swarm at
    /// this step).
    pub fn sync_roster(&mut self, epoch: u64, problem: &Problem) -> anyhow::Result<()> {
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
                    if let Err(e) = check_entry(&entry, &sensor, problem) {
                        log::warn!("robot: ignoring UAV {}: {e}", entry.uav_id);
                        continue;
                    }
                    self.uavs.insert(
                        entry.uav_id,
                        KnownUav {
                            source: entry.source,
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

    /// The announced UAVs at step `t`, in increasing id: ids, costs and
    /// where their sources are.
    pub fn candidates_at(&mut self, t: u64, problem: &Problem) -> anyhow::Result<Vec<Listed>> {
        let mut out = Vec::with_capacity(self.uavs.len());
        for (&id, uav) in &self.uavs {
            let Some(grid) = problem.grid() else {
                // Checked on the roster entry: a declared source of the run.
                out.push(Listed {
                    id,
                    cost: uav.cost,
                    source: SourceAt::Declared(uav.source as usize - 1),
                });
                continue;
            };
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
            out.push(Listed {
                id,
                cost: uav.cost,
                source: SourceAt::Grid(key),
            });
        }
        Ok(out)
    }
}

/// The source of `listed` at step `t`: from the grid UAVs' cache `sources`
/// or the problem's declared ones.
pub fn source_of<'a>(
    sources: &'a FxHashMap<SourceKey, Source>,
    listed: &Listed,
    problem: &'a Problem,
    t: u64,
) -> Option<&'a Source> {
    match listed.source {
        SourceAt::Grid(key) => sources.get(&key),
        SourceAt::Declared(k) => {
            let t = usize::try_from(t).ok()?;
            (k < problem.task().source_count()).then(|| problem.task().source_at(k, t))
        }
    }
}

/// Whether a joining UAV's entry fits the robot's problem: a grid UAV's
/// sensor on the map, or one of a model file's declared sources.
fn check_entry(
    entry: &ipc::RosterEntry,
    sensor: &UavSensor,
    problem: &Problem,
) -> Result<(), String> {
    match (problem.grid(), entry.source) {
        (Some(grid), GRID_SENSOR) => match entry.patrol.cells().first() {
            Some(&cell) => grid::uav_source_on(grid.width(), grid.height(), sensor, cell.into())
                .map(|_| ())
                .map_err(|e| e.to_string()),
            None => Ok(()),
        },
        (Some(_), k) => Err(format!("declared source {k} in a grid's run")),
        (None, GRID_SENSOR) => Err("a grid UAV in a model file's run".to_string()),
        (None, k) if (k as usize) <= problem.task().source_count() => Ok(()),
        (None, k) => Err(format!(
            "declared source {k} of {}",
            problem.task().source_count()
        )),
    }
}
