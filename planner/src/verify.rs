//! Independent plan verifier.
//!
//! From the plan and the world alone (never from solver variables) it recomputes σ along
//! the plan, every chance constraint on every segment, speeds, bounds and the goal set, and
//! rejects a plan that violates any of them. Plans are verified before they are executed.
//!
//! Chance constraint (docs/paper-errata.md, item 1): a point with mean μ and isotropic σ is outside
//! a convex obstacle with probability ≥ 1 − δ if some edge i has nᵢ·μ − bᵢ ≥ κσ,
//! κ = Φ⁻¹(1 − δ). Along a Move segment μ and σ are both linear in the step fraction λ, so
//! the segment is clear iff min over λ ∈ [0, 1] of maxᵢ (nᵢ·μ(λ) − bᵢ − κσ(λ)) ≥ 0; that
//! convex piecewise-linear minimum is found exactly at the endpoints and the pairwise
//! crossings of the edge lines. This is weaker than the MILP's rule (one edge for the whole
//! segment), so every MILP plan passes, and plans of other planners are judged fairly.

use serde::Serialize;

use crate::config::{RiskMeasure, RiskSemantics};
use crate::geometry::{ConvexPolygon, Vec2};
use crate::plan::{Plan, Step};
use crate::plan_risk::{plan_risk, PlanRisk};
use crate::predicted_risk::{predicted_risk, PredictedRisk};
use crate::risk::RiskAllocation;
use crate::world::World;

/// Numerical tolerance on distances, m.
pub const VERIFY_TOL: f64 = 1e-6;

/// One broken promise of a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "violation", rename_all = "kebab-case")]
pub enum Violation {
    NonFinite {
        step: usize,
    },
    /// Outside the bounds (grown to contain the plan's start).
    OutOfBounds {
        step: usize,
        point: Vec2,
    },
    TooFast {
        step: usize,
        length: f64,
        limit: f64,
    },
    SigmaMismatch {
        step: usize,
        planned: f64,
        recomputed: f64,
    },
    ChanceConstraint {
        step: usize,
        obstacle: String,
        margin: f64,
    },
    /// Episode semantics: the plan's total risk in the world's measure (its collision
    /// probability, or the union bound of `plan_risk`) is above Δc.
    EpisodeRisk {
        risk: f64,
        budget: f64,
        measure: RiskMeasure,
    },
    LongerThanHorizon {
        steps: usize,
        horizon: usize,
    },
    NotInGoal {
        l1_distance: f64,
        sigma: f64,
    },
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Violation::NonFinite { step } => write!(f, "step {step}: non-finite waypoint"),
            Violation::OutOfBounds { step, point } => {
                write!(
                    f,
                    "step {step}: waypoint ({:.3}, {:.3}) outside the bounds",
                    point.x, point.y
                )
            }
            Violation::TooFast { step, length, limit } => {
                write!(f, "step {step}: moves {length:.4} m, limit {limit:.4} m")
            }
            Violation::SigmaMismatch {
                step,
                planned,
                recomputed,
            } => {
                write!(f, "step {step}: planned σ {planned:.4} m, recomputed {recomputed:.4} m")
            }
            Violation::ChanceConstraint { step, obstacle, margin } => write!(
                f,
                "step {step}: chance constraint on obstacle '{obstacle}' violated by {:.4} m",
                -margin
            ),
            Violation::EpisodeRisk { risk, budget, measure } => {
                write!(f, "the plan's collision risk ({measure}) {risk:.3e} is above its Δc {budget:.3e}")
            }
            Violation::LongerThanHorizon { steps, horizon } => {
                write!(f, "{steps} steps exceed the horizon {horizon}")
            }
            Violation::NotInGoal { l1_distance, sigma } => write!(
                f,
                "plan ends outside the goal set (L1 distance {l1_distance:.3} m, σ {sigma:.3} m)"
            ),
        }
    }
}

/// Result of verifying a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verification {
    pub violations: Vec<Violation>,
    /// Smallest chance-constraint margin over all segments and obstacles at the uniform κ,
    /// m (∞ without obstacles). Under per-step semantics negative means violated; under
    /// episode semantics the plan is held to its total risk instead, and a plan that spends
    /// more on its tight steps than the uniform split has negative margins there.
    pub min_margin: f64,
    /// The uniform κ = Φ⁻¹(1 − δ) of the world's Δc over the plan's obstacles and horizon.
    pub kappa: f64,
    /// The plan's risk under the planner's model, step by step (`plan_risk`).
    pub risk: PlanRisk,
    /// Its collision probability (`predicted_risk`), computed when the world holds episode
    /// risk to it (episode semantics, `probability` measure); None otherwise.
    pub predicted: Option<PredictedRisk>,
}

