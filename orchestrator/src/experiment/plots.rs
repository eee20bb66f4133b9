//! The experiment's figures, PNG and SVG, drawn with plotters and the
//! embedded DejaVu Sans (no system fonts or libraries needed).
//!
//! Interface fixed by the experiment (`super`); the drawing is filled in
//! here. Every figure is drawn by one generic function on any plotters
//! backend: once into an RGB buffer (encoded with `png`), once into SVG text.

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontDesc, FontFamily, FontStyle};

/// The map of Fig. 2. Cells are `width * row + col`, row 0 at the bottom
/// ("up" is row + 1), as in `shared::grid`.
#[derive(Clone, Debug)]
pub struct MapFigure {
    pub width: usize,
    pub height: usize,
    pub obstacles: Vec<usize>,
    pub goal: usize,
    pub start: usize,
    /// Each patrol ring's cells in patrol order (UAV ids on it in `ring_uavs`);
    /// a one-cell ring is drawn as a hovering position.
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
    ensure_font()?;
    let mut written = Vec::with_capacity(6);
    written.extend(write_figure(&VisitsFigure(figures), dir, "fig2_visits")?);
    written.extend(write_figure(&ReturnsFigure(figures), dir, "fig3_returns")?);
    written.extend(write_figure(&EntropyFigure(figures), dir, "entropy")?);
    Ok(written)
}

/// The family name the embedded font is registered under.
const FONT: &str = "DejaVu Sans";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters, once per process.
fn ensure_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    anyhow::ensure!(ok, "the embedded font {FONT} could not be loaded");
    Ok(())
}

/// The embedded font at `size` pixels.
fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Normal)
}

/// Text in the embedded font, `size` pixels, `color`, anchored at `pos`.
fn text(size: f64, color: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    font(size).color(&color).pos(Pos::new(h, v))
}

const INK: RGBColor = RGBColor(30, 30, 30);
const MUTED: RGBColor = RGBColor(90, 90, 90);
const GRID_LINE: RGBColor = RGBColor(200, 200, 200);
const OBSTACLE: RGBColor = RGBColor(70, 70, 70);
const GOAL: RGBColor = RGBColor(255, 196, 0);
const START: RGBColor = RGBColor(30, 110, 220);

/// Policy colours (by index), chosen to stay apart for common colour
/// blindness; repeated past the end.
const POLICY_COLORS: [RGBColor; 8] = [
    RGBColor(110, 110, 110),
    RGBColor(86, 180, 233),
    RGBColor(0, 114, 178),
    RGBColor(230, 159, 0),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(240, 228, 66),
];

fn policy_color(i: usize) -> RGBColor {
    POLICY_COLORS[i % POLICY_COLORS.len()]
}

/// Ring colours (by index), distinct from the heat scale and the obstacles.
const RING_COLORS: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(213, 94, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 80, 180),
];

fn ring_color(i: usize) -> RGBColor {
    RING_COLORS[i % RING_COLORS.len()]
}

/// The sequential heat scale, white (never visited) to dark red: stops at
/// fractions of the scale's maximum.
const HEAT_STOPS: [(f64, RGBColor); 6] = [
    (0.0, RGBColor(255, 255, 255)),
    (0.12, RGBColor(255, 240, 170)),
    (0.35, RGBColor(253, 180, 80)),
    (0.6, RGBColor(236, 80, 40)),
    (0.82, RGBColor(180, 15, 40)),
    (1.0, RGBColor(95, 0, 35)),
];

/// The heat colour of `x` in `[0, 1]` (clamped), linear between the stops.
fn heat(x: f64) -> RGBColor {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for pair in HEAT_STOPS.windows(2) {
        let ((x0, c0), (x1, c1)) = (pair[0], pair[1]);
        if x <= x1 {
            let f = (x - x0) / (x1 - x0);
            let mix =
                |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
            return RGBColor(mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2));
        }
    }
    HEAT_STOPS[HEAT_STOPS.len() - 1].1
}

/// Black or white, whichever reads better on `bg`.
fn text_on(bg: RGBColor) -> RGBColor {
    let luma = 0.299 * f64::from(bg.0) + 0.587 * f64::from(bg.1) + 0.114 * f64::from(bg.2);
    if luma > 140.0 { INK } else { WHITE }
}

