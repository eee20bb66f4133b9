//! From the runs of each arm to the study's numbers: per-arm summaries and
//! paired comparisons. Pure: no processes, no files.

use serde::Serialize;
use shared::stats::{Summary, paired_difference};

use crate::run::CollectedEpisode;

/// The steps at which the tables report the mean belief entropy. Steps count
/// from 1 here, as in scenario.md: the entropy "at t" is that of the belief
/// after all of the t-th step's updates, `H(b_t)` (the trace's step `t - 1`),
/// and `H(b_0)` is the initial belief's (ln 64 for the paper).
pub const ENTROPY_STEPS: [usize; 4] = [1, 5, 10, 20];

/// The mutual information below which a step's greedy / optimal ratio is not
/// counted (0 / 0: the belief is certain or no UAV sees anything new).
const RATIO_FLOOR: f64 = 1e-12;

/// One run (episode) of one arm, as the files list it.
#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    pub arm: String,
    pub episode: u64,
    pub discounted_return: f64,
    pub reached_goal: bool,
    pub steps: usize,
    pub uavs_asked: usize,
    pub spent: f64,
    pub refusals: u32,
    pub missing: u64,
    /// `H(b_t)`, t in [`ENTROPY_STEPS`] (None: the run ended before).
    pub entropy: Vec<Option<f64>>,
}

/// One arm's results.
#[derive(Clone, Debug, Serialize)]
pub struct ArmSummary {
    pub arm: String,
    pub policy: String,
    pub budget: f64,
    pub runs: usize,
    pub mean_return: f64,
    pub se_return: f64,
    pub sd_return: f64,
    /// Fraction of runs that reached the goal.
    pub goal_rate: f64,
    pub mean_steps: f64,
    /// Mean entropy at [`ENTROPY_STEPS`], over the runs still going (None:
    /// no run got there).
    pub entropy_at: Vec<Option<f64>>,
    /// Mean `H(b_t)`, t = 0, 1, ... over the runs still going at t (for the
    /// figure); t = 0 is the initial belief.
    pub entropy_curve: Vec<f64>,
    /// UAVs asked per step (granted requests only).
    pub uavs_per_step: f64,
    /// Budget spent per step.
    pub spent_per_step: f64,
    /// The most any step spent (never above the budget).
    pub max_spent: f64,
    /// The most UAVs any step asked.
    pub max_uavs: usize,
    /// Perception requests sent per step (granted or not).
    pub requests_per_step: f64,
    /// Perception requests refused (0 for every built-in policy).
    pub refusals: u64,
    /// Readings that never came.
    pub missing: u64,
    /// Mean `I(s; ω)` of the asked set per step.
    pub mi_per_step: f64,
    /// The policy's mutual information over the optimal subset's, over the
    /// audited steps with a positive optimum: min, mean, and how many steps.
    pub mi_ratio_min: Option<f64>,
    pub mi_ratio_mean: Option<f64>,
    pub mi_ratio_steps: usize,
    /// Visits per cell (true cells `s_t`, and the final cell of each run).
    pub visits: Vec<u64>,
    /// The share of those visits on obstacle cells.
    pub obstacle_share: f64,
}

/// A paired comparison of two arms on the same seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Paired {
    pub a: String,
    pub b: String,
    /// Mean of `return(a) - return(b)` over the runs.
    pub mean_difference: f64,
    /// Its standard error.
    pub se: f64,
    /// `mean / se`; `None` (`null` in results.json) when every run's
    /// difference is the same (`se` = 0).
    pub z: Option<f64>,
}

/// Per-run rows of one arm.
pub fn run_rows(arm: &str, episodes: &[CollectedEpisode]) -> Vec<RunRow> {
    episodes
        .iter()
        .map(|e| RunRow {
            arm: arm.to_string(),
            episode: e.episode,
            discounted_return: e.discounted_return,
            reached_goal: e.reached_goal,
            steps: e.steps.len(),
            uavs_asked: e.steps.iter().map(|s| s.record.asked.len()).sum(),
            spent: e.steps.iter().map(|s| s.record.spent).sum(),
            refusals: e.steps.iter().map(|s| s.refusals).sum(),
            missing: e.missing,
            entropy: ENTROPY_STEPS
                .iter()
                .map(|&t| e.steps.get(t - 1).map(|s| s.record.entropy))
                .collect(),
        })
        .collect()
}

