//! A policy's values stored by state in single precision for
//! [`super::best`]'s bounds and estimates, built a block of [`BLOCK`]
//! states at a time the first time a belief needs the block. The exact
//! values stay in the policy's vectors: nothing compared with the
//! reference's dot products comes from here.
//!
//! For a block built: each state's *column* (`α_i(s)` rounded to `f32`
//! for every vector `i`, contiguous) and the largest `|α_i(s)|` of the
//! block. Its summary, computed when the bounded scan first needs it: each
//! vector's largest rounded value on the block, and the same two for the
//! *groups* of [`GROUP`] vectors of consecutive indices (a group's value
//! at a state is the largest of its vectors' there).

use crate::pbvi::AlphaVector;

/// States per block.
pub(super) const BLOCK: usize = 16;

/// Vectors per group.
pub(super) const GROUP: usize = 16;

/// Most floats of the vectors' columns (64 MiB); past it, a belief that
/// needs more is refused ([`Columns::fits`]).
const MAX_COLUMN_FLOATS: usize = 1 << 24;

/// A block not built (or not summarised) yet.
const NONE: u32 = u32::MAX;

/// The store (the module's doc).
pub(super) struct Columns<'p> {
    vectors: &'p [AlphaVector],
    n_states: usize,
    /// `slot[B]`: where block `B` is among the blocks built, or [`NONE`].
    slot: Vec<u32>,
    /// Block slot `c`'s state `d`: `values[(c * BLOCK + d) * n..][..n]`.
    values: Vec<f32>,
    /// Block slot `c`'s bound on `|α_i(s)|` (a NaN is never the largest).
    big: Vec<f64>,
    /// `summary[B]`: where block `B` is among the blocks summarised, or
    /// [`NONE`].
    summary: Vec<u32>,
    /// Summary `c`'s maxima: `hi[c * n + i]`, the largest of vector `i`'s
    /// rounded values on the block.
    hi: Vec<f32>,
    /// The groups' columns, as `values` with `n_groups` for `n`.
    group_values: Vec<f32>,
    /// The groups' maxima, as `hi`.
    group_hi: Vec<f32>,
}

impl<'p> Columns<'p> {
    /// The store of `vectors` (each of `n_states` values), empty.
    pub(super) fn new(vectors: &'p [AlphaVector], n_states: usize) -> Columns<'p> {
        let n_blocks = n_states.div_ceil(BLOCK);
        Columns {
            vectors,
            n_states,
            slot: vec![NONE; n_blocks],
            values: Vec::new(),
            big: Vec::new(),
            summary: vec![NONE; n_blocks],
            hi: Vec::new(),
            group_values: Vec::new(),
            group_hi: Vec::new(),
        }
    }

    /// How many groups.
    pub(super) fn n_groups(&self) -> usize {
        self.vectors.len().div_ceil(GROUP)
    }

    /// The blocks of `b`'s support, in increasing order (each once).
    pub(super) fn blocks_of(b: &[(u32, f64)]) -> impl Iterator<Item = u32> + '_ {
        let mut last = u32::MAX;
        b.iter().filter_map(move |&(s, _)| {
            let block = s / BLOCK as u32;
            (block != last).then(|| {
                last = block;
                block
            })
        })
    }

    /// Whether the columns of `b`'s blocks fit within
    /// [`MAX_COLUMN_FLOATS`] (room reserved for those missing).
    pub(super) fn fits(&mut self, b: &[(u32, f64)]) -> bool {
        let missing = Self::blocks_of(b)
            .filter(|&block| self.slot[block as usize] == NONE)
            .count();
        let floats = missing * BLOCK * self.vectors.len();
        if self.values.len() + floats > MAX_COLUMN_FLOATS {
            return false;
        }
        self.values.reserve(floats);
        true
    }

    /// Whether block `block`'s columns are built.
    pub(super) fn is_built(&self, block: u32) -> bool {
        self.slot[block as usize] != NONE
    }

