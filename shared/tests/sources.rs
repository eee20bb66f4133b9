//! The sources file reader (`shared::sources_file`) on the files of `models/`:
//! each example reads against its model (and Tiger's posts make the choice
//! its header says), the RockSample sensors file is its generator's output
//! and every generated one reads to the sensing law, pattern keys are
//! counted, capped and ranked (a state's own row, a pattern's, `"*"`),
//! every file of `models/malformed-sources/` is refused with the message
//! its entry below expects, and random tables read to the probabilities
//! written (the reference taken from the TOML values directly).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use shared::mi::mutual_information;
use shared::models::rocksample::RockSample;
use shared::pomdp_file::{self, ModelFile};
use shared::select::{Candidate, greedy_select, optimal_select};
use shared::sources_file::{self, SourcesFile};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn tiger() -> ModelFile {
    pomdp_file::load(models().join("tiger.pomdp")).unwrap()
}

#[test]
fn tiger_posts_read_and_make_the_choice_their_header_says() {
    let file = sources_file::load(&models().join("tiger-posts.toml"), &tiger()).unwrap();
    assert_eq!(
        (file.run.horizon, file.run.budget, file.run.beta),
        (40, 1.0, 1.0)
    );
    let [near, far] = &file.sources[..] else {
        panic!("two posts")
    };
    assert_eq!((near.name.as_str(), near.cost), ("post-near", 1.0));
    assert_eq!((far.name.as_str(), far.cost), ("post-far", 0.5));
    assert_eq!(near.at(0).likelihood(0), [0.9, 0.1]);
    assert_eq!(far.at(0).likelihood(1), [0.2, 0.8]);
    let b = [0.5, 0.5];
    let i_near = mutual_information(&b, &[near.at(0)]);
    let i_far = mutual_information(&b, &[far.at(0)]);
    assert!((i_near - 0.368).abs() < 1e-3 && (i_far - 0.193).abs() < 1e-3);
    // The ratio rule prefers post-far, the plain gain post-near; both do
    // not fit the budget together.
    assert!(i_far / far.cost > i_near / near.cost);
    assert!(near.cost + far.cost > file.run.budget);
    let candidates: Vec<Candidate<'_>> = file
        .sources
        .iter()
        .map(|s| Candidate {
            source: s.at(0),
            cost: s.cost,
        })
        .collect();
    let budget = file.run.budget;
    for beta in [0.0, 1.0] {
        assert_eq!(
            greedy_select(&b, &candidates, budget, beta).unwrap().chosen,
            [0]
        );
    }
    assert_eq!(optimal_select(&b, &candidates, budget).unwrap().chosen, [0]);
}

#[test]
fn rocksample_sensors_file_is_its_generators_output_and_reads() {
    let rs = RockSample::standard(4, 4).unwrap();
    let path = models().join("rocksample-4-4-sensors.toml");
    let shipped = std::fs::read_to_string(&path).unwrap();
    let generated = rs.default_sensors_toml().unwrap();
    assert!(
        shipped == generated,
        "{} differs from its generator: regenerate it with `cargo run -p orchestrator -- model rocksample-sensors 4 4 --out models/rocksample-4-4-sensors.toml`",
        path.display()
    );
    let model = pomdp_file::load(models().join("rocksample-4-4.pomdp")).unwrap();
    let file = sources_file::parse(&shipped, &model).unwrap();
    let layout = rs.default_sensor_layout();
    assert_eq!(file.sources.len(), layout.fixed.len() + 1);
    let patrol = file.sources.last().unwrap();
    assert_eq!(patrol.cycle.len(), layout.patrol.len());
    assert!(patrol.is_patrol());
    // The sensor at (0, 0) reports on rock 4 at (1, 0), distance 1, with the
    // model's law (Smith and Simmons' RockSample(4,4): η = e^(-d)); "good"
    // in a state where rock 4 is good.
    let corner = &file.sources[0];
    assert_eq!(corner.name, "sensor-x0y0");
    let p = rs.accuracy(0, 0, 3);
    assert!((p - 0.683_939_720_585_721_2).abs() < 1e-15, "{p}");
    let good = model.states.iter().position(|s| s == "x2y3-bbbg").unwrap();
    let bad = model.states.iter().position(|s| s == "x2y3-gggb").unwrap();
    let exit = model.states.iter().position(|s| s == "exit").unwrap();
    assert_eq!(corner.at(0).likelihood(0)[good], p);
    assert_eq!(corner.at(0).likelihood(0)[bad], 1.0 - p);
    assert_eq!(corner.at(0).likelihood(1)[exit], 0.5);
    // Sharper sensors cost more.
    assert_eq!(corner.cost, 0.368);
}

