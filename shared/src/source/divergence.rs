//! The divergences between a [`super::Source`]'s atoms,
//! `D(P(· | a) ‖ P(· | r))`: precomputed once per source for the lazy
//! greedy's log-free upper bounds on `f({j})` (the "golden formula"
//! `Σ_s b(s) D(P(· | s) ‖ r) ≥ I(s; ω)`, [`crate::mi::mutual_information_bound`]).

/// `D(P(· | a) ‖ P(· | r))` for every pair of atoms, reference-major (entry
/// `r * n_atoms + a`), from the atom-major likelihood table: `Σ_c m_c l_a
/// (ln l_a − ln l_r)` over the classes with `l_a = P(c | a) > 0`, `+∞` where
/// `P(c | r) = 0 < P(c | a)`, exactly `0` on the diagonal, never negative.
pub(super) fn atom_divergences(
    atom_likelihood: &[f64],
    class_mult: &[f64],
    n_atoms: usize,
) -> Vec<f64> {
    let nc = class_mult.len();
    let logs: Vec<f64> = atom_likelihood.iter().map(|&l| l.ln()).collect();
    let mut table = vec![0.0; n_atoms * n_atoms];
    for r in 0..n_atoms {
        for a in 0..n_atoms {
            if a == r {
                continue;
            }
            let mut d = 0.0;
            for c in 0..nc {
                let l = atom_likelihood[a * nc + c];
                if l > 0.0 {
                    d += class_mult[c] * l * (logs[a * nc + c] - logs[r * nc + c]);
                }
            }
            table[r * n_atoms + a] = d.max(0.0);
        }
    }
    table
}
