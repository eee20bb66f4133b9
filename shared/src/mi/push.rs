//! `A ← A ∪ {j}` (Algorithm 1, line 7): a pick joins the chosen set's joint
//! reading classes, the products `q_o(s) P(c | s)` of the classes still
//! possible (equation 4's numerators, for every joint reading at once).

use super::joint::Rows;
use super::kernels::{first_products, live_products, liveness, products};
use super::{JointReadings, Scratch};
use crate::source::Source;

impl JointReadings {
    /// The first push (`A = ∅`, one class) without storing `q`, if every new
    /// class is alive: if the products `b(s*) P(c | s*)` at the state `s*`
    /// of the most belief are all nonzero, the liveness test of the stored
    /// push keeps every class, in order, so the state is the same. Returns
    /// whether it deferred.
    pub(super) fn defer_first(&mut self, src: &Source, probs: &[f64]) -> bool {
        let (table, nc) = (src.atom_likelihood(), src.n_classes());
        let mut top = 0;
        for (s, &x) in self.b.iter().enumerate() {
            if x > self.b[top] {
                top = s;
            }
        }
        let Some(&a) = src.state_atom().get(top) else {
            return false;
        };
        let (x, a) = (self.b[top], a as usize);
        if !table[a * nc..(a + 1) * nc].iter().all(|&l| x * l != 0.0) {
            return false;
        }
        self.first_table.clear();
        self.first_table.extend_from_slice(table);
        self.first_atom.clear();
        self.first_atom.extend_from_slice(src.state_atom());
        let m0 = self.mult[0];
        self.mult.clear();
        self.mult
            .extend(src.class_multiplicities().iter().map(|&m_c| m0 * m_c));
        self.mass.clear();
        self.mass.extend_from_slice(&probs[..nc]);
        self.deferred = true;
        true
    }

    /// Stores deferred rows (bit for bit the products of a stored push).
    pub(super) fn materialize(&mut self) {
        if !self.deferred {
            return;
        }
        let na = self.mult.len();
        let rows = Rows::Scaled {
            b: &self.b,
            table: &self.first_table,
            atom: &self.first_atom,
        };
        self.next_q.clear();
        self.next_q.resize(self.n_states * na, 0.0);
        for (s, out) in self.next_q.chunks_exact_mut(na).enumerate() {
            rows.row_into(s, out);
        }
        std::mem::swap(&mut self.q, &mut self.next_q);
        self.deferred = false;
    }

    /// `A ← A ∪ {src}` (Algorithm 1, line 7). Does nothing if `src` has a
    /// different number of states than the belief.
    pub fn push(&mut self, src: &Source) {
        let value = self.value_with(src);
        self.push_known(src, value);
    }

