//! The live terminal view of a paced run (`orchestrator run --watch`): the
//! grid, the robot's true cell, its belief as shading, the UAVs and their
//! views, the ones asked this step and the budget spent.
//!
//! Pure rendering: [`render`] turns a [`Frame`] into text; the run loop
//! prints it (after [`clear_and_home`]).
//!
//! Each cell is two lines of six characters, row 0 at the bottom:
//!
//! ```text
//! [R# 3]   line 1: R robot (true cell), # obstacle, G goal, UAV id (centre)
//! [!42%]   line 2: belief in percent (and its shading); ! = a reported cell
//! ```
//!
//! `[` `]` frame the cells seen by the UAVs asked this step. With colour
//! (ANSI 256, styles rendered by `anstyle`), the belief shades both lines
//! grey (blue inside an asked UAV's view), the robot's line is red, asked
//! UAVs' ids yellow, others cyan. The status panel, right of the grid, is
//! plain text.

use std::fmt::Write as _;

use anstyle::{Ansi256Color, Reset, Style};

/// One UAV as the view shows it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UavFrame {
    pub id: u32,
    /// Its centre cell at this step.
    pub center: usize,
    /// The cells it sees from there.
    pub view: Vec<usize>,
    /// Asked (and granted) this step.
    pub asked: bool,
    /// The cell it reported, if it was asked and answered.
    pub reading: Option<usize>,
}

/// Everything one picture of the run shows. Cells are `width * row + col`,
/// row 0 at the bottom.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub episode: u64,
    /// The step.
    pub t: u64,
    /// The episode's horizon (for "step t / horizon"; 0 to leave it out).
    pub horizon: u64,
    /// The action taken at this step (`None` before the first).
    pub action: Option<String>,
    /// The robot's true cell.
    pub true_cell: usize,
    pub width: usize,
    pub height: usize,
    pub obstacles: Vec<usize>,
    pub goal: usize,
    /// The robot's belief to shade, one probability per cell (e.g. from
    /// the robot's `BeliefSnapshot`).
    pub belief: Vec<f64>,
    pub uavs: Vec<UavFrame>,
    /// The per-step communication budget.
    pub budget: f64,
    /// The cost charged this step.
    pub spent: f64,
    /// The discounted return of the episode so far.
    pub return_so_far: f64,
    /// The belief's entropy, nats.
    pub entropy: f64,
}

/// The view's only escapes that are not styles (`anstyle` has colours and
/// effects, no cursor movement or erasing), from ECMA-48: ED 2 (erase the
/// whole screen), then CUP (the cursor to the top left).
const CLEAR_AND_HOME: &str = "\x1b[2J\x1b[H";

/// Clears the terminal and moves the cursor to the top left.
pub fn clear_and_home() -> &'static str {
    CLEAR_AND_HOME
}

/// Cell width in characters (two brackets around four).
const CELL_W: usize = 6;

/// Per-cell facts gathered once per frame.
#[derive(Clone, Copy, Default)]
struct CellInfo {
    obstacle: bool,
    /// The UAV centred here, preferring one asked (lowest id first).
    uav: Option<(u32, bool)>,
    /// More than one UAV centred here.
    crowded: bool,
    in_asked_view: bool,
    reported: bool,
}

const ROBOT_BG: u8 = 160;
const TEXT_FG: u8 = 255;
const OBSTACLE_FG: u8 = 208;
const GOAL_FG: u8 = 46;
const VIEW_FG: u8 = 226;
const UAV_FG: u8 = 51;
const REPORT_FG: u8 = 201;

/// A cell's style: 256-colour foreground and background, bold or not.
fn cell_style(fg: u8, bg: u8, bold: bool) -> Style {
    let style = Style::new()
        .fg_color(Some(Ansi256Color(fg).into()))
        .bg_color(Some(Ansi256Color(bg).into()));
    if bold { style.bold() } else { style }
}

/// One line of text with styles, writing an escape only when the style
/// changes (none at all when `color` is false).
struct Line {
    text: String,
    color: bool,
    current: Option<Style>,
}