/// Summarises one arm's runs on a grid of `n_cells` cells whose initial
/// belief has entropy `initial_entropy`.
// Long: every column of the arm's row computed in one place, in the row's order.
pub fn summarise(
    arm: &str,
    policy: &str,
    budget: f64,
    episodes: &[CollectedEpisode],
    n_cells: usize,
    obstacles: &[usize],
    initial_entropy: f64,
) -> ArmSummary {
    let returns: Vec<f64> = episodes.iter().map(|e| e.discounted_return).collect();
    let r = Summary::of(&returns);
    let runs = episodes.len();
    let steps: usize = episodes.iter().map(|e| e.steps.len()).sum();
    let per_step = |total: f64| {
        if steps == 0 {
            0.0
        } else {
            total / steps as f64
        }
    };
    let all_steps = || episodes.iter().flat_map(|e| e.steps.iter());
    let horizon = episodes.iter().map(|e| e.steps.len()).max().unwrap_or(0);
    let mut sums = vec![0.0; horizon];
    let mut counts = vec![0usize; horizon];
    let mut visits = vec![0u64; n_cells];
    for e in episodes {
        for (t, s) in e.steps.iter().enumerate() {
            sums[t] += s.record.entropy;
            counts[t] += 1;
            if let Some(v) = visits.get_mut(s.record.cell) {
                *v += 1;
            }
        }
        if let Some(last) = e.steps.last()
            && let Some(v) = visits.get_mut(last.record.next_cell)
        {
            *v += 1;
        }
    }
    let entropy_curve: Vec<f64> = std::iter::once(initial_entropy)
        .chain(sums.iter().zip(&counts).map(|(s, &c)| s / c as f64))
        .collect();
    let ratios: Vec<f64> = all_steps()
        .filter_map(|s| {
            s.optimal_mutual_information
                .filter(|&opt| opt > RATIO_FLOOR)
                .map(|opt| s.record.mutual_information / opt)
        })
        .collect();
    let total_visits: u64 = visits.iter().sum();
    let on_obstacles: u64 = obstacles.iter().filter_map(|&c| visits.get(c)).sum();
    ArmSummary {
        obstacle_share: if total_visits == 0 {
            0.0
        } else {
            on_obstacles as f64 / total_visits as f64
        },
        arm: arm.to_string(),
        policy: policy.to_string(),
        budget,
        runs,
        mean_return: r.mean,
        se_return: r.se,
        sd_return: r.sd,
        goal_rate: if runs == 0 {
            0.0
        } else {
            episodes.iter().filter(|e| e.reached_goal).count() as f64 / runs as f64
        },
        mean_steps: if runs == 0 {
            0.0
        } else {
            steps as f64 / runs as f64
        },
        entropy_at: ENTROPY_STEPS
            .iter()
            .map(|&t| entropy_curve.get(t).copied())
            .collect(),
        entropy_curve,
        uavs_per_step: per_step(all_steps().map(|s| s.record.asked.len() as f64).sum()),
        spent_per_step: per_step(all_steps().map(|s| s.record.spent).sum()),
        max_spent: all_steps().map(|s| s.record.spent).fold(0.0, f64::max),
        max_uavs: all_steps().map(|s| s.record.asked.len()).max().unwrap_or(0),
        requests_per_step: per_step(all_steps().map(|s| f64::from(s.requests)).sum()),
        refusals: all_steps().map(|s| u64::from(s.refusals)).sum(),
        missing: episodes.iter().map(|e| e.missing).sum(),
        mi_per_step: per_step(all_steps().map(|s| s.record.mutual_information).sum()),
        mi_ratio_min: ratios.iter().copied().reduce(f64::min),
        mi_ratio_mean: (!ratios.is_empty())
            .then(|| ratios.iter().sum::<f64>() / ratios.len() as f64),
        mi_ratio_steps: ratios.len(),
        visits,
    }
}

/// `a - b` on the same episodes (matched by episode number); None if the
/// arms did not run the same episodes.
pub fn paired(a: (&str, &[CollectedEpisode]), b: (&str, &[CollectedEpisode])) -> Option<Paired> {
    let (na, ea) = a;
    let (nb, eb) = b;
    if ea.len() != eb.len() || ea.iter().zip(eb).any(|(x, y)| x.episode != y.episode) {
        return None;
    }
    let ra: Vec<f64> = ea.iter().map(|e| e.discounted_return).collect();
    let rb: Vec<f64> = eb.iter().map(|e| e.discounted_return).collect();
    let d = paired_difference(&ra, &rb)?;
    Some(Paired {
        a: na.to_string(),
        b: nb.to_string(),
        mean_difference: d.mean,
        se: d.se,
        z: (d.se > 0.0).then(|| d.mean / d.se),
    })
}

