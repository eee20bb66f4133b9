//! End-to-end tests of `orchestrator solve`: the model files through the
//! solver, the policy file, the check by simulation, Ctrl-C and bad input.

use crate::util::{Cmd, Proc, temp_path};

/// A model file of the repository.
fn model(name: &str) -> String {
    format!("{}/models/{name}", env!("CARGO_MANIFEST_DIR"))
}

// Tiger from its file: the bounds close on 19.37 (SARSOP 19.371-19.372),
// a progress line per trial, a policy file with honest bounds, and a
// simulated return no worse than the lower bound minus 3 SE.
#[test]
fn tiger_is_solved_to_its_known_value_and_checked_by_simulation() {
    let out = temp_path("tiger.policy.json");
    let mut solve = Cmd::orchestrator("solve")
        .arg(model("tiger.pomdp"))
        .flag("--precision", "1e-3")
        // A bare number is seconds, as pomdpsol takes it.
        .flag("--timeout", 60)
        .out(out.display())
        .flag("--simulate", 3000)
        .seed(4)
        .start();
    let (status, _) = solve.wait();
    let text = solve.stderr.join("\n");
    assert!(status.success(), "{text}");
    assert!(text.contains("trial      1"), "{text}");
    assert!(text.contains("the gap reached the precision"), "{text}");
    assert!(
        text.contains("at least the lower bound minus 3 SE"),
        "{text}"
    );
    let policy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let (lower, upper) = (
        policy["lower_bound"].as_f64().unwrap(),
        policy["upper_bound"].as_f64().unwrap(),
    );
    assert!(lower <= upper && upper - lower <= 1e-3, "{lower} {upper}");
    assert!(lower <= 19.3725 && upper >= 19.371, "{lower} {upper}");
    let vectors = policy["alpha_vectors"].as_array().unwrap();
    assert!(!vectors.is_empty());
    for v in vectors {
        assert_eq!(v["values"].as_array().unwrap().len(), 2);
        assert!(v["action_name"].is_string());
    }
    assert_eq!(policy["model_fingerprint"].as_str().unwrap().len(), 16);
}

// Ctrl-C keeps what the solver has: the policy is written, the exit code is
// 130.
#[test]
fn ctrl_c_keeps_the_policy() {
    let out = temp_path("tag.policy.json");
    let mut solve = Cmd::orchestrator("solve")
        .arg(model("tag.pomdp"))
        .flag("--precision", "1e-9")
        .flag("--timeout", "10m")
        .out(out.display())
        .start();
    solve.wait_for_line("trial      2");
    solve.signal(libc::SIGINT);
    let (status, _) = solve.wait();
    let text = solve.stderr.join("\n");
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(text.contains("interrupted"), "{text}");
    let policy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(policy["lower_bound"].as_f64().unwrap() <= policy["upper_bound"].as_f64().unwrap());
}

// Bad input: exit code 2, the reason named, no policy file.
#[test]
fn bad_input_is_refused() {
    let out = temp_path("refused.policy.json");
    let bad_model = temp_path("bad.pomdp");
    std::fs::write(&bad_model, "discount: 0.95\nvalues: reward\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 0 1.5\n").unwrap();
    let tiger = model("tiger.pomdp");
    for (args, says) in [
        (
            vec!["solve", "/nonexistent/model.pomdp"],
            "/nonexistent/model.pomdp",
        ),
        (vec!["solve", &tiger, "--precision", "0"], "not a precision"),
        (
            vec!["solve", &tiger, "--precision", "nan"],
            "not a precision",
        ),
        (vec!["solve", &tiger, "--timeout", "soon"], "soon"),
        (vec!["solve", &tiger, "--max-depth", "0"], "max-depth"),
        (vec!["solve", &tiger, "--simulate", "0"], "simulate"),
        (vec!["solve", bad_model.to_str().unwrap()], "line 6"),
    ] {
        let mut args = args.clone();
        args.extend(["--out", out.to_str().unwrap()]);
        let mut p = Proc::start("orchestrator", &args, None);
        let (status, _) = p.wait();
        let text = p.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{args:?}: {text}");
        assert!(text.contains(says), "{args:?}: {text}");
        assert!(!out.exists(), "{args:?} wrote a policy");
    }
}
