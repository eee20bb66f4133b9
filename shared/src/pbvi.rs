//! Point-based value iteration (paper, Section II-A).
//!
//! [`solve`] runs synchronous point backups (Steps 1 to 5) over a fixed
//! [`BeliefSet`] `B` and returns a [`Policy`]: a set `Γ` of
//! [`AlphaVector`]s, each tagged with its action, whose upper envelope
//! `V(b) = max_{α ∈ Γ} α · b` (equation 3) approximates the optimal value.
//!
//! As the authors ran it ([`PbviConfig::authors`], [`BeliefSet::one_hot`]):
//!
//! - `Γ_0` is the single vector `min_{s,a} R(s, a) / (1 - γ) · 1`;
//! - every iteration backs up every point of `B` from the previous
//!   iteration's `Γ`, giving one new alpha vector per point;
//! - iteration stops when `‖V_t - V_{t-1}‖₁ / ‖V_{t-1}‖₁ < ε` over the
//!   points' values (the change is divided by the norm of the **previous**
//!   iteration's values; when that norm is 0, the absolute change is
//!   compared with `ε`), or after `max_iterations` backups.
//!
//! **Ties.** Every argmax (over `Γ_{t-1}` for each observation in Step 3,
//! over the actions in Step 4, over `Γ` in [`Policy::action`]) picks the
//! lowest index among the maximisers, as numpy's `argmax` does in the
//! authors' code; actions are ordered as in the model. Scores within
//! [`TIE_TOLERANCE`] (relative) of the maximum count as maximisers: many
//! ties of the paper's problem are exact in real arithmetic (`R` does not
//! depend on the action, many cells look alike) but not in floating point,
//! where an exact comparison would break them by rounding noise, differently
//! in every implementation. See [`argmax`].
//!
//! **Exactness of the shortcuts.** The solver precomputes, per belief point
//! `b` and action `a`, the predicted belief `b^a(s') = Σ_s T(s, a, s') b(s)`
//! and lumps the observations whose `O(·, a, ω)` agree on the support of `b^a`
//! (they score every alpha vector identically, so they pick the same one,
//! ties included). Pruning ([`PbviConfig::prune`]) removes an alpha vector
//! only when an *earlier* vector of the same iteration is pointwise at least
//! as large, so the lowest-index argmax is never one that was removed. The
//! result equals [`crate::textbook::pbvi`] (no lumping, no pruning) to
//! rounding.

use std::fmt;
use std::path::Path;

use crate::pomdp::{Fnv, Pomdp};
use crate::rng::uniform01;

/// Why a solve was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PbviError {
    /// A configuration parameter is out of its domain.
    #[error("invalid PBVI configuration: {0}")]
    InvalidConfig(String),
    /// The belief set has no points.
    #[error("the belief set is empty: PBVI needs at least one belief point")]
    EmptyBeliefSet,
    /// A belief point is not a distribution over the model's states.
    #[error("belief point {index} is not a belief over the model's {n_states} states: {reason}")]
    BadBeliefPoint {
        /// Index of the point in the set.
        index: usize,
        /// |S| of the model.
        n_states: usize,
        /// What is wrong with it.
        reason: String,
    },
}

/// Why a policy could not be loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// Reading or writing the file failed.
    #[error("policy file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A load from a file failed; `source` says why.
    #[error("policy file {path}: {source}")]
    File {
        /// The file.
        path: String,
        /// Why its contents were rejected.
        source: Box<PolicyError>,
    },
    /// The bytes do not start with the policy magic.
    #[error("not a policy file (bad magic); expected a file written by Policy::save")]
    NotAPolicy,
    /// The file was written by an incompatible version of the format.
    #[error(
        "policy format version {found} is not supported (this build reads version {expected}); recompute the policy"
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u16,
        /// The version this build reads and writes.
        expected: u16,
    },
    /// The bytes are truncated or damaged.
    #[error("policy file is truncated or corrupt: {0}; recompute the policy")]
    Corrupt(String),
    /// The policy was computed for a different model.
    #[error(
        "the policy was computed for another model ({what}: policy has {policy}, model has {model}); recompute the policy for this model"
    )]
    WrongModel {
        /// What differs: "fingerprint", "states" or "actions".
        what: &'static str,
        /// The policy's value.
        policy: String,
        /// The model's value.
        model: String,
    },
}

/// A fixed set `B` of belief points to back up.
#[derive(Clone, Debug, PartialEq)]
pub struct BeliefSet {
    n_states: usize,
    points: Vec<Vec<f64>>,
}

impl BeliefSet {
    /// The `n_states` one-hot beliefs (the corners of the simplex), in state
    /// order: the belief set of the authors' run.
    pub fn one_hot(n_states: usize) -> Self {
        let points = (0..n_states)
            .map(|s| {
                let mut b = vec![0.0; n_states];
                b[s] = 1.0;
                b
            })
            .collect();
        BeliefSet { n_states, points }
    }