/// Every generated sensors file, whose rows of the good rock are one pattern
/// a table, reads to the sensing law state by state: `P(good | s)` the
/// accuracy of the rock nearest to the sensor's cell where the model says
/// that rock is good, one minus it where bad, 1/2 in exit (the nearest rock
/// found here again, by distance, the lowest index on ties).
#[test]
fn generated_sensors_files_read_to_the_sensing_law_in_every_state() {
    let cases = [
        RockSample::standard(4, 4).unwrap(),
        RockSample::standard(5, 5).unwrap(),
        RockSample::own(4, 4).unwrap(),
        RockSample::own(3, 2).unwrap(),
    ];
    for rs in cases {
        let model = pomdp_file::parse(&rs.to_pomdp_text()).unwrap();
        let file = sources_file::parse(&rs.default_sensors_toml().unwrap(), &model).unwrap();
        let layout = rs.default_sensor_layout();
        let mut tables: Vec<((usize, usize), &shared::source::Source)> = Vec::new();
        for (j, &cell) in layout.fixed.iter().enumerate() {
            tables.push((cell, file.sources[j].at(0)));
        }
        let patrol = file.sources.last().unwrap();
        for (t, &cell) in layout.patrol.iter().enumerate() {
            tables.push((cell, patrol.at(t)));
        }
        for ((x, y), table) in tables {
            let distance = |&(rx, ry): &(usize, usize)| {
                ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt()
            };
            let mut nearest = 0;
            for (i, rock) in rs.rocks.iter().enumerate() {
                if distance(rock) < distance(&rs.rocks[nearest]) {
                    nearest = i;
                }
            }
            let p = rs.accuracy(x, y, nearest);
            for s in 0..model.states.len() {
                let want = if s == rs.exit() {
                    0.5
                } else if rs.rock_is_good(s, nearest) {
                    p
                } else {
                    1.0 - p
                };
                assert_eq!(
                    table.likelihood(0)[s],
                    want,
                    "{} at ({x}, {y}), state {}",
                    rs.n,
                    model.states[s]
                );
            }
        }
    }
}

/// Every file of `models/malformed-sources/`, and what its refusal says.
const MALFORMED: &[(&str, &str)] = &[
    (
        "bad-name.toml",
        "source[0] \"post near\": name \"post near\" has the character ' '",
    ),
    (
        "both.toml",
        "source[0] \"post\": has both likelihood and patrol",
    ),
    (
        "cost-range.toml",
        "source[0] \"free\": cost 0 must be in [1e-6, 1e6]",
    ),
    (
        "duplicate-id.toml",
        "source[1] \"other\": id 1 is also the id of source[0]; ids must be unique",
    ),
    (
        "duplicate-name.toml",
        "source[1] \"post\": name \"post\" is also the name of source[0]",
    ),
    (
        "missing-state.toml",
        "source[0] \"post\": likelihood has no row for state \"tiger-right\" and no \"*\" row",
    ),
    (
        "nan.toml",
        "source[0] \"post\": likelihood row for state \"tiger-left\": P(reading \"hear-left\" | state) = NaN is not a probability (each must be in [0, 1])",
    ),
    (
        "negative.toml",
        "source[0] \"post\": likelihood row \"*\": P(reading \"hear-left\" | state) = 1.1 is not a probability",
    ),
    (
        "no-sources.toml",
        "source: the file has 0 [[source]] tables; 1..=1024 are allowed",
    ),
    (
        "patrol-phase.toml",
        "source[0] \"post\": phase 2 must be below the 2 table(s) of its cycle (0..=1)",
    ),
    (
        "pattern-overlap.toml",
        "source[0] \"post\": likelihood: state \"tiger-left\" matches both the pattern \"*-left\" and the pattern \"tiger-*\"; at most one pattern may match a state",
    ),
    (
        "pattern-unmatched.toml",
        "source[0] \"post\": likelihood has the pattern \"lion-*\", which matches no state the table does not name",
    ),
    (
        "row-length.toml",
        "source[0] \"post\": likelihood row 0 (state \"tiger-left\") has 3 numbers, but the source has 2 readings (one P(reading | state) per reading: hear-left, hear-right)",
    ),
    (
        "row-sum.toml",
        "source[1] \"post-far\": likelihood row for state \"tiger-left\" sums to 0.9 (each row is P(reading | state) over the 2 readings and must sum to 1 within 1e-9)",
    ),
    ("syntax.toml", "TOML parse error at line 7"),
    (
        "too-many-rows.toml",
        "source[0] \"post\": likelihood has 3 rows, but the model has 2 states",
    ),
    (
        "unknown-key.toml",
        "unknown field `accuracy`, expected one of",
    ),
    (
        "unknown-state.toml",
        "source[0] \"post\": likelihood has a row for state \"tiger-centre\", which the model does not have (its 2 states: tiger-left, tiger-right",
    ),
];