/// One figure: its pixel size and its drawing on any backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draws `figure` as `<stem>.png` and `<stem>.svg` in `dir`.
fn write_figure<F: Figure>(figure: &F, dir: &Path, stem: &str) -> anyhow::Result<[PathBuf; 2]> {
    let (w, h) = figure.size();
    let png_path = dir.join(format!("{stem}.png"));
    let svg_path = dir.join(format!("{stem}.svg"));

    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| root.present().map_err(anyhow::Error::from))
            .with_context(|| format!("drawing {}", png_path.display()))?;
    }
    write_png(&png_path, &rgb, (w, h))
        .with_context(|| format!("writing {}", png_path.display()))?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| root.present().map_err(anyhow::Error::from))
            .with_context(|| format!("drawing {}", svg_path.display()))?;
    }
    // A viewer without DejaVu Sans should still use a sans-serif face.
    let svg = svg.replace(
        &format!("font-family=\"{FONT}\""),
        &format!("font-family=\"{FONT}, sans-serif\""),
    );
    std::fs::write(&svg_path, svg).with_context(|| format!("writing {}", svg_path.display()))?;
    Ok([png_path, svg_path])
}

/// Encodes an 8-bit RGB buffer as a PNG file.
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> anyhow::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(())
}

/// Draws the title and the caption at the top of `root`; returns the height
/// they take.
fn header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    caption: &str,
) -> anyhow::Result<i32>
where
    DB::ErrorType: 'static,
{
    let (w, _) = root.dim_in_pixel();
    let cx = w as i32 / 2;
    root.draw(&Text::new(
        title.to_owned(),
        (cx, 12),
        text(24.0, INK, HPos::Center, VPos::Top),
    ))?;
    root.draw(&Text::new(
        caption.to_owned(),
        (cx, 44),
        text(15.0, MUTED, HPos::Center, VPos::Top),
    ))?;
    Ok(70)
}

// ---------------------------------------------------------------- Fig. 2

/// Fig. 2: the map and one visit heatmap per policy.
struct VisitsFigure<'a, 'b>(&'a Figures<'b>);

/// Pixel layout of Fig. 2.
struct VisitsLayout {
    cell: i32,
    cols: usize,
    rows: usize,
    panel_w: i32,
    panel_h: i32,
    /// Left of the first panel.
    left: i32,
    /// Top of the first row of panels.
    top: i32,
    /// Width of the colour bar column (right of the panels).
    bar_w: i32,
    /// Height of the legend under the panels.
    legend_h: i32,
}

/// Space around a panel's grid: title above, column numbers below, row
/// numbers left.
const PANEL_TITLE: i32 = 34;
const PANEL_AXIS: i32 = 26;
const PANEL_GAP: i32 = 18;
const LEGEND_LINE: i32 = 26;

impl VisitsFigure<'_, '_> {
    fn layout(&self) -> VisitsLayout {
        let map = self.0.map;
        let side = map.width.max(map.height).max(1) as i32;
        let cell = (300 / side).clamp(6, 48);
        let panels = 1 + self.0.policies.len();
        // Two rows once there are more than three panels.
        let cols = if panels <= 3 {
            panels
        } else {
            panels.div_ceil(2)
        };
        let rows = panels.div_ceil(cols);
        let panel_w = PANEL_AXIS + cell * map.width as i32 + PANEL_GAP;
        let panel_h = PANEL_TITLE + cell * map.height as i32 + PANEL_AXIS;
        let legend_lines = 3 + map.rings.len() as i32;
        VisitsLayout {
            cell,
            cols,
            rows,
            panel_w,
            panel_h,
            left: 16,
            top: 80,
            bar_w: 130,
            legend_h: 20 + LEGEND_LINE * legend_lines,
        }
    }
}