impl Line {
    fn new(color: bool, capacity: usize) -> Line {
        Line {
            text: String::with_capacity(capacity),
            color,
            current: None,
        }
    }

    /// Appends `text` in `style`.
    fn paint(&mut self, style: Style, text: &str) {
        // Blanks show only their background: keep the current style if it
        // has the same one.
        let blank = text.bytes().all(|b| b == b' ');
        if blank
            && self
                .current
                .is_some_and(|c| c.get_bg_color() == style.get_bg_color())
        {
            self.text.push_str(text);
            return;
        }
        if self.color && self.current != Some(style) {
            // The old style's reset, then the new one.
            if let Some(current) = self.current {
                let _ = write!(self.text, "{}", current.render_reset());
            }
            let _ = write!(self.text, "{}", style.render());
            self.current = Some(style);
        }
        self.text.push_str(text);
    }

    /// Appends unstyled text.
    fn plain(&mut self, text: &str) {
        if self.color && self.current.is_some() {
            let _ = write!(self.text, "{}", Reset.render());
            self.current = None;
        }
        self.text.push_str(text);
    }

    /// The text, styles reset at its end.
    fn finish(mut self) -> String {
        self.plain("");
        self.text
    }
}

/// Blues of increasing brightness: the shading inside an asked UAV's view.
const VIEW_RAMP: [u8; 7] = [17, 18, 19, 20, 26, 32, 38];

/// The background that shades belief `p`: grey (232 dark to 247, where light
/// text stays readable), or blue inside an asked UAV's view. Square root, so
/// that a spread-out belief still shows.
fn belief_shade(p: f64, in_view: bool) -> u8 {
    let level = if p.is_finite() {
        p.clamp(0.0, 1.0).sqrt()
    } else {
        0.0
    };
    if in_view {
        VIEW_RAMP[(level * (VIEW_RAMP.len() - 1) as f64).round() as usize]
    } else {
        232 + (level * 15.0).round() as u8
    }
}

/// The belief in percent, three characters.
fn percent(p: f64) -> String {
    if !p.is_finite() || p <= 0.0 {
        "   ".to_owned()
    } else if p >= 0.995 {
        "100".to_owned()
    } else if p >= 0.005 {
        format!("{:>2}%", (p * 100.0).round() as u32)
    } else {
        "  .".to_owned()
    }
}

/// `cell` as "27 (r3 c3)".
fn cell_name(frame: &Frame, cell: usize) -> String {
    let w = frame.width.max(1);
    format!("{cell} (r{} c{})", cell / w, cell % w)
}

/// Draws `frame`: the grid with the status panel to its right, lines ending
/// in `\n`. `color` uses ANSI 256-colour escapes; without it the text is plain
/// ASCII. About `(6 w + 50) × max(2 h + 1, 13 + asked UAVs)` characters.
pub fn render(frame: &Frame, color: bool) -> String {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    let mut cells = vec![CellInfo::default(); n];
    for &o in &frame.obstacles {
        if let Some(c) = cells.get_mut(o) {
            c.obstacle = true;
        }
    }
    let mut uavs: Vec<&UavFrame> = frame.uavs.iter().collect();
    uavs.sort_by_key(|u| (!u.asked, u.id));
    for u in &uavs {
        if let Some(c) = cells.get_mut(u.center) {
            match c.uav {
                None => c.uav = Some((u.id, u.asked)),
                Some(_) => c.crowded = true,
            }
        }
        if u.asked {
            for &v in &u.view {
                if let Some(c) = cells.get_mut(v) {
                    c.in_asked_view = true;
                }
            }
            if let Some(c) = u.reading.and_then(|r| cells.get_mut(r)) {
                c.reported = true;
            }
        }
    }

    let grid = grid_lines(frame, &cells, color);
    let panel = panel_lines(frame, &uavs);
    let grid_w = 4 + CELL_W * w;
    let mut out = String::with_capacity((grid_w + 60) * (grid.len().max(panel.len()) + 1) * 2);
    for i in 0..grid.len().max(panel.len()) {
        match grid.get(i) {
            Some(line) => out.push_str(line),
            None => out.push_str(&" ".repeat(grid_w)),
        }
        if let Some(p) = panel.get(i) {
            out.push_str("   ");
            out.push_str(p);
        }
        out.push('\n');
    }
    out
}

