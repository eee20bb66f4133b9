//! A UAV's own sensor once it has joined a run: its information source at
//! every cell of its resolved patrol, and its seeded reading of the robot's
//! true cell (`shared::episode::uav_reading`, the run seed's stream for this
//! UAV, episode and step). A local UAV and a remote one (`--connect`) read
//! through this one type, so that the same id, sensor and patrol give the
//! same readings wherever the UAV runs.

use anyhow::{Context, bail};
use rustc_hash::FxHashMap;
use shared::episode::uav_reading;
use shared::grid::uav_source_on;
use shared::ipc::{PatrolKind, PatrolWire};
use shared::limits::{MAX_CELLS, MAX_MAP_SIDE};
use shared::scenario::UavSensor;
use shared::source::Source;

/// The sensor of UAV `id` in a run of seed `seed`.
pub struct Sensor {
    id: u32,
    seed: u64,
    n_cells: usize,
    patrol: PatrolWire,
    /// One source per cell of the patrol.
    sources: FxHashMap<usize, Source>,
}

impl Sensor {
    /// Builds the source at every cell of `patrol` (as the orchestrator
    /// resolved it) on a `width` x `height` map, which also checks the map
    /// and the patrol the orchestrator sent.
    pub fn new(
        id: u32,
        seed: u64,
        (width, height): (usize, usize),
        sensor: &UavSensor,
        patrol: PatrolWire,
    ) -> anyhow::Result<Sensor> {
        if !(1..=MAX_MAP_SIDE).contains(&width)
            || !(1..=MAX_MAP_SIDE).contains(&height)
            || width * height > MAX_CELLS
        {
            bail!("the orchestrator sent an impossible map of {width} x {height} cells");
        }
        match patrol.kind() {
            Ok(PatrolKind::Ring | PatrolKind::Fixed) if !patrol.cells().is_empty() => {}
            _ => bail!(
                "the orchestrator sent an unresolved patrol: {}",
                describe_patrol(&patrol)
            ),
        }
        let mut sources = FxHashMap::default();
        for &cell in patrol.cells() {
            let cell = usize::from(cell);
            if let std::collections::hash_map::Entry::Vacant(slot) = sources.entry(cell) {
                let source = uav_source_on(width, height, sensor, cell)
                    .with_context(|| format!("UAV {id} at cell {cell}"))?;
                slot.insert(source);
            }
        }
        Ok(Sensor {
            id,
            seed,
            n_cells: width * height,
            patrol,
            sources,
        })
    }

    /// The reading of `true_cell` at step `step` of `episode`, or why there
    /// is none (a true cell off the map, a step without a position).
    pub fn reading(&self, episode: u64, step: u64, true_cell: u32) -> Result<u32, String> {
        let true_cell = true_cell as usize;
        if true_cell >= self.n_cells {
            return Err(format!(
                "true cell {true_cell} is off the map (cells 0..{})",
                self.n_cells
            ));
        }
        let source = self
            .patrol
            .position(step)
            .and_then(|cell| self.sources.get(&cell));
        let (Some(source), Ok(t)) = (source, usize::try_from(step)) else {
            return Err("no position".to_string());
        };
        let reading = uav_reading(self.seed, self.id, episode, t, source, true_cell);
        u32::try_from(reading).map_err(|_| format!("reading {reading} does not fit the wire"))
    }
}

/// Describes a patrol for logs.
pub fn describe_patrol(p: &PatrolWire) -> String {
    let cells = p
        .cells()
        .iter()
        .map(u16::to_string)
        .collect::<Vec<_>>()
        .join(",");
    match p.kind() {
        Ok(PatrolKind::Fixed) => format!("fixed over cell {cells}"),
        Ok(PatrolKind::Ring) => format!("ring [{cells}] phase {}", p.phase),
        Ok(PatrolKind::NamedRing) => format!("ring {:?} phase {}", p.ring_name(), p.phase),
        Err(e) => format!("({e})"),
    }
}