impl Figure for VisitsFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let l = self.layout();
        let w = l.left + l.cols as i32 * l.panel_w + l.bar_w;
        let h = l.top + l.rows as i32 * l.panel_h + l.legend_h;
        (w.max(1000) as u32, h as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let figures = self.0;
        let map = figures.map;
        let l = self.layout();
        let n = map.width * map.height;
        root.fill(&WHITE)?;
        header(
            root,
            "Fig. 2: the map and how often each cell is visited",
            &figures.caption,
        )?;

        // Normalised visit frequency: a policy's visits per cell over its
        // total; one colour scale for all policies.
        let freqs: Vec<Vec<f64>> = figures
            .policies
            .iter()
            .map(|p| {
                let total: u64 = p.visits.iter().sum();
                (0..n)
                    .map(|c| match (p.visits.get(c), total) {
                        (Some(&v), t) if t > 0 => v as f64 / t as f64,
                        _ => 0.0,
                    })
                    .collect()
            })
            .collect();
        let max = freqs.iter().flatten().copied().fold(0.0_f64, f64::max);

        let origin = |k: usize| {
            let (r, c) = (k / l.cols, k % l.cols);
            (l.left + c as i32 * l.panel_w, l.top + r as i32 * l.panel_h)
        };
        let (x, y) = origin(0);
        draw_map_panel(root, map, (x, y), l.cell)?;
        for (i, (policy, freq)) in figures.policies.iter().zip(&freqs).enumerate() {
            let (x, y) = origin(i + 1);
            draw_heat_panel(
                root,
                map,
                &policy.name,
                freq,
                max.max(1e-12),
                (x, y),
                l.cell,
            )?;
        }

        let bar_x = l.left + l.cols as i32 * l.panel_w + 8;
        let bar_top = l.top + PANEL_TITLE;
        let bar_h = (l.rows as i32 * l.panel_h - PANEL_TITLE - PANEL_AXIS).max(60);
        if max > 0.0 {
            draw_color_bar(root, (bar_x, bar_top), bar_h, max)?;
        }

        let legend_top = l.top + l.rows as i32 * l.panel_h + 6;
        draw_map_legend(root, map, (l.left + PANEL_AXIS, legend_top))?;
        Ok(())
    }
}

/// The pixel rectangle of `cell` in a grid whose top-left pixel is `grid`
/// (row 0 drawn at the bottom).
fn cell_rect(map: &MapFigure, grid: (i32, i32), cell_px: i32, cell: usize) -> [(i32, i32); 2] {
    let w = map.width.max(1);
    let (row, col) = (cell / w, cell % w);
    let x0 = grid.0 + col as i32 * cell_px;
    let y0 = grid.1 + (map.height.saturating_sub(1 + row)) as i32 * cell_px;
    [(x0, y0), (x0 + cell_px, y0 + cell_px)]
}

fn cell_center(map: &MapFigure, grid: (i32, i32), cell_px: i32, cell: usize) -> (i32, i32) {
    let [(x0, y0), _] = cell_rect(map, grid, cell_px, cell);
    (x0 + cell_px / 2, y0 + cell_px / 2)
}

/// A five-pointed star centred at `c` with outer radius `r`.
fn star(c: (i32, i32), r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let radius = if k % 2 == 0 { r } else { r * 0.42 };
            let angle = std::f64::consts::PI * (k as f64 / 5.0 - 0.5);
            (
                c.0 + (radius * angle.cos()).round() as i32,
                c.1 + (radius * angle.sin()).round() as i32,
            )
        })
        .collect()
}

/// A panel's title, the grid lines, and the row and column numbers; returns
/// the grid's top-left pixel.
fn panel_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &MapFigure,
    title: &str,
    origin: (i32, i32),
    cell: i32,
) -> anyhow::Result<(i32, i32)>
where
    DB::ErrorType: 'static,
{
    let grid = (origin.0 + PANEL_AXIS, origin.1 + PANEL_TITLE);
    let (gw, gh) = (cell * map.width as i32, cell * map.height as i32);
    root.draw(&Text::new(
        title.to_owned(),
        (grid.0 + gw / 2, origin.1 + PANEL_TITLE / 2),
        text(18.0, INK, HPos::Center, VPos::Center),
    ))?;
    // Label every column and row, or every few on a large map.
    let step = (18 / cell.max(1) + 1) as usize;
    let label = text(12.0, MUTED, HPos::Center, VPos::Center);
    for col in (0..map.width).step_by(step) {
        let x = grid.0 + col as i32 * cell + cell / 2;
        root.draw(&Text::new(
            col.to_string(),
            (x, grid.1 + gh + 12),
            label.clone(),
        ))?;
    }
    for row in (0..map.height).step_by(step) {
        let y = grid.1 + (map.height - 1 - row) as i32 * cell + cell / 2;
        root.draw(&Text::new(row.to_string(), (grid.0 - 12, y), label.clone()))?;
    }
    Ok(grid)
}