/// The grid's lines (column numbers on top, row numbers on the left), each
/// `4 + CELL_W * width` characters wide.
// Long: the grid drawn row by row, each cell's glyph and colour in place.
fn grid_lines(frame: &Frame, cells: &[CellInfo], color: bool) -> Vec<String> {
    let (w, h) = (frame.width, frame.height);
    let mut lines = Vec::with_capacity(2 * h + 1);
    let mut head = String::from("    ");
    for col in 0..w {
        let _ = write!(head, "{col:^CELL_W$}");
    }
    lines.push(head);
    let capacity = 4 + CELL_W * w * if color { 8 } else { 1 };
    for row in (0..h).rev() {
        let mut top = Line::new(color, capacity);
        let mut bottom = Line::new(color, capacity);
        top.plain(&format!("{row:>3} "));
        bottom.plain("    ");
        for col in 0..w {
            let cell = row * w + col;
            let info = cells.get(cell).copied().unwrap_or_default();
            let robot = cell == frame.true_cell;
            let goal = cell == frame.goal;
            let p = frame.belief.get(cell).copied().unwrap_or(0.0);
            let shade = belief_shade(p, info.in_asked_view);
            let (terrain, terrain_fg) = if info.obstacle {
                ('#', OBSTACLE_FG)
            } else if goal {
                ('G', GOAL_FG)
            } else {
                (' ', TEXT_FG)
            };
            let (open, close) = if info.in_asked_view {
                ("[", "]")
            } else {
                (" ", " ")
            };

            // Line 1: robot and terrain, then the UAV id; the robot's cell
            // on red.
            let top_bg = if robot { ROBOT_BG } else { shade };
            top.paint(cell_style(VIEW_FG, top_bg, true), open);
            if robot {
                top.paint(cell_style(TEXT_FG, top_bg, true), "R");
            } else {
                let mut glyph = [0u8; 4];
                top.paint(
                    cell_style(terrain_fg, top_bg, true),
                    terrain.encode_utf8(&mut glyph),
                );
            }
            let mut glyph = [0u8; 4];
            top.paint(
                cell_style(terrain_fg, top_bg, true),
                terrain.encode_utf8(&mut glyph),
            );
            match info.uav {
                Some((id, asked)) => {
                    let id = if info.crowded && id < 10 {
                        format!("{id}+")
                    } else {
                        format!("{id:>2}")
                    };
                    let fg = if asked { VIEW_FG } else { UAV_FG };
                    top.paint(cell_style(fg, top_bg, true), &id);
                }
                None => {
                    let pair: String = [terrain, terrain].iter().collect();
                    top.paint(cell_style(terrain_fg, top_bg, true), &pair);
                }
            }
            top.paint(cell_style(VIEW_FG, top_bg, true), close);

            // Line 2: the reported-cell mark and the belief.
            bottom.paint(cell_style(VIEW_FG, shade, true), open);
            let mark = if info.reported { "!" } else { " " };
            bottom.paint(cell_style(REPORT_FG, shade, true), mark);
            bottom.paint(cell_style(TEXT_FG, shade, false), &percent(p));
            bottom.paint(cell_style(VIEW_FG, shade, true), close);
        }
        lines.push(top.finish());
        lines.push(bottom.finish());
    }
    lines
}

