//! The experiment's figures, PNG and SVG, drawn with plotters and the
//! embedded DejaVu Sans (no system fonts or libraries needed).
//!
//! Interface fixed by the experiment (`super`); the drawing is filled in
//! here. Every figure is drawn by one generic function on any plotters
//! backend: once into an RGB buffer (encoded with `png`), once into SVG text.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontDesc, FontFamily, FontStyle};

mod entropy;
mod returns;
mod visits;

use entropy::EntropyFigure;
use returns::ReturnsFigure;
use visits::VisitsFigure;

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
    /// The grid's map (`None`: a model file's study, which has no map and
    /// no Fig. 2).
    pub map: Option<&'a MapFigure>,
    pub policies: &'a [PolicyFigure],
}

/// Writes `fig2_visits`, `fig3_returns` and `entropy`, each as `.png` and
/// `.svg`, into `dir` (which exists), and returns the paths written.
pub fn write_all(figures: &Figures<'_>, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    ensure_font()?;
    let mut written = Vec::with_capacity(6);
    if let Some(map) = figures.map {
        written.extend(write_figure(
            &VisitsFigure(figures, map),
            dir,
            "fig2_visits",
        )?);
    }
    written.extend(write_figure(&ReturnsFigure(figures), dir, "fig3_returns")?);
    written.extend(write_figure(&EntropyFigure(figures), dir, "entropy")?);
    Ok(written)
}

/// The family name the embedded font is registered under.
const FONT: &str = "DejaVu Sans";
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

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
    shared::files::write_replacing(&svg_path, svg.as_bytes())?;
    Ok([png_path, svg_path])
}

/// Encodes an 8-bit RGB buffer as a PNG file.
/// Whole or not at all (`shared::files`).
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // fdeflate's PNG-tuned level: a few times faster than the default on
    // these flat-coloured charts, the files barely larger; drawn after the
    // blocks, so their time is the study's.
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(shared::files::write_replacing(path, &bytes)?)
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

#[cfg(test)]
mod tests {
    use super::visits::{id_ranges, nice_step};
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
            map: Some(&map),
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
            ("fig2_visits", VisitsFigure(&figures, &map).size()),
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
                map: Some(&map),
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
