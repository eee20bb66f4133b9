//! Steps and episodes closed, slot by slot: a step's record completed with
//! the robot's entropy (to the trace, the live view and the collection),
//! its ledger added to the episode's totals and checked again against the
//! budget, an episode's line printed and its totals added to the run's.

use shared::episode::World;

use super::ledger::EpisodeSummary;
use super::{CollectedEpisode, Run, Step};

impl Run<'_, '_> {
    /// Writes slot `slot`'s open step record, now that its entropy is known.
    pub(super) fn close_record(&mut self, slot: usize, entropy: f64) -> anyhow::Result<()> {
        let Some(mut open) = self.slots[slot].record.take() else {
            return Ok(());
        };
        open.record.entropy = entropy;
        // A record closed without the robot (the run was cut short) has no
        // belief to show.
        if self.view.is_some() && !entropy.is_nan() {
            self.show(slot, &open);
        }
        if self.hooks.collect {
            self.slots[slot].steps.push(open.collected());
        }
        let lost_wakeups = self.health.lost_wakeups();
        if let Some(out) = self.trace.as_mut() {
            out.write(
                open.episode,
                &open.trace_line(self.args.experiment.seed, self.budget, lost_wakeups),
            )?;
        }
        Ok(())
    }

    /// Adds a finished step to its slot's episode and the run's counters;
    /// the ledger is checked again, independently of the grant path.
    pub(super) fn record_step_summary(&mut self, slot: usize, step: &Step) {
        let episode = self.slots[slot].episode;
        self.slots[slot]
            .summary
            .add_step(&step.ledger, step.transition.reached_goal);
        let stats = &mut self.health.stats;
        stats.steps += 1;
        stats.missing_readings += step.ledger.missing;
        if !step.ledger.within(self.budget) {
            stats.steps_over_budget += 1;
            log::error!(
                "orchestrator: error: episode {episode} step {} spent {} of a budget of {}",
                step.t,
                step.ledger.spent,
                self.budget
            );
        }
    }

    /// Ends slot `slot`'s episode: its return, its collection, the progress
    /// bar, its line, the totals, the trace's order. The slot is free for
    /// the run's next episode.
    pub(super) fn end_episode(&mut self, slot: usize) -> anyhow::Result<()> {
        let s = &mut self.slots[slot];
        let episode = s.episode;
        let mut done = std::mem::replace(&mut s.summary, EpisodeSummary::new(episode + 1));
        done.episode = episode;
        done.discounted_return = s.world.take().map_or(0.0, |w| World::episode_return(&w));
        let steps = std::mem::take(&mut s.steps);
        if self.hooks.collect {
            self.episodes.collected.push(CollectedEpisode {
                episode,
                steps,
                discounted_return: done.discounted_return,
                reached_goal: done.reached_goal,
                missing: done.missing,
            });
        }
        if let Some(out) = self.trace.as_mut() {
            out.ended(episode)?;
        }
        if let Some(bar) = &self.hooks.progress {
            bar.inc(1);
        }
        if !self.hooks.quiet {
            self.out_line(format_args!("{}", done.line(self.task.has_goal())));
        }
        self.health.stats.episodes += 1;
        self.episodes.totals.add(&done);
        Ok(())
    }
}
