//! A compensated sum (Knuth's two-sum), the one accumulator of the mutual
//! information's terms and of a source's entropy sums: the same terms in
//! another order give the same bits in all but astronomically rare cases.

/// A compensated sum (Knuth's two-sum): about twice the working precision,
/// so that the same terms summed in another order round to the same value
/// (in all but astronomically rare cases). This is what makes mathematically
/// tied candidates, such as UAVs with mirror-image views under a uniform
/// belief, tie exactly, so that the lowest index wins.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Sum {
    pub(crate) hi: f64,
    pub(crate) lo: f64,
}

/// `(hi, lo) += x`, compensated (Knuth's two-sum).
#[inline(always)]
pub(crate) fn two_sum(hi: &mut f64, lo: &mut f64, x: f64) {
    let s = *hi + x;
    let bp = s - *hi;
    *lo += (*hi - (s - bp)) + (x - bp);
    *hi = s;
}

impl Sum {
    #[inline(always)]
    pub(crate) fn add(&mut self, x: f64) {
        two_sum(&mut self.hi, &mut self.lo, x);
    }

    #[inline(always)]
    pub(crate) fn value(self) -> f64 {
        self.hi + self.lo
    }
}
