//! The terms of `f(A ∪ {j})` for every joint class of `A` at once
//! (equation 7 restricted to one more source; Algorithm 1, line 5): the
//! lane-parallel form of [`super::scratch`]'s single-class steps.

use super::Width;
use super::joint::Rows;
use super::kernels::{Sum, clamp0, two_sum};
use super::scratch::Scratch;
use crate::source::Source;

/// Whether `a` and `b` are both in the fixed-width form (singleton small
/// atoms, `Source::dense_classes`) with the same numbers of states, small
/// states, atoms and classes, so that [`Scratch::first_terms_pair`] can
/// evaluate them side by side.
#[inline]
pub(super) fn same_dense_shape(a: &Source, b: &Source) -> bool {
    a.n_states() == b.n_states()
        && a.small_atoms_are_singletons()
        && b.small_atoms_are_singletons()
        && a.dense_classes().is_some()
        && b.dense_classes().is_some()
        && a.small_states().len() == b.small_states().len()
        && a.n_atoms() == b.n_atoms()
        && a.n_classes() == b.n_classes()
}

impl Scratch {
    /// [`joint_terms`](Self::joint_terms) with one joint class (`q` one value
    /// per state, of multiplicity `mult` and mass `mass`) for two candidates
    /// of the same dense shape ([`same_dense_shape`]) at once, appending
    /// their `p` and weights (first `srcs[0]`'s, then `srcs[1]`'s) and their
    /// ends; with `want_noise[l]` also `noise[l] = Σ_a h(a) M(a)` (the noise
    /// term when `q = b`). Lane by lane exactly the operations of
    /// [`atom_masses`](Self::atom_masses), [`class_probabilities_into`](Self::class_probabilities_into)
    /// and [`noise_from_masses`](Self::noise_from_masses), in the same order:
    /// the same bits. Interleaving two candidates overlaps their dependency
    /// chains (the compensated sums are serial).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub(super) fn first_terms_pair(
        &mut self,
        srcs: [&Source; 2],
        q: &[f64],
        mult: f64,
        mass: f64,
        want_noise: [bool; 2],
        noise: [&mut f64; 2],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        ends: &mut Vec<usize>,
    ) {
        with_width!(srcs[0].n_classes(), |w| self.first_terms_pair_w(
            srcs, q, mult, mass, want_noise, noise, probs, weights, ends, w
        ));
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn first_terms_pair_w<W: Width>(
        &mut self,
        srcs: [&Source; 2],
        q: &[f64],
        mult: f64,
        mass: f64,
        want_noise: [bool; 2],
        noise: [&mut f64; 2],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        ends: &mut Vec<usize>,
        w: W,
    ) {
        let nc = w.get();
        let n_atoms = srcs[0].n_atoms();
        self.mx.resize(2 * n_atoms, 0.0);
        let (mx0, mx1) = self.mx.split_at_mut(n_atoms);
        let mx1 = &mut mx1[..n_atoms];
        let mut small = [Sum::default(); 2];
        for (&(s0, a0), &(s1, a1)) in srcs[0].small_states().iter().zip(srcs[1].small_states()) {
            let (v0, v1) = (q[s0 as usize], q[s1 as usize]);
            mx0[a0 as usize] = v0;
            mx1[a1 as usize] = v1;
            small[0].add(v0);
            small[1].add(v1);
        }
        mx0[srcs[0].big_atom()] = ((mass - small[0].hi) - small[0].lo).max(0.0);
        mx1[srcs[1].big_atom()] = ((mass - small[1].hi) - small[1].lo).max(0.0);
        let (Some(d0), Some(d1)) = (srcs[0].dense_classes(), srcs[1].dense_classes()) else {
            unreachable!("same_dense_shape checked the dense form");
        };
        let (d0, d1) = (&d0[..nc], &d1[..nc]);
        let start = probs.len();
        probs.resize(start + 2 * nc, 0.0);
        let (p0, p1) = probs[start..].split_at_mut(nc);
        for ((p0, p1), (&(bg0, [(x0, e0), (y0, f0)]), &(bg1, [(x1, e1), (y1, f1)]))) in
            p0.iter_mut().zip(p1.iter_mut()).zip(d0.iter().zip(d1))
        {
            let sum0 = bg0 * mass + e0 * mx0[x0 as usize] + f0 * mx0[y0 as usize];
            let sum1 = bg1 * mass + e1 * mx1[x1 as usize] + f1 * mx1[y1 as usize];
            *p0 = sum0.max(0.0);
            *p1 = sum1.max(0.0);
        }
        if want_noise[0] || want_noise[1] {
            let mut sums = [Sum::default(); 2];
            let (h0, h1) = (srcs[0].atom_entropy(), srcs[1].atom_entropy());
            for (((&x0, &h0), &x1), &h1) in mx0.iter().zip(h0).zip(&*mx1).zip(h1) {
                sums[0].add(x0 * h0);
                sums[1].add(x1 * h1);
            }
            let [n0, n1] = noise;
            if want_noise[0] {
                *n0 = sums[0].value();
            }
            if want_noise[1] {
                *n1 = sums[1].value();
            }
        }
        for src in srcs {
            weights.extend(
                src.class_multiplicities()[..nc]
                    .iter()
                    .map(|&m_c| mult * m_c),
            );
        }
        ends.push(start + nc);
        ends.push(start + 2 * nc);
    }

    /// The terms of `f(A ∪ {src})` for every joint class `o` of `A` at once,
    /// from the state-major `qt[s * na + o]` (`na` classes of masses `mass`
    /// and multiplicities `mult`): `M(a)` for every atom into `mx[a * na + o]`
    /// (as [`atom_masses`](Self::atom_masses), lane by lane), then `p` and the
    /// weights `m_{o_A} m_c` appended class-major (`c * na + o`) to `probs`
    /// and `weights` (as `p_c = λ_c P(o_A) + Σ_{a off λ_c} (P(c | a) − λ_c) M(a)`, a plain
    /// sum in the canonical exception order where that order is unambiguous,
    /// compensated otherwise, clamped at 0). Every loop over `o` is independent across lanes, so it
    /// vectorises; each lane performs the operations of one scalar
    /// evaluation in the same order, and adding a zero to a compensated sum
    /// leaves it unchanged, so no zero test is needed.
    pub(super) fn joint_terms(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
    ) {
        let na = mult.len();
        if na == 1 {
            // One joint class (A = ∅ among others): the same operations,
            // without the per-lane loops. (Rows are deferred only after a
            // first push with several classes.)
            let Rows::Dense(qt) = qt else {
                unreachable!("deferred rows have several joint classes")
            };
            self.prepare(src);
            self.atom_masses(src, qt, mass[0]);
            let start = probs.len();
            probs.resize(start + src.n_classes(), 0.0);
            Self::class_probabilities_into(&self.mx, src, mass[0], &mut probs[start..]);
            weights.extend(src.class_multiplicities().iter().map(|&m_c| mult[0] * m_c));
            return;
        }
        with_width!(na, |w| self
            .joint_terms_many(src, qt, mult, mass, probs, weights, w));
    }

    /// [`joint_terms_many`](Self::joint_terms_many) for at most 16 lanes and a
    /// source in the fixed-width form (singleton small atoms, dense classes:
    /// a UAV), the same operations in the same order, with the compensated
    /// sums of the small atoms in local arrays (registers, not memory) and
    /// the clamps in a form that vectorises (explicit SSE2 for an even lane
    /// count, writing every entry of `probs` and `weights` exactly once).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn joint_terms_dense<W: Width>(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        dense: &[crate::source::DenseClass],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        w: W,
    ) {
        let na = w.get();
        let n_atoms = src.n_atoms();
        self.mx.resize(n_atoms * na, 0.0);
        #[cfg(target_arch = "x86_64")]
        if na.is_multiple_of(2) && !super::kernels::scalar_only() {
            let len = src.n_classes() * na;
            let (p0, w0) = (probs.len(), weights.len());
            probs.reserve(len);
            weights.reserve(len);
            sse2::dense_terms(
                src,
                qt,
                mult,
                mass,
                dense,
                &mut self.mx,
                &mut probs.spare_capacity_mut()[..len],
                &mut weights.spare_capacity_mut()[..len],
                w,
            );
            // SAFETY: `dense_terms` wrote all `len` entries of both (every
            // class row of `na` lanes), within the reserved capacity.
            unsafe {
                probs.set_len(p0 + len);
                weights.set_len(w0 + len);
            }
            return;
        }
        let (mut hi, mut lo) = ([0.0f64; 16], [0.0f64; 16]);
        let (hi, lo) = (&mut hi[..na], &mut lo[..na]);
        for &(s, a) in src.small_states() {
            let (s, a) = (s as usize, a as usize);
            let row = &mut self.mx[a * na..(a + 1) * na];
            qt.row_into(s, row);
            for ((hi, lo), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(&*row) {
                two_sum(hi, lo, v);
            }
        }
        let big = src.big_atom();
        for (((x, &m), &hi), &lo) in self.mx[big * na..(big + 1) * na]
            .iter_mut()
            .zip(mass)
            .zip(&*hi)
            .zip(&*lo)
        {
            *x = clamp0((m - hi) - lo);
        }
        let start = probs.len();
        probs.resize(start + src.n_classes() * na, 0.0);
        for (out, &(background, [(a0, d0), (a1, d1)])) in
            probs[start..].chunks_exact_mut(na).zip(dense)
        {
            let (a0, a1) = (a0 as usize, a1 as usize);
            let m0 = &self.mx[a0 * na..(a0 + 1) * na];
            let m1 = &self.mx[a1 * na..(a1 + 1) * na];
            for (((p, &m), &x0), &x1) in out.iter_mut().zip(mass).zip(m0).zip(m1) {
                *p = clamp0(background * m + d0 * x0 + d1 * x1);
            }
        }
        for &m_c in src.class_multiplicities() {
            weights.extend(mult.iter().map(|&m_o| m_o * m_c));
        }
    }

    /// [`joint_terms`](Self::joint_terms) for `na = w.get() > 1` joint
    /// classes (the lanes), a compile-time constant for the common counts.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn joint_terms_many<W: Width>(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        w: W,
    ) {
        let na = w.get();
        let (mult, mass) = (&mult[..na], &mass[..na]);
        if na <= 16
            && src.small_atoms_are_singletons()
            && let Some(dense) = src.dense_classes()
        {
            self.joint_terms_dense(src, qt, mult, mass, dense, probs, weights, w);
            return;
        }
        self.atom_masses_many(src, qt, mass, w);
        let start = probs.len();
        let nc = src.n_classes();
        probs.resize(start + nc * na, 0.0);
        if let Some(dense) = src.dense_classes() {
            self.dense_probabilities_many(mass, dense, &mut probs[start..], w);
        } else {
            self.class_probabilities_many(src, mass, &mut probs[start..], w);
        }
        for &m_c in src.class_multiplicities() {
            weights.extend(mult.iter().map(|&m_o| m_o * m_c));
        }
    }

    /// The first step of [`joint_terms_many`](Self::joint_terms_many):
    /// `M(a)` for every atom and lane into `mx[a * na + o]`, the big atom's
    /// by subtraction from the lane's mass (as
    /// [`atom_masses`](Self::atom_masses), lane by lane).
    #[inline(always)]
    pub(super) fn atom_masses_many<W: Width>(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mass: &[f64],
        w: W,
    ) {
        let na = w.get();
        let n_atoms = src.n_atoms();
        self.mx.resize(n_atoms * na, 0.0);
        self.s_hi.clear();
        self.s_hi.resize(na, 0.0);
        self.s_lo.clear();
        self.s_lo.resize(na, 0.0);
        if src.small_atoms_are_singletons() {
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                let row = &mut self.mx[a * na..(a + 1) * na];
                qt.row_into(s, row);
                for ((hi, lo), &v) in self.s_hi.iter_mut().zip(self.s_lo.iter_mut()).zip(&*row) {
                    two_sum(hi, lo, v);
                }
            }
        } else {
            self.m_hi.clear();
            self.m_hi.resize(n_atoms * na, 0.0);
            self.m_lo.clear();
            self.m_lo.resize(n_atoms * na, 0.0);
            self.row.resize(na, 0.0);
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                let row = &mut self.row[..na];
                qt.row_into(s, row);
                let row = &*row;
                let (m_hi, m_lo) = (
                    &mut self.m_hi[a * na..(a + 1) * na],
                    &mut self.m_lo[a * na..(a + 1) * na],
                );
                for ((hi, lo), &v) in m_hi.iter_mut().zip(m_lo.iter_mut()).zip(row) {
                    two_sum(hi, lo, v);
                }
                for ((hi, lo), &v) in self.s_hi.iter_mut().zip(self.s_lo.iter_mut()).zip(row) {
                    two_sum(hi, lo, v);
                }
            }
            for ((x, &hi), &lo) in self.mx.iter_mut().zip(&self.m_hi).zip(&self.m_lo) {
                *x = hi + lo;
            }
        }
        let big = src.big_atom();
        for (((x, &m), &hi), &lo) in self.mx[big * na..(big + 1) * na]
            .iter_mut()
            .zip(mass)
            .zip(&self.s_hi)
            .zip(&self.s_lo)
        {
            *x = ((m - hi) - lo).max(0.0);
        }
    }

    /// `p` of every class and lane (class-major, `c * na + o`) in the
    /// fixed-width form: every class canonical with at most two exceptions.
    #[inline(always)]
    pub(super) fn dense_probabilities_many<W: Width>(
        &self,
        mass: &[f64],
        dense: &[crate::source::DenseClass],
        probs: &mut [f64],
        w: W,
    ) {
        let na = w.get();
        // Every class canonical with at most two exceptions: the same
        // plain sums in one pass, padded with `+ 0 · M(big)` (which
        // leaves a sum `≥ 0` unchanged bit for bit; a negative one is
        // clamped to zero either way).
        for (out, &(background, [(a0, d0), (a1, d1)])) in probs.chunks_exact_mut(na).zip(dense) {
            let (a0, a1) = (a0 as usize, a1 as usize);
            let m0 = &self.mx[a0 * na..(a0 + 1) * na];
            let m1 = &self.mx[a1 * na..(a1 + 1) * na];
            for (((p, &m), &x0), &x1) in out.iter_mut().zip(mass).zip(m0).zip(m1) {
                *p = (background * m + d0 * x0 + d1 * x1).max(0.0);
            }
        }
    }

    /// `p` of every class and lane (class-major, `c * na + o`) from the
    /// class sums: a plain sum in the canonical exception order where that
    /// order is unambiguous, compensated otherwise, clamped at 0.
    #[inline(always)]
    pub(super) fn class_probabilities_many<W: Width>(
        &mut self,
        src: &Source,
        mass: &[f64],
        probs: &mut [f64],
        w: W,
    ) {
        let na = w.get();
        let all = src.exceptions();
        for (out, class) in probs.chunks_exact_mut(na).zip(src.class_sums()) {
            let exceptions = &all[class.start as usize..class.end as usize];
            if class.canonical {
                for (p, &m) in out.iter_mut().zip(mass) {
                    *p = class.background * m;
                }
                for &(a, delta) in exceptions {
                    let a = a as usize;
                    for (p, &x) in out.iter_mut().zip(&self.mx[a * na..(a + 1) * na]) {
                        *p += delta * x;
                    }
                }
                for p in out.iter_mut() {
                    *p = p.max(0.0);
                }
            } else {
                self.s_lo.clear();
                self.s_lo.resize(na, 0.0);
                for (p, &m) in out.iter_mut().zip(mass) {
                    *p = class.background * m;
                }
                for &(a, delta) in exceptions {
                    let a = a as usize;
                    for ((hi, lo), &x) in out
                        .iter_mut()
                        .zip(self.s_lo.iter_mut())
                        .zip(&self.mx[a * na..(a + 1) * na])
                    {
                        two_sum(hi, lo, delta * x);
                    }
                }
                for (p, &lo) in out.iter_mut().zip(&self.s_lo) {
                    *p = (*p + lo).max(0.0);
                }
            }
        }
    }
}

