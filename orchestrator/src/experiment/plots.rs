//! The experiment's figures, PNG and SVG, drawn with plotters and the
//! embedded DejaVu Sans (no system fonts or libraries needed).
//!
//! Interface fixed by the experiment (`super`); the drawing is filled in
//! here.

use std::path::{Path, PathBuf};

/// The map of Fig. 2. Cells are `width * row + col`, row 0 at the bottom
/// ("up" is row + 1), as in `shared::grid`.
#[derive(Clone, Debug)]
pub struct MapFigure {
    pub width: usize,
    pub height: usize,
    pub obstacles: Vec<usize>,
    pub goal: usize,
    pub start: usize,
    /// Each patrol ring's cells in patrol order (UAV ids on it in `ring_uavs`).
    pub rings: Vec<Vec<usize>>,
    pub ring_uavs: Vec<Vec<u32>>,
}

/// One policy's results, as the figures need them.
#[derive(Clone, Debug)]
pub struct PolicyFigure {
    /// E.g. "greedy-2".
    pub name: String,
    /// Visits per cell (true cells `s_t` over all runs and steps).
    pub visits: Vec<u64>,
    pub mean_return: f64,
    /// Standard error of the mean return.
    pub se_return: f64,
    /// Mean belief entropy (nats) after all of step t's updates, t = 0, 1, ...
    /// (averaged over the runs still going at t).
    pub entropy: Vec<f64>,
}

/// Everything drawn by [`write_all`].
#[derive(Clone, Debug)]
pub struct Figures<'a> {
    /// A subtitle naming the scenario, seed and run count.
    pub caption: String,
    pub map: &'a MapFigure,
    pub policies: &'a [PolicyFigure],
}

/// Writes `fig2_visits`, `fig3_returns` and `entropy`, each as `.png` and
/// `.svg`, into `dir` (which exists), and returns the paths written.
pub fn write_all(figures: &Figures<'_>, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let _ = (figures, dir);
    anyhow::bail!("figures are not drawn yet")
}
