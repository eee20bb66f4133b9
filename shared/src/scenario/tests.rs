//! Scenario files: parsing, validation and warnings.

use super::*;

#[test]
fn the_paper_scenario_round_trips_through_toml() {
    let paper = Scenario::paper();
    paper.validate().unwrap();
    let text = paper.to_toml();
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), paper, "{text}");
}

/// The validation error of the paper scenario after `edit`.
fn invalid(edit: impl FnOnce(&mut Scenario)) -> String {
    let mut s = Scenario::paper();
    edit(&mut s);
    s.validate().unwrap_err().to_string()
}

/// The error of the paper scenario's TOML after replacing `from` by `to`.
fn toml_error(from: &str, to: &str) -> String {
    let text = Scenario::paper().to_toml();
    assert!(text.contains(from), "{from:?} is not in the default TOML");
    Scenario::from_toml_str(&text.replacen(from, to, 1))
        .unwrap_err()
        .to_string()
}

/// A scenario on a `width x height` map with no obstacles, rings or UAVs.
fn bare(width: usize, height: usize) -> Scenario {
    let mut s = Scenario::paper();
    s.map = Map {
        width,
        height,
        obstacles: vec![],
        goal: width * height - 1,
        start: 0,
    };
    s.rings.clear();
    s.uavs.clear();
    s.uav_sensor.fov = 1;
    s
}

fn fixed_uav(id: u32, cell: usize) -> Uav {
    Uav {
        id,
        cost: 1.0,
        patrol: Patrol::Fixed { cell },
        sensor: None,
    }
}

#[test]
fn the_paper_scenario_is_scenario_md() {
    let s = Scenario::paper();
    assert_eq!(
        (s.map.width, s.map.height, s.map.goal, s.map.start),
        (8, 8, 63, 0)
    );
    assert_eq!(s.map.obstacles, [4, 10, 14, 21, 25, 35, 39, 52, 57, 62]);
    assert_eq!((s.horizon, s.gamma, s.budget, s.beta), (40, 0.95, 2.0, 1.0));
    let lens: Vec<usize> = s.rings.iter().map(|r| r.cells.len()).collect();
    assert_eq!(lens, [28, 20, 12]);
    assert_eq!(s.uavs.len(), 12);
    let phases: Vec<(u32, &str, usize)> = s
        .uavs
        .iter()
        .map(|u| match &u.patrol {
            Patrol::Ring { ring, phase } => (u.id, ring.as_str(), *phase),
            Patrol::Fixed { .. } => panic!("the paper's UAVs patrol rings"),
        })
        .collect();
    assert_eq!(phases[1], (1, "outer", 7));
    assert_eq!(phases[7], (7, "middle", 15));
    assert_eq!(phases[11], (11, "inner", 9));
    assert!(s.uavs.iter().all(|u| u.cost == 1.0 && u.sensor.is_none()));
    assert_eq!(s.planning, Planning::default());
    assert_eq!(s.planning.beliefs, PlanningBeliefs::OneHot);
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
}

#[test]
fn omitted_keys_take_the_paper_defaults() {
    let text = "budget = 2\n[map]\nwidth = 4\nheight = 3\ngoal = 11\nstart = 0\n";
    let s = Scenario::from_toml_str(text).unwrap();
    assert_eq!(s.gamma, 0.95);
    assert_eq!(s.horizon, 40);
    assert_eq!(s.rewards, Rewards::default());
    assert_eq!(s.uav_sensor, UavSensor::default());
    assert!(s.uavs.is_empty() && s.map.obstacles.is_empty());
}

#[test]
fn other_variants_round_trip() {
    let mut s = Scenario::paper();
    s.planning.beliefs = PlanningBeliefs::Uniform { count: 7, seed: 9 };
    s.initial_belief = InitialBelief::Start;
    s.uavs.push(Uav {
        sensor: Some(UavSensor {
            fov: 5,
            hit: 0.6,
            in_view_other: 0.3,
        }),
        ..fixed_uav(40, 27)
    });
    let text = s.to_toml();
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), s, "{text}");
}

