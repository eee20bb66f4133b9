//! [`SelectionPolicy`]: the perception policies `μ_t` by name (Problem 1),
//! parsed from and printed as the command line's strings.

use std::fmt;
use std::str::FromStr;

use super::{
    Candidate, SelectError, Selection, greedy_select, lazy_greedy_select, optimal_select,
    random_select, validate,
};

/// A perception policy `μ_t` (Problem 1), as named on the command line.
///
/// Syntax ([`FromStr`] and [`Display`](fmt::Display) agree):
///
/// | string | policy |
/// | --- | --- |
/// | `none` | [`SelectionPolicy::None`] |
/// | `random-K` (`K ≥ 1`) | [`SelectionPolicy::Random`] with `k = K` |
/// | `greedy`, `greedy-beta=B` | [`SelectionPolicy::Greedy`], `β = 1` or `B` |
/// | `lazy`, `lazy-beta=B` | [`SelectionPolicy::LazyGreedy`], `β = 1` or `B` |
/// | `optimal` | [`SelectionPolicy::Optimal`] |
///
/// `β = 1` is Theorem 1's; with equal costs `β` does not matter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SelectionPolicy {
    /// No auxiliary information: the empty set.
    None,
    /// [`random_select`]: a uniform feasible subset of size `k`.
    Random {
        /// The subset size.
        k: usize,
    },
    /// [`greedy_select`]: Algorithm 1.
    Greedy {
        /// The cost exponent `β ≥ 0`.
        beta: f64,
    },
    /// [`lazy_greedy_select`]: Algorithm 1 with lazy evaluations (same
    /// result).
    LazyGreedy {
        /// The cost exponent `β ≥ 0`.
        beta: f64,
    },
    /// [`optimal_select`]: brute force.
    Optimal,
}

impl SelectionPolicy {
    /// Whether the policy keeps its own sets within the selection caps
    /// whatever the candidates: the greedy ones consider a candidate only
    /// while the joint table fits [`crate::limits::MAX_JOINT_ENTRIES`], and
    /// `none` asks nothing. `random-K` and `optimal` take or search sets
    /// whole, so a run must keep their candidates within the caps
    /// ([`crate::scenario::check_selection_on`]) as UAVs join.
    pub fn caps_its_own_set(&self) -> bool {
        matches!(
            self,
            SelectionPolicy::None
                | SelectionPolicy::Greedy { .. }
                | SelectionPolicy::LazyGreedy { .. }
        )
    }

    /// Chooses the sources to ask for belief `b` among `candidates` within
    /// `budget`. Only [`SelectionPolicy::Random`] draws from `rng`.
    pub fn select(
        &self,
        b: &[f64],
        candidates: &[Candidate<'_>],
        budget: f64,
        rng: &mut impl rand::Rng,
    ) -> Result<Selection, SelectError> {
        match *self {
            SelectionPolicy::None => {
                validate(b, candidates, budget)?;
                Ok(Selection::empty())
            }
            SelectionPolicy::Random { k } => random_select(b, candidates, budget, k, rng),
            SelectionPolicy::Greedy { beta } => greedy_select(b, candidates, budget, beta),
            SelectionPolicy::LazyGreedy { beta } => lazy_greedy_select(b, candidates, budget, beta),
            SelectionPolicy::Optimal => optimal_select(b, candidates, budget),
        }
    }
}

/// A policy string that [`SelectionPolicy::from_str`] does not accept.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown selection policy '{}'; expected one of: none, random-K (K >= 1), greedy, greedy-beta=B, lazy, lazy-beta=B, optimal (B in [0, 10])",
    crate::limits::echo(.0)
)]
pub struct ParsePolicyError(pub String);

impl FromStr for SelectionPolicy {
    type Err = ParsePolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || ParsePolicyError(s.to_string());
        let beta = |rest: &str| -> Result<f64, ParsePolicyError> {
            match rest {
                "" => Ok(1.0),
                _ => {
                    let b: f64 = rest
                        .strip_prefix("-beta=")
                        .ok_or_else(err)?
                        .parse()
                        .map_err(|_| err())?;
                    if (0.0..=crate::limits::MAX_BETA).contains(&b) {
                        Ok(b)
                    } else {
                        Err(err())
                    }
                }
            }
        };
        match s {
            "none" => Ok(SelectionPolicy::None),
            "optimal" => Ok(SelectionPolicy::Optimal),
            _ => {
                if let Some(digits) = s.strip_prefix("random-") {
                    match digits.parse::<usize>() {
                        // Canonical digits only: no sign, no leading zeros.
                        Ok(k) if k >= 1 && k.to_string() == digits => {
                            Ok(SelectionPolicy::Random { k })
                        }
                        _ => Err(err()),
                    }
                } else if let Some(rest) = s.strip_prefix("greedy") {
                    Ok(SelectionPolicy::Greedy { beta: beta(rest)? })
                } else if let Some(rest) = s.strip_prefix("lazy") {
                    Ok(SelectionPolicy::LazyGreedy { beta: beta(rest)? })
                } else {
                    Err(err())
                }
            }
        }
    }
}

impl fmt::Display for SelectionPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let with_beta = |f: &mut fmt::Formatter<'_>, name: &str, beta: f64| {
            if beta == 1.0 {
                write!(f, "{name}")
            } else {
                write!(f, "{name}-beta={beta}")
            }
        };
        match *self {
            SelectionPolicy::None => write!(f, "none"),
            SelectionPolicy::Random { k } => write!(f, "random-{k}"),
            SelectionPolicy::Greedy { beta } => with_beta(f, "greedy", beta),
            SelectionPolicy::LazyGreedy { beta } => with_beta(f, "lazy", beta),
            SelectionPolicy::Optimal => write!(f, "optimal"),
        }
    }
}
