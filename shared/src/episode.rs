//! One episode of a [`Task`] (the paper's experiment, or any model with its
//! sources), as pure functions of a seed.
//!
//! The step (scenario.md, "One step") is split by who owns each part, so that
//! the processes and the in-process [`run_episode`] call the very same code:
//!
//! | part | owner | here |
//! | --- | --- | --- |
//! | the true state, motion, reward, own reading | orchestrator | [`World`] |
//! | belief, action, selection, folding readings | robot | [`Robot`] |
//! | a UAV's reading of the true state | uav-swarm | [`uav_reading`] |
//!
//! Every draw comes from [`stream_rng`] keyed by `(seed, stream, id, episode,
//! step)`, so a run is a function of its seed alone.
//!
//! The states are called cells in the names below (the grid's word); on any
//! task they are the POMDP's state indices.
//!
//! **Step numbering.** Step `t` (from 0) starts from belief `b_t` and true
//! state `s_t`; the robot acts `a_t = π(b_t)`; the world moves to `s_{t+1}`
//! and earns `R(s_t, a_t)`; the own reading and the UAV readings are of
//! `s_{t+1}`; the sources are at their step-`t` tables (a UAV at its step-`t`
//! position); the belief after all of step `t`'s updates is `b_{t+1}`. The
//! step that reaches a terminal state (the grid's goal) is completed, then
//! the episode ends with `t_end = t + 1`; otherwise `t_end = horizon`.
//!
//! **Return.** `Σ_{t < t_end} γ^t R(s_t, a_t) + γ^{t_end} F(s_{t_end})`, with
//! `F` the task's [`final_reward`](Task::final_reward) (the grid: `R(s)`,
//! so its return is the paper's `Σ γ^t R(s_t) + γ^{t_end} R(s_{t_end})`; a
//! model file: 0).

use crate::belief::{Belief, BeliefError};
use crate::grid::GridWorld;
use crate::pbvi::{self, BeliefSet, PbviConfig, PbviError, Policy, Solution};
use crate::rng::{Stream, stream_rng, uniform01};
use crate::scenario::PlanningBeliefs;
use crate::select::{Candidate, SelectError, SelectionPolicy, total_cost};
use crate::source::Source;
use crate::task::{Task, sample_observation, sample_transition};

/// Solves the scenario's POMDP with the scenario's planning settings
/// (`planning` in the scenario file).
pub fn plan(grid: &GridWorld) -> Result<Solution, PbviError> {
    let planning = &grid.scenario().planning;
    let n = grid.n_cells();
    let beliefs = match planning.beliefs {
        PlanningBeliefs::OneHot => BeliefSet::one_hot(n),
        PlanningBeliefs::Uniform { count, seed } => {
            let mut rng = stream_rng(seed, Stream::BeliefSampling, 0, 0, 0);
            BeliefSet::uniform(n, count, &mut rng)
        }
    };
    let config = PbviConfig {
        epsilon: planning.epsilon,
        max_iterations: planning.max_iterations,
        prune: true,
    };
    pbvi::solve(grid.pomdp(), &beliefs, &config)
}

/// What the world reports after the robot's action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// `s_t`, the cell the action was taken in.
    pub cell: usize,
    /// `s_{t+1}`.
    pub next_cell: usize,
    /// `R(s_t, a_t)`.
    pub reward: f64,
    /// The robot's own reading of `s_{t+1}`.
    pub own_reading: usize,
    /// Whether `s_{t+1}` ends the episode (the grid's goal).
    pub reached_goal: bool,
}

/// The ground truth of one episode: the orchestrator's side of a step.
#[derive(Clone, Debug)]
pub struct World<'g> {
    task: &'g dyn Task,
    seed: u64,
    episode: u64,
    t: usize,
    cell: usize,
    discounted: f64,
    discount: f64,
}

impl<'g> World<'g> {
    /// Episode `episode` of the run with `seed`, at the task's start state
    /// for it.
    pub fn new(task: &'g dyn Task, seed: u64, episode: u64) -> Self {
        World {
            task,
            seed,
            episode,
            t: 0,
            cell: task.start_state(seed, episode),
            discounted: 0.0,
            discount: 1.0,
        }
    }

    /// The step counter `t`.
    pub fn t(&self) -> usize {
        self.t
    }

    /// The true cell `s_t`.
    pub fn cell(&self) -> usize {
        self.cell
    }

    /// `Σ_{τ < t} γ^τ R(s_τ)` so far.
    pub fn discounted_reward(&self) -> f64 {
        self.discounted
    }