    /// Builds block `block`'s columns if they are not, with a bound on the
    /// block's magnitudes; room for them checked ([`Columns::fits`]).
    pub(super) fn ensure(&mut self, block: u32) {
        let block = block as usize;
        if self.slot[block] != NONE {
            return;
        }
        let n = self.vectors.len();
        let s0 = block * BLOCK;
        let width = BLOCK.min(self.n_states - s0);
        self.slot[block] = self.big.len() as u32;
        let base = self.values.len();
        self.values.resize(base + BLOCK * n, 0.0);
        let out = &mut self.values[base..];
        let row = |i: usize| &self.vectors[i].values[s0..s0 + width];
        // Four vectors at a time: four rows read, each state's four values
        // written together, their magnitudes' maxima kept by lane.
        let mut big = [0.0f32; 4];
        let mut i = 0;
        while i + 4 <= n {
            let rows = [row(i), row(i + 1), row(i + 2), row(i + 3)];
            #[cfg(target_arch = "x86_64")]
            if width == BLOCK {
                let full =
                    |r: &'p [f64]| -> &'p [f64; BLOCK] { r.try_into().expect("a full block") };
                sse2::four_rows(rows.map(full), out, n, i, &mut big);
                i += 4;
                continue;
            }
            for d in 0..width {
                let four = rows.map(|r| r[d] as f32);
                out[d * n + i..d * n + i + 4].copy_from_slice(&four);
                for (m, v) in big.iter_mut().zip(four) {
                    *m = max(v.abs(), *m);
                }
            }
            i += 4;
        }
        for i in i..n {
            for (d, &v) in row(i).iter().enumerate() {
                out[d * n + i] = v as f32;
                big[0] = max((v as f32).abs(), big[0]);
            }
        }
        // From the rounded values: `|α| <= |α32| (1 + 2^-23) + 2^-149`
        // (rounding to nearest, subnormals included; a NaN is never the
        // largest, an infinity is).
        let big = f64::from(big.into_iter().fold(0.0, max));
        self.big
            .push(big * (1.0 + 2f64.powi(-23)) + 2f64.powi(-149));
    }

    /// Summarises `b`'s blocks (built) that are not: each vector's largest
    /// rounded value on the block, the groups' columns and maxima, in
    /// passes over the block's columns.
    pub(super) fn summarise(&mut self, b: &[(u32, f64)]) {
        let (n, n_groups) = (self.vectors.len(), self.n_groups());
        for block in Self::blocks_of(b) {
            let block = block as usize;
            if self.summary[block] != NONE {
                continue;
            }
            let c = self.hi.len() / n;
            self.summary[block] = c as u32;
            let width = BLOCK.min(self.n_states - block * BLOCK);
            let at = self.slot[block] as usize * BLOCK * n;
            let columns = &self.values[at..at + BLOCK * n];
            self.hi.extend_from_slice(&columns[..n]);
            let hi = &mut self.hi[c * n..];
            for column in columns.chunks_exact(n).take(width) {
                for (h, &v) in hi.iter_mut().zip(column) {
                    *h = max(v, *h);
                }
                self.group_values.extend(group_maxima(column));
            }
            self.group_values.resize((c + 1) * BLOCK * n_groups, 0.0);
            self.group_hi.extend(group_maxima(hi));
        }
    }

    /// State `s`'s column (its block built).
    pub(super) fn column(&self, s: u32) -> &[f32] {
        let n = self.vectors.len();
        let c = self.slot[s as usize / BLOCK] as usize * BLOCK + s as usize % BLOCK;
        &self.values[c * n..(c + 1) * n]
    }

    /// State `s`'s groups' column (its block summarised).
    pub(super) fn group_column(&self, s: u32) -> &[f32] {
        let g = self.n_groups();
        let c = self.summary[s as usize / BLOCK] as usize * BLOCK + s as usize % BLOCK;
        &self.group_values[c * g..(c + 1) * g]
    }

