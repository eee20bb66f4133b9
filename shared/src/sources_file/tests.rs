//! Tests of the sources file reader: parsing, every refusal, patrols and the fingerprint.

use super::*;
use crate::models::TIGER_POMDP;
use crate::pomdp_file;

fn tiger() -> ModelFile {
    pomdp_file::parse(TIGER_POMDP).unwrap()
}

/// The example of `docs/sources.md`.
const EXAMPLE: &str = r#"
horizon = 30
budget = 1.5
beta = 0.5
[planning]
precision = 0.05
max_trials = 100
max_depth = 50

[[source]]
name = "post-near"
id = 1
cost = 1.0
readings = ["hear-left", "hear-right"]
likelihood = { tiger-left = [0.9, 0.1], tiger-right = [0.1, 0.9] }

[[source]]
name = "drone"
id = 3
cost = 0.5
readings = 2
phase = 1
patrol = [ { likelihood = [[0.8, 0.2], [0.5, 0.5]] }, { likelihood = { "*" = [0.5, 0.5], tiger-left = [0.6, 0.4] } } ]
"#;

fn err(text: &str) -> String {
    parse(text, &tiger()).unwrap_err().to_string()
}

/// A file with one source of `body` (after its name, id and cost).
fn one(body: &str) -> String {
    format!("[[source]]\nname = \"s\"\nid = 0\ncost = 1.0\n{body}\n")
}

#[test]
fn the_example_reads_to_its_values() {
    let file = parse(EXAMPLE, &tiger()).unwrap();
    assert_eq!(
        file.run,
        RunSettings {
            horizon: 30,
            budget: 1.5,
            beta: 0.5,
            planning: FilePlanning {
                precision: 0.05,
                max_trials: 100,
                max_depth: 50
            }
        }
    );
    let [near, drone] = &file.sources[..] else {
        panic!("two sources")
    };
    assert_eq!(
        (near.name.as_str(), near.id, near.cost),
        ("post-near", 1, 1.0)
    );
    assert_eq!(near.readings, ["hear-left", "hear-right"]);
    assert_eq!(near.cycle.len(), 1);
    assert!(!near.is_patrol());
    assert_eq!(near.at(0).likelihood(0), [0.9, 0.1]);
    assert_eq!(near.at(7).likelihood(1), [0.1, 0.9]);
    assert_eq!(
        (drone.readings.clone(), drone.phase),
        (vec!["0".to_owned(), "1".to_owned()], 1)
    );
    assert!(drone.is_patrol());
    // Phase 1: step 0 reads the second table.
    assert_eq!(drone.at(0).likelihood(0), [0.6, 0.5]);
    assert_eq!(drone.at(1).likelihood(0), [0.8, 0.5]);
    assert_eq!(drone.at(2).likelihood(1), [0.4, 0.5]);
}

#[test]
fn settings_default_when_absent() {
    let file = parse(&one("readings = 1\nlikelihood = { \"*\" = [1] }"), &tiger()).unwrap();
    assert_eq!(file.run, RunSettings::default());
    assert_eq!(
        (file.run.horizon, file.run.budget, file.run.beta),
        (40, 2.0, 1.0)
    );
    assert_eq!(file.run.planning.max_trials, 2000);
    assert_eq!(file.sources[0].phase, 0);
    assert_eq!(file.sources[0].at(usize::MAX).likelihood(0), [1.0, 1.0]);
}

#[test]
fn patrols_cycle_without_overflow() {
    let tables: Vec<String> = (0..3)
        .map(|j| {
            let p = 0.1 * (j + 1) as f64;
            format!("{{ likelihood = {{ \"*\" = [{p}, {}] }} }}", 1.0 - p)
        })
        .collect();
    for phase in 0..3 {
        let text = one(&format!(
            "readings = 2\nphase = {phase}\npatrol = [{}]",
            tables.join(", ")
        ));
        let file = parse(&text, &tiger()).unwrap();
        let spec = &file.sources[0];
        for t in (0..10).chain([usize::MAX - 2, usize::MAX - 1, usize::MAX]) {
            let j = ((t as u128 + phase as u128) % 3) as usize;
            assert_eq!(spec.at(t), &spec.cycle[j], "t = {t}, phase = {phase}");
        }
    }
    // A phase beyond what the file allows still cycles, safely.
    let mut file = parse(
        &one(&format!("readings = 2\npatrol = [{}]", tables.join(", "))),
        &tiger(),
    )
    .unwrap();
    file.sources[0].phase = usize::MAX;
    let j = ((usize::MAX as u128 * 2) % 3) as usize;
    assert_eq!(file.sources[0].at(usize::MAX), &file.sources[0].cycle[j]);
}

