//! The orchestrator's budget rule for one perception request, on UAV ids:
//! what a request may name and what it costs ([`check_request`],
//! [`request_cost`]). The wire maps a [`RequestFault`] to its refusal code;
//! the rule itself is the selection's ([`super::fits`], equation 8).

/// Why the UAVs of a perception request cannot be asked, in the order the
/// rule checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestFault {
    /// More UAVs than a request may name.
    TooMany,
    /// A UAV named twice.
    Duplicate,
    /// A UAV that is not attached (or may not be asked this step).
    Unknown,
    /// Over the step's budget with what was spent already.
    OverBudget,
}

/// The cost of asking `ids`, summed in increasing UAV id (the one order of
/// the budget rule, so that the same set always costs the same); `cost_of`
/// gives an attached UAV's cost (`None`: not attached, which costs
/// infinitely much).
pub fn request_cost(ids: &[u32], cost_of: impl Fn(u32) -> Option<f64>) -> f64 {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted
        .iter()
        .map(|&id| cost_of(id).unwrap_or(f64::INFINITY))
        .sum()
}

/// Checks a request for `ids`, with `spent` of `budget` already spent this
/// step: at most `max_uavs`, none twice, all attached (`cost_of`), within
/// the budget ([`super::fits`]).
pub fn check_request(
    ids: &[u32],
    max_uavs: usize,
    cost_of: impl Fn(u32) -> Option<f64>,
    spent: f64,
    budget: f64,
) -> Result<(), RequestFault> {
    if ids.len() > max_uavs {
        return Err(RequestFault::TooMany);
    }
    if ids.iter().enumerate().any(|(i, id)| ids[..i].contains(id)) {
        return Err(RequestFault::Duplicate);
    }
    if ids.iter().any(|&id| cost_of(id).is_none()) {
        return Err(RequestFault::Unknown);
    }
    if !super::fits(spent + request_cost(ids, cost_of), budget) {
        return Err(RequestFault::OverBudget);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn costs(id: u32) -> Option<f64> {
        [1.0, 0.5, 2.0].get(id as usize).copied()
    }

    #[test]
    fn each_fault_is_found_in_its_order() {
        assert_eq!(check_request(&[0, 1], 2, costs, 0.0, 1.5), Ok(()));
        assert_eq!(
            check_request(&[0, 1, 2], 2, costs, 0.0, 9.0),
            Err(RequestFault::TooMany)
        );
        assert_eq!(
            check_request(&[1, 1], 2, costs, 0.0, 9.0),
            Err(RequestFault::Duplicate)
        );
        assert_eq!(
            check_request(&[7], 2, costs, 0.0, 9.0),
            Err(RequestFault::Unknown)
        );
        assert_eq!(
            check_request(&[2], 2, costs, 0.5, 2.0),
            Err(RequestFault::OverBudget)
        );
        // The tolerance of `fits`, not more.
        assert_eq!(check_request(&[2], 2, costs, 0.0, 2.0 - 1e-12), Ok(()));
    }

    #[test]
    fn the_cost_does_not_depend_on_the_order() {
        let (a, b) = (
            request_cost(&[2, 0, 1], costs),
            request_cost(&[1, 2, 0], costs),
        );
        assert_eq!(a.to_bits(), b.to_bits());
        assert_eq!(request_cost(&[9], costs), f64::INFINITY);
    }
}