    /// `count` beliefs drawn uniformly from the simplex (normalised i.i.d.
    /// `Exp(1)` draws), as the paper proposes (Section III). Call sites pass
    /// `crate::rng::stream_rng(seed, Stream::BeliefSampling, 0, 0, 0)`.
    pub fn uniform(n_states: usize, count: usize, rng: &mut impl rand::Rng) -> Self {
        let mut points = Vec::with_capacity(count);
        if n_states > 0 {
            while points.len() < count {
                // -ln(1 - u) with u in [0, 1) is Exp(1) and finite.
                let b: Vec<f64> = (0..n_states)
                    .map(|_| -(1.0 - uniform01(rng)).ln())
                    .collect();
                let sum: f64 = b.iter().sum();
                if sum > 0.0 {
                    points.push(b.into_iter().map(|x| x / sum).collect());
                }
            }
        }
        BeliefSet { n_states, points }
    }

    /// A belief set from explicit points, each checked to be a distribution
    /// (within 1e-9) over the same number of states.
    pub fn from_points(points: Vec<Vec<f64>>) -> Result<Self, PbviError> {
        let n_states = points.first().map_or(0, Vec::len);
        if points.is_empty() {
            return Err(PbviError::EmptyBeliefSet);
        }
        for (index, b) in points.iter().enumerate() {
            crate::belief::validate_distribution(b, n_states).map_err(|reason| {
                PbviError::BadBeliefPoint {
                    index,
                    n_states,
                    reason,
                }
            })?;
        }
        Ok(BeliefSet { n_states, points })
    }

    /// The same set with the one-hot beliefs appended (those not already in
    /// it), after the existing points.
    pub fn with_corners(mut self) -> Self {
        for corner in BeliefSet::one_hot(self.n_states).points {
            if !self.points.contains(&corner) {
                self.points.push(corner);
            }
        }
        self
    }

    /// The points, in order.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the set has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// |S| of every point.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Checks the set against a model: non-empty, every point a belief over
    /// its states.
    pub(crate) fn validate_for(&self, model: &Pomdp) -> Result<(), PbviError> {
        if self.points.is_empty() {
            return Err(PbviError::EmptyBeliefSet);
        }
        for (index, b) in self.points.iter().enumerate() {
            crate::belief::validate_distribution(b, model.n_states()).map_err(|reason| {
                PbviError::BadBeliefPoint {
                    index,
                    n_states: model.n_states(),
                    reason,
                }
            })?;
        }
        Ok(())
    }
}

/// The stopping rule and options of [`solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbviConfig {
    /// Stop when `‖V_t - V_{t-1}‖₁ / ‖V_{t-1}‖₁ < epsilon` (finite, `> 0`).
    pub epsilon: f64,
    /// Stop after this many backups at most (`>= 1`).
    pub max_iterations: usize,
    /// Remove duplicate and dominated alpha vectors after each iteration
    /// (exact: it never changes the result, only the work).
    pub prune: bool,
}

impl PbviConfig {
    /// The authors' run: `epsilon = 1e-3`, 100 iterations, pruning on.
    pub fn authors() -> Self {
        PbviConfig {
            epsilon: 1e-3,
            max_iterations: 100,
            prune: true,
        }
    }

    /// Checks `epsilon > 0` finite and `max_iterations >= 1`.
    pub fn validate(&self) -> Result<(), PbviError> {
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(PbviError::InvalidConfig(format!(
                "epsilon = {} must be a finite number > 0",
                self.epsilon
            )));
        }
        if self.max_iterations == 0 {
            return Err(PbviError::InvalidConfig(
                "max_iterations = 0 must be at least 1".to_owned(),
            ));
        }
        Ok(())
    }
}

impl Default for PbviConfig {
    fn default() -> Self {
        PbviConfig::authors()
    }
}

/// A hyperplane `α` of the value function and the action it prescribes.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AlphaVector {
    /// The action taken where this vector is the maximum.
    pub action: usize,
    /// `α(s)` for every state.
    pub values: Vec<f64>,
}

impl AlphaVector {
    /// `α · b`.
    #[inline]
    pub fn dot(&self, b: &[f64]) -> f64 {
        self.values.iter().zip(b).map(|(a, p)| a * p).sum()
    }
}

/// A PBVI policy: a non-empty set `Γ` of alpha vectors for one model.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    alpha_vectors: Vec<AlphaVector>,
    n_states: usize,
    n_actions: usize,
    model_fingerprint: u64,
}

/// The first bytes of a saved policy.
const MAGIC: &[u8; 8] = b"APPOLICY";
/// The version of the saved format ([`Policy::save`]).
pub const POLICY_FORMAT_VERSION: u16 = 1;
/// Magic, version (u16), payload length (u64), payload FNV-1a digest (u64).
const HEADER_LEN: usize = 8 + 2 + 8 + 8;

/// The serialised body of a [`Policy`].
#[derive(serde::Serialize, serde::Deserialize)]
struct PolicyRecord {
    n_states: u64,
    n_actions: u64,
    model_fingerprint: u64,
    alpha_vectors: Vec<AlphaVector>,
}

fn digest(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    for &byte in bytes {
        h.write_u64(u64::from(byte));
    }
    h.finish()
}

impl Policy {
    /// The alpha vectors `Γ`, in order (ties go to the lowest index).
    pub fn alpha_vectors(&self) -> &[AlphaVector] {
        &self.alpha_vectors
    }