/// The grid's outline and inner lines.
fn grid_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &MapFigure,
    grid: (i32, i32),
    cell: i32,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (gw, gh) = (cell * map.width as i32, cell * map.height as i32);
    for col in 1..map.width as i32 {
        let x = grid.0 + col * cell;
        root.draw(&PathElement::new(
            vec![(x, grid.1), (x, grid.1 + gh)],
            GRID_LINE.stroke_width(1),
        ))?;
    }
    for row in 1..map.height as i32 {
        let y = grid.1 + row * cell;
        root.draw(&PathElement::new(
            vec![(grid.0, y), (grid.0 + gw, y)],
            GRID_LINE.stroke_width(1),
        ))?;
    }
    root.draw(&Rectangle::new(
        [grid, (grid.0 + gw, grid.1 + gh)],
        INK.stroke_width(2),
    ))?;
    Ok(())
}

/// The map: obstacles, goal, start, the patrol rings (dashed, one colour
/// each, closed loops through the cell centres).
fn draw_map_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &MapFigure,
    origin: (i32, i32),
    cell: i32,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let grid = panel_frame(root, map, "map", origin, cell)?;
    let n = map.width * map.height;
    for &o in map.obstacles.iter().filter(|&&o| o < n) {
        root.draw(&Rectangle::new(
            cell_rect(map, grid, cell, o),
            OBSTACLE.filled(),
        ))?;
    }
    grid_lines(root, map, grid, cell)?;
    for (i, ring) in map.rings.iter().enumerate() {
        let color = ring_color(i);
        let mut points: Vec<(i32, i32)> = ring
            .iter()
            .filter(|&&c| c < n)
            .map(|&c| cell_center(map, grid, cell, c))
            .collect();
        if points.len() == 1 {
            root.draw(&Circle::new(points[0], cell / 3, color.stroke_width(3)))?;
            continue;
        }
        if let Some(&first) = points.first() {
            points.push(first);
        }
        root.draw(&DashedPathElement::new(
            points,
            (cell / 5).max(3),
            (cell / 8).max(2),
            color.stroke_width(3),
        ))?;
    }
    if map.start < n {
        let c = cell_center(map, grid, cell, map.start);
        root.draw(&Circle::new(c, cell * 3 / 8, START.filled()))?;
        root.draw(&Text::new(
            "S",
            c,
            text(f64::from(cell) * 0.5, WHITE, HPos::Center, VPos::Center),
        ))?;
    }
    if map.goal < n {
        let c = cell_center(map, grid, cell, map.goal);
        let r = f64::from(cell) * 0.45;
        root.draw(&Polygon::new(star(c, r), GOAL.filled()))?;
        let mut outline = star(c, r);
        outline.push(outline[0]);
        root.draw(&PathElement::new(outline, INK.stroke_width(1)))?;
    }
    Ok(())
}

