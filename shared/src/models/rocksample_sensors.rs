//! Remote rock sensors for RockSample(n, k): a sources file
//! ([`crate::sources_file`], `docs/sources.md`) of fixed sensors and one
//! patrolling sensor, each reporting on the rock nearest to it with the
//! model's own sensing law ([`RockSample::sensors_toml`]), for either
//! rules ([`super::rocksample::Rules`]): `orchestrator model
//! rocksample-sensors N K` for Smith and Simmons' instances (what
//! `models/rocksample-4-4-sensors.toml` is), `rocksample-own-sensors N K`
//! for this project's own.

use std::fmt::Write as _;

use super::rocksample::{RockSample, Rules};
use crate::limits;

/// Sensor positions of a sources file: the fixed sensors' cells and the
/// cells a patrolling sensor visits, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorLayout {
    /// One fixed sensor per cell (distinct cells).
    pub fixed: Vec<(usize, usize)>,
    /// The patrol's cycle (no patrol when empty).
    pub patrol: Vec<(usize, usize)>,
}

impl RockSample {
    /// The default layout: fixed sensors at the grid's corners, and a
    /// patrol over the midpoints of its sides (south, east, north, west).
    pub fn default_sensor_layout(&self) -> SensorLayout {
        let (m, h) = (self.n - 1, self.n / 2);
        let mut fixed = Vec::new();
        for cell in [(0, 0), (m, 0), (0, m), (m, m)] {
            if !fixed.contains(&cell) {
                fixed.push(cell);
            }
        }
        SensorLayout {
            fixed,
            patrol: vec![(h, 0), (m, h), (h, m), (0, h)],
        }
    }