#[test]
fn cells_off_the_grid_are_named() {
    assert_eq!(
        invalid(|s| s.map.goal = 70),
        "map.goal: cell 70 is off the 8 x 8 grid (cells 0..=63)"
    );
    assert_eq!(
        invalid(|s| s.map.start = 64),
        "map.start: cell 64 is off the 8 x 8 grid (cells 0..=63)"
    );
    assert!(invalid(|s| s.map.obstacles[2] = 99).starts_with("map.obstacles[2]: cell 99 is off"));
    assert!(invalid(|s| s.rings[0].cells[3] = 99).starts_with("rings[0].cells[3]: cell 99 is off"));
    assert!(
        invalid(|s| s.uavs.push(fixed_uav(12, 64))).starts_with("uavs[12].cell: cell 64 is off")
    );
}

#[test]
fn map_layout_errors() {
    assert_eq!(
        invalid(|s| s.map.width = 0),
        "map.width: 0 must be in 1..=64 cells"
    );
    assert_eq!(
        invalid(|s| s.map.height = 65),
        "map.height: 65 must be in 1..=64 cells"
    );
    assert_eq!(
        invalid(|s| (s.map.width, s.map.height) = (40, 40)),
        "map: 40 x 40 = 1600 cells is more than the limit of 1024 cells"
    );
    assert_eq!(
        invalid(|s| s.map.obstacles.push(10)),
        "map.obstacles[10]: cell 10 is listed twice (also map.obstacles[1])"
    );
    // A goal on an obstacle would need two rewards: rejected.
    assert!(
        invalid(|s| s.map.goal = 62)
            .starts_with("map.goal: cell 62 is also an obstacle; the goal must be a free cell")
    );
    // A start on an obstacle is legal: obstacles do not block motion.
    let mut s = Scenario::paper();
    s.map.start = 4;
    s.validate().unwrap();
}

#[test]
fn scalar_ranges() {
    assert_eq!(
        invalid(|s| s.budget = -1.0),
        "budget: -1 must be in [0, 1000000]"
    );
    assert_eq!(invalid(|s| s.beta = -0.5), "beta: -0.5 must be in [0, 10]");
    assert_eq!(invalid(|s| s.gamma = 1.0), "gamma: 1 must be in [0, 1)");
    assert_eq!(invalid(|s| s.gamma = -0.1), "gamma: -0.1 must be in [0, 1)");
    assert_eq!(
        invalid(|s| s.gamma = f64::NAN),
        "gamma: NaN must be in [0, 1)"
    );
    assert_eq!(
        invalid(|s| s.horizon = 0),
        "horizon: 0 must be in 1..=100000 steps"
    );
    assert_eq!(
        invalid(|s| s.horizon = limits::MAX_HORIZON + 1),
        "horizon: 100001 must be in 1..=100000 steps"
    );
    assert_eq!(
        invalid(|s| s.rewards.obstacle = f64::NEG_INFINITY),
        "rewards.obstacle: -inf must be a finite number"
    );
    assert_eq!(
        invalid(|s| s.planning.max_iterations = 0),
        "planning.max_iterations: 0 must be in 1..=10000"
    );
    assert_eq!(
        invalid(|s| s.planning.epsilon = -1e-3),
        "planning.epsilon: -0.001 must be >= 1e-12 (and finite)"
    );
    assert_eq!(
        invalid(|s| s.planning.beliefs = PlanningBeliefs::Uniform { count: 0, seed: 1 }),
        "planning.beliefs.uniform.count: 0 must be in 1..=100000"
    );
}

