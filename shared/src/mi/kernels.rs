//! The hot loops of an evaluation: compensated sums (so that mirror-image
//! candidates tie bit for bit), the sums of the terms `m p ln p` of
//! equation 7 (explicit SSE2 on x86_64, a scalar twin elsewhere and in the
//! tests, [`scalar_only`]), and the
//! products and liveness of a push.

use super::Width;

/// Whether the SSE2 kernels stand aside for their scalar twins. On x86_64
/// nothing else reaches the scalar code, so the unit tests set this (per
/// thread) to compare the two bit for bit; outside the tests it is `false`
/// at compile time.
#[inline(always)]
pub(super) fn scalar_only() -> bool {
    #[cfg(test)]
    return SCALAR_ONLY.with(std::cell::Cell::get);
    #[cfg(not(test))]
    false
}

#[cfg(test)]
thread_local! {
    /// Set by the tests: see [`scalar_only`].
    pub(super) static SCALAR_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

pub(crate) use crate::fastmath::sum::{Sum, two_sum};

/// `max(x, 0)` with `0` for a NaN, in the form of SSE2's `maxpd(x, 0)` (so
/// that a loop of them vectorises; `f64::max` must return a non-NaN operand).
#[inline(always)]
pub(super) fn clamp0(x: f64) -> f64 {
    if x > 0.0 { x } else { 0.0 }
}

/// `−Σ_k w_k p_k l_k`, compensated: four independent two-sum accumulators
/// (by `k mod 4`, so that the additions overlap), merged by two-sums. About
/// twice the working precision, like [`Sum`], so the same terms in another
/// order give the same bits (mirror-image candidates tie). Zero terms leave
/// it unchanged.
#[inline]
pub(super) fn sum_of_terms(w: &[f64], p: &[f64], l: &[f64]) -> f64 {
    merge_partials(term_partials(w, p, l))
}

/// The four accumulators of [`sum_of_terms`], `(hi, lo)`, before merging.
#[inline(always)]
pub(super) fn term_partials(w: &[f64], p: &[f64], l: &[f64]) -> [f64; 8] {
    let mut hi = [0.0; 4];
    let mut lo = [0.0; 4];
    let (w4, p4, l4) = (w.chunks_exact(4), p.chunks_exact(4), l.chunks_exact(4));
    let (wr, pr, lr) = (w4.remainder(), p4.remainder(), l4.remainder());
    if cfg!(target_arch = "x86_64") && !scalar_only() {
        #[cfg(target_arch = "x86_64")]
        sse2::terms_by_four(w4, p4, l4, &mut hi, &mut lo);
    } else {
        for ((w, p), l) in w4.zip(p4).zip(l4) {
            for k in 0..4 {
                two_sum(&mut hi[k], &mut lo[k], -(w[k] * p[k] * l[k]));
            }
        }
    }
    for (k, ((&w, &p), &l)) in wr.iter().zip(pr).zip(lr).enumerate() {
        two_sum(&mut hi[k], &mut lo[k], -(w * p * l));
    }
    [hi[0], hi[1], hi[2], hi[3], lo[0], lo[1], lo[2], lo[3]]
}

/// The end of [`sum_of_terms`]: the accumulators merged by two-sums, `hi`
/// first.
#[inline(always)]
pub(super) fn merge_partials(x: [f64; 8]) -> f64 {
    let mut total = Sum::default();
    x.iter().for_each(|&x| total.add(x));
    total.value()
}

/// [`sum_of_terms`] of two candidates, their serial merges interleaved
/// (the same operations for each, so the same bits).
#[inline]
pub(super) fn sum_of_terms_pair(a: [&[f64]; 3], b: [&[f64]; 3]) -> [f64; 2] {
    let (x, y) = (
        term_partials(a[0], a[1], a[2]),
        term_partials(b[0], b[1], b[2]),
    );
    let (mut s, mut t) = (Sum::default(), Sum::default());
    for (&x, &y) in x.iter().zip(&y) {
        s.add(x);
        t.add(y);
    }
    [s.value(), t.value()]
}

/// The four accumulators of [`sum_of_terms`] as two SSE2 vectors: lane by
/// lane the same operations as the scalar loop, so the same bits.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;
    use std::slice::ChunksExact;

    #[inline(always)]
    pub(super) fn terms_by_four(
        w4: ChunksExact<'_, f64>,
        p4: ChunksExact<'_, f64>,
        l4: ChunksExact<'_, f64>,
        hi: &mut [f64; 4],
        lo: &mut [f64; 4],
    ) {
        // SAFETY: SSE2 is part of the x86_64 baseline; every chunk holds four
        // f64s and loadu/storeu have no alignment requirement.
        unsafe {
            let sign = _mm_set1_pd(-0.0);
            let mut h = [_mm_loadu_pd(hi.as_ptr()), _mm_loadu_pd(hi.as_ptr().add(2))];
            let mut e = [_mm_loadu_pd(lo.as_ptr()), _mm_loadu_pd(lo.as_ptr().add(2))];
            for ((w, p), l) in w4.zip(p4).zip(l4) {
                for k in 0..2 {
                    let wk = _mm_loadu_pd(w.as_ptr().add(2 * k));
                    let pk = _mm_loadu_pd(p.as_ptr().add(2 * k));
                    let lk = _mm_loadu_pd(l.as_ptr().add(2 * k));
                    // −(w p l), then (hi, lo) += it (Knuth's two-sum).
                    let x = _mm_xor_pd(_mm_mul_pd(_mm_mul_pd(wk, pk), lk), sign);
                    let s = _mm_add_pd(h[k], x);
                    let bp = _mm_sub_pd(s, h[k]);
                    let err = _mm_add_pd(_mm_sub_pd(h[k], _mm_sub_pd(s, bp)), _mm_sub_pd(x, bp));
                    e[k] = _mm_add_pd(e[k], err);
                    h[k] = s;
                }
            }
            _mm_storeu_pd(hi.as_mut_ptr(), h[0]);
            _mm_storeu_pd(hi.as_mut_ptr().add(2), h[1]);
            _mm_storeu_pd(lo.as_mut_ptr(), e[0]);
            _mm_storeu_pd(lo.as_mut_ptr().add(2), e[1]);
        }
    }
}