    /// Block `block`'s maxima per vector (summarised).
    pub(super) fn hi(&self, block: u32) -> &[f32] {
        let n = self.vectors.len();
        let c = self.summary[block as usize] as usize;
        &self.hi[c * n..(c + 1) * n]
    }

    /// Block `block`'s maxima per group (summarised).
    pub(super) fn group_hi(&self, block: u32) -> &[f32] {
        let g = self.n_groups();
        let c = self.summary[block as usize] as usize;
        &self.group_hi[c * g..(c + 1) * g]
    }

    /// The largest `|α_i(s)|` over `b`'s blocks (built; a NaN is never the
    /// largest, an infinity is).
    pub(super) fn big(&self, b: &[(u32, f64)]) -> f64 {
        Self::blocks_of(b)
            .map(|block| self.big[self.slot[block as usize] as usize])
            .fold(0.0, max)
    }
}

/// The larger, `a` if the two are unordered.
fn max<T: PartialOrd>(a: T, b: T) -> T {
    if a > b { a } else { b }
}

/// The largest of each [`GROUP`] consecutive values.
fn group_maxima(values: &[f32]) -> impl Iterator<Item = f32> + '_ {
    values
        .chunks(GROUP)
        .map(|g| g.iter().copied().fold(f32::NEG_INFINITY, max))
}

/// The transposition of [`Columns::ensure`] with SSE2 (part of the x86_64
/// baseline): four rows of a full block at a time, each as four vectors of
/// four singles, transposed in registers.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use super::BLOCK;
    use std::arch::x86_64::*;

    /// Rows `i..i + 4` of a block (its [`BLOCK`] states each) rounded to
    /// single precision into the block's columns `out` (`n` values each):
    /// state `d`'s four values to `out[d * n + i..][..4]`; each lane's
    /// largest magnitude into `big` (a NaN is never the largest).
    pub(super) fn four_rows(
        rows: [&[f64; BLOCK]; 4],
        out: &mut [f32],
        n: usize,
        i: usize,
        big: &mut [f32; 4],
    ) {
        assert!(i + 4 <= n && out.len() >= BLOCK * n);
        // SAFETY: SSE2 is part of the x86_64 baseline. Each load reads two
        // of a row's BLOCK values (`d + 4 <= BLOCK`); each store writes
        // `out[(d + j) * n + i..][..4]`, inside `out` by the assertion
        // (`(d + j) * n + i + 4 <= (BLOCK - 1) * n + n`).
        unsafe {
            let magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff));
            let mut m = _mm_loadu_ps(big.as_ptr());
            for d in (0..BLOCK).step_by(4) {
                let four = |r: &[f64; BLOCK]| {
                    let lo = _mm_cvtpd_ps(_mm_loadu_pd(r.as_ptr().add(d)));
                    let hi = _mm_cvtpd_ps(_mm_loadu_pd(r.as_ptr().add(d + 2)));
                    _mm_movelh_ps(lo, hi)
                };
                let [r0, r1, r2, r3] = rows.map(four);
                for r in [r0, r1, r2, r3] {
                    // The magnitude first: maxps returns its second operand
                    // when either is NaN.
                    m = _mm_max_ps(_mm_and_ps(r, magnitude), m);
                }
                let (t0, t1) = (_mm_unpacklo_ps(r0, r1), _mm_unpacklo_ps(r2, r3));
                let (t2, t3) = (_mm_unpackhi_ps(r0, r1), _mm_unpackhi_ps(r2, r3));
                let columns = [
                    _mm_movelh_ps(t0, t1),
                    _mm_movehl_ps(t1, t0),
                    _mm_movelh_ps(t2, t3),
                    _mm_movehl_ps(t3, t2),
                ];
                let at = out.as_mut_ptr().add(d * n + i);
                for (j, c) in columns.into_iter().enumerate() {
                    _mm_storeu_ps(at.add(j * n), c);
                }
            }
            _mm_storeu_ps(big.as_mut_ptr(), m);
        }
    }
}
