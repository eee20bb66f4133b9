//! Each reading class's probability `p_c = Σ_a P(c | a) M(a)` written as a
//! background and exceptions, `λ_c Σ_a M(a) + Σ δ_a M(a)` (equation 7's
//! `P(o)`, one class at a time): the layouts the evaluations of
//! [`crate::mi`] read, built once per [`super::Source`].

/// How to sum `p_c = λ_c P(o_A) + Σ δ_a M(a)` for one class `c`
/// (`Source::class_sums`): the background, the class's range of
/// `Source::exceptions` and whether their order is canonical.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ClassSum {
    /// `λ_c`: the most common `P(c | a)` over the atoms (smallest on ties),
    /// so that `Σ_a P(c | a) M(a) = λ_c Σ_a M(a) + Σ_{exceptions} δ_a M(a)`.
    pub(crate) background: f64,
    /// The class's exceptions are `exceptions()[start..end]`.
    pub(crate) start: u32,
    /// See `start`.
    pub(crate) end: u32,
    /// Whether the exceptions have pairwise distinct `(P(c | a) − λ_c, |a|)`:
    /// then summing them in their (canonical) order gives the same bits for
    /// a mirror-image source, with no compensation.
    pub(crate) canonical: bool,
}

/// One class in fixed-width form (`Source::dense_classes`): `λ_c` and its
/// (at most 2) exceptions `(a, δ)` in canonical order, padded with
/// `(big atom, 0.0)`.
pub(crate) type DenseClass = (f64, [(u32, f64); 2]);

/// The class sums of a lumped source: per class its [`ClassSum`], every
/// class's exceptions concatenated, and the fixed-width form if every class
/// is canonical with at most two exceptions.
pub(super) struct ClassSums {
    pub(super) class_sums: Vec<ClassSum>,
    pub(super) exceptions: Vec<(u32, f64)>,
    pub(super) dense_classes: Option<Vec<DenseClass>>,
}

impl ClassSums {
    /// From the atom-major `atom_likelihood` (`n_atoms × n_classes`), the
    /// atoms' sizes and the big atom (the padding of the fixed-width form).
    pub(super) fn new(
        atom_likelihood: &[f64],
        atom_size: &[usize],
        n_classes: usize,
        big: usize,
    ) -> ClassSums {
        let n_atoms = atom_size.len();
        let mut class_sums = Vec::with_capacity(n_classes);
        let mut exceptions = Vec::new();
        let mut column: Vec<f64> = Vec::with_capacity(n_atoms);
        for c in 0..n_classes {
            let l = |a: usize| atom_likelihood[a * n_classes + c];
            column.clear();
            column.extend((0..n_atoms).map(l));
            let background = background(&mut column);
            let start = exceptions.len();
            exceptions.extend(
                (0..n_atoms)
                    .filter(|&a| l(a) != background)
                    .map(|a| (a as u32, l(a) - background)),
            );
            let canonical = sort_canonically(&mut exceptions[start..], atom_size);
            class_sums.push(ClassSum {
                background,
                start: start as u32,
                end: exceptions.len() as u32,
                canonical,
            });
        }
        let dense_classes = dense_form(&class_sums, &exceptions, big);
        ClassSums {
            class_sums,
            exceptions,
            dense_classes,
        }
    }
}

/// The most common value of `column` (sorted here), the first (smallest) on
/// ties: a choice that does not depend on the order of the atoms.
fn background(column: &mut [f64]) -> f64 {
    column.sort_unstable_by(f64::total_cmp);
    // The longest run of equal values.
    let (mut mode, mut best, mut run) = (column[0], 0, 0);
    for (i, &x) in column.iter().enumerate() {
        run = if i > 0 && x == column[i - 1] {
            run + 1
        } else {
            1
        };
        if run > best {
            best = run;
            mode = x;
        }
    }
    mode
}

/// Sorts one class's exceptions in a canonical order, by (δ, atom size), and
/// returns whether it is unambiguous: if no two exceptions share a key, a
/// mirror-image source lists its exceptions in the same order, and a plain
/// sum in that order gives the same bits.
fn sort_canonically(list: &mut [(u32, f64)], atom_size: &[usize]) -> bool {
    let key = |&(a, d): &(u32, f64)| (d, atom_size[a as usize]);
    list.sort_by(|x, y| {
        let (kx, ky) = (key(x), key(y));
        kx.0.total_cmp(&ky.0).then(kx.1.cmp(&ky.1))
    });
    list.windows(2).all(|w| {
        let (kx, ky) = (key(&w[0]), key(&w[1]));
        kx.0 != ky.0 || kx.1 != ky.1
    })
}

/// The fixed-width form of the class sums, if every class is canonical with
/// at most two exceptions: the exceptions padded with `(big, 0.0)`.
fn dense_form(
    class_sums: &[ClassSum],
    exceptions: &[(u32, f64)],
    big: usize,
) -> Option<Vec<DenseClass>> {
    class_sums
        .iter()
        .all(|class| class.canonical && class.end - class.start <= 2)
        .then(|| {
            class_sums
                .iter()
                .map(|class| {
                    let mut row = [(big as u32, 0.0); 2];
                    let list = &exceptions[class.start as usize..class.end as usize];
                    row[..list.len()].copy_from_slice(list);
                    (class.background, row)
                })
                .collect()
        })
}
