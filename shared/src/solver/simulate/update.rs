//! A simulated step's belief update: the one successor `τ(b, a, o)` for
//! the observation that came (equation 1), as [`super::super::sparse`]
//! computes it (the prediction `b^a(s') = Σ_s T(s, a, s') b(s)` summed
//! over `b` in order, then `b^a(s') O(s', a, o)` for the reached states in
//! increasing order, normalised by their sum): the same floats. The states
//! reached are marked in a bitmap and read back in order from it, instead
//! of being sorted, when their span is narrow enough.

use crate::pomdp::Pomdp;

/// Bitmap words scanned per state reached, at most, before sorting is
/// preferred.
const WORDS_PER_STATE: usize = 4;

/// The update's work space, kept zero between calls.
pub(super) struct Update {
    /// `b^a(s')`.
    dense: Vec<f64>,
    /// The states reached, one bit each.
    marks: Vec<u64>,
    /// The states reached, in the order reached, each as often as reached.
    touched: Vec<u32>,
}

impl Update {
    /// Work space for a model of `n_states` states.
    pub(super) fn new(n_states: usize) -> Update {
        Update {
            dense: vec![0.0; n_states],
            marks: vec![0; n_states.div_ceil(64)],
            touched: Vec::new(),
        }
    }

    /// `τ(b, a, o)` into `out`; returns `P(o | b, a)`, 0 (and `out` empty)
    /// when `o` cannot follow.
    pub(super) fn successor(
        &mut self,
        model: &Pomdp,
        b: &[(u32, f64)],
        a: usize,
        o: usize,
        out: &mut Vec<(u32, f64)>,
    ) -> f64 {
        // The prediction, without a branch: every state reached is listed
        // (again each time it is reached), the bitmap keeps each once.
        let transition = model.transition_matrix(a);
        let observation = model.observation_matrix(a);
        self.touched.clear();
        for &(s, p) in b {
            let (cols, probs) = transition.row(s as usize);
            for (&s2, &t) in cols.iter().zip(probs) {
                self.touched.push(s2);
                self.dense[s2 as usize] += t * p;
            }
        }
        let (mut word, mut bits) = (usize::MAX, 0u64);
        let (mut lo, mut hi) = (usize::MAX, 0);
        for &s2 in &self.touched {
            let w = s2 as usize / 64;
            if w != word {
                if word != usize::MAX {
                    self.marks[word] |= bits;
                }
                (word, bits) = (w, 0);
                (lo, hi) = (lo.min(w), hi.max(w));
            }
            bits |= 1 << (s2 % 64);
        }
        if word != usize::MAX {
            self.marks[word] |= bits;
        }
        out.clear();
        let mut total = 0.0;
        let mut take = |s2: u32, dense: &mut [f64]| {
            let predicted = std::mem::take(&mut dense[s2 as usize]);
            if predicted <= 0.0 {
                return;
            }
            let q = observation.get(s2 as usize, o);
            if q > 0.0 {
                let w = predicted * q;
                out.push((s2, w));
                total += w;
            }
        };
        let (first, last) = if lo <= hi { (lo, hi) } else { (0, 0) };
        if last - first < WORDS_PER_STATE * self.touched.len() {
            for word in first..=last {
                let mut bits = std::mem::take(&mut self.marks[word]);
                while bits != 0 {
                    let s2 = (word * 64) as u32 + bits.trailing_zeros();
                    bits &= bits - 1;
                    take(s2, &mut self.dense);
                }
            }
        } else {
            self.touched.sort_unstable();
            self.touched.dedup();
            for &s2 in &self.touched {
                self.marks[s2 as usize / 64] = 0;
                take(s2, &mut self.dense);
            }
        }
        for entry in out.iter_mut() {
            entry.1 /= total;
        }
        total
    }
}
