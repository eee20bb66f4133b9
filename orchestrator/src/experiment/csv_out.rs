//! `results.csv` (one row per arm) and `runs.csv` (one row per run),
//! written by the `csv` crate from serde rows: the header is the row
//! struct's field names, quoting is the crate's.
//!
//! Floats keep the text the files have always had, Rust's `Display`
//! (shortest round trip: `1`, not the `1.0` the crate would write), and a
//! missing value is an empty field.

use serde::{Serialize, Serializer};

use super::ArmResult;
use super::summary::{ENTROPY_STEPS, RunRow};

// The rows name one column per entry of `ENTROPY_STEPS`.
const _: () = assert!(matches!(ENTROPY_STEPS, [1, 5, 10, 20]));

/// `v` as `Display` writes it.
fn display<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// `v` as `Display` writes it, or an empty field.
fn display_opt<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.collect_str(x),
        None => s.serialize_none(),
    }
}

/// The `i`-th entropy column of a row (`None`: the run ended before).
fn entropy(v: &[Option<f64>], i: usize) -> Option<f64> {
    v.get(i).copied().flatten()
}

/// One row of `results.csv`.
#[derive(Serialize)]
struct SummaryRow<'a> {
    arm: &'a str,
    policy: &'a str,
    #[serde(serialize_with = "display")]
    budget: f64,
    runs: usize,
    #[serde(serialize_with = "display")]
    mean_return: f64,
    #[serde(serialize_with = "display")]
    se_return: f64,
    #[serde(serialize_with = "display")]
    sd_return: f64,
    #[serde(serialize_with = "display")]
    goal_rate: f64,
    #[serde(serialize_with = "display")]
    mean_steps: f64,
    #[serde(serialize_with = "display")]
    obstacle_share: f64,
    #[serde(serialize_with = "display_opt")]
    entropy_t1: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t5: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t10: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t20: Option<f64>,
    #[serde(serialize_with = "display")]
    uavs_per_step: f64,
    #[serde(serialize_with = "display")]
    spent_per_step: f64,
    #[serde(serialize_with = "display")]
    max_spent: f64,
    max_uavs: usize,
    #[serde(serialize_with = "display")]
    requests_per_step: f64,
    refusals: u64,
    missing: u64,
    #[serde(serialize_with = "display")]
    mi_per_step: f64,
    #[serde(serialize_with = "display_opt")]
    mi_ratio_min: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    mi_ratio_mean: Option<f64>,
    mi_ratio_steps: usize,
}

/// One row of `runs.csv`.
#[derive(Serialize)]
struct RunCsvRow<'a> {
    arm: &'a str,
    episode: u64,
    #[serde(serialize_with = "display")]
    discounted_return: f64,
    reached_goal: bool,
    steps: usize,
    uavs_asked: usize,
    #[serde(serialize_with = "display")]
    spent: f64,
    refusals: u32,
    missing: u64,
    #[serde(serialize_with = "display_opt")]
    entropy_t1: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t5: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t10: Option<f64>,
    #[serde(serialize_with = "display_opt")]
    entropy_t20: Option<f64>,
}

/// `rows` as CSV text, the header first.
fn to_csv<T: Serialize>(rows: impl IntoIterator<Item = T>) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row)?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

/// The summary as CSV: one row per arm.
pub(super) fn summary_csv(results: &[ArmResult]) -> anyhow::Result<String> {
    to_csv(results.iter().map(|r| {
        let s = &r.summary;
        SummaryRow {
            arm: &s.arm,
            policy: &s.policy,
            budget: s.budget,
            runs: s.runs,
            mean_return: s.mean_return,
            se_return: s.se_return,
            sd_return: s.sd_return,
            goal_rate: s.goal_rate,
            mean_steps: s.mean_steps,
            obstacle_share: s.obstacle_share,
            entropy_t1: entropy(&s.entropy_at, 0),
            entropy_t5: entropy(&s.entropy_at, 1),
            entropy_t10: entropy(&s.entropy_at, 2),
            entropy_t20: entropy(&s.entropy_at, 3),
            uavs_per_step: s.uavs_per_step,
            spent_per_step: s.spent_per_step,
            max_spent: s.max_spent,
            max_uavs: s.max_uavs,
            requests_per_step: s.requests_per_step,
            refusals: s.refusals,
            missing: s.missing,
            mi_per_step: s.mi_per_step,
            mi_ratio_min: s.mi_ratio_min,
            mi_ratio_mean: s.mi_ratio_mean,
            mi_ratio_steps: s.mi_ratio_steps,
        }
    }))
}

/// Every run as CSV.
pub(super) fn runs_csv(rows: &[RunRow]) -> anyhow::Result<String> {
    to_csv(rows.iter().map(|r| RunCsvRow {
        arm: &r.arm,
        episode: r.episode,
        discounted_return: r.discounted_return,
        reached_goal: r.reached_goal,
        steps: r.steps,
        uavs_asked: r.uavs_asked,
        spent: r.spent,
        refusals: r.refusals,
        missing: r.missing,
        entropy_t1: entropy(&r.entropy, 0),
        entropy_t5: entropy(&r.entropy, 1),
        entropy_t10: entropy(&r.entropy, 2),
        entropy_t20: entropy(&r.entropy, 3),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(arm: &str, entropy: Vec<Option<f64>>) -> RunRow {
        RunRow {
            arm: arm.to_string(),
            episode: 4,
            discounted_return: -3.0,
            reached_goal: true,
            steps: 12,
            uavs_asked: 7,
            spent: 7.5,
            refusals: 0,
            missing: 1,
            entropy,
        }
    }

    #[test]
    fn runs_csv_keeps_the_header_quoting_and_float_text() {
        let rows = [
            run("greedy-2", vec![Some(2.0), Some(0.25), None, None]),
            run("a,\"b\"", vec![Some(1e-7), None, None, None]),
        ];
        assert_eq!(
            runs_csv(&rows).unwrap(),
            "arm,episode,discounted_return,reached_goal,steps,uavs_asked,spent,refusals,missing,\
             entropy_t1,entropy_t5,entropy_t10,entropy_t20\n\
             greedy-2,4,-3,true,12,7,7.5,0,1,2,0.25,,\n\
             \"a,\"\"b\"\"\",4,-3,true,12,7,7.5,0,1,0.0000001,,,\n"
        );
    }
}
