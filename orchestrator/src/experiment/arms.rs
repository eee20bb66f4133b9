//! The experiment's arms: a perception policy with a per-step budget, named
//! as in the paper ("greedy-2" is greedy with a budget of 2 UAVs).

use std::fmt;

use shared::select::SelectionPolicy;

/// One arm of the study: every run of it uses this policy and budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Arm {
    /// As written on the command line (the tables' and files' name).
    pub label: String,
    /// The robot's selection policy.
    pub policy: SelectionPolicy,
    /// The per-step budget the orchestrator enforces.
    pub budget: f64,
}

impl fmt::Display for Arm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.label)
    }
}

/// The paper's five arms (Fig. 3).
pub const PAPER_ARMS: &str = "none,random-1,random-2,greedy-1,greedy-2";

impl Arm {
    /// Parses one arm. `default_budget` is the budget of arms that do not
    /// fix their own (the scenario's, or `--budget`).
    ///
    /// | arm | policy | budget |
    /// | --- | --- | --- |
    /// | `none` | none | default |
    /// | `random-K` | random-K | default |
    /// | `greedy-K`, `lazy-K`, `optimal-K` | greedy / lazy / optimal, β = 1 | K |
    /// | `POLICY@B` (e.g. `greedy-beta=0.5@3`, `random-2@3`) | POLICY | B |
    ///
    /// `greedy-K` is the paper's notation: with unit costs a budget of K is
    /// K UAVs.
    pub fn parse(text: &str, default_budget: f64) -> Result<Arm, String> {
        let text = text.trim();
        let label = text.to_string();
        let shown = shared::limits::echo(text);
        if let Some((policy, budget)) = text.split_once('@') {
            let policy: SelectionPolicy =
                policy.parse().map_err(|e| format!("arm '{shown}': {e}"))?;
            let budget =
                cmdline::parse_budget(budget.trim()).map_err(|e| format!("arm '{shown}': {e}"))?;
            return Ok(Arm {
                label,
                policy,
                budget,
            });
        }
        for (prefix, policy) in [
            ("greedy-", SelectionPolicy::Greedy { beta: 1.0 }),
            ("lazy-", SelectionPolicy::LazyGreedy { beta: 1.0 }),
            ("optimal-", SelectionPolicy::Optimal),
        ] {
            if let Some(k) = text.strip_prefix(prefix)
                && let Ok(budget) = cmdline::parse_budget(k.trim())
            {
                return Ok(Arm {
                    label,
                    policy,
                    budget,
                });
            }
        }
        match text.parse::<SelectionPolicy>() {
            Ok(policy) => Ok(Arm {
                label,
                policy,
                budget: default_budget,
            }),
            Err(_) => Err(format!(
                "unknown arm '{shown}': write none, random-K, greedy-K, lazy-K, optimal-K (K: the budget), or POLICY@BUDGET with POLICY one of none, random-K, greedy, greedy-beta=B, lazy, lazy-beta=B, optimal"
            )),
        }
    }

    /// Parses a comma-separated list; labels must be unique.
    pub fn parse_list(text: &str, default_budget: f64) -> Result<Vec<Arm>, String> {
        let mut arms: Vec<Arm> = Vec::new();
        for part in text.split(',').filter(|p| !p.trim().is_empty()) {
            let arm = Arm::parse(part, default_budget)?;
            if arms.iter().any(|a| a.label == arm.label) {
                return Err(format!("arm '{}' is listed twice", arm.label));
            }
            arms.push(arm);
        }
        Ok(arms)
    }

    /// The beta sweep's arms: Algorithm 1 with each `β` at `budget`.
    pub fn beta_sweep(betas: &[f64], budget: f64) -> Vec<Arm> {
        betas
            .iter()
            .map(|&beta| Arm {
                label: format!("greedy-beta={beta}@{budget}"),
                policy: SelectionPolicy::Greedy { beta },
                budget,
            })
            .collect()
    }

    /// Whether the robot should audit this arm against the optimum (the
    /// greedy family, whose ratio the theory bounds; and optimal itself).
    pub fn audited(&self) -> bool {
        matches!(
            self.policy,
            SelectionPolicy::Greedy { .. }
                | SelectionPolicy::LazyGreedy { .. }
                | SelectionPolicy::Optimal
        )
    }
}

/// Parses `--beta-sweep 0,0.5,1,2`: distinct values in
/// `[0, limits::MAX_BETA]`.
pub fn parse_betas(text: &str) -> Result<Vec<f64>, String> {
    use shared::limits::{MAX_BETA, echo};
    let mut out: Vec<f64> = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.parse::<f64>() {
            Ok(b) if (0.0..=MAX_BETA).contains(&b) => {
                if out.contains(&b) {
                    return Err(format!(
                        "--beta-sweep: beta {b} is listed twice ('{}'): give each value once",
                        echo(part)
                    ));
                }
                out.push(b);
            }
            _ => {
                return Err(format!(
                    "'{}' is not a cost exponent beta (a number in [0, {MAX_BETA}])",
                    echo(part)
                ));
            }
        }
    }
    if out.is_empty() {
        return Err("--beta-sweep needs at least one beta, e.g. 0,0.5,1,2".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_names_fix_the_budget() {
        let arms = Arm::parse_list(PAPER_ARMS, 2.0).expect("the paper's arms parse");
        let got: Vec<(String, String, f64)> = arms
            .iter()
            .map(|a| (a.label.clone(), a.policy.to_string(), a.budget))
            .collect();
        assert_eq!(
            got,
            vec![
                ("none".into(), "none".into(), 2.0),
                ("random-1".into(), "random-1".into(), 2.0),
                ("random-2".into(), "random-2".into(), 2.0),
                ("greedy-1".into(), "greedy".into(), 1.0),
                ("greedy-2".into(), "greedy".into(), 2.0),
            ]
        );
    }

    #[test]
    fn explicit_budgets_and_betas() {
        let a = Arm::parse("greedy-beta=0.5@3", 2.0).expect("parses");
        assert_eq!(a.policy, SelectionPolicy::Greedy { beta: 0.5 });
        assert_eq!(a.budget, 3.0);
        let r = Arm::parse("random-2@4.5", 2.0).expect("parses");
        assert_eq!(r.policy, SelectionPolicy::Random { k: 2 });
        assert_eq!(r.budget, 4.5);
        assert_eq!(Arm::parse("lazy-2", 1.0).expect("parses").budget, 2.0);
        let sweep = Arm::beta_sweep(&[0.0, 2.0], 3.0);
        assert_eq!(sweep[0].label, "greedy-beta=0@3");
        assert_eq!(sweep[1].policy, SelectionPolicy::Greedy { beta: 2.0 });
    }

    #[test]
    fn bad_arms_say_what_is_allowed() {
        let e = Arm::parse("greedy-x", 2.0).expect_err("rejected");
        assert!(
            e.contains("unknown arm 'greedy-x'") && e.contains("POLICY@BUDGET"),
            "{e}"
        );
        let e = Arm::parse("greedy@-1", 2.0).expect_err("rejected");
        assert!(e.contains("-1 is not a budget"), "{e}");
        let e = Arm::parse("fancy@1", 2.0).expect_err("rejected");
        assert!(e.contains("unknown selection policy"), "{e}");
        let e = Arm::parse_list("none,none", 2.0).expect_err("rejected");
        assert!(e.contains("listed twice"), "{e}");
        assert!(parse_betas("0,-1").expect_err("rejected").contains("'-1'"));
        assert!(parse_betas("").is_err());
    }
}
