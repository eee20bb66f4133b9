//! The grid world: the paper's model (motion, sensors, rewards), patrols, views and sources.

use super::*;
use crate::scenario::{Map, Uav};

const OBSTACLES: [usize; 10] = [4, 10, 14, 21, 25, 35, 39, 52, 57, 62];

fn paper() -> GridWorld {
    GridWorld::new(&Scenario::paper()).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// (row, col) of a cell of the 8 x 8 map, recomputed here.
fn rc(cell: usize) -> (i32, i32) {
    ((cell / 8) as i32, (cell % 8) as i32)
}

fn on_grid(r: i32, c: i32) -> Option<usize> {
    ((0..8).contains(&r) && (0..8).contains(&c)).then(|| (8 * r + c) as usize)
}

#[test]
fn actions() {
    assert_eq!(Action::ALL.map(|a| a.index()), [0, 1, 2, 3, 4]);
    assert_eq!(
        Action::ALL.map(|a| a.to_string()),
        ["up", "right", "down", "left", "stop"]
    );
    for a in Action::ALL {
        assert_eq!(Action::from_index(a.index()), Some(a));
    }
    assert_eq!(Action::from_index(5), None);
}

#[test]
fn the_paper_world_builds() {
    let w = paper();
    let m = w.pomdp();
    assert_eq!(
        (m.n_states(), m.n_actions(), m.n_observations()),
        (64, 5, 64)
    );
    assert!(m.observation_is_action_independent());
    assert_eq!(m.gamma(), 0.95);
    assert!(m.initial_belief().iter().all(|&p| p == 1.0 / 64.0));
    assert_eq!((w.width(), w.height(), w.n_cells()), (8, 8, 64));
    assert_eq!((w.goal(), w.start(), w.uav_count()), (63, 0, 12));
    assert_eq!(w.cell(2, 3), 19);
    assert_eq!(w.position(19), IVec2::new(3, 2));
    assert_eq!(w.cell_at(IVec2::new(3, 2)), Some(19));
    assert_eq!(w.cell_at(IVec2::new(8, 0)), None);
    assert_eq!(w.cell_at(IVec2::new(0, -1)), None);
}

#[test]
fn every_motion_row_follows_the_rule() {
    let w = paper();
    let m = w.pomdp();
    let deltas = [(1, 0), (0, 1), (-1, 0), (0, -1)]; // (drow, dcol): up, right, down, left
    for s in 0..64 {
        let (r, c) = rc(s);
        let inside = (1..7).contains(&r) && (1..7).contains(&c);
        let corner = (r == 0 || r == 7) && (c == 0 || c == 7);
        let slip = if inside {
            0.1
        } else if corner {
            0.3
        } else {
            0.15
        };
        for a in Action::ALL {
            let mut expected = vec![0.0; 64];
            let intended = deltas
                .get(a.index())
                .and_then(|&(dr, dc)| on_grid(r + dr, c + dc));
            match intended {
                None => expected[s] = 1.0,
                Some(target) => {
                    expected[target] = 0.7;
                    for (k, &(dr, dc)) in deltas.iter().enumerate() {
                        if let Some(other) = on_grid(r + dr, c + dc).filter(|_| k != a.index()) {
                            expected[other] = slip;
                        }
                    }
                }
            }
            let row = m.transition_matrix(a.index()).dense_row(s);
            for (s_next, (&got, &want)) in row.iter().zip(&expected).enumerate() {
                assert!(
                    close(got, want),
                    "T({s}, {a}, {s_next}) = {got}, want {want}"
                );
            }
        }
    }
    // Spot checks: "up" is +8, "right" is +1; the corner's slip goes behind.
    assert_eq!(m.transition(0, Action::Up.index(), 8), 0.7);
    assert_eq!(m.transition(0, Action::Right.index(), 1), 0.7);
    assert!(close(m.transition(0, Action::Up.index(), 1), 0.3));
    assert!(close(m.transition(27, Action::Up.index(), 19), 0.1));
    assert_eq!(m.transition(0, Action::Down.index(), 0), 1.0);
    assert_eq!(m.transition(63, Action::Stop.index(), 63), 1.0);
    // The goal is not absorbing.
    assert_eq!(m.transition(63, Action::Left.index(), 62), 0.7);
}

#[test]
fn every_robot_sensor_row_follows_the_rule() {
    let w = paper();
    let m = w.pomdp();
    for s_next in 0..64 {
        let (r, c) = rc(s_next);
        let near: Vec<usize> = (-1..=1)
            .flat_map(|dr| (-1..=1).map(move |dc| (dr, dc)))
            .filter(|&d| d != (0, 0))
            .filter_map(|(dr, dc)| on_grid(r + dr, c + dc))
            .collect();
        for a in Action::ALL {
            for o in 0..64 {
                let want = if o == s_next {
                    0.5
                } else if near.contains(&o) {
                    0.4 / near.len() as f64
                } else {
                    0.1 / (63 - near.len()) as f64
                };
                let got = m.observation(s_next, a.index(), o);
                assert!(
                    close(got, want),
                    "O({s_next}, {a}, {o}) = {got}, want {want}"
                );
            }
        }
    }
    assert!(close(m.observation(0, 0, 9), 0.4 / 3.0));
    assert!(close(m.observation(0, 0, 63), 0.1 / 60.0));
    assert!(close(m.observation(27, 0, 63), 0.1 / 55.0));
}

#[test]
fn rewards_depend_on_the_cell_only() {
    let w = paper();
    for s in 0..64 {
        let want = if s == 63 {
            10.0
        } else if OBSTACLES.contains(&s) {
            -5.0
        } else {
            -1.0
        };
        assert_eq!(w.reward(s), want, "cell {s}");
        assert_eq!(w.is_obstacle(s), OBSTACLES.contains(&s));
        for a in Action::ALL {
            assert_eq!(w.pomdp().reward(s, a.index()), want);
        }
    }
}

#[test]
fn uav_views_shift_inward_at_the_border() {
    let w = paper();
    let cases: [(usize, [usize; 9]); 7] = [
        (0, [0, 1, 2, 8, 9, 10, 16, 17, 18]),
        (7, [5, 6, 7, 13, 14, 15, 21, 22, 23]),
        (63, [45, 46, 47, 53, 54, 55, 61, 62, 63]),
        (56, [40, 41, 42, 48, 49, 50, 56, 57, 58]),
        (3, [2, 3, 4, 10, 11, 12, 18, 19, 20]),
        (31, [21, 22, 23, 29, 30, 31, 37, 38, 39]),
        (27, [18, 19, 20, 26, 27, 28, 34, 35, 36]),
    ];
    for (center, want) in cases {
        assert_eq!(w.uav_view(center, 3), want, "view of cell {center}");
    }
    for center in 0..64 {
        let view = w.uav_view(center, 3);
        assert_eq!(view.len(), 9);
        assert!(view.contains(&center) && view.iter().all(|&c| c < 64));
    }
    assert_eq!(w.uav_view(12, 1), [12]);
    assert_eq!(w.uav_view(0, 5).len(), 25);
}

#[test]
fn uav_positions_follow_the_rings() {
    let w = paper();
    let at_0: Vec<usize> = (0..12).map(|k| w.uav_position(k, 0)).collect();
    assert_eq!(at_0, [0, 7, 63, 56, 9, 14, 54, 49, 18, 21, 45, 42]);
    // UAVs 0 and 4 share the bottom-left view at t = 0.
    assert_eq!(w.uav_view(at_0[0], 3), w.uav_view(at_0[4], 3));
    assert!(w.uav_source_at(0, 0).same_likelihood(w.uav_source_at(4, 0)));
    assert_eq!(w.uav_position(0, 1), 1);
    assert_eq!(w.uav_position(0, 28), 0);
    assert_eq!(w.uav_position(3, 7), 0);
    assert_eq!(w.uav_position(11, 3), 18);
    assert_eq!(
        w.uav_position(5, usize::MAX),
        w.uav_position(5, usize::MAX % 20)
    );
    assert_eq!(
        (w.uav_id(7), w.uav_cost(7), w.uav_sensor(7).fov),
        (7, 1.0, 3)
    );
}

#[test]
fn uav_sources_are_distributions_with_ten_classes() {
    let w = paper();
    for t in 0..28 {
        let sources = w.uav_sources_at(t);
        assert_eq!(sources.len(), 12);
        for (k, src) in sources.iter().enumerate() {
            assert_eq!((src.n_readings(), src.n_states()), (64, 64));
            assert_eq!(src.n_classes(), 10, "UAV {k} at t = {t}");
            assert_eq!(src.n_atoms(), 10, "UAV {k} at t = {t}");
            for s in 0..64 {
                let sum: f64 = (0..src.n_classes())
                    .map(|c| src.multiplicity(c) as f64 * src.class_likelihood(c)[s])
                    .sum();
                assert!(
                    (sum - 1.0).abs() < 1e-12,
                    "UAV {k}, t = {t}, state {s}: {sum}"
                );
            }
        }
    }
}

#[test]
fn the_uav_sensor_rule() {
    let w = paper();
    let src = w.uav_source(&UavSensor::default(), 0).unwrap();
    let view = [0, 1, 2, 8, 9, 10, 16, 17, 18];
    for state in 0..64 {
        for reading in 0..64 {
            let want = if !view.contains(&state) {
                1.0 / 64.0
            } else if reading == state {
                0.75
            } else if view.contains(&reading) {
                0.025
            } else {
                0.05 / 55.0
            };
            let got = src.likelihood(reading)[state];
            assert!(
                close(got, want),
                "P({reading} | {state}) = {got}, want {want}"
            );
        }
    }
    let bad = UavSensor {
        fov: 4,
        ..UavSensor::default()
    };
    assert!(
        w.uav_source(&bad, 0)
            .unwrap_err()
            .to_string()
            .starts_with("sensor.fov: 4 must be odd")
    );
    assert!(
        w.uav_source(&UavSensor::default(), 64)
            .unwrap_err()
            .to_string()
            .starts_with("center: cell 64 is off")
    );
}

#[test]
fn sampling_by_inverse_cdf() {
    let w = paper();
    // From cell 0, "up": 0.3 to cell 1, then 0.7 to cell 8.
    assert_eq!(w.sample_motion(0, Action::Up, 0.0), 1);
    assert_eq!(w.sample_motion(0, Action::Up, 0.299), 1);
    assert_eq!(w.sample_motion(0, Action::Up, 0.301), 8);
    assert_eq!(w.sample_motion(0, Action::Up, 0.999_999), 8);
    assert_eq!(w.sample_motion(0, Action::Stop, 0.5), 0);
    assert_eq!(w.sample_robot_reading(0, 0.0), 0);
    assert_eq!(w.sample_robot_reading(0, 0.499), 0);
    assert_eq!(w.sample_robot_reading(0, 0.501), 1);
    // Over an even grid of u the frequencies are the probabilities.
    let n = 60_000;
    let mut motion = vec![0usize; 64];
    let mut reading = vec![0usize; 64];
    for i in 0..n {
        let u = (i as f64 + 0.5) / n as f64;
        motion[w.sample_motion(27, Action::Right, u)] += 1;
        reading[w.sample_robot_reading(27, u)] += 1;
    }
    for c in 0..64 {
        let (pm, po) = (
            w.pomdp().transition(27, 1, c),
            w.pomdp().observation(27, 0, c),
        );
        assert!(
            (motion[c] as f64 / n as f64 - pm).abs() <= 1.0 / n as f64,
            "motion to {c}"
        );
        assert!(
            (reading[c] as f64 / n as f64 - po).abs() <= 1.0 / n as f64,
            "reading {c}"
        );
    }
}

fn tiny(width: usize, height: usize, fov: usize) -> Scenario {
    let mut s = Scenario::paper();
    s.map = Map {
        width,
        height,
        obstacles: vec![],
        goal: width * height - 1,
        start: 0,
    };
    s.rings.clear();
    s.uav_sensor.fov = fov;
    s.uavs = vec![Uav {
        id: 0,
        cost: 1.0,
        patrol: Patrol::Fixed { cell: 0 },
        sensor: None,
    }];
    s
}

#[test]
fn degenerate_maps_still_give_distributions() {
    // 1 x 1: nowhere to go, nothing else to report.
    let w = GridWorld::new(&tiny(1, 1, 1)).unwrap();
    for a in Action::ALL {
        assert_eq!(w.pomdp().transition(0, a.index(), 0), 1.0);
    }
    assert_eq!(w.pomdp().observation(0, 0, 0), 1.0);
    assert_eq!(w.uav_source_at(0, 0).likelihood(0), [1.0]);
    // A corridor one cell wide: the only other neighbour is behind.
    let w = GridWorld::new(&tiny(1, 4, 1)).unwrap();
    assert_eq!(w.pomdp().transition(0, Action::Up.index(), 1), 1.0);
    assert!(close(w.pomdp().transition(1, Action::Up.index(), 0), 0.3));
    assert_eq!(w.pomdp().transition(1, Action::Left.index(), 1), 1.0);
    // A view covering the whole 3 x 3 map.
    let w = GridWorld::new(&tiny(3, 3, 3)).unwrap();
    let src = w.uav_source_at(0, 0);
    assert!(close(src.likelihood(4)[4], 0.8));
    assert!(close(src.likelihood(0)[4], 0.025));
}

#[test]
fn a_uav_with_its_own_sensor() {
    let mut s = Scenario::paper();
    s.uavs[0].sensor = Some(UavSensor {
        fov: 5,
        hit: 0.5,
        in_view_other: 0.48,
    });
    let w = GridWorld::new(&s).unwrap();
    let src = w.uav_source_at(0, 0);
    assert_eq!(src.n_classes(), 26);
    assert!(close(src.likelihood(0)[0], 0.5));
    assert!(close(src.likelihood(1)[0], 0.02));
    assert!(close(src.likelihood(63)[0], 0.02 / 39.0));
    assert_eq!(w.uav_source_at(1, 0).n_classes(), 10);
}

#[test]
fn an_invalid_scenario_is_refused() {
    let mut s = Scenario::paper();
    s.map.goal = 70;
    let e = GridWorld::new(&s).unwrap_err().to_string();
    assert_eq!(e, "map.goal: cell 70 is off the 8 x 8 grid (cells 0..=63)");
}