    /// |S| of the model the policy was computed for.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// |A| of the model the policy was computed for.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// [`Pomdp::fingerprint`] of the model the policy was computed for.
    pub fn model_fingerprint(&self) -> u64 {
        self.model_fingerprint
    }

    fn scores(&self, b: &[f64]) -> Vec<f64> {
        debug_assert_eq!(b.len(), self.n_states, "belief of the wrong length");
        self.alpha_vectors
            .iter()
            .map(|alpha| alpha.dot(b))
            .collect()
    }

    /// `V(b) = max_{α ∈ Γ} α · b` (equation 3). `b` has
    /// [`n_states`](Self::n_states) entries.
    pub fn value(&self, b: &[f64]) -> f64 {
        max_of(&self.scores(b))
    }

    /// The index in [`alpha_vectors`](Self::alpha_vectors) of the vector that
    /// maximises `α · b` (lowest index on ties, see [`argmax`]).
    pub fn best_alpha(&self, b: &[f64]) -> usize {
        argmax(&self.scores(b))
    }

    /// The action of the alpha vector that maximises `α · b` (lowest vector
    /// index on ties, see [`argmax`]).
    pub fn action(&self, b: &[f64]) -> usize {
        let k = self.best_alpha(b);
        self.alpha_vectors.get(k).map_or(0, |alpha| alpha.action)
    }

    /// The policy as bytes: a header (magic, format version, payload length
    /// and digest) and a postcard payload.
    pub fn save(&self) -> Vec<u8> {
        let record = PolicyRecord {
            n_states: self.n_states as u64,
            n_actions: self.n_actions as u64,
            model_fingerprint: self.model_fingerprint,
            alpha_vectors: self.alpha_vectors.clone(),
        };
        // Serialising plain integers, floats and vectors into a Vec cannot
        // fail; an empty payload would be rejected on load.
        let payload = postcard::to_allocvec(&record).unwrap_or_default();
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&POLICY_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&digest(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Reads a policy written by [`save`](Self::save) and checks it was
    /// computed for `model` (same fingerprint, states and actions).
    pub fn load(bytes: &[u8], model: &Pomdp) -> Result<Policy, PolicyError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(PolicyError::NotAPolicy);
        }
        if bytes.len() < HEADER_LEN {
            return Err(PolicyError::Corrupt(format!(
                "{} bytes, shorter than the {HEADER_LEN}-byte header",
                bytes.len()
            )));
        }
        let word = |at: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&bytes[at..at + 8]);
            u64::from_le_bytes(w)
        };
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        if version != POLICY_FORMAT_VERSION {
            return Err(PolicyError::UnsupportedVersion {
                found: version,
                expected: POLICY_FORMAT_VERSION,
            });
        }
        let (length, expected_digest) = (word(10), word(18));
        let payload = &bytes[HEADER_LEN..];
        if payload.len() as u64 != length {
            return Err(PolicyError::Corrupt(format!(
                "payload is {} bytes, the header says {length}",
                payload.len()
            )));
        }
        if digest(payload) != expected_digest {
            return Err(PolicyError::Corrupt("payload digest mismatch".to_owned()));
        }
        let (record, rest): (PolicyRecord, _) = postcard::take_from_bytes(payload)
            .map_err(|e| PolicyError::Corrupt(format!("cannot decode payload: {e}")))?;
        if !rest.is_empty() {
            return Err(PolicyError::Corrupt(format!(
                "{} unexpected bytes after the payload",
                rest.len()
            )));
        }
        let policy = Policy::from_record(record)?;
        policy.check_model(model)?;
        Ok(policy)
    }

    fn from_record(record: PolicyRecord) -> Result<Policy, PolicyError> {
        let corrupt = |msg: String| Err(PolicyError::Corrupt(msg));
        let (Ok(n_states), Ok(n_actions)) = (
            usize::try_from(record.n_states),
            usize::try_from(record.n_actions),
        ) else {
            return corrupt("sizes do not fit this machine".to_owned());
        };
        if record.alpha_vectors.is_empty() {
            return corrupt("no alpha vectors".to_owned());
        }
        for (k, alpha) in record.alpha_vectors.iter().enumerate() {
            if alpha.values.len() != n_states
                || alpha.action >= n_actions
                || !alpha.values.iter().all(|v| v.is_finite())
            {
                return corrupt(format!("alpha vector {k} is inconsistent with the header"));
            }
        }
        Ok(Policy {
            alpha_vectors: record.alpha_vectors,
            n_states,
            n_actions,
            model_fingerprint: record.model_fingerprint,
        })
    }

    fn check_model(&self, model: &Pomdp) -> Result<(), PolicyError> {
        let differ = |what, policy: String, model: String| {
            Err(PolicyError::WrongModel {
                what,
                policy,
                model,
            })
        };
        if self.n_states != model.n_states() {
            return differ(
                "states",
                self.n_states.to_string(),
                model.n_states().to_string(),
            );
        }
        if self.n_actions != model.n_actions() {
            return differ(
                "actions",
                self.n_actions.to_string(),
                model.n_actions().to_string(),
            );
        }
        if self.model_fingerprint != model.fingerprint() {
            return differ(
                "fingerprint",
                format!("{:016x}", self.model_fingerprint),
                format!("{:016x}", model.fingerprint()),
            );
        }
        Ok(())
    }

    /// [`save`](Self::save) to a file.
    pub fn save_to_path(&self, path: &Path) -> Result<(), PolicyError> {
        std::fs::write(path, self.save()).map_err(|source| PolicyError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// [`load`](Self::load) from a file; errors name the file.
    pub fn load_from_path(path: &Path, model: &Pomdp) -> Result<Policy, PolicyError> {
        let bytes = std::fs::read(path).map_err(|source| PolicyError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Policy::load(&bytes, model).map_err(|e| PolicyError::File {
            path: path.display().to_string(),
            source: Box::new(e),
        })
    }
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "PBVI policy: {} alpha vectors over {} states, {} actions (model {:016x})",
            self.alpha_vectors.len(),
            self.n_states,
            self.n_actions,
            self.model_fingerprint
        )
    }
}

