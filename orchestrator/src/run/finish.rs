//! The end of a run, whatever happened: the step cut short counted, the
//! UAVs told to leave, every child stopped (or killed after a grace period)
//! and reaped, dead nodes' resources removed, the summary line and the last
//! stats file written, and the exit code.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use ipc::Wake;
use ipc::wake::inbox;

use super::Run;
use super::event_loop::Ended;

/// How long children get to exit on their own at the end of a run.
const EXIT_GRACE: Duration = Duration::from_secs(2);

impl Run<'_, '_> {
    /// Ends the run whatever happened: the UAVs are told to leave, every
    /// child exits (or is killed after a grace period) and is reaped, dead
    /// nodes' resources are removed, and the summary is printed.
    pub(super) fn finish(&mut self, result: anyhow::Result<Ended>) -> anyhow::Result<ExitCode> {
        // A step cut short still counts in the summary.
        for slot in 0..self.slots.len() {
            let _ = self.close_record(slot, f64::NAN);
            if let Some(step) = self.slots[slot].step.take() {
                self.record_step_summary(slot, &step);
                if step.last {
                    let _ = self.end_episode(slot);
                }
            }
        }
        if let Some(out) = self.trace.as_mut() {
            let _ = out.flush();
        }
        for uav in self.uavs.values() {
            let _ = uav.notifier.ring(Wake::Shutdown);
        }
        if !matches!(result, Ok(Ended::Done)) {
            // The robot may be blocked in a request: tell it to stop.
            self.children.terminate_robot();
        }
        // Nobody reads the roster any more.
        self.roster.set_subscribed(false);
        self.shutdown.acknowledge();
        self.wait_for_exits();
        self.children.reap();
        self.uavs.clear();
        self.clean_up_nodes();
        self.print_summary();
        if let Some(path) = &self.args.stats
            && let Err(e) = self.health.stats_now(false).write_atomic(path)
        {
            log::warn!("orchestrator: warning: {e:#}");
        }
        // A terminal's Ctrl-C reaches every process of the group at once: the
        // robot's goodbye may have been seen before our own signal.
        let result = match result {
            Err(_) if self.shutdown.requested() => Ok(Ended::Interrupted),
            other => other,
        };
        Ok(exit_code(result))
    }

    /// Waits, at most [`EXIT_GRACE`], for the children and the hand-attached
    /// UAVs to exit, answering the goodbyes of UAVs meanwhile.
    fn wait_for_exits(&mut self) {
        let started = Instant::now();
        loop {
            let mut running = self.children.any_running();
            // Hand-attached UAVs are not our children: their pidfds tell.
            for key in self.deaths.exited() {
                self.deaths.forget(key);
            }
            running |= self
                .uavs
                .keys()
                .any(|&id| self.deaths.is_watched(u64::from(id)));
            if !running {
                break;
            }
            let left = EXIT_GRACE.saturating_sub(started.elapsed());
            if left.is_zero() {
                break;
            }
            let _ = self.waiter.wait(Some(left.min(Duration::from_millis(50))));
            let _ = inbox::drain(&self.ports.inbox, |_| {});
            // UAVs stopped by the same Ctrl-C say goodbye: answer at once.
            let _ = self.serve_roster();
        }
    }

    /// Removes what dead processes left, now that every process is gone.
    fn clean_up_nodes(&self) {
        if self.janitor.failures() > 0 {
            log::warn!(
                "orchestrator: warning: {} dead node(s) could not be cleaned up during the run",
                self.janitor.failures()
            );
        }
        let cleaned = ipc::Namespace::new(&self.args.namespace)
            .and_then(|ns| ipc::config(&ns, ipc::Role::Orchestrator))
            .and_then(|config| ipc::sweep_dead_nodes(&config, self.args.wake));
        if let Ok(cleaned) = cleaned
            && cleaned.removed > 0
        {
            log::info!(
                "orchestrator: removed the resources of {} dead process(es)",
                cleaned.removed
            );
        }
    }

    /// The run's summary line on standard output (none without a finished
    /// episode, or when quiet).
    fn print_summary(&mut self) {
        let t = &self.episodes.totals;
        let n = t.episodes;
        if n > 0 && !self.hooks.quiet {
            let mean = t.sum_return / n as f64;
            let (goals, refusals, missing) = (t.goals, t.refusals, t.missing);
            let lost = self.health.lost_wakeups();
            let stalls = self.health.watchdog.stalls();
            let bad = self.health.stats.bad_readings;
            let goals = if self.task.has_goal() {
                format!(", goal reached {goals}/{n}")
            } else {
                String::new()
            };
            self.out_line(format_args!(
                "summary: run {} seed {}: {n} episode(s), mean return {mean:.3}{goals}, refusals {refusals}, missing readings {missing} ({bad} refused as garbage), lost wake-ups recovered {lost}, stalls {stalls}",
                self.args.namespace, self.args.experiment.seed
            ));
        }
    }
}

/// The exit code of how the run ended (0 done, 130 interrupted, 1 failed,
/// 74 out of room),
/// said on stderr unless done.
fn exit_code(result: anyhow::Result<Ended>) -> ExitCode {
    match result {
        Ok(Ended::Done) => ExitCode::SUCCESS,
        Ok(Ended::OutputClosed) => {
            log::info!(
                "orchestrator: standard output was closed; all processes of the run stopped"
            );
            ExitCode::SUCCESS
        }
        Ok(Ended::Interrupted) => {
            log::info!("orchestrator: interrupted; all processes of the run stopped");
            ExitCode::from(cmdline::exit::INTERRUPTED)
        }
        Err(e) => {
            log::error!("orchestrator: error: {e:#}");
            // Failed (1), or out of room (74) if that was the cause.
            cmdline::exit::code(&cmdline::exit::failed(e))
        }
    }
}