/// `alive[o * nc + c]` nonzero iff some state's product `q_o(s) P(c | s)` is
/// nonzero, from the state-major `q` (`na = alive.len() / nc` classes per
/// state) and the atom-major `table`. Every `q ≥ 0` and `P(c | s)` is the
/// same on an atom, and rounding is monotone, so some product on atom `a` is
/// nonzero iff `max_{s∈a} q_o(s) · P(c | a)` is: the maxima per atom
/// (`qmax[a * na + o]`, zeros on entry) are taken first, then one product
/// per atom and class. (Free function: the slices cannot alias, so the
/// loops vectorise without run-time checks.)
#[inline(never)]
pub(super) fn liveness(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    qmax: &mut [f64],
    alive: &mut [u64],
) {
    with_width!(nc, |w| liveness_w(q, state_atom, table, w, qmax, alive));
}

/// [`liveness`] for a class count known at compile time where `W` says so.
#[inline(always)]
pub(super) fn liveness_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    qmax: &mut [f64],
    alive: &mut [u64],
) {
    let nc = w.get();
    let na = alive.len() / nc;
    for (row, &a) in q.chunks_exact(na).zip(state_atom) {
        let a = a as usize;
        for (m, &x) in qmax[a * na..(a + 1) * na].iter_mut().zip(row) {
            *m = if x > *m { x } else { *m };
        }
    }
    for (row, column) in qmax.chunks_exact(na).zip(table.chunks_exact(nc)) {
        for (&x, alive) in row.iter().zip(alive.chunks_exact_mut(nc)) {
            if x != 0.0 {
                for (alive, &l) in alive.iter_mut().zip(column) {
                    *alive |= (x * l).to_bits() << 1;
                }
            }
        }
    }
}

/// `out[s * na * nc + o * nc + c] = q_o(s) P(c | s)` for every state (see
/// [`liveness`]).
#[inline(never)]
pub(super) fn products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    with_width!(nc, |w| products_w(q, state_atom, table, w, out));
}

/// [`products`] for a class count known at compile time where `W` says so.
#[inline(always)]
pub(super) fn products_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    let nc = w.get();
    let na = q.len() / state_atom.len().max(1);
    if na == 1 {
        for ((&x, out), &a) in q.iter().zip(out.chunks_exact_mut(nc)).zip(state_atom) {
            let a = a as usize;
            for (y, &l) in out.iter_mut().zip(&table[a * nc..(a + 1) * nc]) {
                y.write(x * l);
            }
        }
        return;
    }
    for ((row, out), &a) in q
        .chunks_exact(na)
        .zip(out.chunks_exact_mut(na * nc))
        .zip(state_atom)
    {
        let a = a as usize;
        let column = &table[a * nc..(a + 1) * nc];
        for (&x, out) in row.iter().zip(out.chunks_exact_mut(nc)) {
            for (y, &l) in out.iter_mut().zip(column) {
                y.write(x * l);
            }
        }
    }
}

/// [`products`] for `A = ∅` (`q` one value per state), and `alive[c]`
/// nonzero iff some product of class `c` is (the OR of their bits without
/// the sign, as in [`liveness`]; `alive` zeroed on entry).
#[inline(never)]
pub(super) fn first_products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    out: &mut [std::mem::MaybeUninit<f64>],
    alive: &mut [u64],
) {
    with_width!(alive.len(), |w| first_products_w(
        q, state_atom, table, w, out, alive
    ));
}

#[inline(always)]
pub(super) fn first_products_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    out: &mut [std::mem::MaybeUninit<f64>],
    alive: &mut [u64],
) {
    let nc = w.get();
    // The ORs in a local array (registers for a fixed width), not through
    // memory from one state to the next.
    let mut local = [0u64; 16];
    let acc = if nc <= local.len() {
        &mut local[..nc]
    } else {
        &mut alive[..nc]
    };
    for ((&x, out), &a) in q.iter().zip(out.chunks_exact_mut(nc)).zip(state_atom) {
        let a = a as usize;
        for ((y, &l), acc) in out
            .iter_mut()
            .zip(&table[a * nc..(a + 1) * nc])
            .zip(acc.iter_mut())
        {
            let v = x * l;
            y.write(v);
            *acc |= v.to_bits() << 1;
        }
    }
    if nc <= local.len() {
        alive[..nc].copy_from_slice(&local[..nc]);
    }
}

/// [`products`] of the live classes `keep` only, in their order.
#[inline(never)]
pub(super) fn live_products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    keep: &[(u32, u32)],
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    let na = q.len() / state_atom.len().max(1);
    for ((row, out), &a) in q
        .chunks_exact(na)
        .zip(out.chunks_exact_mut(keep.len()))
        .zip(state_atom)
    {
        let column = &table[a as usize * nc..(a as usize + 1) * nc];
        for (y, &(o, c)) in out.iter_mut().zip(keep) {
            y.write(row[o as usize] * column[c as usize]);
        }
    }
}
