//! Fig. 2: the map and one visit heatmap per policy.

use super::*;

/// Fig. 2: the map and one visit heatmap per policy.
pub(super) struct VisitsFigure<'a, 'b>(pub(super) &'a Figures<'b>, pub(super) &'a MapFigure);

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
        let map = self.1;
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
        let map = self.1;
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
pub(super) fn id_ranges(ids: &[u32]) -> String {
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
pub(super) fn nice_step(raw: f64) -> f64 {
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
