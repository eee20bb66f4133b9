//! The documented caps of the simulator, in one place.
//!
//! Messages between the processes have fixed layouts (`#[repr(C)]` payloads
//! in shared memory), so the sizes they carry are bounded. A scenario that
//! exceeds a cap is rejected when it is loaded, with an error naming the cap.

/// Largest map side (width or height), in cells.
pub const MAX_MAP_SIDE: usize = 64;
/// Largest number of cells (states) of a map.
pub const MAX_CELLS: usize = 1024;
/// Largest number of UAVs in a swarm (scenario UAVs plus attached ones).
pub const MAX_UAVS: usize = 1024;
/// Largest number of patrol rings of a scenario.
pub const MAX_RINGS: usize = 64;
/// Longest patrol ring, in cells.
pub const MAX_RING_LEN: usize = 256;
/// Most UAVs one perception request may name.
pub const MAX_UAVS_PER_REQUEST: usize = 16;
/// Largest UAV field of view (side of the square block, odd).
pub const MAX_FOV: usize = 15;
/// Longest episode horizon, in steps.
pub const MAX_HORIZON: usize = 100_000;
