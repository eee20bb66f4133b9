//! The budget ledger: every perception request of a step, granted or
//! refused, what it cost, and the orchestrator's budget check (the only
//! authority: `select::fits` through `ipc::check_uavs`); then each episode's
//! totals and the run's. Pure: no IPC, no clock.

use std::fmt;

use ipc::{self, Refusal, RobotRequest};
use shared::episode::EpisodeTrace;
use shared::trace::LedgerRequest;

/// One step's ledger.
#[derive(Default)]
pub(super) struct StepLedger {
    /// Every perception request of the step, in order.
    pub(super) requests: Vec<LedgerRequest>,
    /// What the granted ones cost.
    pub(super) spent: f64,
    /// Readings asked for that never came.
    pub(super) missing: u64,
}

impl StepLedger {
    /// The budget check of a perception request for this step (its episode
    /// and step already checked): at most `max_requests` requests, then
    /// `ipc::check_uavs` with `cost_of` the UAVs the robot may name.
    pub(super) fn check(
        &self,
        request: &RobotRequest,
        max_requests: u32,
        budget: f64,
        cost_of: impl Fn(u32) -> Option<f64>,
    ) -> Refusal {
        if self.requests.len() >= max_requests as usize {
            return Refusal::TooManyRequests;
        }
        ipc::check_uavs(request, cost_of, self.spent, budget)
    }

    /// Records a request of `uavs` that the check answered with `refusal`:
    /// a granted one is charged `cost` when granted, a refused one costs
    /// nothing.
    pub(super) fn record(&mut self, uavs: Vec<u32>, refusal: Refusal, cost: f64) {
        let granted = refusal == Refusal::None;
        self.requests.push(LedgerRequest {
            uavs,
            granted,
            refusal: refusal.describe(),
            cost: if granted { cost } else { 0.0 },
        });
        if granted {
            self.spent += cost;
        }
    }

    /// Whether what the step spent fits `budget` (the ledger checked again,
    /// independently of the grant path).
    pub(super) fn within(&self, budget: f64) -> bool {
        shared::select::fits(self.spent, budget)
    }
}

/// An episode's totals; displayed as its line on standard output (`run`'s
/// and `simulate`'s).
pub struct EpisodeSummary {
    pub(super) episode: u64,
    pub(super) discounted_return: f64,
    pub(super) steps: u64,
    pub(super) reached_goal: bool,
    pub(super) asked: u64,
    pub(super) spent: f64,
    pub(super) refusals: u64,
    pub(super) missing: u64,
}

impl EpisodeSummary {
    pub(super) fn new(episode: u64) -> Self {
        EpisodeSummary {
            episode,
            discounted_return: 0.0,
            steps: 0,
            reached_goal: false,
            asked: 0,
            spent: 0.0,
            refusals: 0,
            missing: 0,
        }
    }

    /// Adds a finished step (`reached_goal`: whether it ended on the goal).
    pub(super) fn add_step(&mut self, ledger: &StepLedger, reached_goal: bool) {
        self.steps += 1;
        self.spent += ledger.spent;
        for r in &ledger.requests {
            if r.granted {
                self.asked += r.uavs.len() as u64;
            } else {
                self.refusals += 1;
            }
        }
        self.reached_goal = reached_goal;
        self.missing += ledger.missing;
    }
}

/// Episode 0's, before its first step.
impl Default for EpisodeSummary {
    fn default() -> Self {
        EpisodeSummary::new(0)
    }
}

impl EpisodeSummary {
    /// The totals of an episode run in one process (`simulate`): nothing
    /// refused, nothing missing.
    pub fn of_trace(trace: &EpisodeTrace) -> Self {
        let mut summary = EpisodeSummary::new(trace.episode);
        summary.discounted_return = trace.discounted_return;
        summary.reached_goal = trace.reached_goal;
        for step in &trace.steps {
            summary.steps += 1;
            summary.asked += step.asked.len() as u64;
            summary.spent += step.spent;
        }
        summary
    }

    /// The episode's line up to its refusals; `run` ends it with the
    /// missing readings ([`EpisodeSummary::line`]), `simulate` with the
    /// final belief entropy. Whether it reached the goal only for a task
    /// that has one (`has_goal`: the grid, a model file with `E:` states).
    pub fn head(&self, has_goal: bool) -> impl fmt::Display + '_ {
        struct Head<'a>(&'a EpisodeSummary, bool);
        impl fmt::Display for Head<'_> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let s = self.0;
                write!(
                    f,
                    "episode {}: return {:.3}, {} steps, ",
                    s.episode, s.discounted_return, s.steps
                )?;
                if self.1 {
                    let reached = if s.reached_goal {
                        "reached"
                    } else {
                        "not reached"
                    };
                    write!(f, "goal {reached}, ")?;
                }
                write!(
                    f,
                    "UAVs asked per step {:.2}, budget spent {} ({:.2} per step), refusals {}",
                    s.asked as f64 / s.steps.max(1) as f64,
                    s.spent,
                    s.spent / s.steps.max(1) as f64,
                    s.refusals,
                )
            }
        }
        Head(self, has_goal)
    }

    /// `run`'s line of the episode: [`EpisodeSummary::head`], then the
    /// missing readings.
    pub fn line(&self, has_goal: bool) -> impl fmt::Display + '_ {
        struct Line<'a>(&'a EpisodeSummary, bool);
        impl fmt::Display for Line<'_> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "{}, missing readings {}",
                    self.0.head(self.1),
                    self.0.missing
                )
            }
        }
        Line(self, has_goal)
    }
}

