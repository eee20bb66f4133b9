//! The messages between a remote UAV and the gateway, as postcard bytes in
//! Zenoh payloads. Every decoder caps the payload first
//! ([`MAX_PAYLOAD`]) and the gateway checks an announcement as the
//! orchestrator checks a local UAV's (it becomes one).

use ipc::{PatrolKind, PatrolWire};
use serde::{Deserialize, Serialize};
use shared::scenario::UavSensor;

use crate::cli::PatrolArg;

/// The largest payload either side decodes.
pub const MAX_PAYLOAD: usize = 4096;

/// A remote UAV's announcement: what a local UAV's command line says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Announcement {
    /// The UAV's id.
    pub id: u32,
    /// The cost of one reading.
    pub cost: f64,
    /// Field of view side.
    pub fov: u32,
    /// Probability of reporting the true cell when it is in view.
    pub hit: f64,
    /// Probability, in total, of reporting another in-view cell.
    pub in_view_other: f64,
    /// The patrol, as asked for.
    pub patrol: Patrol,
}

/// A patrol as asked for (a named ring is resolved by the orchestrator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Patrol {
    /// The scenario's ring of this name.
    Named {
        /// The ring's name.
        ring: String,
        /// Offset into the ring at step 0.
        phase: u32,
    },
    /// Explicit ring cells.
    Cells {
        /// The cells.
        cells: Vec<u16>,
        /// Offset into the ring at step 0.
        phase: u32,
    },
    /// One cell.
    Fixed {
        /// The cell.
        cell: u16,
    },
}

impl Patrol {
    /// The patrol of a command line.
    pub fn from_arg(arg: &PatrolArg) -> anyhow::Result<Patrol> {
        let small = |n: usize, what: &str| {
            u32::try_from(n).map_err(|_| anyhow::anyhow!("{what} {n} is too large"))
        };
        Ok(match arg {
            PatrolArg::Named { ring, phase } => Patrol::Named {
                ring: ring.clone(),
                phase: small(*phase, "phase")?,
            },
            PatrolArg::Cells { cells, phase } => Patrol::Cells {
                cells: cells
                    .iter()
                    .map(|&c| {
                        u16::try_from(c).map_err(|_| anyhow::anyhow!("cell {c} is too large"))
                    })
                    .collect::<anyhow::Result<_>>()?,
                phase: small(*phase, "phase")?,
            },
            PatrolArg::Fixed { cell } => Patrol::Fixed {
                cell: u16::try_from(*cell)
                    .map_err(|_| anyhow::anyhow!("cell {cell} is too large"))?,
            },
        })
    }

    /// The patrol on the iceoryx2 wire (checked: lengths, names).
    pub fn to_wire(&self) -> anyhow::Result<PatrolWire> {
        let wire = match self {
            Patrol::Named { ring, phase } => PatrolWire::named(ring, *phase as usize),
            Patrol::Cells { cells, phase } => {
                let cells: Vec<usize> = cells.iter().map(|&c| usize::from(c)).collect();
                PatrolWire::ring(&cells, *phase as usize)
            }
            Patrol::Fixed { cell } => PatrolWire::fixed(usize::from(*cell)),
        };
        Ok(wire?)
    }
}

impl Announcement {
    /// The sensor announced.
    pub fn sensor(&self) -> UavSensor {
        UavSensor {
            fov: self.fov as usize,
            hit: self.hit,
            in_view_other: self.in_view_other,
        }
    }
}

/// The run's answer to a remote UAV's join: what a local UAV reads in the
/// orchestrator's `AnnounceReply`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    /// The run's name.
    pub run: String,
    /// The run seed.
    pub seed: u64,
    /// Map width.
    pub width: u32,
    /// Map height.
    pub height: u32,
    /// Whether the resolved patrol is one cell (else a ring).
    pub fixed: bool,
    /// The resolved patrol's cells.
    pub cells: Vec<u16>,
    /// Offset into the ring at step 0.
    pub phase: u32,
}

impl Welcome {
    /// The welcome of `reply`'s patrol.
    pub fn of(run: &str, seed: u64, (width, height): (u32, u32), patrol: &PatrolWire) -> Welcome {
        Welcome {
            run: run.to_string(),
            seed,
            width,
            height,
            fixed: patrol.kind() == Ok(PatrolKind::Fixed),
            cells: patrol.cells().to_vec(),
            phase: patrol.phase,
        }
    }

    /// The resolved patrol on the iceoryx2 wire.
    pub fn patrol(&self) -> anyhow::Result<PatrolWire> {
        let cells: Vec<usize> = self.cells.iter().map(|&c| usize::from(c)).collect();
        let wire = match (self.fixed, cells.as_slice()) {
            (true, [cell]) => PatrolWire::fixed(*cell),
            (true, _) => anyhow::bail!("a fixed patrol of {} cells", cells.len()),
            (false, _) => PatrolWire::ring(&cells, self.phase as usize),
        };
        Ok(wire?)
    }
}

/// One observe request: the orchestrator's `ObserveRequest`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Observe {
    /// The episode.
    pub episode: u64,
    /// The step `t`.
    pub step: u64,
    /// `s_{t+1}`, the robot's true cell after the move.
    pub true_cell: u32,
}

/// Why the gateway is done with a remote UAV.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Bye {
    /// The run ended.
    RunOver,
    /// The orchestrator's process is gone.
    OrchestratorDied,
    /// The gateway stopped (Ctrl-C, SIGTERM).
    GatewayStopped,
    /// The UAV was not let in, and why.
    Refused(String),
}

/// Encodes a message.
pub fn encode<T: Serialize>(message: &T) -> Vec<u8> {
    // Serialising these plain types into a Vec cannot fail.
    postcard::to_allocvec(message).unwrap_or_default()
}

/// Decodes a message of at most [`MAX_PAYLOAD`] bytes.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, String> {
    if bytes.len() > MAX_PAYLOAD {
        return Err(format!(
            "a message of {} bytes (at most {MAX_PAYLOAD})",
            bytes.len()
        ));
    }
    postcard::from_bytes(bytes).map_err(|e| format!("a malformed message: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_and_garbage_is_refused() {
        let a = Announcement {
            id: 20,
            cost: 1.5,
            fov: 3,
            hit: 0.75,
            in_view_other: 0.2,
            patrol: Patrol::Named {
                ring: "outer".into(),
                phase: 3,
            },
        };
        assert_eq!(decode::<Announcement>(&encode(&a)), Ok(a));
        let w = Welcome::of(
            "t1",
            7,
            (8, 8),
            &PatrolWire::ring(&[1, 2, 3], 1).expect("ring"),
        );
        let back: Welcome = decode(&encode(&w)).expect("decodes");
        assert_eq!(back.patrol().expect("patrol").cells(), &[1, 2, 3]);
        assert!(decode::<Announcement>(&[0xff; 3]).is_err());
        assert!(decode::<Observe>(&vec![0; MAX_PAYLOAD + 1]).is_err());
    }
}