/// One policy's heatmap; obstacles outlined, the goal marked with a star's
/// outline, the percentage written in each visited cell when cells are
/// large enough.
fn draw_heat_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &MapFigure,
    name: &str,
    freq: &[f64],
    max: f64,
    origin: (i32, i32),
    cell: i32,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let grid = panel_frame(root, map, name, origin, cell)?;
    let n = map.width * map.height;
    for (c, &f) in freq.iter().enumerate().take(n) {
        root.draw(&Rectangle::new(
            cell_rect(map, grid, cell, c),
            heat(f / max).filled(),
        ))?;
    }
    grid_lines(root, map, grid, cell)?;
    for &o in map.obstacles.iter().filter(|&&o| o < n) {
        let [(x0, y0), (x1, y1)] = cell_rect(map, grid, cell, o);
        root.draw(&Rectangle::new(
            [(x0 + 2, y0 + 2), (x1 - 2, y1 - 2)],
            OBSTACLE.stroke_width(3),
        ))?;
    }
    if map.goal < n {
        // A small star in the goal cell's top-right corner, clear of the
        // number.
        let [(_, y0), (x1, _)] = cell_rect(map, grid, cell, map.goal);
        let r = f64::from(cell) * 0.2;
        let c = (x1 - (r * 1.1) as i32 - 1, y0 + (r * 1.1) as i32 + 1);
        root.draw(&Polygon::new(star(c, r), GOAL.filled()))?;
        let mut outline = star(c, r);
        outline.push(outline[0]);
        root.draw(&PathElement::new(outline, INK.stroke_width(1)))?;
    }
    if cell >= 30 {
        for (c, &f) in freq.iter().enumerate().take(n) {
            if f <= 0.0 {
                continue;
            }
            let pct = 100.0 * f;
            let label = if pct >= 9.95 {
                format!("{pct:.0}")
            } else if pct >= 0.05 {
                format!("{pct:.1}")
            } else {
                "<.1".to_owned()
            };
            let center = cell_center(map, grid, cell, c);
            let color = text_on(heat(f / max));
            root.draw(&Text::new(
                label,
                center,
                text(f64::from(cell) * 0.34, color, HPos::Center, VPos::Center),
            ))?;
        }
    }
    Ok(())
}

/// The shared colour scale, 0 to `max` (a fraction), in percent.
fn draw_color_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, top): (i32, i32),
    height: i32,
    max: f64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let width = 22;
    let steps = height.max(1);
    for k in 0..steps {
        let y = top + height - 1 - k;
        let v = f64::from(k) / f64::from(steps - 1).max(1.0);
        root.draw(&Rectangle::new(
            [(x, y), (x + width, y + 1)],
            heat(v).filled(),
        ))?;
    }
    root.draw(&Rectangle::new(
        [(x, top), (x + width, top + height)],
        INK.stroke_width(1),
    ))?;
    let max_pct = 100.0 * max;
    let tick = nice_step(max_pct / 5.0);
    let decimals = if tick >= 1.0 {
        0
    } else {
        (-tick.log10().floor()) as usize
    };
    let mut v = 0.0;
    while v <= max_pct * (1.0 + 1e-9) {
        let y = top + height - (f64::from(height) * v / max_pct).round() as i32;
        root.draw(&PathElement::new(
            vec![(x + width, y), (x + width + 5, y)],
            INK.stroke_width(1),
        ))?;
        root.draw(&Text::new(
            format!("{v:.decimals$}%"),
            (x + width + 8, y),
            text(13.0, INK, HPos::Left, VPos::Center),
        ))?;
        v += tick;
    }
    root.draw(&Text::new(
        "share of steps",
        (x - 4, top - 18),
        text(13.0, MUTED, HPos::Left, VPos::Center),
    ))?;
    Ok(())
}

/// What the map's symbols mean and which UAVs patrol each ring.
fn draw_map_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &MapFigure,
    (x, top): (i32, i32),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let label = text(14.0, INK, HPos::Left, VPos::Center);
    let mut y = top + LEGEND_LINE / 2;
    let mut cx = x;
    root.draw(&Rectangle::new(
        [(cx, y - 8), (cx + 16, y + 8)],
        OBSTACLE.filled(),
    ))?;
    root.draw(&Text::new("obstacle", (cx + 22, y), label.clone()))?;
    cx += 110;
    root.draw(&Polygon::new(star((cx + 8, y), 10.0), GOAL.filled()))?;
    root.draw(&Text::new("goal", (cx + 22, y), label.clone()))?;
    cx += 80;
    root.draw(&Circle::new((cx + 8, y), 8, START.filled()))?;
    root.draw(&Text::new("start", (cx + 22, y), label.clone()))?;
    cx += 90;
    root.draw(&Text::new(
        "(row 0 at the bottom, cell = width \u{d7} row + column)",
        (cx, y),
        text(14.0, MUTED, HPos::Left, VPos::Center),
    ))?;
    y += LEGEND_LINE;
    root.draw(&Text::new(
        "Heatmaps: share of all steps (all runs of the policy) spent in each cell, in percent; \
         obstacle cells outlined.",
        (x, y),
        label.clone(),
    ))?;
    y += LEGEND_LINE;
    root.draw(&Text::new(
        "UAV patrol rings (dashed; each UAV moves one cell per step along its ring):",
        (x, y),
        label.clone(),
    ))?;
    for (i, ring) in map.rings.iter().enumerate() {
        y += LEGEND_LINE;
        root.draw(&DashedPathElement::new(
            vec![(x + 10, y), (x + 44, y)],
            6,
            4,
            ring_color(i).stroke_width(3),
        ))?;
        let uavs = map.ring_uavs.get(i).map(Vec::as_slice).unwrap_or(&[]);
        let ids = match uavs {
            [] => "no UAV".to_owned(),
            [one] => format!("UAV {one}"),
            many => format!("UAVs {}", id_ranges(many)),
        };
        root.draw(&Text::new(
            match ring.as_slice() {
                [cell] => format!("hovering over cell {cell}: {ids}"),
                _ => format!("ring {} ({} cells): {ids}", i + 1, ring.len()),
            },
            (x + 52, y),
            label.clone(),
        ))?;
    }
    Ok(())
}