    /// Steps 2 and 3 of the step: the true move `s_{t+1} ~ T(s_t, a_t, ·)`,
    /// the reward `R(s_t, a_t)` and the robot's own reading
    /// `o ~ O(s_{t+1}, a_t, ·)`. `action` must be one of the model's (the
    /// orchestrator refuses others before calling this).
    pub fn step(&mut self, action: usize) -> Transition {
        let (seed, episode, t) = (self.seed, self.episode, self.t as u64);
        let u_motion = uniform01(&mut stream_rng(seed, Stream::Motion, 0, episode, t));
        let u_sensor = uniform01(&mut stream_rng(seed, Stream::RobotSensor, 0, episode, t));
        let cell = self.cell;
        let pomdp = self.task.pomdp();
        let next_cell = sample_transition(pomdp, cell, action, u_motion);
        let own_reading = sample_observation(pomdp, next_cell, action, u_sensor);
        let reward = self.task.reward(cell, action);
        self.discounted += self.discount * reward;
        self.discount *= pomdp.gamma();
        self.cell = next_cell;
        self.t += 1;
        Transition {
            cell,
            next_cell,
            reward,
            own_reading,
            reached_goal: self.task.is_terminal(next_cell),
        }
    }

    /// The episode's return once it has ended at `t_end = t`: the rewards so
    /// far plus the final `γ^{t_end} F(s_{t_end})`.
    pub fn episode_return(&self) -> f64 {
        self.discounted + self.discount * self.task.final_reward(self.cell)
    }
}

/// The uniform draw in `[0, 1)` of UAV `uav_id`'s reading at step `t` of
/// `episode`: the stream of `(seed, UAV reading, id, episode, t)`. The
/// orchestrator sends it with each observe request, so that a reading is a
/// pure function of the UAV's source, the true state and this draw,
/// whatever process (or language) makes it.
pub fn uav_draw(seed: u64, uav_id: u32, episode: u64, t: u64) -> f64 {
    let mut rng = stream_rng(seed, Stream::UavReading, u64::from(uav_id), episode, t);
    uniform01(&mut rng)
}

/// A UAV's reading of the true cell `s_{t+1}` at step `t`, drawn from its own
/// source with [`uav_draw`].
pub fn uav_reading(
    seed: u64,
    uav_id: u32,
    episode: u64,
    t: usize,
    source: &Source,
    true_cell: usize,
) -> usize {
    source.reading_for_uniform(true_cell, uav_draw(seed, uav_id, episode, t as u64))
}

/// The robot's side of a step: its belief, its plan and its perception
/// policy.
#[derive(Clone, Debug)]
pub struct Robot<'p> {
    task: &'p dyn Task,
    policy: &'p Policy,
    selection: SelectionPolicy,
    belief: Belief,
    seed: u64,
    episode: u64,
}

impl<'p> Robot<'p> {
    /// A robot at the start of episode `episode`, with belief `b_0`.
    pub fn new(
        task: &'p dyn Task,
        policy: &'p Policy,
        selection: SelectionPolicy,
        seed: u64,
        episode: u64,
    ) -> Self {
        Robot {
            task,
            policy,
            selection,
            belief: Belief::initial(task.pomdp()),
            seed,
            episode,
        }
    }

    /// The current belief.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// Step 1: `a_t`, the action of the best alpha vector at `b_t` (a
    /// policy is checked against its model when loaded, so it is one of the
    /// model's).
    pub fn act(&self) -> usize {
        self.policy.action(self.belief.as_slice())
    }

    /// Step 3: equation (1) with the own reading. The grid's sensor gives
    /// every cell a positive probability, so this cannot fail there; should
    /// it (a reading impossible under the belief), the belief stays as it
    /// was and the error is returned.
    pub fn observe_own(&mut self, action: usize, reading: usize) -> Result<(), BeliefError> {
        self.belief.update(self.task.pomdp(), action, reading)
    }

