//! The paper's 8 x 8 navigation POMDP, built directly from the rules of
//! `scenario.md` ("Map", "Motion", "The robot's own sensor"), independently of
//! `shared::grid`. Used by the PBVI tests and bench to cross-check.

use shared::pomdp::{Pomdp, PomdpBuilder};

const SIDE: usize = 8;
const OBSTACLES: [usize; 10] = [4, 10, 14, 21, 25, 35, 39, 52, 57, 62];
const GOAL: usize = 63;

/// The in-grid cell one step from `cell` in direction `a` (0 up, 1 right,
/// 2 down, 3 left), if any.
fn step(cell: usize, a: usize) -> Option<usize> {
    let (row, col) = (cell / SIDE, cell % SIDE);
    match a {
        0 if row + 1 < SIDE => Some(cell + SIDE),
        1 if col + 1 < SIDE => Some(cell + 1),
        2 if row > 0 => Some(cell - SIDE),
        3 if col > 0 => Some(cell - 1),
        _ => None,
    }
}

/// The paper's POMDP: 64 cells, actions up/right/down/left/stop, 64
/// observations (a reported cell), gamma 0.95.
pub fn paper_grid() -> Pomdp {
    let n = SIDE * SIDE;
    let mut m = PomdpBuilder::new(n, 5, n);
    for s in 0..n {
        let r = if s == GOAL {
            10.0
        } else if OBSTACLES.contains(&s) {
            -5.0
        } else {
            -1.0
        };
        for a in 0..5 {
            m.reward(s, a, r);
            match (a < 4).then(|| step(s, a)).flatten() {
                None => {
                    m.transition(s, a, s, 1.0);
                }
                Some(intended) => {
                    m.transition(s, a, intended, 0.7);
                    let others: Vec<usize> = (0..4)
                        .filter(|&d| d != a)
                        .filter_map(|d| step(s, d))
                        .collect();
                    for &o in &others {
                        m.transition(s, a, o, 0.3 / others.len() as f64);
                    }
                }
            }
        }
        let (row, col) = ((s / SIDE) as i64, (s % SIDE) as i64);
        let neighbours: Vec<usize> = (-1..=1)
            .flat_map(|dr| (-1..=1).map(move |dc| (row + dr, col + dc)))
            .filter(|&(r, c)| (r, c) != (row, col))
            .filter(|&(r, c)| (0..SIDE as i64).contains(&r) && (0..SIDE as i64).contains(&c))
            .map(|(r, c)| (r as usize) * SIDE + c as usize)
            .collect();
        for o in 0..n {
            let p = if o == s {
                0.5
            } else if neighbours.contains(&o) {
                0.4 / neighbours.len() as f64
            } else {
                0.1 / (n - 1 - neighbours.len()) as f64
            };
            m.observation_all_actions(s, o, p);
        }
    }
    m.gamma(0.95);
    m.build().expect("the paper's grid is a valid POMDP")
}