#[test]
fn absurd_numbers_are_rejected_with_the_allowed_range() {
    for (cost, shown) in [
        (1e-300, "1e-300"),
        (1e308, "1e308"),
        (f64::INFINITY, "inf"),
        (f64::NAN, "NaN"),
    ] {
        let e = invalid(|s| s.uavs[3].cost = cost);
        assert!(
            e.starts_with(&format!("uavs[3].cost: {shown}"))
                && e.ends_with("must be in [1e-6, 1e6]"),
            "{e}"
        );
    }
    for budget in [1e308, f64::INFINITY, f64::NAN] {
        let e = invalid(|s| s.budget = budget);
        assert!(
            e.starts_with("budget: ") && e.ends_with("must be in [0, 1000000]"),
            "{e}"
        );
    }
    assert_eq!(
        invalid(|s| s.beta = 1e308),
        "beta: 1e308 must be in [0, 10]"
    );
    assert!(invalid(|s| s.beta = 11.0).ends_with("11 must be in [0, 10]"));
    // ε = 0 never stops PBVI early and PBVI itself refuses it: rejected
    // here too, as `run` would.
    assert_eq!(
        invalid(|s| s.planning.epsilon = 0.0),
        "planning.epsilon: 0 must be >= 1e-12 (and finite)"
    );
    assert_eq!(
        invalid(|s| s.planning.epsilon = 1e-300),
        "planning.epsilon: 1e-300 must be >= 1e-12 (and finite)"
    );
    assert_eq!(
        invalid(|s| s.planning.max_iterations = 4_000_000_000),
        "planning.max_iterations: 4000000000 must be in 1..=10000"
    );
    // Within every range, but too much work together.
    let e = invalid(|s| {
        s.planning.beliefs = PlanningBeliefs::Uniform {
            count: 100_000,
            seed: 1,
        }
    });
    assert!(
            e.starts_with("planning: max_iterations 100 x 100000 belief points^2 x 64 cells = 6.400e13 is more planning work than the cap of 1.000e10"),
            "{e}"
        );
    // The paper's planning and its text's 500 points are well within.
    let mut s = Scenario::paper();
    s.planning.beliefs = PlanningBeliefs::Uniform {
        count: 500,
        seed: 7,
    };
    s.validate().unwrap();
}

#[test]
fn long_inputs_are_not_echoed_in_full() {
    let long = "r".repeat(5 << 20);
    let e = invalid(|s| s.rings[0].name = long.clone());
    assert!(e.len() < 300, "{} bytes", e.len());
    assert!(
        e.starts_with("rings[0].name: a ring name has at most 32 bytes (limits::MAX_RING_NAME)")
            && e.ends_with(&format!("... ({} bytes)\" has {}", long.len(), long.len())),
        "{e}"
    );
    let e = invalid(|s| {
        s.uavs[3].patrol = Patrol::Ring {
            ring: long.clone(),
            phase: 0,
        }
    });
    assert!(e.len() < 300, "{} bytes", e.len());
    assert!(
        e.starts_with("uavs[3].ring: no ring is named \"rrrr"),
        "{e}"
    );
    // A syntax error quotes its line: cut.
    let text = format!("budget = 2 {}", "x".repeat(100_000));
    let e = Scenario::from_toml_str(&text).unwrap_err().to_string();
    assert!(e.len() < 1000 && e.contains("... (100015 bytes)"), "{e}");
}

#[test]
fn a_scenario_file_is_read_only_up_to_its_cap() {
    let dir = std::env::temp_dir();
    let path = dir.join(format!("scenario-cap-{}.toml", std::process::id()));
    // A list of 30 MB (valid TOML, and 2 GB once parsed): refused before
    // it is read.
    let mut text = Scenario::paper().to_toml();
    text.push_str(&format!("\n# {}\n", "0, ".repeat(10 << 20)));
    std::fs::write(&path, &text).unwrap();
    let e = Scenario::load(&path).unwrap_err();
    let _ = std::fs::remove_file(&path);
    assert!(matches!(e, ScenarioError::TooLarge { size, .. } if size == text.len() as u64));
    assert!(
        e.to_string().ends_with(&format!(
            "has {} bytes, more than the limit of 1048576 bytes (limits::MAX_SCENARIO_BYTES)",
            text.len()
        )),
        "{e}"
    );
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert!(matches!(e, ScenarioError::TooLarge { .. }), "{e}");
    // The largest scenario the other caps allow fits easily.
    let mut s = Scenario::paper();
    s.uavs = (0..limits::MAX_UAVS as u32)
        .map(|id| Uav {
            sensor: Some(UavSensor::default()),
            ..fixed_uav(id, 63)
        })
        .collect();
    s.budget = 0.5;
    assert!((s.to_toml().len() as u64) < limits::MAX_SCENARIO_BYTES / 4);
}