/// Ids as comma-separated runs: `[0, 1, 2, 3, 7]` is "0\u{2013}3, 7".
fn id_ranges(ids: &[u32]) -> String {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(match j - i {
            0 => sorted[i].to_string(),
            1 => format!("{}, {}", sorted[i], sorted[j]),
            _ => format!("{}\u{2013}{}", sorted[i], sorted[j]),
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// The smallest of 1, 2, 2.5, 5 times a power of ten that is at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * p)
}

// ---------------------------------------------------------------- Fig. 3

/// Fig. 3: mean discounted return per policy, ±1 SE.
struct ReturnsFigure<'a, 'b>(&'a Figures<'b>);

/// Decimals that show a value with standard error `se` to about two
/// significant digits of the error.
fn decimals_for(se: f64) -> usize {
    if se.is_finite() && se > 0.0 {
        (1.0 - se.log10().floor()).clamp(1.0, 5.0) as usize
    } else {
        2
    }
}

impl Figure for ReturnsFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let n = self.0.policies.len().max(1) as u32;
        ((260 + 150 * n).max(900), 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let figures = self.0;
        let policies = figures.policies;
        root.fill(&WHITE)?;
        let top = header(
            root,
            "Fig. 3: mean discounted return per policy (\u{b1}1 standard error)",
            &figures.caption,
        )?;
        let area = root.margin(top, 10, 10, 30);

        let finite = |v: f64| v.is_finite().then_some(v);
        let se = |p: &PolicyFigure| finite(p.se_return).unwrap_or(0.0).abs();
        let lo = policies
            .iter()
            .filter_map(|p| finite(p.mean_return).map(|m| m - se(p)))
            .fold(f64::INFINITY, f64::min);
        let hi = policies
            .iter()
            .filter_map(|p| finite(p.mean_return).map(|m| m + se(p)))
            .fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        let span = (hi - lo).max(hi.abs().max(lo.abs()) * 0.05).max(1e-6);
        // Room above for the value labels.
        let (y0, y1) = (lo - 0.12 * span, hi + 0.22 * span);
        let n = policies.len().max(1);

        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, y0..y1)?;
        let names: Vec<&str> = policies.iter().map(|p| p.name.as_str()).collect();
        let x_fmt = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                names
                    .get(i as usize)
                    .map(|s| s.to_string())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&x_fmt)
            .y_labels(8)
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .label_style(font(16.0).color(&INK))
            .axis_desc_style(font(17.0).color(&INK))
            .x_desc("policy")
            .y_desc("mean discounted return")
            .draw()?;

        if y0 < 0.0 && y1 > 0.0 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
                MUTED.stroke_width(1),
            )))?;
        }
        for (i, p) in policies.iter().enumerate() {
            let Some(mean) = finite(p.mean_return) else {
                continue;
            };
            let (x, s) = (i as f64, se(p));
            let color = policy_color(i);
            let style = color.stroke_width(3);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, mean - s), (x, mean + s)],
                style,
            )))?;
            for end in [mean - s, mean + s] {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((x, end)) + PathElement::new(vec![(-14, 0), (14, 0)], style),
                ))?;
            }
            chart.draw_series(std::iter::once(Circle::new((x, mean), 7, color.filled())))?;
            let d = decimals_for(s);
            chart.draw_series(std::iter::once(
                EmptyElement::at((x, mean + s))
                    + Text::new(
                        format!("{mean:.d$} \u{b1} {s:.d$}"),
                        (0, -14),
                        text(16.0, INK, HPos::Center, VPos::Bottom),
                    ),
            ))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- entropy

