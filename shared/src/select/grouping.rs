//! The lazy greedy's groups of identical sources: candidates with equal
//! [`Source`](crate::source::Source)s have equal marginal gains given the
//! same set, so `f` is evaluated once per group per round (Algorithm 1,
//! line 5). Two ways to the same groups and representatives: direct
//! comparison for up to 32 candidates, sorting by fingerprint beyond.

use super::Candidate;

/// Up to this many candidates, groups are found by direct comparison.
const DIRECT_MAX: usize = 32;

/// Candidates grouped by equal sources.
#[derive(Clone, Debug, Default)]
pub(super) struct Grouping {
    /// Candidate -> group.
    pub(super) group_of: Vec<usize>,
    /// Group -> its lowest candidate.
    pub(super) reps: Vec<usize>,
    /// More than [`DIRECT_MAX`] candidates: `(fingerprint, candidate)`,
    /// sorted.
    order: Vec<(u64, usize)>,
}

impl Grouping {
    /// Groups candidates with equal sources into `group_of` and `reps` (one
    /// representative per group, its lowest index): by fingerprint, confirmed
    /// by equality.
    pub(super) fn group(&mut self, candidates: &[Candidate<'_>]) {
        if candidates.len() <= DIRECT_MAX {
            self.group_directly(candidates);
        } else {
            self.group_by_sorting(candidates);
        }
    }

    /// Few candidates: compare with every earlier group directly (the same
    /// groups and representatives as sorting; only the group numbers
    /// differ, and nothing depends on them). The fingerprints of the groups
    /// so far are tested all at once, without a branch (sources are mostly
    /// distinct); equality only on a match.
    fn group_directly(&mut self, candidates: &[Candidate<'_>]) {
        self.group_of.clear();
        self.reps.clear();
        let mut fingerprints = [0u64; DIRECT_MAX];
        for (j, c) in candidates.iter().enumerate() {
            let (src, fp) = (c.source, c.source.fingerprint());
            let known = &fingerprints[..self.reps.len()];
            let seen = known.iter().fold(false, |seen, &f| seen | (f == fp));
            let found = if seen {
                (0..known.len()).find(|&g| {
                    let other = candidates[self.reps[g]].source;
                    known[g] == fp && (std::ptr::eq(other, src) || other == src)
                })
            } else {
                None
            };
            let g = found.unwrap_or_else(|| {
                fingerprints[self.reps.len()] = fp;
                self.reps.push(j);
                self.reps.len() - 1
            });
            self.group_of.push(g);
        }
    }

    /// Many candidates: sorted by fingerprint, each compared only with the
    /// groups of its run of equal fingerprints.
    fn group_by_sorting(&mut self, candidates: &[Candidate<'_>]) {
        self.order.clear();
        self.order.extend(
            candidates
                .iter()
                .enumerate()
                .map(|(j, c)| (c.source.fingerprint(), j)),
        );
        self.order.sort_unstable();
        self.group_of.clear();
        self.group_of.resize(candidates.len(), 0);
        self.reps.clear();
        // Groups of the current run of equal fingerprints start here.
        let mut run_groups = 0;
        for i in 0..self.order.len() {
            let (fp, j) = self.order[i];
            if i == 0 || self.order[i - 1].0 != fp {
                run_groups = self.reps.len();
            }
            let src = candidates[j].source;
            let found = (run_groups..self.reps.len()).find(|&g| {
                let other = candidates[self.reps[g]].source;
                std::ptr::eq(other, src) || other == src
            });
            self.group_of[j] = found.unwrap_or_else(|| {
                self.reps.push(j);
                self.reps.len() - 1
            });
        }
    }
}