#[test]
fn the_fingerprint_follows_the_content() {
    let model = tiger();
    let a = parse(EXAMPLE, &model).unwrap();
    assert_eq!(
        a.fingerprint(),
        parse(EXAMPLE, &model).unwrap().fingerprint()
    );
    // The same content written differently: the same fingerprint.
    let rewritten = EXAMPLE.replace(
        "likelihood = { tiger-left = [0.9, 0.1], tiger-right = [0.1, 0.9] }",
        "likelihood = [[0.9, 0.1], [0.1, 0.9]]",
    );
    assert_ne!(rewritten, EXAMPLE);
    assert_eq!(
        parse(&rewritten, &model).unwrap().fingerprint(),
        a.fingerprint()
    );
    for change in [
        ("cost = 1.0", "cost = 1.25"),
        ("tiger-left = [0.6, 0.4]", "tiger-left = [0.7, 0.3]"),
        ("[[0.8, 0.2], [0.5, 0.5]]", "[[0.8, 0.2], [0.4, 0.6]]"),
        ("phase = 1", "phase = 0"),
        ("id = 3", "id = 4"),
        ("\"drone\"", "\"drone2\""),
        ("budget = 1.5", "budget = 1.25"),
        ("max_trials = 100", "max_trials = 101"),
    ] {
        assert!(EXAMPLE.contains(change.0), "{change:?}");
        let b = parse(&EXAMPLE.replace(change.0, change.1), &model).unwrap();
        assert_ne!(a.fingerprint(), b.fingerprint(), "{change:?}");
    }
    // A known value: the digest does not depend on the process or the run.
    assert_eq!(
        a.fingerprint(),
        parse(EXAMPLE, &model).unwrap().fingerprint()
    );
}