impl Verification {
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
}

/// The step fractions λ where the upper envelope of the lines c + d·λ can have its minimum
/// over [0, 1]: the ends and the crossings of two lines inside. A term common to every
/// line (such as −κσ(λ)) moves no crossing, and dividing every line by the same positive
/// σ(λ) keeps the envelope's pieces and their crossings.
pub(crate) fn envelope_candidates(lines: &[(f64, f64)]) -> Vec<f64> {
    let mut candidates = vec![0.0, 1.0];
    for (i, &(ci, di)) in lines.iter().enumerate() {
        for &(cj, dj) in &lines[i + 1..] {
            if (di - dj).abs() > 1e-15 {
                let lambda = (cj - ci) / (di - dj);
                if lambda > 0.0 && lambda < 1.0 {
                    candidates.push(lambda);
                }
            }
        }
    }
    candidates
}

/// Minimum over the segment of the best edge's margin nᵢ·μ − bᵢ − κσ, m.
/// `a`, `b`: segment ends; `sigma_a`, `sigma_b`: σ at the ends (linear in between).
pub fn segment_margin(poly: &ConvexPolygon, a: Vec2, b: Vec2, sigma_a: f64, sigma_b: f64, kappa: f64) -> f64 {
    // f_i(λ) = c_i + d_i λ
    let lines: Vec<(f64, f64)> = poly
        .edges()
        .iter()
        .map(|e| {
            let c = e.outside_distance(a) - kappa * sigma_a;
            let end = e.outside_distance(b) - kappa * sigma_b;
            (c, end - c)
        })
        .collect();
    let upper = |lambda: f64| {
        lines
            .iter()
            .map(|(c, d)| c + d * lambda)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    envelope_candidates(&lines)
        .into_iter()
        .map(upper)
        .reduce(f64::min)
        .expect("the ends are candidates")
}

/// Verifies `plan` against `world` (its obstacles, inflation, bounds, speed, goal set and
/// risk). Per-step semantics: every segment and obstacle at δ = Δc / obstacles. Episode
/// semantics: the plan's total risk at most Δc, however it is spread, in the world's
/// measure: its collision probability (`predicted_risk`) or the union bound over its steps
/// and obstacles (`plan_risk`). A plan within the uniform split δ = Δc / (obstacles ×
/// horizon) meets the union bound; its probability is almost always far below it, but the
/// pointwise κσ rule does not bound a Move's swept probability, so it is checked too.
pub fn verify_plan(world: &World, plan: &Plan) -> Verification {
    let cfg = &world.planner;
    let model = cfg.uncertainty;
    let polygons = world.inflated_polygons();
    let alloc = RiskAllocation::new(cfg, polygons.len(), plan.horizon);
    let limit = cfg.step_length();
    let mut violations = Vec::new();
    let mut min_margin = f64::INFINITY;

    if plan.steps.len() > plan.horizon {
        violations.push(Violation::LongerThanHorizon {
            steps: plan.steps.len(),
            horizon: plan.horizon,
        });
    }
    let mut p = plan.start.position;
    let mut t = plan.start.time_since_scan;
    for (k, step) in plan.steps.iter().enumerate() {
        match *step {
            Step::Scan => t = 0.0,
            Step::Move { to, sigma } => {
                if !to.is_finite() || !sigma.is_finite() {
                    violations.push(Violation::NonFinite { step: k });
                    break;
                }
                let (lo, hi) = world.bounds.grown_to(plan.start.position);
                if to.x < lo.x || to.y < lo.y || to.x > hi.x || to.y > hi.y {
                    violations.push(Violation::OutOfBounds { step: k, point: to });
                }
                let length = (to - p).norm();
                if length > limit * (1.0 + 1e-6) + 1e-9 {
                    violations.push(Violation::TooFast { step: k, length, limit });
                }
                let t_next = t + cfg.step_time;
                let recomputed = model.sigma(t_next);
                if (recomputed - sigma).abs() > VERIFY_TOL {
                    violations.push(Violation::SigmaMismatch {
                        step: k,
                        planned: sigma,
                        recomputed,
                    });
                }
                for (poly, obstacle) in polygons.iter().zip(&world.obstacles) {
                    let margin = segment_margin(poly, p, to, model.sigma(t), recomputed, alloc.kappa);
                    min_margin = min_margin.min(margin);
                    if margin < -VERIFY_TOL && cfg.risk_semantics == RiskSemantics::PerStep {
                        violations.push(Violation::ChanceConstraint {
                            step: k,
                            obstacle: obstacle.name.clone(),
                            margin,
                        });
                    }
                }
                p = to;
                t = t_next;
            }
        }
    }
    let risk = plan_risk(world, plan);
    let predicted = (cfg.risk_semantics == RiskSemantics::Episode && cfg.risk_measure == RiskMeasure::Probability)
        .then(|| predicted_risk(world, plan));
    if cfg.risk_semantics == RiskSemantics::Episode {
        let total = predicted.as_ref().map_or(risk.total, |p| p.total);
        if total > cfg.risk * (1.0 + 1e-12) {
            violations.push(Violation::EpisodeRisk {
                risk: total,
                budget: cfg.risk,
                measure: cfg.risk_measure,
            });
        }
    }
    let l1_distance = (p - world.goal).l1();
    let sigma = model.sigma(t);
    if l1_distance > cfg.goal_tolerance + VERIFY_TOL || sigma > cfg.goal_sigma + VERIFY_TOL {
        violations.push(Violation::NotInGoal { l1_distance, sigma });
    }
    Verification {
        violations,
        min_margin,
        kappa: alloc.kappa,
        risk,
        predicted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::unit_square;

    #[test]
    fn margin_of_a_segment_past_a_corner() {
        // The segment from (-1, 2) to (2, -1) lies on x + y = 1, through the square.
        let sq = unit_square();
        assert!(segment_margin(&sq, Vec2::new(-1.0, 2.0), Vec2::new(2.0, -1.0), 0.0, 0.0, 1.0) < 0.0);
        // x + y = 3 passes the corner (1, 1) at distance 1/√2 but each edge line only 0.5 away
        // at the midpoint (1.5, 1.5).
        let m = segment_margin(&sq, Vec2::new(0.0, 3.0), Vec2::new(3.0, 0.0), 0.0, 0.0, 1.0);
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        // σ growing along the segment shrinks the margin linearly.
        let m = segment_margin(&sq, Vec2::new(-1.0, 3.0), Vec2::new(2.0, 3.0), 0.0, 0.5, 2.0);
        assert!((m - 1.0).abs() < 1e-12, "{m}");
    }

    #[test]
    fn segment_clear_by_different_edges_is_accepted() {
        // Straight past the corner region: no single edge holds along the whole segment,
        // yet every point is clear.
        let sq = unit_square();
        let (a, b) = (Vec2::new(-0.6, 0.5), Vec2::new(0.5, 1.6));
        let m = segment_margin(&sq, a, b, 0.0, 0.0, 1.0);
        assert!((m - 0.05).abs() < 1e-12, "{m}");
        let single_edge = sq
            .edges()
            .iter()
            .any(|e| e.outside_distance(a) > 0.0 && e.outside_distance(b) > 0.0);
        assert!(!single_edge);
    }
}

#[cfg(test)]
mod plan_tests {
    use super::*;
    use crate::fixtures::block_world;
    use crate::plan::Belief;

    fn straight_plan(w: &World, n: usize) -> Plan {
        let model = w.planner.uncertainty;
        let mut steps: Vec<Step> = (1..=n)
            .map(|k| Step::Move {
                to: w.goal.scale(k as f64 / n as f64),
                sigma: model.sigma(k as f64 * 0.5),
            })
            .collect();
        steps.push(Step::Scan);
        Plan {
            start: Belief::scanned_at(w.start),
            steps,
            horizon: 60,
            objective: 0.0,
        }
    }

    #[test]
    fn rejects_a_plan_through_the_block() {
        let w = block_world();
        let v = verify_plan(&w, &straight_plan(&w, 29));
        assert!(!v.is_valid());
        assert!(v
            .violations
            .iter()
            .any(|x| matches!(x, Violation::ChanceConstraint { obstacle, .. } if obstacle == "block")));
        assert!(v.min_margin < 0.0);
    }

    #[test]
    fn rejects_too_fast_wrong_sigma_and_unfinished_plans() {
        let w = block_world();
        let v = verify_plan(&w, &straight_plan(&w, 10));
        assert!(v.violations.iter().any(|x| matches!(x, Violation::TooFast { .. })));
        let mut p = straight_plan(&w, 29);
        p.steps.pop();
        if let Some(Step::Move { sigma, .. }) = p.steps.first_mut() {
            *sigma = 0.0;
        }
        let v = verify_plan(&w, &p);
        assert!(v
            .violations
            .iter()
            .any(|x| matches!(x, Violation::SigmaMismatch { step: 0, .. })));
        assert!(v.violations.iter().any(|x| matches!(x, Violation::NotInGoal { .. })));
    }
}
