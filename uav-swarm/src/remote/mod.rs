//! Remote UAVs over Zenoh: the one place of the project that knows Zenoh.
//!
//! A UAV on another host (`uav-swarm --connect tcp/HOST:PORT ...`,
//! [`uav`]) opens a Zenoh client session to the run's gateway (`uav-swarm
//! gateway`, [`gateway`]), declares a liveliness token and a queryable, and
//! computes its readings itself with the run's RNG streams
//! ([`crate::sensor::Sensor`]). The gateway, a local process of the run,
//! notices the token, fetches the UAV's announcement and joins the run on its
//! behalf exactly as a local `uav-swarm` does ([`crate::uav::attend`], one
//! thread per remote UAV, [`proxy`]); each observe request the orchestrator
//! sends it becomes a Zenoh query to the remote UAV, and its reply the
//! reading. The orchestrator and the robot know nothing of Zenoh: to them a
//! remote UAV is a local UAV whose process is the gateway.
//!
//! Key expressions ([`keys`]), the messages ([`wire`]) and the Zenoh
//! configuration every session of ours uses ([`config`]: explicit endpoints,
//! multicast scouting and gossip off) are here.

pub mod config;
pub mod gateway;
pub mod keys;
pub mod proxy;
pub mod uav;
pub mod wire;
