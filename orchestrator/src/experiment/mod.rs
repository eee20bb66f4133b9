//! `orchestrator experiment`: the paper's Monte Carlo study through the real
//! processes (work in progress).

// Used once the experiment lands (this commit fixes the interface).
#[allow(dead_code)]
pub mod plots;