    /// Step 4: the sources to ask at step `t`, among `candidates`, within
    /// `budget`. Random selection draws from the stream of `(seed, episode,
    /// t)`, independent of the belief.
    pub fn choose(
        &self,
        t: usize,
        candidates: &[Candidate<'_>],
        budget: f64,
    ) -> Result<crate::select::Selection, SelectError> {
        let mut rng = stream_rng(
            self.seed,
            Stream::RandomSelection,
            0,
            self.episode,
            t as u64,
        );
        self.selection
            .select(self.belief.as_slice(), candidates, budget, &mut rng)
    }

    /// The optimum of equation (8) on the current belief, exact, by branch
    /// and bound ([`crate::select::optimal_value`]): the reference against
    /// which a run measures its policy's mutual information.
    pub fn optimal_mutual_information(
        &self,
        candidates: &[Candidate<'_>],
        budget: f64,
    ) -> Result<f64, SelectError> {
        crate::select::optimal_value(self.belief.as_slice(), candidates, budget)
    }

    /// Step 5: equation (4) with the readings `(source, reading)` received.
    /// If one is impossible under the belief, none is applied.
    pub fn fold_readings<'s>(
        &mut self,
        readings: impl IntoIterator<Item = (&'s Source, usize)>,
    ) -> Result<(), BeliefError> {
        self.belief
            .fold_likelihoods(readings.into_iter().map(|(src, o)| src.likelihood(o)))
    }
}

/// One step of a trace.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// `t`.
    pub t: usize,
    /// `s_t`.
    pub cell: usize,
    /// `a_t`, by name (the grid: "up", "right", "down", "left", "stop").
    pub action: String,
    /// `s_{t+1}`.
    pub next_cell: usize,
    /// `R(s_t)`.
    pub reward: f64,
    /// The robot's own reading of `s_{t+1}`.
    pub own_reading: usize,
    /// The UAV ids asked, in the order the policy picked them.
    pub asked: Vec<u32>,
    /// Their readings, in the same order (`None`: the UAV died or timed out
    /// before replying).
    pub readings: Vec<Option<usize>>,
    /// Sum of the asked UAVs' costs.
    pub spent: f64,
    /// `I(s; ω^ι)` of the chosen set under the belief it was chosen on.
    pub mutual_information: f64,
    /// `H(b_{t+1})`, nats.
    pub entropy: f64,
}

/// A whole episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeTrace {
    /// The run's seed.
    pub seed: u64,
    /// The episode number.
    pub episode: u64,
    /// The steps, in order.
    pub steps: Vec<StepRecord>,
    /// Whether the goal was reached.
    pub reached_goal: bool,
    /// The discounted return.
    pub discounted_return: f64,
    /// `H(b_0)`, nats.
    pub initial_entropy: f64,
}

/// Why an in-process episode could not run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    /// The selection policy rejected its input.
    #[error("selection at step {t}")]
    Select {
        /// The step.
        t: usize,
        /// The cause.
        source: SelectError,
    },
    /// A belief update failed.
    #[error("belief update at step {t}")]
    Belief {
        /// The step.
        t: usize,
        /// The cause.
        source: BeliefError,
    },
}

/// Runs episode `episode` of the task in one process: the reference that
/// the multi-process run must reproduce step for step.
pub fn run_episode(
    task: &dyn Task,
    policy: &Policy,
    selection: SelectionPolicy,
    budget: f64,
    seed: u64,
    episode: u64,
) -> Result<EpisodeTrace, EpisodeError> {
    let mut world = World::new(task, seed, episode);
    let mut robot = Robot::new(task, policy, selection, seed, episode);
    let initial_entropy = robot.belief().entropy();
    let mut steps = Vec::new();
    let mut reached_goal = false;
    // Candidates in increasing UAV id, as the robot process lists them.
    let mut by_id: Vec<usize> = (0..task.source_count()).collect();
    by_id.sort_by_key(|&k| task.source_id(k));
    for t in 0..task.horizon() {
        let action = robot.act();
        let tr = world.step(action);
        robot
            .observe_own(action, tr.own_reading)
            .map_err(|source| EpisodeError::Belief { t, source })?;
        let perceived = perceive(
            task,
            &mut robot,
            &by_id,
            (seed, episode, t),
            tr.next_cell,
            budget,
        )?;
        steps.push(StepRecord {
            t,
            cell: tr.cell,
            action: task.action_name(action),
            next_cell: tr.next_cell,
            reward: tr.reward,
            own_reading: tr.own_reading,
            asked: perceived.asked,
            readings: perceived.readings.into_iter().map(Some).collect(),
            spent: perceived.spent,
            mutual_information: perceived.mutual_information,
            entropy: robot.belief().entropy(),
        });
        if tr.reached_goal {
            reached_goal = true;
            break;
        }
    }
    Ok(EpisodeTrace {
        seed,
        episode,
        steps,
        reached_goal,
        discounted_return: world.episode_return(),
        initial_entropy,
    })
}

/// What one step's perception gave (steps 4 to 6 of the step, in one
/// process).
struct Perceived {
    asked: Vec<u32>,
    readings: Vec<usize>,
    spent: f64,
    mutual_information: f64,
}