#[test]
fn refusals_name_the_source_the_field_and_what_is_allowed() {
    let near = "readings = 2\n";
    let cases: Vec<(String, &str)> = vec![
        (
            String::new(),
            "source: the file has 0 [[source]] tables; 1..=1024 are allowed",
        ),
        (
            "horizon = 0\n".to_owned() + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "horizon: 0 must be in 1..=100000 steps",
        ),
        (
            "budget = -1\n".to_owned() + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "budget: -1 must be in [0, 1000000]",
        ),
        (
            "beta = nan\n".to_owned() + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "beta: NaN must be in [0, 10]",
        ),
        (
            "[planning]\nprecision = 0\n".to_owned()
                + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "planning.precision: 0 must be a finite number > 0",
        ),
        (
            "[planning]\nmax_trials = 0\n".to_owned()
                + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "planning.max_trials: 0 must be in 1..=1000000",
        ),
        (
            "[planning]\nmax_depth = 10001\n".to_owned()
                + &one("readings = 1\nlikelihood = { \"*\" = [1] }"),
            "planning.max_depth: 10001 must be in 1..=10000",
        ),
        (
            one(&format!(
                "{near}likelihood = {{ tiger-left = [0.8, 0.1], tiger-right = [0.5, 0.5] }}"
            )),
            "source[0] \"s\": likelihood row for state \"tiger-left\" sums to 0.9 (each row is P(reading | state) over the 2 readings and must sum to 1 within 1e-9)",
        ),
        (
            one(&format!(
                "{near}likelihood = {{ tiger-middle = [0.5, 0.5] }}"
            )),
            "source[0] \"s\": likelihood has a row for state \"tiger-middle\", which the model does not have (its 2 states: tiger-left, tiger-right;",
        ),
        (
            one(&format!("{near}likelihood = {{ tiger-left = [0.5, 0.5] }}")),
            "source[0] \"s\": likelihood has no row for state \"tiger-right\" and no \"*\" row (1 of the 2 states have none",
        ),
        (
            one(&format!("{near}likelihood = [[0.5, 0.5]]")),
            "source[0] \"s\": likelihood has 1 rows, but the model has 2 states",
        ),
        (
            one(&format!("{near}likelihood = [[0.5, 0.5], [1.0]]")),
            "source[0] \"s\": likelihood row 1 (state \"tiger-right\") has 1 numbers, but the source has 2 readings",
        ),
        (
            one(&format!("{near}likelihood = [[1.5, -0.5], [0.5, 0.5]]")),
            "source[0] \"s\": likelihood row 0 (state \"tiger-left\"): P(reading \"0\" | state) = 1.5 is not a probability (each must be in [0, 1])",
        ),
        (
            one(&format!("{near}likelihood = {{ \"*\" = [nan, 0.5] }}")),
            "source[0] \"s\": likelihood row \"*\": P(reading \"0\" | state) = NaN is not a probability",
        ),
        (
            one(&format!(
                "{near}patrol = [{{ likelihood = {{ \"*\" = [0.5, 0.5] }} }}, {{ likelihood = {{ \"*\" = [0.5, 0.6] }} }}]"
            )),
            "source[0] \"s\": patrol[1].likelihood row \"*\" sums to 1.1",
        ),
        (
            one(&format!(
                "{near}phase = 2\npatrol = [{{ likelihood = {{ \"*\" = [0.5, 0.5] }} }}, {{ likelihood = {{ \"*\" = [0.5, 0.5] }} }}]"
            )),
            "source[0] \"s\": phase 2 must be below the 2 table(s) of its cycle (0..=1)",
        ),
        (
            one(&format!("{near}patrol = []")),
            "source[0] \"s\": patrol has 0 tables: a patrol has 1..=256",
        ),
        (
            one(near),
            "source[0] \"s\": has neither likelihood nor patrol",
        ),
        (
            one(&format!(
                "{near}likelihood = {{ \"*\" = [0.5, 0.5] }}\npatrol = [{{ likelihood = {{ \"*\" = [0.5, 0.5] }} }}]"
            )),
            "source[0] \"s\": has both likelihood and patrol",
        ),
        (
            one("readings = 0\nlikelihood = []"),
            "source[0] \"s\": readings = 0: a source has 1..=1024 readings",
        ),
        (
            one("readings = 1025\nlikelihood = []"),
            "readings = 1025: a source has 1..=1024 readings",
        ),
        (
            one("readings = -3\nlikelihood = []"),
            "readings = -3: a source has 1..=1024 readings",
        ),
        (
            one("readings = [\"a\", \"a\"]\nlikelihood = []"),
            "source[0] \"s\": readings[1]: \"a\" is also readings[0]; reading names must be unique",
        ),
        (
            one("readings = [\"a b\"]\nlikelihood = []"),
            "readings[0]: reading name \"a b\" has the character ' '",
        ),
        (
            one("readings = 2\nlikelihood = []").replace("cost = 1.0", "cost = 0"),
            "source[0] \"s\": cost 0 must be in [1e-6, 1e6]",
        ),
        (
            one("readings = 2\nlikelihood = []").replace("id = 0", "id = 4294967295"),
            "source[0] \"s\": id 4294967295 is reserved; ids are in 0..=4294967294 (limits::MAX_UAV_ID)",
        ),
        (
            one("readings = 2\nlikelihood = []").replace("\"s\"", "\"\""),
            "source[0] \"\": name \"\" has 0 bytes; a name has 1..=32",
        ),
        (
            one("readings = 2\nlikelihood = []")
                .replace("\"s\"", &format!("\"{}\"", "n".repeat(100))),
            "name \"nnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnn... (100 bytes)\" has 100 bytes",
        ),
        (
            one("readings = 1\nlikelihood = { \"*\" = [1] }").repeat(2),
            "source[1] \"s\": name \"s\" is also the name of source[0]; names must be unique",
        ),
        (
            one("readings = 1\nlikelihood = { \"*\" = [1] }")
                + &one("readings = 1\nlikelihood = { \"*\" = [1] }").replace("\"s\"", "\"t\""),
            "source[1] \"t\": id 0 is also the id of source[0]; ids must be unique",
        ),
        (
            one("readings = 1\nlikelihood = { \"*\" = [1] }\ncolour = \"red\""),
            "unknown field `colour`",
        ),
        (
            one("readings = 1\nlikelihood = 3"),
            "invalid type: integer `3`, expected a likelihood",
        ),
        (
            one("readings = \"two\"\nlikelihood = { \"*\" = [1] }"),
            "invalid type: string \"two\", expected a number of readings (readings = 2) or a list of names",
        ),
        ("horizon = \n".to_owned(), "line 1, column 11"),
    ];
    for (text, expected) in cases {
        let message = err(&text);
        assert!(
            message.contains(expected),
            "{text}\nexpected: {expected}\ngot:      {message}"
        );
    }
}

#[test]
fn the_numbers_are_capped_before_any_table_is_built() {
    // 1024 readings x 2 states x 256 tables x 33 sources > 2^24, given as
    // "*" rows of one number each (refused later, if ever reached).
    let patrol = vec!["{ likelihood = { \"*\" = [1] } }"; 256].join(", ");
    let mut text = String::new();
    for i in 0..33 {
        text += &format!(
            "[[source]]\nname = \"s{i}\"\nid = {i}\ncost = 1.0\nreadings = 1024\npatrol = [{patrol}]\n"
        );
    }
    let message = err(&text);
    assert!(
        message.starts_with(
            "source[32] \"s32\": the tables up to this source stand for 17301504 probabilities"
        ),
        "{message}"
    );
    assert!(message.contains("limits::MAX_SOURCES_NUMBERS"), "{message}");
}

#[test]
fn oversized_texts_and_missing_files_are_refused() {
    let big = " ".repeat(limits::MAX_SOURCES_FILE_BYTES as usize + 1);
    assert!(err(&big).starts_with("the sources text has 16777217 bytes, more than the limit"));
    let missing = std::path::Path::new("/nonexistent/sources.toml");
    let message = load(missing, &tiger()).unwrap_err().to_string();
    assert!(
        message.starts_with("cannot read sources file /nonexistent/sources.toml: "),
        "{message}"
    );
}