/// The status panel's lines (plain text).
fn panel_lines(frame: &Frame, uavs: &[&UavFrame]) -> Vec<String> {
    let mut lines = Vec::with_capacity(16);
    let step = if frame.horizon > 0 {
        format!("step {} / {}", frame.t, frame.horizon)
    } else {
        format!("step {}", frame.t)
    };
    lines.push(format!("episode {}   {step}", frame.episode));
    let action = frame.action.as_deref().unwrap_or("-");
    lines.push(format!("action   {action}"));
    let at_goal = if frame.true_cell == frame.goal {
        "  GOAL"
    } else if frame.obstacles.contains(&frame.true_cell) {
        "  on an obstacle"
    } else {
        ""
    };
    lines.push(format!(
        "robot    {}{at_goal}",
        cell_name(frame, frame.true_cell)
    ));
    let believed = frame
        .belief
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_finite())
        .fold(None, |best: Option<(usize, f64)>, (c, &p)| match best {
            Some((_, q)) if q >= p => best,
            _ => Some((c, p)),
        });
    if let Some((c, p)) = believed {
        let there = frame.belief.get(frame.true_cell).copied().unwrap_or(0.0);
        lines.push(format!(
            "belief   likeliest {} {:.0}%, true cell {:.0}%",
            cell_name(frame, c),
            100.0 * p,
            100.0 * there
        ));
    }
    lines.push(if frame.entropy.is_finite() {
        format!("entropy  {:.3} nats", frame.entropy)
    } else {
        "entropy  -".to_owned()
    });
    lines.push(format!(
        "budget   {:.2} of {:.2} spent this step",
        frame.spent, frame.budget
    ));
    lines.push(format!(
        "return   {:.3} (discounted, so far)",
        frame.return_so_far
    ));
    let asked: Vec<&&UavFrame> = uavs.iter().filter(|u| u.asked).collect();
    lines.push(format!("UAVs     {}, asked {}", uavs.len(), asked.len()));
    for u in asked {
        let sees = if u.view.contains(&frame.true_cell) {
            "robot in view"
        } else {
            "robot not in view"
        };
        let reading = match u.reading {
            Some(r) => format!("says {}", cell_name(frame, r)),
            None => "no reading".to_owned(),
        };
        lines.push(format!(
            "  UAV {:>2} at {:>3}: {reading} ({sees})",
            u.id, u.center
        ));
    }
    lines.push(String::new());
    lines.push("R robot's true cell   # obstacle   G goal".to_owned());
    lines.push("7 UAV 7's centre   [ ] an asked UAV's view".to_owned());
    lines.push("! the cell an asked UAV reported".to_owned());
    lines.push("lower line: belief in %, brighter = likelier".to_owned());
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 × 3 map: robot at (r0 c0), goal top right, an obstacle in the
    /// middle, UAV 7 asked over the top-left corner, UAV 2 idle.
    fn small() -> Frame {
        let mut belief = vec![0.0; 9];
        belief[0] = 0.6;
        belief[1] = 0.4;
        Frame {
            episode: 2,
            t: 5,
            horizon: 40,
            action: Some("up".to_string()),
            true_cell: 0,
            width: 3,
            height: 3,
            obstacles: vec![4],
            goal: 8,
            belief,
            uavs: vec![
                UavFrame {
                    id: 7,
                    center: 6,
                    view: vec![3, 6],
                    asked: true,
                    reading: Some(3),
                },
                UavFrame {
                    id: 2,
                    center: 5,
                    view: vec![2, 5],
                    asked: false,
                    reading: None,
                },
            ],
            budget: 2.0,
            spent: 1.0,
            return_so_far: -3.5,
            entropy: 0.673,
        }
    }

    #[test]
    fn plain_mode_has_markers_and_no_escapes() {
        let text = render(&small(), false);
        assert!(!text.contains('\x1b'), "{text}");
        assert!(text.is_ascii(), "{text}");
        for needle in [
            "R ",
            "##",
            "GG",
            " 7]",
            " 2",
            "60%",
            "40%",
            "[!",
            "episode 2",
            "step 5 / 40",
            "action   up",
            "1.00 of 2.00",
            "-3.500",
            "0.673",
            "UAV  7",
            "says 3 (r1 c0)",
            "robot not in view",
        ] {
            assert!(text.contains(needle), "missing {needle:?} in\n{text}");
        }
    }

    #[test]
    fn row_zero_is_drawn_last() {
        let text = render(&small(), false);
        let lines: Vec<&str> = text.lines().collect();
        let line_of = |needle: &str| {
            lines
                .iter()
                .position(|l| l.contains(needle))
                .unwrap_or_else(|| panic!("{needle:?} not drawn in\n{text}"))
        };
        // The goal (row 2) above the obstacle (row 1) above the robot (row 0).
        assert!(line_of("GG") < line_of("##"));
        assert!(line_of("##") < line_of("R "));
        assert!(lines[line_of("R ")].trim_start().starts_with('0'));
        // Header, then two lines per row.
        assert_eq!(
            lines[0].split_whitespace().collect::<Vec<_>>()[..3],
            ["0", "1", "2"]
        );
    }

    #[test]
    fn color_mode_shades_and_resets() {
        let text = render(&small(), true);
        assert!(text.contains(&format!("48;5;{ROBOT_BG}mR")), "{text:?}");
        assert!(text.contains(&format!("48;5;{}", belief_shade(0.6, false))));
        assert!(text.contains(&format!("48;5;{}", belief_shade(0.0, true))));
        let reset = Reset.render().to_string();
        for line in text.lines().skip(1).take(6) {
            assert!(line.contains(&reset), "{line:?}");
        }
        // The plain text is the coloured text without its escapes.
        let mut stripped = String::new();
        let mut chars = text.chars();
        while let Some(c) = chars.next() {
            if c == '\x1b' {
                chars.by_ref().find(|&c| c == 'm');
            } else {
                stripped.push(c);
            }
        }
        assert_eq!(stripped, render(&small(), false));
        assert_eq!(clear_and_home(), "\x1b[2J\x1b[H");
    }

    /// The paper's map at step 7 of an episode, UAVs 0 and 5 asked.
    fn paper_frame() -> Frame {
        use shared::grid::GridWorld;
        use shared::scenario::Scenario;
        let world = GridWorld::new(&Scenario::paper()).expect("the paper's scenario builds");
        let n = world.n_cells();
        let t = 7;
        let mut belief: Vec<f64> = (0..n)
            .map(|c| if c % 9 == 2 { 0.05 } else { 0.004 })
            .collect();
        belief[27] = 0.35;
        belief[19] = 0.12;
        let total: f64 = belief.iter().sum();
        belief.iter_mut().for_each(|p| *p /= total);
        let uavs = (0..world.uav_count())
            .map(|k| {
                let center = world.uav_position(k, t);
                let asked = k == 0 || k == 5;
                UavFrame {
                    id: world.uav_id(k),
                    center,
                    view: world.uav_view(center, world.uav_sensor(k).fov),
                    asked,
                    reading: asked.then_some(27),
                }
            })
            .collect();
        Frame {
            episode: 3,
            t: t as u64,
            horizon: 40,
            action: Some("right".to_string()),
            true_cell: 27,
            width: world.width(),
            height: world.height(),
            obstacles: (0..n).filter(|&c| world.is_obstacle(c)).collect(),
            goal: world.goal(),
            belief,
            uavs,
            budget: 2.0,
            spent: 2.0,
            return_so_far: -6.12,
            entropy: 2.31,
        }
    }

    #[test]
    fn paper_frame_has_one_line_pair_per_row() {
        let frame = paper_frame();
        let plain = render(&frame, false);
        if std::env::var_os("WATCH_SHOW").is_some() {
            println!("{plain}\n{}", render(&frame, true));
        }
        // Header and two lines per row, then the rest of the panel.
        let lines: Vec<&str> = plain.lines().collect();
        assert!(lines.len() > 2 * frame.height);
        for row in 0..frame.height {
            let line = lines[1 + 2 * (frame.height - 1 - row)];
            assert_eq!(line[..3].trim(), row.to_string(), "{line}");
        }
        assert!(plain.contains("R "));
    }

    #[test]
    fn odd_frames_do_not_panic() {
        let mut frame = small();
        frame.belief.truncate(2);
        frame.entropy = f64::NAN;
        frame.uavs[0].view.push(99);
        frame.uavs[0].reading = Some(1000);
        frame.uavs[1].center = 6;
        frame.obstacles.push(50);
        for color in [false, true] {
            let text = render(&frame, color);
            assert!(text.contains("entropy  -"));
        }
        let empty = render(&Frame::default(), false);
        assert!(empty.contains("episode 0"));
    }
}
