//! `orchestrator bench`: latency benchmarks through the real processes, with
//! baselines measured in the same run (work in progress).