/// The SSE2 form of [`Scratch::joint_terms_dense`].
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;

    /// [`super::Scratch::joint_terms_dense`] for an even number of lanes
    /// `na = w.get() ≤ 16`, two lanes per SSE2 vector: lane by lane the
    /// same operations in the same order (`maxpd(x, 0)` is `clamp0`), so
    /// the same bits. `mx` holds `n_atoms × na` entries; `probs` and
    /// `weights` exactly `n_classes × na`, class-major, every one of them
    /// written.
    // Long on purpose (about 90 lines): the hot loop of every UAV evaluation,
    // one pass whose values stay in registers; split, they would go through memory.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn dense_terms<W: super::Width>(
        src: &crate::source::Source,
        qt: super::Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        dense: &[crate::source::DenseClass],
        mx: &mut [f64],
        probs: &mut [std::mem::MaybeUninit<f64>],
        weights: &mut [std::mem::MaybeUninit<f64>],
        w: W,
    ) {
        let na = w.get();
        let nv = na / 2;
        assert!(na.is_multiple_of(2) && nv <= 8 && mult.len() >= na && mass.len() >= na);
        assert!(probs.len() == src.n_classes() * na && weights.len() == probs.len());
        assert!(mx.len() >= src.n_atoms() * na && dense.len() >= src.n_classes());
        let n = src.n_states();
        // SAFETY: SSE2 is part of the x86_64 baseline; every pointer below
        // stays within the slices whose lengths were asserted above (`a` is an
        // atom below `n_atoms`, `s` a state below `n`, every class row of
        // `probs`/`weights` and atom row of `mx` holds `na = 2 nv` lanes, a
        // stored `q` row `na` entries and a deferred table row `na`: the
        // source's and the first push's shapes, checked by the callers' size
        // tests); loadu/storeu have no alignment requirement.
        unsafe {
            let zero = _mm_setzero_pd();
            let mut hi = [zero; 8];
            let mut lo = [zero; 8];
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                assert!(s < n && a < src.n_atoms());
                let out = mx.as_mut_ptr().add(a * na);
                // The stored row, or the deferred one's table row and scale.
                let (row, scale) = match qt {
                    super::Rows::Dense(q) => (&q[s * na..(s + 1) * na], None),
                    super::Rows::Scaled { b, table, atom } => {
                        let t = atom[s] as usize;
                        (&table[t * na..(t + 1) * na], Some(_mm_set1_pd(b[s])))
                    }
                };
                for k in 0..nv {
                    let l = _mm_loadu_pd(row.as_ptr().add(2 * k));
                    let x = match scale {
                        Some(x) => _mm_mul_pd(x, l),
                        None => l,
                    };
                    _mm_storeu_pd(out.add(2 * k), x);
                    // (hi, lo) += x (Knuth's two-sum), as `two_sum`.
                    let sum = _mm_add_pd(hi[k], x);
                    let bp = _mm_sub_pd(sum, hi[k]);
                    let err = _mm_add_pd(_mm_sub_pd(hi[k], _mm_sub_pd(sum, bp)), _mm_sub_pd(x, bp));
                    lo[k] = _mm_add_pd(lo[k], err);
                    hi[k] = sum;
                }
            }
            let big = src.big_atom();
            let out = mx.as_mut_ptr().add(big * na);
            for k in 0..nv {
                let m = _mm_loadu_pd(mass.as_ptr().add(2 * k));
                let x = _mm_sub_pd(_mm_sub_pd(m, hi[k]), lo[k]);
                _mm_storeu_pd(out.add(2 * k), _mm_max_pd(x, zero));
            }
            let cm = src.class_multiplicities();
            for (c, &(background, [(a0, d0), (a1, d1)])) in
                dense[..src.n_classes()].iter().enumerate()
            {
                let (a0, a1) = (a0 as usize, a1 as usize);
                assert!(a0 < src.n_atoms() && a1 < src.n_atoms());
                let (m0, m1) = (mx.as_ptr().add(a0 * na), mx.as_ptr().add(a1 * na));
                let (bg, d0, d1) = (_mm_set1_pd(background), _mm_set1_pd(d0), _mm_set1_pd(d1));
                let m_c = _mm_set1_pd(cm[c]);
                let (p, wt) = (
                    probs.as_mut_ptr().add(c * na).cast::<f64>(),
                    weights.as_mut_ptr().add(c * na).cast::<f64>(),
                );
                for k in 0..nv {
                    let m = _mm_loadu_pd(mass.as_ptr().add(2 * k));
                    let x0 = _mm_loadu_pd(m0.add(2 * k));
                    let x1 = _mm_loadu_pd(m1.add(2 * k));
                    let sum = _mm_add_pd(
                        _mm_add_pd(_mm_mul_pd(bg, m), _mm_mul_pd(d0, x0)),
                        _mm_mul_pd(d1, x1),
                    );
                    _mm_storeu_pd(p.add(2 * k), _mm_max_pd(sum, zero));
                    let m_o = _mm_loadu_pd(mult.as_ptr().add(2 * k));
                    _mm_storeu_pd(wt.add(2 * k), _mm_mul_pd(m_o, m_c));
                }
            }
        }
    }
}
