//! The step's hand-offs: how many sequential process wake-ups one step's
//! IPC is made of, for each shape of the step, and the floor they put under
//! it (one one-way wake-up per hand-off).

use std::fmt;

/// The UAVs one step asks in the bench's paper run: greedy-2 with the
/// paper's unit costs and budget 2 asks two every step (the run's note
/// gives the measured mean).
pub const STEP_UAVS: usize = 2;

/// Sequential hand-offs of a *relay* step (the orchestrator relays the
/// readings), each a process waking up on a message: `Act` (robot →
/// orchestrator), `Moved` (orchestrator → robot), `Perceive` (robot →
/// orchestrator), the `ObserveRequest`s (orchestrator → each UAV: the UAVs
/// wake up at about the same time, one level), the replies (each UAV →
/// orchestrator: they overlap, one level), `Readings` (orchestrator →
/// robot). Six levels.
pub const RELAY_HANDOFFS: u32 = 6;

/// Sequential hand-offs of a *direct* step (each UAV sends its reading to
/// the robot and to the orchestrator): `Act`, `Moved`, `Perceive`, the
/// `ObserveRequest`s (one level), the replies (each UAV → robot, the
/// orchestrator's copies off the critical path; one level). No `Readings`:
/// five levels.
pub const DIRECT_HANDOFFS: u32 = 5;

/// Who delivers the UAVs' readings to the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Shape {
    /// The orchestrator collects the replies and sends one `Readings`.
    Relay,
    /// Each UAV writes its reply to the robot and to the orchestrator.
    Direct,
}

impl Shape {
    /// Both shapes, relay first.
    pub const ALL: [Shape; 2] = [Shape::Relay, Shape::Direct];

    /// The step's sequential hand-offs in this shape.
    pub fn handoffs(self) -> u32 {
        match self {
            Shape::Relay => RELAY_HANDOFFS,
            Shape::Direct => DIRECT_HANDOFFS,
        }
    }

    /// The shape's name in keys and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Relay => "relay",
            Shape::Direct => "direct",
        }
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The shape of today's real step (`orchestrator run`): the orchestrator
/// relays every reading. The step's IPC is compared with the socket twin
/// and the hand-off floor of this shape.
pub const REAL_STEP: Shape = Shape::Relay;

/// One process waking another: half of a ping-pong's median round trip.
pub fn one_way_us(round_trip_p50_us: f64) -> f64 {
    round_trip_p50_us / 2.0
}

/// The hand-off floor of a step: the one-way wake-up of a ping-pong whose
/// median round trip is `round_trip_p50_us`, times `handoffs` sequential
/// hand-offs (µs).
pub fn handoff_floor_us(round_trip_p50_us: f64, handoffs: u32) -> f64 {
    one_way_us(round_trip_p50_us) * f64::from(handoffs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_is_one_way_wake_ups_times_hand_offs() {
        assert_eq!(one_way_us(20.0), 10.0);
        assert_eq!(handoff_floor_us(20.0, RELAY_HANDOFFS), 60.0);
        assert_eq!(handoff_floor_us(20.0, DIRECT_HANDOFFS), 50.0);
        assert!((handoff_floor_us(12.9, 6) - 38.7).abs() < 1e-9);
        assert_eq!(handoff_floor_us(0.0, 6), 0.0);
        assert_eq!(handoff_floor_us(20.0, 0), 0.0);
        assert_eq!(Shape::Relay.handoffs(), 6);
        assert_eq!(Shape::Direct.handoffs(), 5);
        assert_eq!(Shape::Direct.to_string(), "direct");
    }
}