    /// [`push`](Self::push) when `f(A ∪ {src})` is already known (it must be
    /// `self.value_with(src)`). The new classes' masses are the `p` of the
    /// evaluation; classes whose `q` is identically zero are dropped.
    pub(crate) fn push_known(&mut self, src: &Source, value: f64) {
        if src.n_states() != self.n_states {
            return;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let noise = self.source_noise(src, &mut scratch);
        // The evaluation's p, class-major (c * na + o), and the weights.
        let mut probs = std::mem::take(&mut scratch.probs);
        let mut weights = std::mem::take(&mut scratch.weights);
        probs.clear();
        weights.clear();
        scratch.joint_terms(
            src,
            self.rows(),
            &self.mult,
            &self.mass,
            &mut probs,
            &mut weights,
        );
        scratch.probs = probs;
        scratch.weights = weights;
        self.scratch = scratch;
        let probs = std::mem::take(&mut self.scratch.probs);
        self.push_evaluated(src, value, noise, &probs);
        self.scratch.probs = probs;
    }

    /// [`push_known`](Self::push_known) given also the evaluation's noise
    /// term (`self.source_noise(src)`) and class probabilities `probs`
    /// (class-major `c * n_classes() + o`, as the evaluation of `src`
    /// against this `A` left them in a [`Scratch`]; see
    /// [`Scratch::candidate_probs`]): no recomputation, bit-identical state.
    pub(crate) fn push_evaluated(&mut self, src: &Source, value: f64, noise: f64, probs: &[f64]) {
        if src.n_states() != self.n_states {
            return;
        }
        self.materialize();
        let n = self.n_states;
        let na = self.mult.len();
        let nc = src.n_classes();
        let width = na * nc;
        debug_assert_eq!(probs.len(), width);
        if self.len == 0 && na == 1 && nc > 1 && self.defer_first(src, probs) {
            self.noise += noise;
            self.value = value;
            self.len += 1;
            return;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        // New class o * nc + c: q(s) = q_o(s) P(c | s), state-major. P(· | s)
        // is contiguous in the atom-major table (the states of an atom have
        // bit-identical columns). A class is alive iff some product is
        // nonzero: iff the OR of their bits without the sign (±0 have none)
        // is. First the liveness (a zero q_o(s) gives only ±0 products), then
        // the products of the live classes only, so that dead ones are never
        // written (every entry of `next_q` is written: no clearing).
        assert!((self.len == 0 || self.q.len() == n * na) && src.state_atom().len() == n);
        scratch.alive.clear();
        scratch.alive.resize(width, 0);
        if na == 1 {
            self.first_classes(src, probs, &mut scratch);
        } else {
            self.next_classes(src, probs, &mut scratch);
        }
        std::mem::swap(&mut self.q, &mut self.next_q);
        std::mem::swap(&mut self.mult, &mut self.next_mult);
        std::mem::swap(&mut self.mass, &mut self.next_mass);
        self.scratch = scratch;
        self.noise += noise;
        self.value = value;
        self.len += 1;
    }

    /// The new classes of a push onto one class (A = ∅, or a set with one
    /// live class): every product at once, the liveness from the products
    /// themselves, then the dead classes squeezed out; into `next_q`,
    /// `next_mult` and `next_mass`.
    pub(super) fn first_classes(&mut self, src: &Source, probs: &[f64], scratch: &mut Scratch) {
        let n = self.n_states;
        let nc = src.n_classes();
        let table = src.atom_likelihood();
        // A = ∅ (one class): every product at once, the liveness from
        // the products themselves, then the dead classes squeezed out.
        self.next_q.clear();
        self.next_q.reserve(n * nc);
        let out = &mut self.next_q.spare_capacity_mut()[..n * nc];
        // (`q` is `b` itself while `A = ∅`.)
        let q = if self.len == 0 { &self.b } else { &self.q };
        first_products(q, src.state_atom(), table, out, &mut scratch.alive);
        // SAFETY: `first_products` wrote all `n * nc` entries (`n` rows
        // of `nc`), within the reserved capacity.
        unsafe { self.next_q.set_len(n * nc) };
        self.next_mult.clear();
        self.next_mass.clear();
        scratch.keep.clear();
        let cm = src.class_multiplicities();
        for (c, &alive) in scratch.alive.iter().enumerate() {
            if alive != 0 {
                self.next_mult.push(self.mult[0] * cm[c]);
                self.next_mass.push(probs[c]);
                scratch.keep.push((0, c as u32));
            }
        }
        let kept = self.next_mult.len();
        if kept < nc {
            // Forward, in place: entry `s * kept + i` comes from
            // `s * nc + c_i` with `c_i ≥ i`, never from before it.
            for s in 0..n {
                for (i, &(_, c)) in scratch.keep.iter().enumerate() {
                    self.next_q[s * kept + i] = self.next_q[s * nc + c as usize];
                }
            }
            self.next_q.truncate(n * kept);
        }
    }

    /// The new classes of a push onto several: the liveness first, then the
    /// products of the live classes only; into `next_q`, `next_mult` and
    /// `next_mass`.
    pub(super) fn next_classes(&mut self, src: &Source, probs: &[f64], scratch: &mut Scratch) {
        let n = self.n_states;
        let na = self.mult.len();
        let nc = src.n_classes();
        let width = na * nc;
        let table = src.atom_likelihood();
        scratch.qmax.clear();
        scratch.qmax.resize(src.n_atoms() * na, 0.0);
        liveness(
            &self.q,
            src.state_atom(),
            table,
            nc,
            &mut scratch.qmax,
            &mut scratch.alive,
        );
        self.next_mult.clear();
        self.next_mass.clear();
        scratch.keep.clear();
        let cm = src.class_multiplicities();
        for (k, &alive) in scratch.alive.iter().enumerate() {
            if alive != 0 {
                let (o, c) = (k / nc, k % nc);
                self.next_mult.push(self.mult[o] * cm[c]);
                self.next_mass.push(probs[c * na + o]);
                scratch.keep.push((o as u32, c as u32));
            }
        }
        let kept = self.next_mult.len();
        // Written in place of the old contents or in spare capacity: every
        // one of the `n * kept` entries is written before the length covers it.
        self.next_q.clear();
        self.next_q.reserve(n * kept);
        let out = &mut self.next_q.spare_capacity_mut()[..n * kept];
        if kept == width {
            products(&self.q, src.state_atom(), table, nc, out);
        } else if kept > 0 {
            // Zero-probability joint readings: their branches are pruned.
            live_products(&self.q, src.state_atom(), table, nc, &scratch.keep, out);
        }
        // SAFETY: `products` and `live_products` wrote all `n * kept` entries
        // (`n` rows of `kept`), within the reserved capacity.
        unsafe { self.next_q.set_len(n * kept) };
    }
}