/// What [`solve`] computed.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The final alpha vectors.
    pub policy: Policy,
    /// Number of backups performed (`1..=max_iterations`).
    pub iterations: usize,
    /// Whether the stopping rule fired (rather than the iteration cap).
    pub converged: bool,
    /// `‖V_t - V_{t-1}‖₁ / ‖V_{t-1}‖₁` at the last iteration (absolute change
    /// when `‖V_{t-1}‖₁ = 0`).
    pub relative_change: f64,
    /// `V(b) = α^b · b` at each belief point, in the set's order.
    pub values: Vec<f64>,
}

/// Scores within `TIE_TOLERANCE · max(1, |max|)` of the maximum are tied.
///
/// Far above the rounding noise of the scores (about `1e-13` relative here)
/// and far below the differences that matter.
pub const TIE_TOLERANCE: f64 = 1e-10;

/// The lowest score that ties with `max` (see [`TIE_TOLERANCE`]).
#[inline]
pub fn tie_threshold(max: f64) -> f64 {
    max - TIE_TOLERANCE * max.abs().max(1.0)
}

/// The lowest index whose score ties with the maximum (0 when empty).
pub fn argmax(scores: &[f64]) -> usize {
    let threshold = tie_threshold(max_of(scores));
    scores.iter().position(|&x| x >= threshold).unwrap_or(0)
}

/// The stopping-rule quantity: `‖new - old‖₁ / ‖old‖₁`, or `‖new - old‖₁`
/// when `‖old‖₁ = 0`.
pub fn relative_l1_change(old: &[f64], new: &[f64]) -> f64 {
    let change: f64 = old.iter().zip(new).map(|(o, n)| (n - o).abs()).sum();
    let norm: f64 = old.iter().map(|o| o.abs()).sum();
    if norm > 0.0 { change / norm } else { change }
}

/// The initial value `min_{s,a} R(s, a) / (1 - γ)` of every state.
pub fn initial_alpha_value(model: &Pomdp) -> f64 {
    model.min_reward() / (1.0 - model.gamma())
}

/// Observations of one `(b, a)` that score every alpha vector identically.
struct ObservationClass {
    /// Number of observations in the class.
    multiplicity: f64,
    /// `b^a(s') O(s', a, ω)` on the support of `b^a` (any member `ω`).
    weights: std::ops::Range<usize>,
    /// `W(s') = Σ_{ω ∈ class} O(s', a, ω)`, non-zeros over all `s'`.
    lumped: std::ops::Range<usize>,
    /// All weights are 0 (observations impossible under `b^a`): every alpha
    /// vector scores 0 and the argmax is vector 0.
    impossible: bool,
}

/// Everything about one `(b, a)` that does not change across iterations.
struct PointAction {
    /// `Σ_s b(s) R(s, a)`.
    reward: f64,
    /// Support of `b^a`, into [`Precomputed::support`].
    support: std::ops::Range<usize>,
    /// The observation classes, into [`Precomputed::classes`].
    classes: std::ops::Range<usize>,
}

/// An observation matrix by columns: `(s', O(s', a, ω))` for each `ω`.
struct Columns {
    offsets: Vec<usize>,
    rows: Vec<usize>,
    values: Vec<f64>,
}

impl Columns {
    fn new(matrix: &crate::pomdp::SparseMatrix, n_o: usize) -> Self {
        let mut counts = vec![0usize; n_o + 1];
        for r in 0..matrix.n_rows() {
            for &o in matrix.row(r).0 {
                counts[o as usize + 1] += 1;
            }
        }
        for o in 0..n_o {
            counts[o + 1] += counts[o];
        }
        let offsets = counts.clone();
        let mut next = counts;
        let mut rows = vec![0; matrix.nnz()];
        let mut values = vec![0.0; matrix.nnz()];
        for r in 0..matrix.n_rows() {
            let (cols, probs) = matrix.row(r);
            for (&o, &p) in cols.iter().zip(probs) {
                let at = &mut next[o as usize];
                rows[*at] = r;
                values[*at] = p;
                *at += 1;
            }
        }
        Columns {
            offsets,
            rows,
            values,
        }
    }
}

/// The per-`(b, a)` tables of one solve, in flat arenas.
struct Precomputed {
    n_actions: usize,
    point_actions: Vec<PointAction>,
    support: Vec<usize>,
    classes: Vec<ObservationClass>,
    weights: Vec<f64>,
    lumped_states: Vec<usize>,
    lumped_values: Vec<f64>,
    /// Support of each belief point: `(s, b(s))`.
    belief_support: Vec<Vec<(usize, f64)>>,
}

