//! The live view's feed (`run --watch`): after each step, the robot's newest
//! belief snapshot, the true cell, the UAVs at their step-`t` positions and
//! the ones asked, drawn by [`super::watch`].

use std::io::{IsTerminal, Write};

use shared::episode::World;
use shared::grid;

use super::Run;
use super::trace::OpenRecord;
use super::watch;

impl Run<'_, '_> {
    /// Draws the live view of a finished step: the robot's true cell after
    /// the move, its belief after all of the step's updates, the UAVs at
    /// their step-`t` positions and the ones asked.
    pub(super) fn show(&self, slot: usize, open: &OpenRecord) {
        let Some(subscriber) = self.view else {
            return;
        };
        // Only the newest snapshot counts (the buffer holds one).
        let mut belief = None;
        while let Ok(Some(sample)) = subscriber.receive() {
            belief = Some(*sample);
        }
        let r = &open.record;
        let belief: Vec<f64> = match belief {
            Some(b) if b.episode == open.episode && b.step == r.t as u64 + 1 => {
                b.cells().iter().map(|&p| f64::from(p)).collect()
            }
            // The robot's snapshot of this step is not there (the step ended
            // the episode): show none rather than a stale one.
            _ => vec![0.0; self.task.pomdp().n_states()],
        };
        let Some(frame) = self.frame(slot, open, belief) else {
            return;
        };
        // A terminal gets colour and a redrawn screen; a pipe gets plain
        // frames one after the other.
        let terminal = std::io::stdout().is_terminal();
        let mut out = std::io::stdout().lock();
        let _ = write!(
            out,
            "{}{}",
            if terminal {
                watch::clear_and_home()
            } else {
                "\n"
            },
            watch::render(&frame, terminal)
        );
        let _ = out.flush();
    }

    /// The frame of `open` with the robot's `belief`.
    fn frame(&self, slot: usize, open: &OpenRecord, belief: Vec<f64>) -> Option<watch::Frame> {
        let grid = self.problem.grid()?;
        let r = &open.record;
        let uavs = self
            .uavs
            .iter()
            .filter_map(|(&id, uav)| {
                let center = uav.patrol.position(r.t as u64)?;
                let asked = r.asked.iter().position(|&a| a == id);
                Some(watch::UavFrame {
                    id,
                    center,
                    view: grid::uav_view_on(grid.width(), grid.height(), center, uav.fov),
                    asked: asked.is_some(),
                    reading: asked.and_then(|k| r.readings.get(k).copied().flatten()),
                })
            })
            .collect();
        Some(watch::Frame {
            episode: open.episode,
            t: r.t as u64,
            horizon: grid.scenario().horizon as u64,
            action: Some(r.action.clone()),
            true_cell: r.next_cell,
            width: grid.width(),
            height: grid.height(),
            obstacles: grid.scenario().map.obstacles.clone(),
            goal: grid.goal(),
            belief,
            uavs,
            budget: self.budget,
            spent: r.spent,
            return_so_far: self.slots[slot]
                .world
                .as_ref()
                .map_or(0.0, World::discounted_reward),
            entropy: r.entropy,
        })
    }
}