/// Steps 4 to 6 in one process: the robot's selection among the UAVs at
/// their step-`t` positions (candidates in increasing UAV id, as the robot
/// process lists them), each chosen UAV's reading of `next_cell` from its
/// own stream, and equation (4).
fn perceive(
    task: &dyn Task,
    robot: &mut Robot<'_>,
    by_id: &[usize],
    (seed, episode, t): (u64, u64, usize),
    next_cell: usize,
    budget: f64,
) -> Result<Perceived, EpisodeError> {
    let candidates: Vec<Candidate<'_>> = by_id
        .iter()
        .map(|&k| Candidate {
            source: task.source_at(k, t),
            cost: task.source_cost(k),
        })
        .collect();
    let chosen = robot
        .choose(t, &candidates, budget)
        .map_err(|source| EpisodeError::Select { t, source })?;
    let readings: Vec<usize> = chosen
        .chosen
        .iter()
        .map(|&k| {
            uav_reading(
                seed,
                task.source_id(by_id[k]),
                episode,
                t,
                candidates[k].source,
                next_cell,
            )
        })
        .collect();
    robot
        .fold_readings(
            chosen
                .chosen
                .iter()
                .zip(&readings)
                .map(|(&k, &o)| (candidates[k].source, o)),
        )
        .map_err(|source| EpisodeError::Belief { t, source })?;
    Ok(Perceived {
        asked: chosen
            .chosen
            .iter()
            .map(|&k| task.source_id(by_id[k]))
            .collect(),
        readings,
        spent: total_cost(&candidates, &chosen.chosen),
        mutual_information: chosen.mutual_information,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn paper() -> (GridWorld, Policy) {
        let grid = GridWorld::new(&Scenario::paper()).unwrap();
        let policy = plan(&grid).unwrap().policy;
        (grid, policy)
    }

    #[test]
    fn the_return_follows_the_accounting_rule() {
        let (grid, policy) = paper();
        let greedy = SelectionPolicy::Greedy { beta: 1.0 };
        for episode in 0..5 {
            let trace = run_episode(&grid, &policy, greedy, 2.0, 11, episode).unwrap();
            let gamma: f64 = 0.95;
            let mut expect = 0.0;
            for s in &trace.steps {
                expect += gamma.powi(s.t as i32) * grid.reward(s.cell);
            }
            let last = trace.steps.last().unwrap();
            let t_end = trace.steps.len();
            expect += gamma.powi(t_end as i32) * grid.reward(last.next_cell);
            assert!((trace.discounted_return - expect).abs() < 1e-12);
            assert_eq!(trace.reached_goal, last.next_cell == grid.goal());
            if !trace.reached_goal {
                assert_eq!(t_end, 40);
            }
            // Consecutive steps chain: s_{t+1} of one is s_t of the next.
            for w in trace.steps.windows(2) {
                assert_eq!(w[0].next_cell, w[1].cell);
            }
            assert_eq!(trace.steps[0].cell, grid.start());
        }
    }

    #[test]
    fn one_seed_one_trace_and_episodes_differ() {
        let (grid, policy) = paper();
        let greedy = SelectionPolicy::Greedy { beta: 1.0 };
        let a = run_episode(&grid, &policy, greedy, 2.0, 3, 0).unwrap();
        let b = run_episode(&grid, &policy, greedy, 2.0, 3, 0).unwrap();
        assert_eq!(a, b);
        let c = run_episode(&grid, &policy, greedy, 2.0, 3, 1).unwrap();
        assert_ne!(a.steps, c.steps);
    }

    #[test]
    fn budgets_are_respected_and_none_asks_nobody() {
        let (grid, policy) = paper();
        for (policy_name, budget, most) in [
            ("greedy", 2.0, 2),
            ("greedy", 1.0, 1),
            ("random-2", 2.0, 2),
            ("none", 2.0, 0),
            ("greedy", 0.0, 0),
        ] {
            let selection: SelectionPolicy = policy_name.parse().unwrap();
            let trace = run_episode(&grid, &policy, selection, budget, 5, 0).unwrap();
            for s in &trace.steps {
                assert!(s.asked.len() <= most, "{policy_name}: {:?}", s.asked);
                assert!(s.spent <= budget + 1e-9);
                assert_eq!(s.asked.len(), s.readings.len());
            }
        }
    }

    #[test]
    fn policies_on_one_seed_share_the_noise_until_their_paths_split() {
        let (grid, policy) = paper();
        let none = run_episode(&grid, &policy, SelectionPolicy::None, 2.0, 9, 0).unwrap();
        let greedy = run_episode(
            &grid,
            &policy,
            SelectionPolicy::Greedy { beta: 1.0 },
            2.0,
            9,
            0,
        )
        .unwrap();
        // Step 0 starts from the same belief, so the same action, the same
        // motion draw and the same own reading.
        assert_eq!(none.steps[0].action, greedy.steps[0].action);
        assert_eq!(none.steps[0].next_cell, greedy.steps[0].next_cell);
        assert_eq!(none.steps[0].own_reading, greedy.steps[0].own_reading);
    }
}
