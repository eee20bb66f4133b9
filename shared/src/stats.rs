//! Summary statistics for Monte Carlo results: mean, standard deviation,
//! standard error, and the paired difference of two policies run on the same
//! episode seeds.
//!
//! Two-pass formulas (mean first, then squared deviations), which are exact
//! enough for the thousands of episode returns an experiment produces.

/// Mean, spread and count of a sample.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean (NaN for an empty sample).
    pub mean: f64,
    /// Sample standard deviation, with `n - 1` (0 for one value, NaN for
    /// none).
    pub sd: f64,
    /// Standard error of the mean, `sd / √n`.
    pub se: f64,
}

impl Summary {
    /// The summary of `values`.
    pub fn of(values: &[f64]) -> Summary {
        let n = values.len();
        if n == 0 {
            return Summary {
                n,
                mean: f64::NAN,
                sd: f64::NAN,
                se: f64::NAN,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n == 1 {
            0.0
        } else {
            let ss: f64 = values.iter().map(|x| (x - mean) * (x - mean)).sum();
            (ss / (n - 1) as f64).sqrt()
        };
        Summary {
            n,
            mean,
            sd,
            se: sd / (n as f64).sqrt(),
        }
    }

    /// How many standard errors the mean lies from zero (`mean / se`; ±∞
    /// when the spread is zero and the mean is not).
    pub fn z(&self) -> f64 {
        self.mean / self.se
    }
}

/// The paired difference `a[i] - b[i]` of two samples taken on the same
/// seeds (its standard error accounts for their correlation). `None` if the
/// lengths differ.
pub fn paired_difference(a: &[f64], b: &[f64]) -> Option<Summary> {
    if a.len() != b.len() {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    Some(Summary::of(&d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_by_hand() {
        // mean 5, deviations -3 -1 1 3, ss 20, sd sqrt(20/3).
        let s = Summary::of(&[2.0, 4.0, 6.0, 8.0]);
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, 5.0);
        assert!((s.sd - (20.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((s.se - (20.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-15);
        assert_eq!(Summary::of(&[7.0]).sd, 0.0);
        assert!(Summary::of(&[]).mean.is_nan());
    }

    #[test]
    fn pairing_removes_the_shared_noise() {
        let base = [10.0, -3.0, 7.5, 0.25, 4.0];
        let better: Vec<f64> = base.iter().map(|x| x + 1.0).collect();
        let d = paired_difference(&better, &base).unwrap();
        assert!((d.mean - 1.0).abs() < 1e-15);
        assert!(d.sd < 1e-15, "the same noise cancels");
        assert!(d.z() > 1e10);
        // Unpaired, the difference of means has the samples' full spread.
        assert!(Summary::of(&base).se > 1.0);
        assert_eq!(paired_difference(&[1.0], &[1.0, 2.0]), None);
    }
}