#[test]
fn a_budget_that_passes_the_selection_cap_is_rejected() {
    // The paper's UAVs have 10 reading classes on 64 cells: 6 of them
    // need 64 x 10^6 = 6.4e7 entries (within 2^26), 7 need 6.4e8.
    let mut s = Scenario::paper();
    s.budget = 6.0;
    s.validate().unwrap();
    let e = invalid(|s| s.budget = 7.0);
    assert_eq!(
        e,
        "budget: 7 is too large for the selection cap: budget 7 affords up to 7 UAVs at once, \
             whose joint readings need a table of up to 640000000 entries (64 cells x 10000000 reading classes), \
             more than the cap of 67108864 (limits::MAX_JOINT_ENTRIES); at most 6 UAVs fit the cap, \
             so the budget must be below 7 (what the 7 cheapest UAVs cost)"
    );
    for budget in [100.0, 1e6] {
        assert!(invalid(|s| s.budget = budget).contains("affords up to 12 UAVs"));
    }
    // A tiny cost is a huge set too.
    let e = invalid(|s| s.uavs.iter_mut().for_each(|u| u.cost = 1e-6));
    assert!(
        e.starts_with("budget: 2 is too large for the selection cap"),
        "{e}"
    );
    // The policy and a budget given on a command line.
    let s = Scenario::paper();
    assert!(s.check_selection(&SelectionPolicy::None, 100.0).is_ok());
    assert!(
        s.check_selection(&SelectionPolicy::Random { k: 6 }, 100.0)
            .is_ok()
    );
    let e = s
        .check_selection(&SelectionPolicy::Random { k: 7 }, 100.0)
        .unwrap_err();
    assert!(e.contains("random-7 asks up to 7 UAVs"), "{e}");
    let e = s
        .check_selection(&SelectionPolicy::LazyGreedy { beta: 1.0 }, 7.0)
        .unwrap_err();
    assert!(e.starts_with("7 is too large for the selection cap"), "{e}");
    assert_eq!(
        s.check_selection(&SelectionPolicy::Optimal, 1e7)
            .unwrap_err(),
        "1e7 must be in [0, 1000000]".replace("1e7", "10000000")
    );
}

#[test]
fn probabilities_and_sensor_parts() {
    assert_eq!(
        invalid(|s| s.motion.success = 1.5),
        "motion.success: 1.5 is not a probability: it must be in [0, 1]"
    );
    assert_eq!(
        invalid(|s| s.robot_sensor.hit = f64::NAN),
        "robot_sensor.hit: NaN is not a probability: it must be in [0, 1]"
    );
    assert_eq!(
        invalid(|s| s.robot_sensor.hit = 0.75),
        "robot_sensor: hit + neighbourhood = 1.15 must be <= 1 (the rest goes to the remaining cells)"
    );
    assert_eq!(
        invalid(|s| s.uav_sensor.in_view_other = -0.2),
        "uav_sensor.in_view_other: -0.2 is not a probability: it must be in [0, 1]"
    );
    assert_eq!(
        invalid(|s| s.uav_sensor.hit = 0.875),
        "uav_sensor: hit + in_view_other = 1.075 must be <= 1 (the rest goes to the remaining cells)"
    );
    // Parts summing to exactly 1 are fine.
    let mut s = Scenario::paper();
    s.uav_sensor.hit = 0.8;
    s.validate().unwrap();
}