#[test]
fn every_malformed_file_is_refused_with_its_message() {
    let dir = models().join("malformed-sources");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    let listed: Vec<&str> = MALFORMED.iter().map(|(f, _)| *f).collect();
    assert_eq!(
        files,
        listed,
        "every file of {} has one entry",
        dir.display()
    );
    let model = tiger();
    for (file, expected) in MALFORMED {
        let message = sources_file::load(&dir.join(file), &model)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains(expected),
            "{file}\nexpected: {expected}\ngot:      {message}"
        );
    }
}

/// A model of `n` states named `s0`.. (one action, one observation).
fn model_of(n: usize) -> ModelFile {
    let names: Vec<String> = (0..n).map(|s| format!("s{s}")).collect();
    let text = format!(
        "discount: 0.9\nstates: {}\nactions: a\nobservations: o\nT: a\nidentity\nO: a\nuniform\n",
        names.join(" ")
    );
    pomdp_file::parse(&text).unwrap()
}

/// A distribution over `weights.len()` readings with an exact sum: the
/// weights normalised, the last entry what the others leave.
fn distribution(weights: &[u32]) -> Vec<f64> {
    let total: f64 = weights.iter().map(|&w| f64::from(w)).sum();
    let mut row: Vec<f64> = weights.iter().map(|&w| f64::from(w) / total).collect();
    let last = row.len() - 1;
    row[last] = (1.0 - row[..last].iter().sum::<f64>()).max(0.0);
    row
}

fn toml_row(row: &[f64]) -> String {
    let numbers: Vec<String> = row.iter().map(|p| format!("{p:?}")).collect();
    format!("[{}]", numbers.join(", "))
}

/// `P(o | s)` for every `(o, s)`, read from the TOML values of the table
/// alone: an array of rows, or rows keyed by state name with a `"*"` row.
fn reference(table: &toml::Value, n_states: usize) -> Vec<Vec<f64>> {
    let row = |v: &toml::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect()
    };
    match table {
        toml::Value::Array(rows) => rows.iter().map(row).collect(),
        toml::Value::Table(keyed) => (0..n_states)
            .map(|s| {
                row(keyed
                    .get(&format!("s{s}"))
                    .or_else(|| keyed.get("*"))
                    .unwrap())
            })
            .collect(),
        other => panic!("not a table: {other:?}"),
    }
}

/// How a random table is written: the array form, or keyed rows with the
/// states `keyed` named and a `"*"` row for the others.
fn random_file(
    rows: &[Vec<f64>],
    keyed: Option<&[bool]>,
    star: &[f64],
    phase: usize,
    patrol: usize,
) -> String {
    let table = match keyed {
        None => {
            let rows: Vec<String> = rows.iter().map(|r| toml_row(r)).collect();
            format!("[{}]", rows.join(", "))
        }
        Some(named) => {
            let mut entries = vec![format!("\"*\" = {}", toml_row(star))];
            for (s, row) in rows.iter().enumerate() {
                if named[s] {
                    entries.push(format!("s{s} = {}", toml_row(row)));
                }
            }
            format!("{{ {} }}", entries.join(", "))
        }
    };
    let readings = rows[0].len();
    let mut text =
        format!("[[source]]\nname = \"r\"\nid = 7\ncost = 0.25\nreadings = {readings}\n");
    if patrol == 0 {
        text += &format!("likelihood = {table}\n");
    } else {
        let tables = vec![format!("{{ likelihood = {table} }}"); patrol];
        text += &format!("phase = {phase}\npatrol = [{}]\n", tables.join(", "));
    }
    text
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn built_tables_hold_the_files_probabilities(
        n_states in 1usize..6,
        n_readings in 1usize..5,
        seed_rows in prop::collection::vec(prop::collection::vec(0u32..5, 5), 7),
        named in prop::collection::vec(any::<bool>(), 6),
        keyed in any::<bool>(),
        patrol in 0usize..3,
    ) {
        let weights = |w: &[u32]| -> Vec<u32> {
            let mut w = w[..n_readings].to_vec();
            w[0] += 1; // never all zero
            w
        };
        let rows: Vec<Vec<f64>> = (0..n_states).map(|s| distribution(&weights(&seed_rows[s]))).collect();
        let star = distribution(&weights(&seed_rows[6]));
        let text = random_file(&rows, keyed.then_some(&named[..n_states]), &star, patrol.saturating_sub(1), patrol);
        let model = model_of(n_states);
        let file: SourcesFile = sources_file::parse(&text, &model).unwrap();
        let value: toml::Value = toml::from_str(&text).unwrap();
        let source = &value["source"][0];
        let spec = &file.sources[0];
        prop_assert_eq!(spec.readings.len(), n_readings);
        for (j, table) in spec.cycle.iter().enumerate() {
            let written = match source.get("patrol") {
                Some(p) => &p[j]["likelihood"],
                None => &source["likelihood"],
            };
            let expected = reference(written, n_states);
            for (s, row) in expected.iter().enumerate() {
                for (o, &p) in row.iter().enumerate() {
                    prop_assert_eq!(table.likelihood(o)[s].to_bits(), p.to_bits(), "P({} | {})", o, s);
                }
            }
        }
    }
}

