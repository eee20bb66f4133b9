//! Steps and episodes closed: a step's record completed with the robot's
//! entropy (to the trace, the live view and the collection), its ledger
//! added to the episode's totals and checked again against the budget, an
//! episode's line printed and its totals added to the run's.

use shared::episode::World;

use super::ledger::EpisodeSummary;
use super::{CollectedEpisode, Run, Step};

impl Run<'_, '_> {
    /// Writes the previous step's record, now that its entropy is known.
    pub(super) fn close_record(&mut self, entropy: f64) -> anyhow::Result<()> {
        if let Some(mut open) = self.record.take() {
            open.record.entropy = entropy;
            // A record closed without the robot (the run was cut short) has
            // no belief to show.
            if self.view.is_some() && !entropy.is_nan() {
                self.show(&open);
            }
            if self.hooks.collect {
                self.episodes.current_steps.push(open.collected());
            }
            let lost_wakeups = self.health.lost_wakeups();
            if let Some(out) = self.trace.as_mut() {
                out.write(&open.trace_line(self.args.experiment.seed, self.budget, lost_wakeups))?;
            }
        }
        Ok(())
    }

    /// Adds a finished step to its episode and the run's counters; the
    /// ledger is checked again, independently of the grant path.
    pub(super) fn record_step_summary(&mut self, step: &Step) {
        self.episodes
            .current
            .add_step(&step.ledger, step.transition.reached_goal);
        let stats = &mut self.health.stats;
        stats.steps += 1;
        stats.missing_readings += step.ledger.missing;
        if !step.ledger.within(self.budget) {
            stats.steps_over_budget += 1;
            log::error!(
                "orchestrator: error: episode {} step {} spent {} of a budget of {}",
                self.episode,
                step.t,
                step.ledger.spent,
                self.budget
            );
        }
    }

    /// Ends the current episode: its return, its collection, the progress
    /// bar, its line, the totals.
    pub(super) fn end_episode(&mut self) {
        let mut done = std::mem::replace(
            &mut self.episodes.current,
            EpisodeSummary::new(self.episode + 1),
        );
        done.discounted_return = self.world.as_ref().map_or(0.0, World::episode_return);
        if self.hooks.collect {
            self.episodes.collected.push(CollectedEpisode {
                episode: done.episode,
                steps: std::mem::take(&mut self.episodes.current_steps),
                discounted_return: done.discounted_return,
                reached_goal: done.reached_goal,
                missing: done.missing,
            });
        }
        if let Some(bar) = &self.hooks.progress {
            bar.inc(1);
        }
        if !self.hooks.quiet {
            self.out_line(format_args!("{done}"));
        }
        self.health.stats.episodes += 1;
        self.episodes.totals.add(&done);
    }
}