#[test]
fn field_of_view_errors() {
    assert_eq!(
        invalid(|s| s.uav_sensor.fov = 4),
        "uav_sensor.fov: 4 must be odd and in 1..=15 (the UAV sits at the centre of its view)"
    );
    assert!(invalid(|s| s.uav_sensor.fov = 0).starts_with("uav_sensor.fov: 0 must be odd"));
    assert!(
        invalid(|s| s.uav_sensor.fov = 17)
            .starts_with("uav_sensor.fov: 17 must be odd and in 1..=15")
    );
    assert_eq!(
        invalid(|s| s.uav_sensor.fov = 9),
        "uav_sensor.fov: 9 is larger than the 8 x 8 map: a view must fit on the grid"
    );
    let mut s = bare(8, 2);
    s.uav_sensor.fov = 3;
    assert_eq!(
        s.validate().unwrap_err().to_string(),
        "uav_sensor.fov: 3 is larger than the 8 x 2 map: a view must fit on the grid"
    );
    assert_eq!(
        invalid(|s| {
            s.uavs[2].sensor = Some(UavSensor {
                fov: 3,
                hit: 1.25,
                in_view_other: 0.0,
            })
        }),
        "uavs[2].sensor.hit: 1.25 is not a probability: it must be in [0, 1]"
    );
}

#[test]
fn ring_errors() {
    assert_eq!(
        invalid(|s| s.rings[1].cells.clear()),
        "rings[1] (\"middle\"): a ring needs at least one cell"
    );
    assert_eq!(
        invalid(|s| s.rings[2].name = "outer".into()),
        "rings[2].name: name \"outer\" is used twice (also rings[0])"
    );
    assert_eq!(
        invalid(|s| s.rings[0].name.clear()),
        "rings[0].name: a ring needs a non-empty name"
    );
    assert_eq!(
        invalid(|s| s.rings[2].cells[1] = 27),
        "rings[2].cells[0]: cell 18 is not a 4-neighbour of cells[1] = 27: \
             consecutive cells must be 4-neighbours (a UAV moves one cell per step)"
    );
    // 7 and 8 differ by one but sit at opposite ends of two rows.
    assert!(
        invalid(|s| s.rings[0].cells = vec![6, 7, 8])
            .starts_with("rings[0].cells[1]: cell 7 is not a 4-neighbour of cells[2] = 8")
    );
    assert_eq!(
        invalid(|s| s.rings[0].cells = vec![0, 1, 2]),
        "rings[0].cells[2]: cell 2 is not a 4-neighbour of cells[0] = 0: \
             the last cell must be a 4-neighbour of the first (a ring is a closed loop)"
    );
    assert_eq!(
        invalid(|s| s.rings[0].cells = [0, 1].repeat(129)),
        "rings[0] (\"outer\"): 258 cells is more than the limit of 256 per ring"
    );
    assert_eq!(
        invalid(|s| {
            s.rings = (0..65)
                .map(|i| Ring {
                    name: format!("r{i}"),
                    cells: vec![0],
                })
                .collect()
        }),
        "rings: 65 rings is more than the limit of 64"
    );
    // One-cell and two-cell rings are legal.
    let mut s = Scenario::paper();
    s.rings[0].cells = vec![5];
    s.rings[1].cells = vec![5, 13];
    s.validate().unwrap();
}