/// Whether two arms produced the very same runs (lazy greedy must reproduce
/// greedy): same returns bit for bit and the same steps.
pub fn identical(a: &[CollectedEpisode], b: &[CollectedEpisode]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.discounted_return.to_bits() == y.discounted_return.to_bits()
                && x.steps.len() == y.steps.len()
                && x.steps.iter().zip(&y.steps).all(|(p, q)| {
                    p.record.asked == q.record.asked
                        && p.record.readings == q.record.readings
                        && p.record.next_cell == q.record.next_cell
                        && p.record.mutual_information.to_bits()
                            == q.record.mutual_information.to_bits()
                })
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::CollectedStep;
    use shared::episode::StepRecord;

    fn step(t: usize, cell: usize, next: usize, asked: &[u32], entropy: f64) -> CollectedStep {
        CollectedStep {
            record: StepRecord {
                t,
                cell,
                action: "up".to_string(),
                next_cell: next,
                reward: -1.0,
                own_reading: next,
                asked: asked.to_vec(),
                readings: asked.iter().map(|_| Some(next)).collect(),
                spent: asked.len() as f64,
                mutual_information: 0.5 * asked.len() as f64,
                entropy,
            },
            optimal_mutual_information: Some(1.0),
            requests: u32::from(!asked.is_empty()),
            refusals: 0,
        }
    }

    fn episode(n: u64, ret: f64, steps: Vec<CollectedStep>, goal: bool) -> CollectedEpisode {
        CollectedEpisode {
            episode: n,
            steps,
            discounted_return: ret,
            reached_goal: goal,
            missing: 0,
        }
    }

    #[test]
    fn summaries_count_what_happened() {
        let eps = vec![
            episode(
                0,
                1.0,
                vec![step(0, 0, 1, &[3], 2.0), step(1, 1, 2, &[3, 4], 1.0)],
                true,
            ),
            episode(1, 3.0, vec![step(0, 0, 0, &[], 4.0)], false),
        ];
        let s = summarise("greedy-2", "greedy", 2.0, &eps, 4, &[1], 5.0);
        assert_eq!(s.runs, 2);
        assert_eq!(s.mean_return, 2.0);
        assert_eq!(s.goal_rate, 0.5);
        assert_eq!(s.mean_steps, 1.5);
        // H(b_0), then H(b_1) over both runs, H(b_2) over the one still
        // going.
        assert_eq!(s.entropy_curve, vec![5.0, 3.0, 1.0]);
        assert_eq!(s.entropy_at, vec![Some(3.0), None, None, None]);
        assert_eq!(s.uavs_per_step, 1.0);
        assert_eq!(s.max_uavs, 2);
        assert_eq!(s.max_spent, 2.0);
        // s_0 of both runs at cell 0, s_1 = 1 and the final cells 2 and 0.
        assert_eq!(s.visits, vec![3, 1, 1, 0]);
        assert_eq!(s.obstacle_share, 0.2);
        // Ratios: 0.5, 1.0, 0.0 (the empty set at a positive optimum).
        assert_eq!(s.mi_ratio_steps, 3);
        assert_eq!(s.mi_ratio_min, Some(0.0));
        assert_eq!(s.mi_ratio_mean, Some(0.5));
        let rows = run_rows("greedy-2", &eps);
        assert_eq!(rows[0].uavs_asked, 3);
        assert_eq!(rows[0].entropy, vec![Some(2.0), None, None, None]);
        assert_eq!(rows[1].entropy, vec![Some(4.0), None, None, None]);
    }

    #[test]
    fn paired_differences_need_the_same_episodes() {
        let a = vec![episode(0, 2.0, vec![], true), episode(1, 4.0, vec![], true)];
        let b = vec![episode(0, 1.0, vec![], true), episode(1, 2.0, vec![], true)];
        let p = paired(("a", &a), ("b", &b)).expect("same episodes");
        assert_eq!(p.mean_difference, 1.5);
        assert!((p.se - 0.5).abs() < 1e-12, "{}", p.se);
        assert!((p.z.unwrap() - 3.0).abs() < 1e-9);
        assert!(paired(("a", &a), ("b", &b[..1])).is_none());
        // The same difference in every run: no spread, no z (never NaN).
        let c = vec![episode(0, 3.0, vec![], true), episode(1, 5.0, vec![], true)];
        let p = paired(("c", &c), ("a", &a)).expect("same episodes");
        assert_eq!((p.mean_difference, p.se, p.z), (1.0, 0.0, None));
        assert!(identical(&a, &a));
        assert!(!identical(&a, &b));
    }
}