    /// The rock nearest to `(x, y)` (the lowest index on ties) and its
    /// Euclidean distance.
    fn nearest_rock(&self, x: usize, y: usize) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for (i, &(rx, ry)) in self.rocks.iter().enumerate() {
            let d = ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt();
            if d < best.1 {
                best = (i, d);
            }
        }
        best
    }

    /// [`RockSample::sensors_toml`] with [`RockSample::default_sensor_layout`]
    /// (what `orchestrator model rocksample-sensors N K` prints).
    pub fn default_sensors_toml(&self) -> Result<String, String> {
        self.sensors_toml(&self.default_sensor_layout())
    }

    /// A sources file of remote rock sensors: one per fixed cell of
    /// `layout` (named `sensor-x<X>y<Y>`, ids from 1) and, if `layout.patrol`
    /// is not empty, one patrolling sensor (`patrol`, the next id) with one
    /// table per cell it visits.
    ///
    /// At a cell, a sensor reports `good` or `bad` on the rock nearest to it
    /// (the lowest index on ties) with the model's law: correct with
    /// probability `(1 + η) / 2`, `η` the model's [`super::rocksample::SensorLaw`] at `d`, the
    /// distance from the cell to the rock ([`RockSample::accuracy`]); the
    /// row of the states where the rock is good is a pattern over their
    /// names ([`RockSample::good_pattern`]; both rules name their states
    /// alike, whatever their numbering). In `exit` it reads
    /// `good` or `bad` with probability 1/2 (there is no rock to see). A
    /// sensor's cost is its efficiency `η` rounded to 3 decimals (at least
    /// 0.001): sharper sensors cost more, a sensor on its rock costs 1. The
    /// patrol's cost is the mean `η` of its cells, rounded the same way.
    /// The run settings are the defaults (horizon 40, budget 2, `β` 1).
    ///
    /// # Errors
    ///
    /// No rocks, a cell off the grid, two fixed sensors on one cell, or
    /// more sensors or patrol cells than [`limits::MAX_UAVS`] and
    /// [`limits::MAX_RING_LEN`] allow.
    // Long: the layout's checks, then the file written section by section in
    // its order (its text is the committed models/rocksample-4-4-sensors.toml).
    pub fn sensors_toml(&self, layout: &SensorLayout) -> Result<String, String> {
        if self.rocks.is_empty() {
            return Err("RockSample with no rocks has nothing to sense".to_owned());
        }
        let n = self.n;
        for &(x, y) in layout.fixed.iter().chain(&layout.patrol) {
            if x >= n || y >= n {
                return Err(format!("sensor cell ({x}, {y}) is off the {n} x {n} grid"));
            }
        }
        for (i, cell) in layout.fixed.iter().enumerate() {
            if layout.fixed[..i].contains(cell) {
                return Err(format!(
                    "two fixed sensors at ({}, {}): one sensor a cell",
                    cell.0, cell.1
                ));
            }
        }
        let count = layout.fixed.len() + usize::from(!layout.patrol.is_empty());
        if count == 0 || count > limits::MAX_UAVS || layout.patrol.len() > limits::MAX_RING_LEN {
            return Err(format!(
                "{count} sensors and a patrol of {} cells: 1..={} sensors, at most {} cells",
                layout.patrol.len(),
                limits::MAX_UAVS,
                limits::MAX_RING_LEN
            ));
        }
        let k = self.rocks.len();
        let (model, command, sensors) = match self.rules {
            Rules::Standard => (
                "Smith and Simmons' instance",
                "rocksample",
                "rocksample-sensors",
            ),
            Rules::Own => (
                "this project's own rules",
                "rocksample-own",
                "rocksample-own-sensors",
            ),
        };
        let mut out = format!(
            "# Remote rock sensors for RockSample({n}, {k}), {model} (orchestrator\n\
             # model {command} {n} {k}), generated by shared::models::rocksample_sensors\n\
             # (orchestrator model {sensors} {n} {k}); read with shared::sources_file\n\
             # (docs/sources.md).\n\
             #\n\
             # Each sensor reports good or bad on the rock nearest to its cell, correct\n\
             # with probability (1 + eta) / 2, eta = {}, d its distance to the\n\
             # rock (the model's own check law); in exit, a coin flip. Its cost is eta\n\
             # rounded to 3 decimals (a patrol: the mean eta of its cells). Rows: \"*\"\n\
             # for the states where the rock is bad, exit's, and a pattern (? any one\n\
             # character, * any run of them) for the states where it is good.\n\
             \n\
             horizon = 40\nbudget = 2.0\nbeta = 1.0\n\n\
             [planning]\nprecision = 0.01\nmax_trials = 2000\nmax_depth = 200\n",
            self.law
        );
        let eta = |cell: (usize, usize)| {
            self.efficiency(cell.0, cell.1, self.nearest_rock(cell.0, cell.1).0)
        };
        let cost = |eta: f64| (eta * 1000.0).round().max(1.0) / 1000.0;
        for (j, &(x, y)) in layout.fixed.iter().enumerate() {
            let _ = write!(
                out,
                "\n[[source]]\nname = \"sensor-x{x}y{y}\"\nid = {}\ncost = {:?}\nreadings = [\"good\", \"bad\"]\n",
                j + 1,
                cost(eta((x, y)))
            );
            self.write_table(&mut out, (x, y), "source.likelihood");
        }
        if !layout.patrol.is_empty() {
            let mean =
                layout.patrol.iter().map(|&c| eta(c)).sum::<f64>() / layout.patrol.len() as f64;
            let cells: Vec<String> = layout
                .patrol
                .iter()
                .map(|(x, y)| format!("({x}, {y})"))
                .collect();
            let _ = write!(
                out,
                "\n# A patrol: at step t the sensor is at cell (t + phase) mod {} of {}.\n\
                 [[source]]\nname = \"patrol\"\nid = {}\ncost = {:?}\nreadings = [\"good\", \"bad\"]\nphase = 0\n",
                cells.len(),
                cells.join(", "),
                layout.fixed.len() + 1,
                cost(mean)
            );
            for &cell in &layout.patrol {
                out.push_str("\n[[source.patrol]]\n");
                self.write_table(&mut out, cell, "source.patrol.likelihood");
            }
        }
        Ok(out)
    }

    /// The table `[header]` of a sensor at `cell`, with a comment line: a
    /// `"*"` row (the rock bad), `exit`'s, and the pattern of the states
    /// where the rock is good ([`RockSample::good_pattern`]).
    fn write_table(&self, out: &mut String, cell: (usize, usize), header: &str) {
        let (i, d) = self.nearest_rock(cell.0, cell.1);
        let p = self.accuracy(cell.0, cell.1, i);
        let q = 1.0 - p;
        let (rx, ry) = self.rocks[i];
        let _ = write!(
            out,
            "# At ({}, {}): rock {} at ({rx}, {ry}), distance {d:.3}, accuracy {p:.6}.\n[{header}]\n\"*\" = [{q:?}, {p:?}]\nexit = [0.5, 0.5]\n\"{}\" = [{p:?}, {q:?}]\n",
            cell.0,
            cell.1,
            i + 1,
            self.good_pattern(i)
        );
    }

    /// The pattern of the state names where rock `i` is good (a state's
    /// name is `x<X>y<Y>-` then one `g` or `b` a rock; `docs/sources.md`'s
    /// patterns): `x*-`, then `?` for every other rock and `g` for rock `i`.
    pub fn good_pattern(&self, i: usize) -> String {
        let rocks: String = (0..self.rocks.len())
            .map(|j| if j == i { 'g' } else { '?' })
            .collect();
        format!("x*-{rocks}")
    }
}
