//! A UAV's own sensor once it has joined a run: its information source at
//! every cell of its resolved patrol, and its reading of the robot's true
//! cell for a uniform draw (the inverse CDF of its likelihood; the draw is
//! the run seed's stream for this UAV, episode and step,
//! `shared::episode::uav_draw`, sent by the orchestrator). A local UAV and a
//! remote one (`--connect`) read through this one type, so that the same
//! id, sensor and patrol give the same readings wherever the UAV runs.

use std::cell::OnceCell;

use anyhow::{Context, bail};
use ipc::{PatrolKind, PatrolWire};
use rustc_hash::FxHashMap;
use shared::grid::uav_source_on;
use shared::limits::{MAX_CELLS, MAX_MAP_SIDE};
use shared::scenario::UavSensor;
use shared::source::Source;

/// A UAV's sensor over its patrol.
pub struct Sensor {
    map: (usize, usize),
    sensor: UavSensor,
    patrol: PatrolWire,
    /// One source per cell of the patrol, built when first read (a block's
    /// UAV processes start by the dozen, and many are never asked at most
    /// of their cells).
    sources: FxHashMap<usize, OnceCell<Source>>,
}

impl Sensor {
    /// The sensor over every cell of `patrol` (as the orchestrator resolved
    /// it) on a `width` x `height` map: checks the map, the patrol's cells
    /// and (building the source at its first cell) the sensor; the other
    /// cells' sources are built when first read.
    pub fn new(
        id: u32,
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
        let mut sources: FxHashMap<usize, OnceCell<Source>> = FxHashMap::default();
        for &cell in patrol.cells() {
            let cell = usize::from(cell);
            if cell >= width * height {
                bail!(
                    "UAV {id}: the orchestrator sent a patrol over cell {cell}, off the {width} x {height} map"
                );
            }
            sources.entry(cell).or_default();
        }
        let Some(first) = patrol.cells().first().map(|&c| usize::from(c)) else {
            bail!("the orchestrator sent an empty patrol");
        };
        let source = uav_source_on(width, height, sensor, first)
            .with_context(|| format!("UAV {id} at cell {first}"))?;
        if let Some(slot) = sources.get(&first) {
            let _ = slot.set(source);
        }
        Ok(Sensor {
            map: (width, height),
            sensor: sensor.clone(),
            patrol,
            sources,
        })
    }

    /// The reading of `true_cell` at step `step` for the uniform `draw`, or
    /// why there is none (a true cell off the map, a step without a
    /// position, a draw outside `[0, 1)`).
    pub fn reading(&self, step: u64, true_cell: u32, draw: f64) -> Result<u32, String> {
        if !(0.0..1.0).contains(&draw) {
            return Err(format!("draw {draw} is not in [0, 1)"));
        }
        let true_cell = true_cell as usize;
        let (width, height) = self.map;
        if true_cell >= width * height {
            return Err(format!(
                "true cell {true_cell} is off the map (cells 0..{})",
                width * height
            ));
        }
        let at = self
            .patrol
            .position(step)
            .and_then(|cell| Some((cell, self.sources.get(&cell)?)));
        let Some((cell, slot)) = at else {
            return Err("no position".to_string());
        };
        let source = match slot.get() {
            Some(source) => source,
            None => {
                let built = uav_source_on(width, height, &self.sensor, cell)
                    .map_err(|e| format!("no source at cell {cell}: {e}"))?;
                slot.get_or_init(|| built)
            }
        };
        let reading = source.reading_for_uniform(true_cell, draw);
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

#[cfg(test)]
mod tests {
    use super::*;
    use shared::episode::uav_reading;
    use shared::scenario::Scenario;

    // Sources built when first read give the readings of sources built
    // from the definition at once, at every cell of the patrol, in any
    // order of reads.
    #[test]
    fn a_lazily_built_sensor_reads_as_the_definition_says() {
        let scenario = Scenario::paper();
        let (w, h) = (8, 8);
        let ring: Vec<usize> = (0..8).chain([15, 23, 31, 39]).collect();
        let patrol = PatrolWire::ring(&ring, 3).unwrap();
        let sensor = &scenario.uav_sensor;
        let s = Sensor::new(4, (w, h), sensor, patrol).unwrap();
        for step in (0..40u64).rev() {
            for true_cell in [0usize, 9, 27, 63] {
                let cell = patrol.position(step).unwrap();
                let source = uav_source_on(w, h, sensor, cell).unwrap();
                let want = uav_reading(77, 4, 5, step as usize, &source, true_cell);
                let draw = shared::episode::uav_draw(77, 4, 5, step);
                let got = s.reading(step, true_cell as u32, draw).unwrap();
                assert_eq!(got as usize, want, "step {step} true cell {true_cell}");
            }
        }
        assert!(s.reading(0, 64, 0.5).unwrap_err().contains("off the map"));
        assert!(s.reading(0, 0, 1.0).unwrap_err().contains("not in [0, 1)"));
        assert!(
            s.reading(0, 0, f64::NAN)
                .unwrap_err()
                .contains("not in [0, 1)")
        );
    }

    #[test]
    fn a_patrol_off_the_map_is_refused_at_the_join() {
        let scenario = Scenario::paper();
        let patrol = PatrolWire::ring(&[3, 64], 0).unwrap();
        let err = Sensor::new(1, (8, 8), &scenario.uav_sensor, patrol)
            .err()
            .unwrap();
        assert!(
            err.to_string().contains("cell 64, off the 8 x 8 map"),
            "{err}"
        );
    }
}