// A sources file that is not TOML, or not the schema, is named in the
// error a command line prints; one that cannot be read names itself once.
#[test]
fn a_bad_sources_file_is_named_on_the_command_line() {
    let dir = std::env::temp_dir().join(format!("sources-named-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("posts.toml");
    std::fs::write(&bad, "not = [toml\n").unwrap();
    let message = format!(
        "{:#}",
        sources_file::load_named(&bad, &tiger()).unwrap_err()
    );
    assert!(
        message.starts_with(&format!(
            "{} is not a valid sources file: TOML parse error at line 1, column 12",
            bad.display()
        )),
        "{message}"
    );
    let missing = dir.join("missing.toml");
    let message = format!(
        "{:#}",
        sources_file::load_named(&missing, &tiger()).unwrap_err()
    );
    assert_eq!(message.matches("missing.toml").count(), 1, "{message}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Patterns whose matches (patterns x states not named, over the tables)
/// pass `limits::MAX_PATTERN_MATCHES` are refused before any is matched;
/// the states a table names are not counted.
#[test]
fn patterns_are_counted_and_capped() {
    // 4096 states s0..s4095; the pattern "?<p>" matches state s<p> alone.
    let n = 1 << 12;
    let model = model_of(n);
    let file = |patterns: usize, named: &[usize]| {
        let mut text = String::from(
            "[[source]]\nname = \"s\"\nid = 1\ncost = 1.0\nreadings = [\"a\", \"b\"]\n[source.likelihood]\n",
        );
        for p in 0..patterns {
            let row = if p % 2 == 0 {
                "[0.9, 0.1]"
            } else {
                "[0.2, 0.8]"
            };
            text.push_str(&format!("\"?{p}\" = {row}\n"));
        }
        for s in named {
            text.push_str(&format!("s{s} = [0.5, 0.5]\n"));
        }
        text
    };
    // 4096 patterns x 4096 states is the cap itself: read, each state's row
    // its own pattern's.
    let read = sources_file::parse(&file(n, &[]), &model).unwrap();
    let table = read.sources[0].at(0);
    assert_eq!(table.likelihood(0)[0], 0.9);
    assert_eq!(table.likelihood(0)[4095], 0.2);
    // One pattern more (it would match nothing: there is no s4096): over
    // the cap, refused as that, before any match.
    let over = sources_file::parse(&file(n + 1, &[]), &model)
        .unwrap_err()
        .to_string();
    assert!(over.contains("limits::MAX_PATTERN_MATCHES"), "{over}");
    // With s7 named, 4097 x 4095 is under the cap: the refusal is then the
    // pattern that matches no state left unnamed ("?7"; "?4096" comes
    // after it in key order).
    let under = sources_file::parse(&file(n + 1, &[7]), &model)
        .unwrap_err()
        .to_string();
    assert!(
        under.contains("the pattern \"?4096\", which matches no state")
            || under.contains("the pattern \"?7\", which matches no state"),
        "{under}"
    );
    // A named state's own row wins over the pattern that matches it, and
    // the pattern's over "*".
    let text = "[[source]]\nname = \"s\"\nid = 1\ncost = 1.0\nreadings = [\"a\", \"b\"]\nlikelihood = { \"*\" = [0.5, 0.5], \"s1*\" = [0.9, 0.1], s10 = [0.7, 0.3] }\n";
    let table = &sources_file::parse(text, &model).unwrap().sources[0];
    let p = |s: usize| table.at(0).likelihood(0)[s];
    assert_eq!((p(10), p(11), p(1999), p(2)), (0.7, 0.9, 0.9, 0.5));
}
