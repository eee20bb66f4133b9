//! `orchestrator experiment`: the paper's Monte Carlo study through the real
//! processes (work in progress).

pub mod plots;