#[test]
fn uav_errors() {
    assert_eq!(
        invalid(|s| s.uavs[3].cost = -1.0),
        "uavs[3].cost: -1 must be in [1e-6, 1e6]"
    );
    assert_eq!(
        invalid(|s| s.uavs[3].cost = 0.0),
        "uavs[3].cost: 0 must be in [1e-6, 1e6]"
    );
    assert_eq!(
        invalid(|s| s.uavs[5].id = 4),
        "uavs[5].id: id 4 is used twice (also uavs[4])"
    );
    assert_eq!(
        invalid(|s| {
            s.uavs[3].patrol = Patrol::Ring {
                ring: "outr".into(),
                phase: 0,
            }
        }),
        "uavs[3].ring: no ring is named \"outr\"; the rings are \"outer\", \"middle\", \"inner\""
    );
    assert_eq!(
        invalid(|s| s.rings.clear()),
        "uavs[0].ring: no ring is named \"outer\"; the scenario defines no rings"
    );
    assert_eq!(
        invalid(|s| s.uavs = (0..1025).map(|i| fixed_uav(i, 0)).collect()),
        "uavs: 1025 UAVs is more than the limit of 1024"
    );
}

#[test]
fn toml_errors_name_the_key_and_the_place() {
    let e = toml_error("gamma = 0.95", "gamma = 0.95\ncolour = 3");
    assert!(e.contains("line 5, column 1"), "{e}");
    assert!(
        e.contains("unknown field `colour`, expected one of `budget`, `beta`"),
        "{e}"
    );
    let e = toml_error("success = 0.7", "sucess = 0.7");
    assert!(
        e.contains("unknown field `sucess`, expected `success`"),
        "{e}"
    );
    let e = toml_error("goal = 63", "goal = 63 x");
    assert!(
        e.starts_with("TOML parse error at line 11, column 8"),
        "{e}"
    );
    let e = toml_error("budget = 2.0\n", "");
    assert!(e.contains("missing field `budget`"), "{e}");
    let e = toml_error("width = 8", "width = -8");
    assert!(
        e.contains("invalid value: integer `-8`, expected usize"),
        "{e}"
    );
    let e = toml_error("beliefs = \"one_hot\"", "beliefs = \"random\"");
    assert!(
        e.contains("unknown variant `random`, expected `one_hot` or `uniform`"),
        "{e}"
    );
    let e = toml_error(
        "beliefs = \"one_hot\"",
        "beliefs = { uniform = { count = 5 } }",
    );
    assert!(e.contains("missing field `seed`"), "{e}");
    let e = toml_error("[rewards]\ngoal = 10.0", "[rewards]\ngoal = inf");
    assert_eq!(e, "rewards.goal: inf must be a finite number");
    let e = toml_error("budget = 2.0", "budget = -1");
    assert_eq!(e, "budget: -1 must be in [0, 1000000]");
}

#[test]
fn a_uav_patrols_a_ring_or_hovers_over_a_cell() {
    let both = "ring = \"outer\"\nphase = 7";
    let e = toml_error(both, "ring = \"outer\"\nphase = 7\ncell = 3");
    assert!(
        e.contains("UAV id 1: give either `ring` (with `phase`) or `cell`, not both"),
        "{e}"
    );
    let e = toml_error(both, "");
    assert!(e.contains("UAV id 1: missing its patrol"), "{e}");
    let e = toml_error(both, "phase = 7\ncell = 3");
    assert!(e.contains("UAV id 1: `phase` needs a `ring`"), "{e}");
    let e = toml_error(both, "cell = 3\nspeed = 2");
    assert!(e.contains("unknown field `speed`"), "{e}");
    // A missing phase is 0.
    let s = Scenario::from_toml_str(&Scenario::paper().to_toml().replacen(
        both,
        "ring = \"outer\"",
        1,
    ))
    .unwrap();
    assert_eq!(
        s.uavs[1].patrol,
        Patrol::Ring {
            ring: "outer".into(),
            phase: 0
        }
    );
}

#[test]
fn no_input_panics() {
    let text = Scenario::paper().to_toml();
    for (end, _) in text.char_indices() {
        let _ = Scenario::from_toml_str(&text[..end]);
    }
    for garbage in [
        "",
        "=",
        "[[[",
        "budget = \"two\"",
        "map = 3",
        "\u{0}",
        "uavs = [1, 2]",
    ] {
        assert!(Scenario::from_toml_str(garbage).is_err());
    }
}