impl Precomputed {
    fn new(model: &Pomdp, beliefs: &BeliefSet) -> Self {
        let (n_s, n_a, n_o) = (model.n_states(), model.n_actions(), model.n_observations());
        let mut pre = Precomputed {
            n_actions: n_a,
            point_actions: Vec::with_capacity(beliefs.len() * n_a),
            support: Vec::new(),
            classes: Vec::new(),
            weights: Vec::new(),
            lumped_states: Vec::new(),
            lumped_values: Vec::new(),
            belief_support: Vec::with_capacity(beliefs.len()),
        };
        let n_matrices = if model.observation_is_action_independent() {
            1
        } else {
            n_a
        };
        let columns: Vec<Columns> = (0..n_matrices)
            .map(|a| Columns::new(model.observation_matrix(a), n_o))
            .collect();
        let mut partitions: std::collections::HashMap<(usize, Vec<usize>), usize> =
            std::collections::HashMap::new();
        let mut predicted = vec![0.0; n_s];
        // O(s', a, ω) on the support, observation-major: row ω has |supp|
        // entries.
        let mut restricted: Vec<f64> = Vec::new();
        let mut order: Vec<usize> = (0..n_o).collect();
        let mut class_of = vec![usize::MAX; n_o];
        let mut lumped = Vec::new();
        for b in beliefs.points() {
            let b_support: Vec<(usize, f64)> = b
                .iter()
                .enumerate()
                .filter(|&(_, &p)| p != 0.0)
                .map(|(s, &p)| (s, p))
                .collect();
            for a in 0..n_a {
                // b^a(s') = Σ_s T(s, a, s') b(s).
                predicted.fill(0.0);
                for &(s, p) in &b_support {
                    let (cols, probs) = model.transition_row(s, a);
                    for (&s_next, &t) in cols.iter().zip(probs) {
                        predicted[s_next as usize] += t * p;
                    }
                }
                let support_start = pre.support.len();
                pre.support
                    .extend((0..n_s).filter(|&s_next| predicted[s_next] != 0.0));
                let supp = &pre.support[support_start..];
                let j = supp.len();
                restricted.clear();
                restricted.resize(n_o * j, 0.0);
                let o_matrix = model.observation_matrix(a);
                for (i, &s_next) in supp.iter().enumerate() {
                    let (cols, probs) = o_matrix.row(s_next);
                    for (&o, &p) in cols.iter().zip(probs) {
                        restricted[o as usize * j + i] = p;
                    }
                }
                // Group the observations with bitwise-identical restricted
                // rows; classes are numbered by their first member.
                let row = |o: usize| &restricted[o * j..(o + 1) * j];
                order.sort_by(|&x, &y| {
                    row(x)
                        .iter()
                        .zip(row(y))
                        .map(|(p, q)| p.total_cmp(q))
                        .find(|c| c.is_ne())
                        .unwrap_or(x.cmp(&y))
                });
                let mut n_classes = 0;
                let mut firsts: Vec<(usize, usize)> = Vec::new(); // (first ω, group)
                for (pos, &o) in order.iter().enumerate() {
                    if pos == 0 || row(order[pos - 1]) != row(o) {
                        firsts.push((o, n_classes));
                        n_classes += 1;
                    }
                    class_of[o] = n_classes - 1;
                }
                firsts.sort_unstable();
                let mut renumber = vec![0; n_classes];
                for (new, &(_, group)) in firsts.iter().enumerate() {
                    renumber[group] = new;
                }
                for c in class_of.iter_mut() {
                    *c = renumber[*c];
                }
                // The classes and their W_c depend only on (O, supp b^a):
                // reuse them when an earlier (b, a) had the same support.
                let matrix_id = if model.observation_is_action_independent() {
                    0
                } else {
                    a
                };
                let key = (matrix_id, supp.to_vec());
                let cached = partitions.get(&key).copied();
                // W_c(s') = Σ_{ω ∈ c} O(s', a, ω), dense per class, then
                // compressed.
                lumped.clear();
                lumped.resize(n_classes * n_s, 0.0);
                let mut multiplicity = vec![0usize; n_classes];
                for &c in &class_of {
                    multiplicity[c] += 1;
                }
                // Column by column (ascending ω, as a row-wise sum would), so
                // that consecutive additions hit different entries.
                let columns = &columns[matrix_id];
                for (o, &c) in class_of.iter().enumerate() {
                    if cached.is_some() {
                        break;
                    }
                    let target = &mut lumped[c * n_s..(c + 1) * n_s];
                    let range = columns.offsets[o]..columns.offsets[o + 1];
                    for (&s_next, &p) in columns.rows[range.clone()]
                        .iter()
                        .zip(&columns.values[range])
                    {
                        target[s_next] += p;
                    }
                }
                let classes_start = pre.classes.len();
                if cached.is_none() {
                    partitions.insert(key, classes_start);
                }
                for (c, &(first, _)) in firsts.iter().enumerate() {
                    let lumped_range = if let Some(start) = cached {
                        pre.classes[start + c].lumped.clone()
                    } else {
                        let lumped_start = pre.lumped_states.len();
                        for s_next in 0..n_s {
                            let w = lumped[c * n_s + s_next];
                            if w != 0.0 {
                                pre.lumped_states.push(s_next);
                                pre.lumped_values.push(w);
                            }
                        }
                        lumped_start..pre.lumped_states.len()
                    };
                    let weights_start = pre.weights.len();
                    pre.weights.extend(
                        row(first)
                            .iter()
                            .zip(supp)
                            .map(|(o, &s_next)| predicted[s_next] * o),
                    );
                    let impossible = pre.weights[weights_start..].iter().all(|&w| w == 0.0);
                    pre.classes.push(ObservationClass {
                        multiplicity: multiplicity[c] as f64,
                        weights: weights_start..pre.weights.len(),
                        lumped: lumped_range,
                        impossible,
                    });
                }
                let reward = b_support.iter().map(|&(s, p)| p * model.reward(s, a)).sum();
                pre.point_actions.push(PointAction {
                    reward,
                    support: support_start..pre.support.len(),
                    classes: classes_start..pre.classes.len(),
                });
            }
            pre.belief_support.push(b_support);
        }
        pre
    }

