//! Statistics for Monte Carlo results: a binomial proportion with its Wilson score
//! interval (collision rates from a few dozen episodes need an interval, not just a rate).

use bliss_planner::risk::normal_quantile;
use serde::{Deserialize, Serialize};

/// Reads a number that JSON wrote as `null` (serde_json writes NaN so) back as NaN.
pub fn nan_as_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Events out of trials, with a two-sided Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    pub events: usize,
    pub trials: usize,
    /// events / trials (NaN without trials).
    #[serde(deserialize_with = "nan_as_null")]
    pub rate: f64,
    /// Confidence of the interval, e.g. 0.95.
    pub confidence: f64,
    pub lower: f64,
    pub upper: f64,
}

/// The Wilson score interval for `events` out of `trials` with normal quantile `z`.
pub fn wilson(events: usize, trials: usize, z: f64) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let n = trials as f64;
    let p = events as f64 / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

impl Proportion {
    /// Two-sided interval at `confidence` (e.g. 0.95: z = 1.96).
    pub fn new(events: usize, trials: usize, confidence: f64) -> Self {
        let z = normal_quantile(0.5 + confidence / 2.0);
        let (lower, upper) = wilson(events, trials, z);
        Self {
            events,
            trials,
            rate: if trials == 0 {
                f64::NAN
            } else {
                events as f64 / trials as f64
            },
            confidence,
            lower,
            upper,
        }
    }

    /// One-sided upper bound at `confidence`: the true rate is below it with that confidence.
    pub fn upper_bound(events: usize, trials: usize, confidence: f64) -> f64 {
        wilson(events, trials, normal_quantile(confidence)).1
    }

    /// One-sided lower bound at `confidence`.
    pub fn lower_bound(events: usize, trials: usize, confidence: f64) -> f64 {
        wilson(events, trials, normal_quantile(confidence)).0
    }
}

impl std::fmt::Display for Proportion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.1} [{:.1}, {:.1}]",
            100.0 * self.rate,
            100.0 * self.lower,
            100.0 * self.upper
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Newcombe (1998), table I: 81/263 → 0.2553 .. 0.3662 at 95 %.
        let p = Proportion::new(81, 263, 0.95);
        assert!(
            (p.lower - 0.2553).abs() < 5e-4 && (p.upper - 0.3662).abs() < 5e-4,
            "{p:?}"
        );
        // 0 of 10: [0, 0.2775].
        let p = Proportion::new(0, 10, 0.95);
        assert!(p.lower.abs() < 1e-12);
        assert!((p.upper - 0.2775).abs() < 5e-4);
        assert_eq!(p.to_string(), "0.0 [0.0, 27.8]");
    }

    #[test]
    fn one_sided_bounds_are_tighter_than_two_sided() {
        let two = Proportion::new(3, 50, 0.95);
        let up = Proportion::upper_bound(3, 50, 0.95);
        assert!(up < two.upper && up > two.rate);
        assert!(Proportion::lower_bound(3, 50, 0.95) > two.lower);
        assert!(Proportion::new(0, 0, 0.95).rate.is_nan());
    }
}