#[test]
fn loading_a_missing_file_names_it() {
    let e = Scenario::load("/nonexistent/scenario.toml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "cannot read scenario file /nonexistent/scenario.toml"
    );
    assert!(std::error::Error::source(&e).is_some());
}

#[test]
fn the_schema_document_shows_the_default() {
    let doc = include_str!("../../../docs/scenario.md");
    let example = format!("```toml\n{}```", Scenario::paper().to_toml());
    assert!(
        doc.contains(&example),
        "docs/scenario.md: update the example to `orchestrator scenario --print-default`"
    );
}

#[test]
fn warnings_for_legal_but_useless_settings() {
    let mut s = Scenario::paper();
    s.budget = 0.0;
    assert_eq!(
        s.warnings(),
        ["budget 0 is below every UAV's cost (the cheapest costs 1): no UAV can ever be asked"]
    );
    s.budget = 2.0;
    s.uavs[0].cost = 3.0;
    assert_eq!(
        s.warnings(),
        ["uavs[0] (id 0) costs 3, more than the budget 2: it can never be asked"]
    );
    let mut s = Scenario::paper();
    s.budget = 12.0;
    assert!(s.warnings().is_empty(), "12 UAVs fit one request");
    let mut extra = s.uavs.clone();
    for (k, uav) in extra.iter_mut().enumerate() {
        uav.id = 100 + k as u32;
    }
    s.uavs.extend(extra);
    s.budget = 20.0;
    assert_eq!(
        s.warnings(),
        [
            "budget 20 affords up to 20 UAVs in one step, but a request carries at most 16 (limits::MAX_UAVS_PER_REQUEST): the robot asks the first 16 its policy picks"
        ]
    );
    let mut s = bare(4, 4);
    s.map.start = s.map.goal;
    s.rings.push(Ring {
        name: "lonely".into(),
        cells: vec![0],
    });
    s.validate().unwrap();
    assert_eq!(
        s.warnings(),
        [
            "the scenario has no UAVs: the robot relies on its own sensor only",
            "rings[0] (\"lonely\") is not patrolled by any UAV",
            "map.start is the goal (cell 15): every episode ends after one step",
        ]
    );
}

#[test]
fn a_uavs_command_line_spells_out_its_patrol_cost_and_sensor() {
    let mut scenario = Scenario::paper();
    scenario.uavs[0].cost = 0.1;
    assert_eq!(
        scenario.uavs[0]
            .command_line(&scenario)
            .expect("a known ring"),
        [
            "--id",
            "0",
            "--cost",
            "0.1",
            "--fov",
            "3",
            "--hit",
            "0.75",
            "--in-view-other",
            "0.2",
            "--ring-cells",
            "0,1,2,3,4,5,6,7,15,23,31,39,47,55,63,62,61,60,59,58,57,56,48,40,32,24,16,8",
            "--phase",
            "0",
        ]
    );
    let uav = Uav {
        id: 9,
        cost: 2.5,
        patrol: Patrol::Fixed { cell: 12 },
        sensor: Some(UavSensor {
            fov: 5,
            hit: 0.5,
            in_view_other: 0.25,
        }),
    };
    assert_eq!(
        uav.command_line(&scenario).expect("a fixed UAV"),
        [
            "--id",
            "9",
            "--cost",
            "2.5",
            "--fov",
            "5",
            "--hit",
            "0.5",
            "--in-view-other",
            "0.25",
            "--cell",
            "12",
        ]
    );
}

#[test]
fn a_uav_on_an_unknown_ring_has_no_command_line() {
    let mut scenario = Scenario::paper();
    scenario.rings.clear();
    assert_eq!(
        scenario.uavs[0]
            .command_line(&scenario)
            .expect_err("no rings")
            .to_string(),
        "UAV 0: no ring is named \"outer\""
    );
}