    fn point_action(&self, point: usize, a: usize) -> &PointAction {
        &self.point_actions[point * self.n_actions + a]
    }
}

/// `Γ` in two layouts: row-major (`α_k(s)` at `k * n + s`) for building
/// vectors, and state-major (`α_k(s)` at `s * K + k`) so that scoring every
/// vector against one class is a few contiguous axpys.
struct AlphaSet {
    n_states: usize,
    actions: Vec<usize>,
    row_major: Vec<f64>,
    state_major: Vec<f64>,
}

impl AlphaSet {
    fn len(&self) -> usize {
        self.actions.len()
    }

    fn vector(&self, k: usize) -> &[f64] {
        &self.row_major[k * self.n_states..(k + 1) * self.n_states]
    }

    fn state_row(&self, s: usize) -> &[f64] {
        let k = self.len();
        &self.state_major[s * k..(s + 1) * k]
    }

    /// Builds the set from row-major vectors, optionally dropping every
    /// vector that an earlier kept vector dominates pointwise (duplicates
    /// included).
    fn from_vectors(
        n_states: usize,
        actions: Vec<usize>,
        row_major: Vec<f64>,
        prune: bool,
    ) -> Self {
        let (actions, row_major) = if prune {
            let mut kept_actions = Vec::with_capacity(actions.len());
            let mut kept: Vec<f64> = Vec::with_capacity(row_major.len());
            for (k, &action) in actions.iter().enumerate() {
                let candidate = &row_major[k * n_states..(k + 1) * n_states];
                let dominated = kept
                    .chunks_exact(n_states)
                    .any(|earlier| earlier.iter().zip(candidate).all(|(e, c)| e >= c));
                if !dominated {
                    kept_actions.push(action);
                    kept.extend_from_slice(candidate);
                }
            }
            (kept_actions, kept)
        } else {
            (actions, row_major)
        };
        let n_alpha = actions.len();
        let mut state_major = vec![0.0; row_major.len()];
        for (k, alpha) in row_major.chunks_exact(n_states).enumerate() {
            for (s, &v) in alpha.iter().enumerate() {
                state_major[s * n_alpha + k] = v;
            }
        }
        AlphaSet {
            n_states,
            actions,
            row_major,
            state_major,
        }
    }
}

/// `scores[k] = Σ_j weights[j] α_k(support[j])` for every alpha vector `k`.
#[inline]
fn score_class(alphas: &AlphaSet, support: &[usize], weights: &[f64], scores: &mut [f64]) {
    let mut rows = support.iter().zip(weights);
    if let Some((&s, &w)) = rows.next() {
        for (x, &a) in scores.iter_mut().zip(alphas.state_row(s)) {
            *x = w * a;
        }
    }
    for (&s, &w) in rows {
        for (x, &a) in scores.iter_mut().zip(alphas.state_row(s)) {
            *x += w * a;
        }
    }
}

/// `max_k Σ_j weights[j] α_k(rows[j])` without storing the scores: the same
/// arithmetic, in the same order, as [`score_class`] then [`max_of`].
#[inline(always)]
fn fused_class_max<const J: usize>(rows: [&[f64]; J], weights: &[f64]) -> f64 {
    let n = rows[0].len();
    let rows = rows.map(|r| &r[..n]);
    let mut w = [0.0; J];
    w.copy_from_slice(&weights[..J]);
    let mut lanes = [f64::NEG_INFINITY; 4];
    let full = n - n % 4;
    let score = |k: usize| {
        let mut x = w[0] * rows[0][k];
        for j in 1..J {
            x += w[j] * rows[j][k];
        }
        x
    };
    let mut k = 0;
    while k < full {
        // Four scores at once, term by term in the order of `score`.
        let mut acc = [0.0; 4];
        let first = &rows[0][k..k + 4];
        for l in 0..4 {
            acc[l] = w[0] * first[l];
        }
        for j in 1..J {
            let row = &rows[j][k..k + 4];
            for l in 0..4 {
                acc[l] += w[j] * row[l];
            }
        }
        for (m, &x) in lanes.iter_mut().zip(&acc) {
            *m = if x > *m { x } else { *m };
        }
        k += 4;
    }
    let mut m = lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3]));
    for k in full..n {
        let x = score(k);
        m = if x > m { x } else { m };
    }
    m
}

