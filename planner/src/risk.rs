//! Risk allocation: from the tolerance Δc to the per-constraint risk δ and the safety
//! factor κ = Φ⁻¹(1 − δ) that multiplies σ in every chance constraint.

use statrs::distribution::{ContinuousCDF, Normal};

use crate::config::{PlannerConfig, RiskSemantics};

/// Φ⁻¹(p), the standard normal quantile.
pub fn normal_quantile(p: f64) -> f64 {
    Normal::standard().inverse_cdf(p)
}

/// Per-constraint risk allocation for one plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiskAllocation {
    /// Risk δ allowed per (obstacle, step) chance constraint.
    pub delta: f64,
    /// κ = Φ⁻¹(1 − δ): the mean must clear an edge by κ·σ.
    pub kappa: f64,
}

impl RiskAllocation {
    /// δ for `obstacles` obstacles and a plan of `horizon` steps under `cfg`'s semantics.
    pub fn new(cfg: &PlannerConfig, obstacles: usize, horizon: usize) -> Self {
        let shares = match cfg.risk_semantics {
            RiskSemantics::PerStep => obstacles.max(1),
            RiskSemantics::Episode => obstacles.max(1) * horizon.max(1),
        };
        let delta = cfg.risk / shares as f64;
        Self {
            delta,
            kappa: normal_quantile(1.0 - delta),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_tables() {
        assert!((normal_quantile(0.9) - 1.281_551_565_5).abs() < 1e-8);
        assert!((normal_quantile(0.95) - 1.644_853_626_9).abs() < 1e-8);
        assert!(normal_quantile(0.5).abs() < 1e-12);
    }

    #[test]
    fn episode_semantics_splits_over_steps() {
        let mut cfg = PlannerConfig {
            risk: 0.1,
            ..Default::default()
        };
        assert!((RiskAllocation::new(&cfg, 2, 40).delta - 0.05).abs() < 1e-15);
        cfg.risk_semantics = RiskSemantics::Episode;
        assert!((RiskAllocation::new(&cfg, 2, 40).delta - 0.1 / 80.0).abs() < 1e-15);
    }
}
