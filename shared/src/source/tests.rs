//! Information sources: lumping, equality, validation of likelihoods, sampling.

use super::*;

#[test]
fn lumps_identical_rows_and_columns() {
    // 3 states, 4 readings; readings 2 and 3 identical; states 1 and 2
    // identical columns.
    let rows = vec![
        vec![0.5, 0.1, 0.1],
        vec![0.1, 0.5, 0.5],
        vec![0.2, 0.2, 0.2],
        vec![0.2, 0.2, 0.2],
    ];
    let src = Source::from_rows(&rows).unwrap();
    assert_eq!(src.n_classes(), 3);
    assert_eq!(src.multiplicity(2), 2);
    assert_eq!(src.readings_of_class(2), &[2, 3]);
    assert_eq!(src.likelihood(3), &[0.2, 0.2, 0.2]);
    assert_eq!(src.n_atoms(), 2);
    assert_eq!(src.state_atom(), &[0, 1, 1]);
    let h0 = -(0.5f64 * 0.5f64.ln() + 0.1 * 0.1f64.ln() + 2.0 * 0.2 * 0.2f64.ln());
    assert!((src.entropy_given_state()[0] - h0).abs() < 1e-15);
}

#[test]
fn equality_is_equality_of_the_likelihood() {
    let rows = vec![vec![0.5, 0.1, 0.1], vec![0.5, 0.9, 0.9]];
    let a = Source::from_rows(&rows).unwrap();
    let b = Source::from_rows(&rows).unwrap();
    assert_eq!(a, b);
    // One entry off by an ulp; the readings swapped; the states permuted.
    let ulp = |x: f64| f64::from_bits(x.to_bits() + 1);
    let nudged = vec![vec![0.5, ulp(0.1), 0.1], vec![0.5, 0.9, 0.9]];
    let swapped = vec![rows[1].clone(), rows[0].clone()];
    let permuted = vec![vec![0.1, 0.5, 0.1], vec![0.9, 0.5, 0.9]];
    for other in [nudged, swapped, permuted] {
        // (The nudged column sums to 1 within the 1e-9 tolerance.)
        let c = Source::from_fn(2, 3, |o, s| other[o][s]).unwrap();
        assert_ne!(a, c);
    }
    // Many atoms and classes (two-byte indices) still compare exactly.
    let n = 300;
    let big = |shift: usize| {
        Source::from_fn(n, n, |o, s| if (s + shift) % n == o { 1.0 } else { 0.0 }).unwrap()
    };
    assert_eq!(big(0), big(0));
    assert_ne!(big(0), big(1));
}

#[test]
fn rejects_bad_likelihoods() {
    assert_eq!(
        Source::from_rows(&[vec![0.5, 1.0], vec![0.4, 0.0]])
            .unwrap_err()
            .to_string(),
        "the readings' probabilities given state 0 sum to 0.9, not 1"
    );
    assert!(matches!(
        Source::from_rows(&[vec![1.5], vec![-0.5]]),
        Err(SourceError::Probability { .. })
    ));
    assert!(matches!(
        Source::from_rows(&[]),
        Err(SourceError::Empty { .. })
    ));
}

#[test]
fn sampling_follows_the_cdf() {
    let src = Source::from_rows(&[vec![0.25, 0.0], vec![0.0, 1.0], vec![0.75, 0.0]]).unwrap();
    assert_eq!(src.reading_for_uniform(0, 0.0), 0);
    assert_eq!(src.reading_for_uniform(0, 0.2499), 0);
    assert_eq!(src.reading_for_uniform(0, 0.25), 2);
    assert_eq!(src.reading_for_uniform(0, 0.999_999_9), 2);
    assert_eq!(src.reading_for_uniform(1, 0.3), 1);
}
