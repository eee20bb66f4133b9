//! `orchestrator bench`'s flags: bad values are errors with code 2. (Its
//! smoke test through the processes is the workspace's `tests/e2e/bench.rs`.)

use std::process::Command;

#[test]
fn bad_bench_flags_are_errors_with_code_2() {
    for args in [
        &["bench", "--wait", "spin"][..],
        &["bench", "--pin", "numa"][..],
        &["bench", "--uavs", "12,x"][..],
        &["bench", "--budgets", "-1"][..],
        &["bench", "--round-trips", "0"][..],
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .args(args)
            .output()
            .expect("running orchestrator bench");
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(!output.stderr.is_empty(), "{args:?}");
    }
}