/// The finished episodes' totals for the summary line (endless runs keep no
/// per-episode list).
#[derive(Default)]
pub(super) struct Totals {
    pub(super) episodes: u64,
    pub(super) sum_return: f64,
    pub(super) goals: u64,
    pub(super) refusals: u64,
    pub(super) missing: u64,
}

impl Totals {
    /// Adds a finished episode.
    pub(super) fn add(&mut self, done: &EpisodeSummary) {
        self.episodes += 1;
        self.sum_return += done.discounted_return;
        self.goals += u64::from(done.reached_goal);
        self.refusals += done.refusals;
        self.missing += done.missing;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc::RequestKind;

    fn perceive(uavs: &[u32]) -> RobotRequest {
        let mut r = RobotRequest::new(RequestKind::Perceive);
        r.n_uavs = uavs.len() as u32;
        r.uav_ids[..uavs.len()].copy_from_slice(uavs);
        r
    }

    /// UAVs 1 and 2 cost 1, UAV 3 costs 2; no other is attached.
    fn cost_of(id: u32) -> Option<f64> {
        match id {
            1 | 2 => Some(1.0),
            3 => Some(2.0),
            _ => None,
        }
    }

    #[test]
    fn granted_requests_are_charged_and_the_budget_is_enforced() {
        let mut ledger = StepLedger::default();
        let first = perceive(&[1]);
        assert_eq!(ledger.check(&first, 3, 2.0, cost_of), Refusal::None);
        ledger.record(vec![1], Refusal::None, 1.0);
        // 1 + 2 is over a budget of 2: refused, and it costs nothing.
        let second = perceive(&[3]);
        let refusal = ledger.check(&second, 3, 2.0, cost_of);
        assert_eq!(refusal, Refusal::OverBudget);
        ledger.record(vec![3], refusal, 2.0);
        assert_eq!(ledger.spent, 1.0);
        assert_eq!(ledger.requests[1].cost, 0.0);
        assert!(!ledger.requests[1].granted);
        assert_eq!(ledger.requests[1].refusal, Refusal::OverBudget.describe());
        // 1 + 1 fits exactly.
        let third = perceive(&[2]);
        assert_eq!(ledger.check(&third, 3, 2.0, cost_of), Refusal::None);
        ledger.record(vec![2], Refusal::None, 1.0);
        assert_eq!(ledger.spent, 2.0);
        assert!(ledger.within(2.0));
        assert!(!ledger.within(1.5));
    }

    #[test]
    fn requests_past_the_cap_are_refused_before_their_uavs_are_looked_at() {
        let mut ledger = StepLedger::default();
        ledger.record(vec![1], Refusal::None, 1.0);
        ledger.record(vec![9], Refusal::UnknownUav, 0.0);
        let unknown = perceive(&[9]);
        assert_eq!(ledger.check(&unknown, 3, 5.0, cost_of), Refusal::UnknownUav);
        assert_eq!(
            ledger.check(&unknown, 2, 5.0, cost_of),
            Refusal::TooManyRequests
        );
        assert_eq!(
            ledger.check(&perceive(&[2, 2]), 3, 5.0, cost_of),
            Refusal::DuplicateUav
        );
    }

    #[test]
    fn an_episode_counts_asked_uavs_refusals_and_missing_readings() {
        let mut step = StepLedger::default();
        step.record(vec![1, 2], Refusal::None, 2.0);
        step.record(vec![3], Refusal::OverBudget, 2.0);
        step.missing = 1;
        let mut summary = EpisodeSummary::new(4);
        summary.add_step(&step, false);
        summary.add_step(&StepLedger::default(), true);
        summary.discounted_return = -1.5;
        assert_eq!(
            summary.line(true).to_string(),
            "episode 4: return -1.500, 2 steps, goal reached, UAVs asked per step 1.00, budget spent 2 (1.00 per step), refusals 1, missing readings 1"
        );
        // A task without a goal says nothing of one.
        assert_eq!(
            summary.line(false).to_string(),
            "episode 4: return -1.500, 2 steps, UAVs asked per step 1.00, budget spent 2 (1.00 per step), refusals 1, missing readings 1"
        );
        let mut totals = Totals::default();
        totals.add(&summary);
        totals.add(&EpisodeSummary::new(5));
        assert_eq!(
            (
                totals.episodes,
                totals.goals,
                totals.refusals,
                totals.missing
            ),
            (2, 1, 1, 1)
        );
        assert_eq!(totals.sum_return, -1.5);
    }

    #[test]
    fn an_empty_episode_divides_by_one() {
        assert_eq!(
            EpisodeSummary::new(0).line(true).to_string(),
            "episode 0: return 0.000, 0 steps, goal not reached, UAVs asked per step 0.00, budget spent 0 (0.00 per step), refusals 0, missing readings 0"
        );
    }
}