/// `max_k Σ_j weights[j] α_k(support[j])`, fused for small supports.
#[inline]
fn class_max(alphas: &AlphaSet, support: &[usize], weights: &[f64], scores: &mut [f64]) -> f64 {
    let row = |j: usize| alphas.state_row(support[j]);
    match support.len() {
        1 => fused_class_max([row(0)], weights),
        2 => fused_class_max([row(0), row(1)], weights),
        3 => fused_class_max([row(0), row(1), row(2)], weights),
        4 => fused_class_max([row(0), row(1), row(2), row(3)], weights),
        5 => fused_class_max([row(0), row(1), row(2), row(3), row(4)], weights),
        _ => {
            score_class(alphas, support, weights, scores);
            max_of(scores)
        }
    }
}

/// `max_k scores[k]` (exact; in four lanes so that it vectorises).
#[inline]
fn max_of(scores: &[f64]) -> f64 {
    let mut lanes = [f64::NEG_INFINITY; 4];
    let mut chunks = scores.chunks_exact(4);
    for chunk in &mut chunks {
        for (m, &x) in lanes.iter_mut().zip(chunk) {
            *m = if x > *m { x } else { *m };
        }
    }
    let mut m = lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3]));
    for &x in chunks.remainder() {
        m = if x > m { x } else { m };
    }
    m
}

/// Runs PBVI on `model` over `beliefs` (Section II-A, Steps 1 to 5).
///
/// Errors when the configuration is invalid or a belief point is not a
/// distribution over the model's states; never panics.
pub fn solve(
    model: &Pomdp,
    beliefs: &BeliefSet,
    config: &PbviConfig,
) -> Result<Solution, PbviError> {
    config.validate()?;
    beliefs.validate_for(model)?;
    let (n_s, n_a) = (model.n_states(), model.n_actions());
    let gamma = model.gamma();
    let pre = Precomputed::new(model, beliefs);
    let n_points = beliefs.len();

    // Γ_0: one vector min R / (1 - γ) · 1 (as good as one per point).
    let v0 = initial_alpha_value(model);
    let mut alphas = AlphaSet::from_vectors(n_s, vec![0], vec![v0; n_s], false);
    let mut values_old: Vec<f64> = pre
        .belief_support
        .iter()
        .map(|support| support.iter().map(|&(_, p)| v0 * p).sum())
        .collect();

    let mut scores = Vec::new();
    let mut g = vec![0.0; n_s];
    let mut action_scores = vec![0.0; n_a];
    let mut iterations = 0;
    let mut relative_change = f64::INFINITY;
    let mut converged = false;
    let mut values = values_old.clone();
    let mut new_actions = Vec::with_capacity(n_points);
    let mut new_vectors = Vec::with_capacity(n_points * n_s);
    while iterations < config.max_iterations {
        iterations += 1;
        let n_alpha = alphas.len();
        scores.resize(n_alpha, 0.0);
        new_actions.clear();
        new_vectors.clear();
        for (point, b_support) in pre.belief_support.iter().enumerate() {
            // Steps 3 and 4: α^{b,a} · b = Σ_s b(s) R(s, a)
            //   + γ Σ_ω max_{α ∈ Γ_{t-1}} Σ_{s'} b^a(s') O(s', a, ω) α(s').
            for (a, action_score) in action_scores.iter_mut().enumerate() {
                let pa = pre.point_action(point, a);
                let support = &pre.support[pa.support.clone()];
                let mut future = 0.0;
                for class in &pre.classes[pa.classes.clone()] {
                    if !class.impossible {
                        let weights = &pre.weights[class.weights.clone()];
                        future +=
                            class.multiplicity * class_max(&alphas, support, weights, &mut scores);
                    }
                }
                *action_score = pa.reward + gamma * future;
            }
            // The winning action's vector, from the argmax α per class:
            // g(s') = Σ_ω O(s', a, ω) α_ω(s'), α(x) = R(x, a) + γ Σ_{s'} T(x, a, s') g(s').
            let a = argmax(&action_scores);
            let pa = pre.point_action(point, a);
            let support = &pre.support[pa.support.clone()];
            g.fill(0.0);
            for class in &pre.classes[pa.classes.clone()] {
                let k = if class.impossible {
                    0
                } else {
                    let weights = &pre.weights[class.weights.clone()];
                    score_class(&alphas, support, weights, &mut scores);
                    argmax(&scores)
                };
                let alpha = alphas.vector(k);
                let range = class.lumped.clone();
                for (&s_next, &w) in pre.lumped_states[range.clone()]
                    .iter()
                    .zip(&pre.lumped_values[range])
                {
                    g[s_next] += w * alpha[s_next];
                }
            }
            let start = new_vectors.len();
            for x in 0..n_s {
                let (cols, probs) = model.transition_row(x, a);
                let future: f64 = cols
                    .iter()
                    .zip(probs)
                    .map(|(&s_next, &t)| t * g[s_next as usize])
                    .sum();
                new_vectors.push(model.reward(x, a) + gamma * future);
            }
            let alpha_b = &new_vectors[start..];
            values[point] = b_support.iter().map(|&(s, p)| alpha_b[s] * p).sum();
            new_actions.push(a);
        }
        // Step 5: Γ_t = ∪_b α^b (then pruning).
        alphas = AlphaSet::from_vectors(
            n_s,
            std::mem::take(&mut new_actions),
            std::mem::take(&mut new_vectors),
            config.prune,
        );
        relative_change = relative_l1_change(&values_old, &values);
        values_old.copy_from_slice(&values);
        if relative_change < config.epsilon {
            converged = true;
            break;
        }
    }
    let alpha_vectors = (0..alphas.len())
        .map(|k| AlphaVector {
            action: alphas.actions[k],
            values: alphas.vector(k).to_vec(),
        })
        .collect();
    Ok(Solution {
        policy: Policy {
            alpha_vectors,
            n_states: n_s,
            n_actions: n_a,
            model_fingerprint: model.fingerprint(),
        },
        iterations,
        converged,
        relative_change,
        values,
    })
}

