//! Tests of the `.pomdp` reader: every form of entry, wildcards, overrides,
//! names and numbers, the expected rewards, renormalisation and the
//! located errors (the malformed files are in `shared/tests/pomdp_file.rs`).

use super::*;
use crate::pomdp::PomdpBuilder;

const TIGER: &str = include_str!("../../../models/tiger.pomdp");

fn err(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn tiger_reads_to_the_built_in_model() {
    let file = parse(TIGER).unwrap();
    let built = crate::models::tiger();
    assert_eq!(file.pomdp, built);
    assert_eq!(file.pomdp.fingerprint(), built.fingerprint());
    assert_eq!(file.states, ["tiger-left", "tiger-right"]);
    assert_eq!(file.actions, ["listen", "open-left", "open-right"]);
    assert_eq!(file.observations, ["hear-left", "hear-right"]);
    assert!(file.renormalised.is_empty());
    assert!(
        file.summary()
            .contains("2 states, 3 actions, 2 observations")
    );
}

const PREAMBLE: &str = "discount: 0.9\nstates: 3\nactions: a b\nobservations: x y\n";

/// A valid model of 3 states, 2 actions, 2 observations, to which `extra`
/// is appended (later entries override).
fn with(extra: &str) -> Result<ModelFile, PomdpFileError> {
    parse(&format!(
        "{PREAMBLE}T: * identity\nO: * uniform\nR: * : * : * : * 0\n{extra}"
    ))
}

#[test]
fn counts_name_elements_by_number() {
    let m = with("T: b : 2 : 0 1\nT: b : 2 : 2 0\n").unwrap();
    assert_eq!(m.states, ["0", "1", "2"]);
    assert_eq!(m.pomdp.transition(2, 1, 0), 1.0);
    assert_eq!(m.pomdp.transition(2, 1, 2), 0.0);
    assert_eq!(m.pomdp.transition(2, 0, 2), 1.0);
    assert!(m.pomdp.observation_is_action_independent());
}

#[test]
fn rows_matrices_and_single_entries_override_in_file_order() {
    let m = with(
        "T: a : 0\n0.5 0.25 0.25\n\
         T: a : 0 : 1 0.5\nT: a : 0 : 2 0\n\
         T: b\n0 1 0\n0 0 1\n1 0 0\n\
         T: b : 1 uniform\n\
         O: a : * : x 0.75\nO: a : * : y 0.25\nO: a : 2\n1 0\n",
    )
    .unwrap();
    let p = &m.pomdp;
    assert_eq!(p.transition_row(0, 0), (&[0u32, 1][..], &[0.5, 0.5][..]));
    assert_eq!(p.transition(0, 1, 1), 1.0);
    assert_eq!(p.transition(1, 1, 0), 1.0 / 3.0);
    assert_eq!(p.transition(2, 1, 0), 1.0);
    assert_eq!(p.observation(0, 0, 0), 0.75);
    assert_eq!(p.observation(2, 0, 0), 1.0);
    assert_eq!(p.observation(2, 1, 0), 0.5);
    assert!(!p.observation_is_action_independent());
}

#[test]
fn rewards_become_their_expectation() {
    // R on arriving in state 1, and an observation-dependent bonus.
    let m = with(
        "T: a : 0\n0.5 0.5 0\n\
         R: a : * : 1 : * 10\n\
         R: b : 0 : 0 : x 4\n\
         values: reward\n",
    );
    // `values:` after an entry is refused.
    assert!(
        m.unwrap_err()
            .to_string()
            .contains("values: after the first T/O/R entry")
    );
    let m = with("T: a : 0\n0.5 0.5 0\nR: a : * : 1 : * 10\nR: b : 0 : 0 : x 4\n").unwrap();
    let p = &m.pomdp;
    assert_eq!(p.reward(0, 0), 5.0);
    assert_eq!(p.reward(1, 0), 10.0);
    assert_eq!(p.reward(2, 0), 0.0);
    // T(0, b, 0) = 1, O(0, b, x) = 1/2.
    assert_eq!(p.reward(0, 1), 2.0);
    // A row and a matrix of R.
    let m = with("R: b : 1 : 1\n2 4\nR: a : 2\n1 1\n1 1\n6 8\n").unwrap();
    assert_eq!(m.pomdp.reward(1, 1), 3.0);
    assert_eq!(m.pomdp.reward(2, 0), 7.0);
}

#[test]
fn costs_are_negated() {
    let text = format!("values: cost\n{PREAMBLE}T: * identity\nO: * uniform\nR: a : * : * : * 2\n");
    let m = parse(&text).unwrap();
    assert_eq!(m.values, Values::Cost);
    assert_eq!(m.pomdp.reward(0, 0), -2.0);
    assert_eq!(m.pomdp.reward(0, 1), 0.0);
}

#[test]
fn start_forms() {
    let base = "discount: 0.5\nstates: l m r\nactions: 1\nobservations: 1\n";
    let tail = "T: * identity\nO: * uniform\n";
    let b0 = |start: &str| {
        parse(&format!("{base}{start}\n{tail}"))
            .unwrap()
            .pomdp
            .initial_belief()
            .to_vec()
    };
    assert_eq!(b0(""), vec![1.0 / 3.0; 3]);
    assert_eq!(b0("start: uniform"), vec![1.0 / 3.0; 3]);
    assert_eq!(b0("start: 0.5 0 0.5"), vec![0.5, 0.0, 0.5]);
    assert_eq!(b0("start: m"), vec![0.0, 1.0, 0.0]);
    assert_eq!(b0("start: 2"), vec![0.0, 0.0, 1.0]);
    assert_eq!(b0("start include: l 2"), vec![0.5, 0.0, 0.5]);
    assert_eq!(b0("start exclude: l"), vec![0.0, 0.5, 0.5]);
    let m = parse(&format!("{base}start: 0.333333 0.333333 0.333333\n{tail}")).unwrap();
    assert_eq!(m.renormalised.len(), 1);
    assert!((m.pomdp.initial_belief()[0] - 1.0 / 3.0).abs() < 1e-15);
}

#[test]
fn rounded_rows_are_renormalised_and_listed() {
    let m = with("T: a : 1\n0.333333 0.333333 0.333333\nO: b : 0\n0.5000001 0.5\n").unwrap();
    assert_eq!(m.renormalised.len(), 2);
    let r = &m.renormalised[0];
    assert_eq!(
        (r.table, r.state, r.action),
        (Some(Table::Transition), 1, Some(0))
    );
    assert_eq!(r.row, "T(s' | s = 1, a = 'a')");
    assert!(
        r.to_string()
            .starts_with("line 8, column 1: T(s' | s = 1, a = 'a') summed to 0.999999")
    );
    let sum: f64 = m.pomdp.transition_row(1, 0).1.iter().sum();
    assert!((sum - 1.0).abs() < 1e-15);
    assert_eq!(m.renormalised[1].row, "O(o | s' = 0, a = 'b')");
}

#[test]
fn a_row_beyond_the_tolerance_is_refused_where_it_was_set() {
    assert_eq!(
        err(&format!(
            "{PREAMBLE}T: * identity\nT: b : 1 : 1 0.9\nO: * uniform\n"
        )),
        "line 6, column 1: the row T(s' | s = 1, a = 'b') sums to 0.9, not 1 (a row within 1e-5 of 1 is renormalised; this one is not): it was last set here"
    );
    assert_eq!(
        err(&format!("{PREAMBLE}T: * identity\n")),
        "line 6, column 1: the row O(o | s' = 0, a = * (every action)) sums to 0, not 1 (a row within 1e-5 of 1 is renormalised; this one is not): no entry sets it"
    );
}

#[test]
fn the_built_in_tiger_written_with_other_forms_reads_the_same() {
    // Numbers instead of names, single entries instead of matrices.
    let text = "discount: 0.95\nstates: 2\nactions: 3\nobservations: 2\nstart: 0.5 0.5\n\
        T: 0 : 0 : 0 1.0\nT: 0 : 1 : 1 1.0\nT: 1 : * : * 0.5\nT: 2 : * uniform\n\
        O: 0 : 0\n0.85 0.15\nO: 0 : 1 : 0 0.15\nO: 0 : 1 : 1 0.85\nO: 1 : * : * 0.5\nO: 2 uniform\n\
        R: * : * : * : * 10\nR: 0 : * : * : * -1\nR: 1 : 0\n-100 -100\n-100 -100\nR: 2 : 1 : * : * -100\n";
    let m = parse(text).unwrap();
    assert_eq!(m.pomdp.fingerprint(), crate::models::tiger().fingerprint());
}

#[test]
fn a_model_built_directly_equals_its_file() {
    let mut b = PomdpBuilder::new(2, 1, 1);
    b.transition(0, 0, 1, 1.0)
        .transition(1, 0, 0, 0.25)
        .transition(1, 0, 1, 0.75)
        .observation_all_actions(0, 0, 1.0)
        .observation_all_actions(1, 0, 1.0)
        .reward(1, 0, -2.5e-3)
        .gamma(0.5);
    let text = "discount: .5\nstates: 2 # by count\nactions: go\nobservations: o\n\
        T: go : 0 : 1 1\nT: go : 1\n+.25 7.5E-1\nO: * : * : o 1\nR: go : 1 : * : * -2.5e-3\n";
    assert_eq!(parse(text).unwrap().pomdp, b.build().unwrap());
}

#[test]
fn sizes_over_a_cap_are_refused_naming_it() {
    // |S| x |A| over MAX_POMDP_STATE_ACTIONS (2^22), at the first entry.
    let e = err("discount: 0.5\nstates: 5000\nactions: 1000\nobservations: 1\nT: * uniform\n");
    assert_eq!(
        e,
        "line 5, column 1: 5000 states x 1000 actions is over the cap of 4194304 state-action pairs (limits::MAX_POMDP_STATE_ACTIONS)"
    );
    // Dense fills beyond MAX_POMDP_ENTRIES non-zeros, counted before they
    // are built.
    let e = err(
        "discount: 0.5\nstates: 2000\nactions: 2000\nobservations: 1\nT: * uniform\nO: * uniform\n",
    );
    assert!(
        e.contains("T and O would have up to 8004000000 non-zero entries, over the cap of 33554432 (limits::MAX_POMDP_ENTRIES)"),
        "{e}"
    );
    // A matrix of numbers larger than MAX_POMDP_ENTRY_NUMBERS.
    let e = err("discount: 0.5\nstates: 3000\nactions: 1\nobservations: 1\nT: 0\n1 0 0\n");
    assert!(
        e.starts_with("line 5, column 1: T: 0 would take 3000 x 3000 = 9000000 numbers, over the cap of 4194304 in one statement (limits::MAX_POMDP_ENTRY_NUMBERS)"),
        "{e}"
    );
    // (A file over MAX_POMDP_FILE_BYTES: shared/tests/pomdp_file.rs, with a
    // sparse file.)
}

#[test]
fn windows_line_endings_and_tabs_read_the_same() {
    let crlf = TIGER.replace('\n', "\r\n").replace(' ', "\t");
    assert_eq!(parse(&crlf).unwrap().pomdp, crate::models::tiger());
}

// ZMDP's `E:` lines: the listed states become absorbing with reward 0 under
// every action, whatever the file's rows for them say; any number of lines,
// by name or number, before or after the entries.
#[test]
fn terminal_states_are_absorbing_with_zero_reward() {
    let corridor = include_str!("../../../models/corridor.pomdp");
    let file = parse(corridor).unwrap();
    assert_eq!(file.terminal, [false, false, false, true]);
    let m = &file.pomdp;
    for a in 0..m.n_actions() {
        // The file sends the exit to `left` and pays 5 there: neither holds.
        assert_eq!(m.transition(3, a, 3), 1.0);
        assert_eq!(m.transition(3, a, 0), 0.0);
        assert_eq!(m.reward(3, a), 0.0);
    }
    assert_eq!(m.reward(2, 0), 10.0, "east from the right cell exits");
    assert_eq!(m.transition(0, 0, 1), 1.0, "the other rows are the file's");

    let t = with("E: 2\nE: 0\n").unwrap();
    assert_eq!(t.terminal, [true, false, true]);
    assert_eq!(t.pomdp.transition(2, 1, 2), 1.0);
    let none = with("").unwrap();
    assert_eq!(none.terminal, [false, false, false]);
    // The model differs from the same file without its E: line.
    let without = parse(&corridor.replace("E: exit", "")).unwrap();
    assert_ne!(without.pomdp.fingerprint(), file.pomdp.fingerprint());
}

#[test]
fn bad_terminal_lines_are_refused_where_they_are() {
    let e = err("discount: 0.9\nE: 1\nstates: 3\nactions: a\nobservations: x\n");
    assert!(e.contains("line 2") && e.contains("before states:"), "{e}");
    let e = with("E: 7\n").unwrap_err().to_string();
    assert!(e.contains("line 8") && e.contains("'7'"), "{e}");
    let e = with("E:\n").unwrap_err().to_string();
    assert!(e.contains("terminal states after E:"), "{e}");
    let e = with("E: *\n").unwrap_err().to_string();
    assert!(e.contains("line 8"), "{e}");
}