/// Mean belief entropy against the step, one line per policy.
struct EntropyFigure<'a, 'b>(&'a Figures<'b>);

impl Figure for EntropyFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        (1000, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let figures = self.0;
        let policies = figures.policies;
        root.fill(&WHITE)?;
        let top = header(root, "Mean belief entropy over time", &figures.caption)?;
        let area = root.margin(top, 10, 10, 30);

        let t_max = policies
            .iter()
            .map(|p| p.entropy.len())
            .max()
            .unwrap_or(0)
            .saturating_sub(1)
            .max(1);
        let h_max = policies
            .iter()
            .flat_map(|p| p.entropy.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        let y1 = if h_max > 0.0 { h_max * 1.08 } else { 1.0 };

        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_max as f64, 0.0..y1)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(font(16.0).color(&INK))
            .axis_desc_style(font(17.0).color(&INK))
            .x_desc("step t (mean over the runs still going at t)")
            .y_desc("mean belief entropy (nats)")
            .draw()?;

        for (i, p) in policies.iter().enumerate() {
            let color = policy_color(i);
            let points: Vec<(f64, f64)> = p
                .entropy
                .iter()
                .enumerate()
                .filter(|(_, h)| h.is_finite())
                .map(|(t, &h)| (t as f64, h))
                .collect();
            let line = color.stroke_width(3);
            let anno = chart
                .draw_series(LineSeries::new(points.clone(), line))?
                .label(p.name.clone());
            // A marker every fifth step tells the lines apart without colour:
            // circle, triangle, cross, square, repeating.
            let icon = move |(x, y)| {
                EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (30, 0)], line)
            };
            match i % 4 {
                0 => anno.legend(move |c| icon(c) + Circle::new((15, 0), 5, color.filled())),
                1 => {
                    anno.legend(move |c| icon(c) + TriangleMarker::new((15, 0), 7, color.filled()))
                }
                2 => anno.legend(move |c| icon(c) + Cross::new((15, 0), 5, color.stroke_width(3))),
                _ => anno
                    .legend(move |c| icon(c) + Rectangle::new([(10, -5), (20, 5)], color.filled())),
            };
            let marks = points
                .into_iter()
                .filter(|(t, _)| (*t as usize).is_multiple_of(5));
            match i % 4 {
                0 => chart.draw_series(marks.map(|c| Circle::new(c, 5, color.filled())))?,
                1 => chart.draw_series(marks.map(|c| TriangleMarker::new(c, 7, color.filled())))?,
                2 => chart.draw_series(marks.map(|c| Cross::new(c, 5, color.stroke_width(3))))?,
                _ => chart.draw_series(marks.map(|c| {
                    EmptyElement::at(c) + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                }))?,
            };
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .margin(12)
            .legend_area_size(40)
            .label_font(font(16.0).color(&INK))
            .background_style(WHITE.mix(0.9))
            .border_style(MUTED)
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::grid::GridWorld;
    use shared::scenario::{Patrol, Scenario};

    /// The paper's map with its rings, and five policies' synthetic results.
    fn synthetic() -> (MapFigure, Vec<PolicyFigure>) {
        let scenario = Scenario::paper();
        let world = GridWorld::new(&scenario).expect("the paper's scenario builds");
        let n = world.n_cells();
        let map = MapFigure {
            width: world.width(),
            height: world.height(),
            obstacles: (0..n).filter(|&c| world.is_obstacle(c)).collect(),
            goal: world.goal(),
            start: world.start(),
            rings: scenario.rings.iter().map(|r| r.cells.clone()).collect(),
            ring_uavs: scenario
                .rings
                .iter()
                .map(|r| {
                    scenario
                        .uavs
                        .iter()
                        .filter(
                            |u| matches!(&u.patrol, Patrol::Ring { ring, .. } if *ring == r.name),
                        )
                        .map(|u| u.id)
                        .collect()
                })
                .collect(),
        };
        let names = ["none", "random-1", "random-2", "greedy-1", "greedy-2"];
        let policies = names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                // Visits concentrated along the diagonal, more so for later
                // policies; some on obstacles.
                let visits = (0..n)
                    .map(|c| {
                        let (row, col) = ((c / map.width) as f64, (c % map.width) as f64);
                        let off = (row - col).abs();
                        let base = 400.0 * (-(off * off) * (0.2 + 0.3 * i as f64)).exp();
                        let noise = ((c * 37 + i * 11) % 17) as f64;
                        (base + noise * (5 - i) as f64) as u64
                    })
                    .collect();
                let entropy = (0..=40)
                    .map(|t| 4.1 * (-(t as f64) / (6.0 + 3.0 * (4 - i) as f64)).exp() + 0.3)
                    .collect();
                PolicyFigure {
                    name: (*name).to_owned(),
                    visits,
                    mean_return: -2.5 + 0.9 * i as f64,
                    se_return: 0.15 + 0.02 * i as f64,
                    entropy,
                }
            })
            .collect();
        (map, policies)
    }

    /// Width and height from a PNG's IHDR chunk.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
        (be(16), be(20))
    }

    #[test]
    fn writes_all_six_files() {
        let (map, policies) = synthetic();
        let figures = Figures {
            caption: "paper scenario, seed 1, 50 runs per policy (synthetic test data)".to_owned(),
            map: &map,
            policies: &policies,
        };
        let dir = std::env::temp_dir().join(format!(
            "orchestrator-plots-test-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0)
        ));
        std::fs::create_dir_all(&dir).expect("create the temp dir");
        let written = write_all(&figures, &dir).expect("figures are written");
        assert_eq!(written.len(), 6);
        let sizes = [
            ("fig2_visits", VisitsFigure(&figures).size()),
            ("fig3_returns", ReturnsFigure(&figures).size()),
            ("entropy", EntropyFigure(&figures).size()),
        ];
        for (stem, size) in sizes {
            let png = std::fs::read(dir.join(format!("{stem}.png"))).expect("png exists");
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png signature");
            assert_eq!(png_size(&png), size, "{stem}.png size");
            let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).expect("svg exists");
            assert!(svg.contains("<svg"), "{stem}.svg is SVG");
            assert!(written.contains(&dir.join(format!("{stem}.png"))));
            assert!(written.contains(&dir.join(format!("{stem}.svg"))));
        }
        if std::env::var_os("KEEP_PLOTS").is_some() {
            eprintln!("figures kept in {}", dir.display());
        } else {
            std::fs::remove_dir_all(&dir).expect("remove the temp dir");
        }
    }

    #[test]
    fn degenerate_inputs_still_draw() {
        let (mut map, mut policies) = synthetic();
        map.rings.push(vec![27]);
        map.ring_uavs.push(vec![12]);
        policies.truncate(2);
        policies[0].visits = vec![0; 3];
        policies[0].entropy.clear();
        policies[0].mean_return = f64::NAN;
        policies[1].se_return = 0.0;
        policies[1].entropy = vec![0.0];
        let dir =
            std::env::temp_dir().join(format!("orchestrator-plots-edge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create the temp dir");
        for policies in [&policies[..], &[]] {
            let figures = Figures {
                caption: String::new(),
                map: &map,
                policies,
            };
            write_all(&figures, &dir).expect("degenerate figures are written");
        }
        if std::env::var_os("KEEP_PLOTS").is_none() {
            std::fs::remove_dir_all(&dir).expect("remove the temp dir");
        }
    }

    #[test]
    fn heat_scale_ends_and_clamps() {
        assert_eq!(heat(0.0), RGBColor(255, 255, 255));
        assert_eq!(heat(1.0), HEAT_STOPS[5].1);
        assert_eq!(heat(2.0), heat(1.0));
        assert_eq!(heat(f64::NAN), heat(0.0));
        assert_eq!(nice_step(1.3), 2.0);
        assert_eq!(nice_step(0.21), 0.25);
        assert_eq!(id_ranges(&[3, 0, 1, 2, 7, 9, 10]), "0\u{2013}3, 7, 9, 10");
    }
}