/// Builds a [`Policy`] from alpha vectors computed elsewhere (for example by
/// [`crate::textbook::pbvi`]). Errors when the vectors are empty or do not
/// fit the model.
pub fn policy_from_alpha_vectors(
    model: &Pomdp,
    alpha_vectors: Vec<AlphaVector>,
) -> Result<Policy, PolicyError> {
    let policy = Policy::from_record(PolicyRecord {
        n_states: model.n_states() as u64,
        n_actions: model.n_actions() as u64,
        model_fingerprint: model.fingerprint(),
        alpha_vectors,
    })?;
    Ok(policy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_validation_is_an_error_not_a_panic() {
        for epsilon in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let c = PbviConfig {
                epsilon,
                ..PbviConfig::authors()
            };
            assert!(matches!(c.validate(), Err(PbviError::InvalidConfig(_))));
        }
        let c = PbviConfig {
            max_iterations: 0,
            ..PbviConfig::authors()
        };
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "invalid PBVI configuration: max_iterations = 0 must be at least 1"
        );
        assert!(PbviConfig::authors().validate().is_ok());
    }

    #[test]
    fn relative_change_divides_by_the_old_norm() {
        assert_eq!(relative_l1_change(&[-100.0, 100.0], &[-90.0, 100.0]), 0.05);
        assert_eq!(relative_l1_change(&[0.0, 0.0], &[0.5, -0.25]), 0.75);
    }

    #[test]
    fn argmax_takes_the_lowest_index_among_near_equal_maxima() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 2.0]), 1);
        assert_eq!(argmax(&[1.0, 3.0 - 1e-13, 3.0, 2.0]), 1);
        assert_eq!(argmax(&[1.0, 3.0 - 1e-6, 3.0, 2.0]), 2);
        assert_eq!(argmax(&[0.0, 0.0]), 0);
        assert_eq!(argmax(&[]), 0);
    }

    #[test]
    fn max_of_is_exact() {
        let x = [3.0, -1.0, 7.5, 7.5, 2.0, 9.0, -4.0];
        assert_eq!(max_of(&x), 9.0);
        assert_eq!(max_of(&x[..4]), 7.5);
        assert_eq!(max_of(&[-2.0]), -2.0);
    }

    #[test]
    fn pruning_keeps_the_first_of_equals_and_drops_dominated_later_vectors() {
        let set = AlphaSet::from_vectors(
            2,
            vec![0, 1, 2, 3],
            vec![1.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.5, 0.5],
            true,
        );
        // Vector 1 duplicates 0, vector 3 is dominated by 0; vector 2 is not.
        assert_eq!(set.actions, vec![0, 2]);
        assert_eq!(set.state_row(1), &[1.0, 2.0]);
    }

    #[test]
    fn bad_belief_sets_are_errors() {
        assert_eq!(
            BeliefSet::from_points(vec![]).unwrap_err(),
            PbviError::EmptyBeliefSet
        );
        let err = BeliefSet::from_points(vec![vec![0.5, 0.5], vec![0.7, 0.7]]).unwrap_err();
        assert!(matches!(err, PbviError::BadBeliefPoint { index: 1, .. }));
        let err = BeliefSet::from_points(vec![vec![0.5, 0.5], vec![1.0]]).unwrap_err();
        assert!(matches!(err, PbviError::BadBeliefPoint { index: 1, .. }));
        let model = crate::problems::tiger();
        let err = solve(&model, &BeliefSet::one_hot(3), &PbviConfig::authors()).unwrap_err();
        assert!(matches!(
            err,
            PbviError::BadBeliefPoint {
                index: 0,
                n_states: 2,
                ..
            }
        ));
    }

    #[test]
    fn uniform_points_are_beliefs_and_corners_are_appended_once() {
        let mut rng = crate::rng::stream_rng(1, crate::rng::Stream::BeliefSampling, 0, 0, 0);
        let set = BeliefSet::uniform(5, 20, &mut rng).with_corners();
        assert_eq!(set.len(), 25);
        for b in set.points() {
            assert!(crate::belief::validate_distribution(b, 5).is_ok());
        }
        assert_eq!(BeliefSet::one_hot(3).with_corners().len(), 3);
    }
}
