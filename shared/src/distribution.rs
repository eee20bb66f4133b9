//! What a probability distribution over a model's states must be: the one
//! check of an initial belief, a belief set's points and a selection's
//! belief (used by `pomdp`, `belief`, `pbvi` and `select`, so that none of
//! them reaches into another for it).

/// Checks that `p` is a probability distribution over `n` states (within
/// 1e-9). The error text says what is wrong.
pub(crate) fn validate_distribution(p: &[f64], n: usize) -> Result<(), String> {
    if p.len() != n {
        return Err(format!(
            "it has {} entries, the model has {n} states",
            p.len()
        ));
    }
    if let Some((s, &x)) = p
        .iter()
        .enumerate()
        .find(|&(_, &x)| !(0.0..=1.0).contains(&x))
    {
        return Err(format!("entry {s} is {x}, not in [0, 1]"));
    }
    let sum: f64 = p.iter().sum();
    if (sum - 1.0).abs() > 1e-9 {
        return Err(format!("its entries sum to {sum}, not 1"));
    }
    Ok(())
}
