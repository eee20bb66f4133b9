//! The paper's values (Section V): [`Scenario::paper`], the experiment
//! exactly, and the defaults that omitted TOML keys take.

use super::*;

pub(super) fn default_beta() -> f64 {
    1.0
}

pub(super) fn default_horizon() -> usize {
    40
}

pub(super) fn default_gamma() -> f64 {
    0.95
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards {
            goal: 10.0,
            obstacle: -5.0,
            other: -1.0,
        }
    }
}

impl Default for Motion {
    fn default() -> Self {
        Motion { success: 0.7 }
    }
}

impl Default for RobotSensor {
    fn default() -> Self {
        RobotSensor {
            hit: 0.5,
            neighbourhood: 0.4,
        }
    }
}

impl Default for UavSensor {
    fn default() -> Self {
        UavSensor {
            fov: 3,
            hit: 0.75,
            in_view_other: 0.2,
        }
    }
}

pub(super) fn default_epsilon() -> f64 {
    1e-3
}

pub(super) fn default_max_iterations() -> usize {
    100
}

impl Default for Planning {
    fn default() -> Self {
        Planning {
            beliefs: PlanningBeliefs::default(),
            epsilon: default_epsilon(),
            max_iterations: default_max_iterations(),
        }
    }
}

impl Scenario {
    /// The paper's experiment, exactly as `scenario.md` describes it: the
    /// 8 × 8 map, 12 UAVs with unit costs on 3 rings, budget 2, `β = 1`.
    pub fn paper() -> Scenario {
        let ring = |name: &str, cells: &[usize]| Ring {
            name: name.to_owned(),
            cells: cells.to_vec(),
        };
        let rings = vec![
            ring(
                "outer",
                &[
                    0, 1, 2, 3, 4, 5, 6, 7, 15, 23, 31, 39, 47, 55, 63, 62, 61, 60, 59, 58, 57, 56,
                    48, 40, 32, 24, 16, 8,
                ],
            ),
            ring(
                "middle",
                &[
                    9, 10, 11, 12, 13, 14, 22, 30, 38, 46, 54, 53, 52, 51, 50, 49, 41, 33, 25, 17,
                ],
            ),
            ring("inner", &[18, 19, 20, 21, 29, 37, 45, 44, 43, 42, 34, 26]),
        ];
        let placement: [(&str, [usize; 4]); 3] = [
            ("outer", [0, 7, 14, 21]),
            ("middle", [0, 5, 10, 15]),
            ("inner", [0, 3, 6, 9]),
        ];
        let uavs = placement
            .iter()
            .flat_map(|&(ring, phases)| phases.map(|phase| (ring, phase)))
            .zip(0u32..)
            .map(|((ring, phase), id)| Uav {
                id,
                cost: 1.0,
                patrol: Patrol::Ring {
                    ring: ring.to_owned(),
                    phase,
                },
                sensor: None,
            })
            .collect();
        Scenario {
            budget: 2.0,
            beta: 1.0,
            horizon: 40,
            gamma: 0.95,
            initial_belief: InitialBelief::Uniform,
            map: Map {
                width: 8,
                height: 8,
                obstacles: vec![4, 10, 14, 21, 25, 35, 39, 52, 57, 62],
                goal: 63,
                start: 0,
            },
            rewards: Rewards::default(),
            motion: Motion::default(),
            robot_sensor: RobotSensor::default(),
            uav_sensor: UavSensor::default(),
            planning: Planning::default(),
            rings,
            uavs,
        }
    }
}
