//! Planner settings: every default in one place, with validation.
//!
//! Units: SI (metres, seconds). A world file may override any of these under `[planner]`
//! (and its sub-tables `[planner.uncertainty]`, `[planner.solver]`, `[planner.two_stage]`);
//! command-line flags override the world file.

use serde::{Deserialize, Serialize};

pub use crate::path_frame::PathFrameModel;

use crate::error::ConfigError;

/// How the risk tolerance Δc is split into per-constraint risks δ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RiskSemantics {
    /// The paper's Remark 1: δ = Δc / N_obstacles at *every* step. The per-episode risk
    /// can then reach N·Δc.
    #[default]
    PerStep,
    /// Boole's bound over obstacles × steps: δ = Δc / (N_obstacles · N). The whole
    /// episode's collision probability is then at most Δc (under the planner's model).
    Episode,
}

impl std::fmt::Display for RiskSemantics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RiskSemantics::PerStep => "per-step",
            RiskSemantics::Episode => "episode",
        })
    }
}

/// Under `episode` semantics, which measure of a plan's collision risk is held to Δc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RiskMeasure {
    /// The plan's collision probability under the planner's error model
    /// (`predicted_risk`: joint over its steps, obstacles and scan intervals, computed by
    /// exact Gaussian integration). The risk search spends Δc up to it, and an episode's
    /// carried budget is charged each executed interval's probability.
    #[default]
    Probability,
    /// Boole's bound over (step, obstacle) pairs (`plan_risk`): Σ Φ(−κ*) per pair. Sound
    /// but 5–14× the probability on the paper's maps, because one error draw is behind
    /// every step of a scan interval.
    UnionBound,
}

impl std::fmt::Display for RiskMeasure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RiskMeasure::Probability => "probability",
            RiskMeasure::UnionBound => "union-bound",
        })
    }
}

/// Position uncertainty while moving blind: the standard deviation per axis grows linearly
/// with the time since the last scan, σ(t) = `sigma_scan` + `sigma_rate`·t (the paper's
/// Σ = Σ_ω t² plus a post-scan floor), plus `sigma_start` once the robot has moved: for
/// t > 0, σ(t) = `sigma_scan` + `sigma_start` + `sigma_rate`·t. Isotropic.
///
/// `sigma_start` is the error a drive makes as it starts off after a scan and that does
/// not grow with time (a screw that spins before it grips at low gravity): the calibration
/// line's intercept above the scan's σ. Along a Move σ is linear between its ends, so the
/// first Move after a scan takes it from `sigma_scan` to `sigma_scan + sigma_start +
/// sigma_rate·Δt`. The MILP writes the jump at step j as σ_start·(1 − s_{j−1}), with
/// s_{j−1} the scan before it: exact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UncertaintyModel {
    /// σ right after a scan (scan noise), m. Default 0.02.
    pub sigma_scan: f64,
    /// Growth of σ per second of blind motion, m/s. Default 0.05 (5 % of distance at 1 m/s).
    pub sigma_rate: f64,
    /// σ gained by the end of the first Move after a scan and kept until the next, m.
    /// Default 0.
    pub sigma_start: f64,
}

impl Default for UncertaintyModel {
    fn default() -> Self {
        Self {
            sigma_scan: 0.02,
            sigma_rate: 0.05,
            sigma_start: 0.0,
        }
    }
}

/// σ_rate by ground, m/s: `base` off every patch, `patches[i]` on the world's terrain
/// patch i (the first listed patch that holds a point decides, as for friction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundRates {
    pub base: f64,
    #[serde(default)]
    pub patches: Vec<f64>,
}

impl GroundRates {
    /// The largest rate.
    pub fn largest(&self) -> f64 {
        self.patches.iter().fold(self.base, |a, &b| a.max(b))
    }
}

impl UncertaintyModel {
    /// σ after `t` seconds of blind motion.
    pub fn sigma(&self, t: f64) -> f64 {
        self.sigma_scan + self.jump(t) + self.sigma_rate * t
    }

    /// The start-up jump σ has made after `t` seconds blind: `sigma_start` once t > 0.
    pub fn jump(&self, t: f64) -> f64 {
        if t > 0.0 {
            self.sigma_start
        } else {
            0.0
        }
    }
}

/// How the MILP planner searches its formulation (all three are exact: same optimum).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MilpAlgorithm {
    /// One MILP per scan count S = S_min, S_min+1, … with Σ sₖ = S fixed, each on the
    /// horizon that can still beat the best plan so far, until the next count's lower bound
    /// (S·T_scan + the fewest moves) reaches the best plan. The scan count is what the LP
    /// relaxation of the edge formulation cannot see; fixing it makes every stage's bound
    /// tight.
    ScanStaged,
    /// The edge formulation solved as one MILP (the formulation of issue 2), for
    /// comparison.
    Monolithic,
    /// The exact reachable-set search over the same formulation (`milp::reach`): no
    /// branch-and-bound; falls back to `scan-staged` when it runs out of `reach_pieces`
    /// (or of time).
    #[default]
    Reach,
}

impl std::fmt::Display for MilpAlgorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            MilpAlgorithm::ScanStaged => "scan-staged",
            MilpAlgorithm::Monolithic => "monolithic",
            MilpAlgorithm::Reach => "reach",
        })
    }
}

/// MILP solver (HiGHS) settings.
///
/// Results are decided by deterministic work limits (`node_limit`), never by the clock:
/// the same inputs give the same plan on any machine. `time_limit` is only a safety net;
/// when it fires the report says `time-limit`, and that result may depend on the machine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSettings {
    /// Wall-clock safety net per planning call, s. Default 120 (above what the node limit
    /// takes on this machine kind). On expiry the best plan so far (if any) is returned
    /// with status `time-limit`.
    pub time_limit: f64,
    /// Branch-and-bound nodes per planning call, over all its MILP solves (HiGHS
    /// `mip_max_nodes`, each solve gets what is left): the deterministic work limit.
    /// Default 6000 (about 80 s at the ≈ 13 ms per node measured on the random maps, so it
    /// binds before the time limit). On expiry the best plan so far (if any) is returned
    /// with status `node-limit` and its proven gap.
    pub node_limit: u64,
    /// Relative MIP gap at which the solve stops. Default 1e-4.
    pub mip_gap: f64,
    /// Solver threads. Default 1 (as fast as 2 on this problem, and deterministic).
    pub threads: u32,
    /// Search strategy. Default `reach` (exact, no branch-and-bound; `mip_gap` and
    /// `node_limit` then apply only if it falls back to `scan-staged`).
    pub algorithm: MilpAlgorithm,
    /// Scan-staged only: start at the scan count proven necessary by the grid relaxation
    /// (`milp::relaxation`) instead of trying every smaller count. Default true.
    pub scan_bound: bool,
    /// On a re-plan after a scan, offer the rest of the previous plan (re-anchored at the
    /// fix, `warm_start`) as a start; it is used only once certified against the MILP's
    /// rows, so the optimum is unchanged. Default true.
    pub warm_start: bool,
    /// Reach only: convex pieces the reachable-set search may make per planning call (the
    /// deterministic work limit) before the scan-staged search takes over. Default
    /// 1,000,000 (an estimate from the worst 12-obstacle world measured, 185,000 pieces in
    /// 89 MB and 1.3 s: about 450 MB and 7 s; the 26 first plans of the shipped worlds need
    /// at most 34,132).
    pub reach_pieces: usize,
    /// Scan-staged and monolithic: solve each model by obstacle generation (start with the
    /// obstacles found to matter so far in the call, add every obstacle the solution
    /// breaks, solve again); exact, each model being a relaxation of the full one with the
    /// same objective. Default true.
    pub lazy_obstacles: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            time_limit: 120.0,
            node_limit: 6_000,
            mip_gap: 1e-4,
            threads: 1,
            algorithm: MilpAlgorithm::Reach,
            scan_bound: true,
            warm_start: true,
            lazy_obstacles: true,
            reach_pieces: 1_000_000,
        }
    }
}

/// Two-stage baseline (A* then scan scheduling) settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwoStageSettings {
    /// Grid cell size for A*, m. Default 0.1.
    pub grid_resolution: f64,
}

impl Default for TwoStageSettings {
    fn default() -> Self {
        Self { grid_resolution: 0.1 }
    }
}

/// POMDP baseline (MCTS with double progressive widening over beliefs) settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PomdpSettings {
    /// Simulations per planning call (the anytime search stops at this or the time limit).
    /// Default 4000.
    pub iterations: usize,
    /// Wall-clock budget per planning call, s. Default 10.
    pub time_limit: f64,
    /// Tree depth in steps; below it the roadmap's cost-to-go is the value. Default 40.
    pub depth: usize,
    /// UCB exploration constant, s (costs are seconds). Default 50.
    pub exploration: f64,
    /// Action widening: a belief node with N visits may try ⌈k·N^α⌉ actions. Defaults
    /// k = 2, α = 0.5.
    pub action_k: f64,
    pub action_alpha: f64,
    /// State widening of a Scan's outcomes: ⌈k·n^α⌉ sampled post-scan beliefs per Scan
    /// edge with n visits. Defaults k = 1, α = 0.3.
    pub state_k: f64,
    pub state_alpha: f64,
    /// Cell size of the cost-to-go roadmap from the goal, m. Default 0.1.
    pub roadmap_resolution: f64,
    /// Seed of the search's random numbers (scan outcomes, tie breaks). Default 0.
    pub seed: u64,
}

impl Default for PomdpSettings {
    fn default() -> Self {
        Self {
            iterations: 4000,
            time_limit: 10.0,
            depth: 40,
            exploration: 50.0,
            action_k: 2.0,
            action_alpha: 0.5,
            state_k: 1.0,
            state_alpha: 0.3,
            roadmap_resolution: 0.1,
            seed: 0,
        }
    }
}

/// All planning parameters. Defaults reproduce the paper's setting (Δc = 0.1, Move 0.5 s,
/// Scan 100 s) on its 10 m maps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Δc, collision-risk tolerance in (0, 1). Default 0.1.
    pub risk: f64,
    /// How Δc is split over obstacles and steps. Default `per-step` (the paper).
    pub risk_semantics: RiskSemantics,
    /// Under `episode` semantics, the measure of a plan's risk held to Δc. Default
    /// `probability` (per-step semantics ignores it).
    pub risk_measure: RiskMeasure,
    /// Number of MILP steps N. Default: automatic, `horizon_factor` × (shortest inflated
    /// grid path / step length) + `horizon_slack` steps, so detours and scans fit.
    pub horizon: Option<usize>,
    /// Multiplier on the shortest-path step count for the automatic horizon. Default 1.5.
    pub horizon_factor: f64,
    /// Extra steps (room for scans) in the automatic horizon. Default 6.
    pub horizon_slack: usize,
    /// Duration (and cost) of one Move step, s. Default 0.5.
    pub step_time: f64,
    /// Duration (and cost) of one Scan, s. Default 100.
    pub scan_time: f64,
    /// Speed limit (Euclidean norm), m/s. Default 1.0.
    pub max_speed: f64,
    /// Sides of the inscribed polygon that bounds the velocity's Euclidean norm. Default 16.
    pub speed_polygon_sides: usize,
    /// Goal set: mean within this L1 distance of the goal, m. Default 0.25.
    pub goal_tolerance: f64,
    /// Goal set: σ at most this, m (forces a final scan). Default 0.1.
    pub goal_sigma: f64,
    /// Obstacles are grown by this before planning (body half-width + tracking allowance),
    /// m. Default 0 (the paper's point mass).
    pub inflation: f64,
    /// Obstacles are grown by this instead of `inflation` where the plan's collision
    /// probability decides a touch (`predicted_risk`, and so the episode rule and the risk
    /// search under the probability measure): the body's own half-width, when `inflation`
    /// also holds an allowance for tracking that the probability should not count as
    /// obstacle. At most `inflation`. Default none (`inflation`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collision_inflation: Option<f64>,
    /// Uncertainty growth model. With `ground_rates` its σ_rate must be at least the
    /// largest of them: the MILP, which does not know its path in advance, uses it.
    pub uncertainty: UncertaintyModel,
    /// σ_rate by the ground under the robot (the base ground's and each terrain patch's):
    /// the plan's collision probability then grows σ by the ground each Move crosses.
    /// Default none (`uncertainty.sigma_rate` everywhere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_rates: Option<GroundRates>,
    /// σ along and across the direction of travel (`path_frame`): the plan's collision
    /// probability and the refinement then use the plan's directions; the MILP keeps the
    /// isotropic `uncertainty`. Default none (isotropic everywhere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path_frame: Option<PathFrameModel>,
    /// MILP solver settings.
    pub solver: SolverSettings,
    /// Two-stage baseline settings.
    pub two_stage: TwoStageSettings,
    /// POMDP baseline settings.
    pub pomdp: PomdpSettings,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            risk: 0.1,
            risk_semantics: RiskSemantics::PerStep,
            risk_measure: RiskMeasure::Probability,
            horizon: None,
            horizon_factor: 1.5,
            horizon_slack: 6,
            step_time: 0.5,
            scan_time: 100.0,
            max_speed: 1.0,
            speed_polygon_sides: 16,
            goal_tolerance: 0.25,
            goal_sigma: 0.1,
            inflation: 0.0,
            collision_inflation: None,
            uncertainty: UncertaintyModel::default(),
            ground_rates: None,
            path_frame: None,
            solver: SolverSettings::default(),
            two_stage: TwoStageSettings::default(),
            pomdp: PomdpSettings::default(),
        }
    }
}

impl PlannerConfig {
    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |field: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange { field, value, expected })
            }
        };
        let r = self.risk;
        range("risk", r, r > 0.0 && r < 1.0, "in (0, 1)")?;
        range(
            "horizon_factor",
            self.horizon_factor,
            self.horizon_factor >= 1.0,
            ">= 1",
        )?;
        range("step_time", self.step_time, self.step_time > 0.0, "> 0 s")?;
        range("scan_time", self.scan_time, self.scan_time >= 0.0, ">= 0 s")?;
        range("max_speed", self.max_speed, self.max_speed > 0.0, "> 0 m/s")?;
        let sides = self.speed_polygon_sides as f64;
        range("speed_polygon_sides", sides, self.speed_polygon_sides >= 4, ">= 4")?;
        range(
            "goal_tolerance",
            self.goal_tolerance,
            self.goal_tolerance > 0.0,
            "> 0 m",
        )?;
        range("goal_sigma", self.goal_sigma, self.goal_sigma > 0.0, "> 0 m")?;
        range("inflation", self.inflation, self.inflation >= 0.0, ">= 0 m")?;
        if let Some(c) = self.collision_inflation {
            range("collision_inflation", c, c >= 0.0 && c <= self.inflation, "in [0, inflation] m")?;
        }
        let u = self.uncertainty;
        range("uncertainty.sigma_scan", u.sigma_scan, u.sigma_scan >= 0.0, ">= 0 m")?;
        range("uncertainty.sigma_rate", u.sigma_rate, u.sigma_rate >= 0.0, ">= 0 m/s")?;
        range("uncertainty.sigma_start", u.sigma_start, u.sigma_start >= 0.0, ">= 0 m")?;
        if let Some(g) = &self.ground_rates {
            for (i, &r) in [g.base].iter().chain(&g.patches).enumerate() {
                if !(r.is_finite() && r >= 0.0) {
                    return Err(ConfigError::OutOfRange {
                        field: if i == 0 { "ground_rates.base" } else { "ground_rates.patches" },
                        value: r,
                        expected: ">= 0 m/s",
                    });
                }
            }
            if g.largest() > u.sigma_rate * (1.0 + 1e-12) {
                return Err(ConfigError::Inconsistent(format!(
                    "a ground's σ_rate ({}) exceeds uncertainty.sigma_rate ({}), which the MILP uses on every ground: it must be the largest",
                    g.largest(),
                    u.sigma_rate
                )));
            }
        }
        if let Some(p) = &self.path_frame {
            p.validate()?;
        }
        if u.sigma_scan > self.goal_sigma {
            return Err(ConfigError::Inconsistent(format!(
                "uncertainty.sigma_scan ({}) exceeds goal_sigma ({}): no scan can ever satisfy the goal set",
                u.sigma_scan, self.goal_sigma
            )));
        }
        let s = self.solver;
        range("solver.time_limit", s.time_limit, s.time_limit > 0.0, "> 0 s")?;
        range(
            "solver.mip_gap",
            s.mip_gap,
            (0.0..1.0).contains(&s.mip_gap),
            "in [0, 1)",
        )?;
        range("solver.threads", s.threads as f64, s.threads >= 1, ">= 1")?;
        range("solver.node_limit", s.node_limit as f64, s.node_limit >= 1, ">= 1")?;
        let g = self.two_stage.grid_resolution;
        range("two_stage.grid_resolution", g, g > 0.0, "> 0 m")?;
        let m = &self.pomdp;
        range("pomdp.iterations", m.iterations as f64, m.iterations >= 1, ">= 1")?;
        range("pomdp.time_limit", m.time_limit, m.time_limit > 0.0, "> 0 s")?;
        range("pomdp.depth", m.depth as f64, m.depth >= 1, ">= 1 step")?;
        range("pomdp.exploration", m.exploration, m.exploration >= 0.0, ">= 0 s")?;
        range("pomdp.action_k", m.action_k, m.action_k > 0.0, "> 0")?;
        range(
            "pomdp.action_alpha",
            m.action_alpha,
            (0.0..=1.0).contains(&m.action_alpha),
            "in [0, 1]",
        )?;
        range("pomdp.state_k", m.state_k, m.state_k > 0.0, "> 0")?;
        range(
            "pomdp.state_alpha",
            m.state_alpha,
            (0.0..=1.0).contains(&m.state_alpha),
            "in [0, 1]",
        )?;
        let rr = m.roadmap_resolution;
        range("pomdp.roadmap_resolution", rr, rr > 0.0, "> 0 m")?;
        if let Some(h) = self.horizon {
            range("horizon", h as f64, h >= 1, ">= 1 step")?;
        }
        Ok(())
    }

    /// Distance covered by one Move step at full speed, m.
    pub fn step_length(&self) -> f64 {
        self.max_speed * self.step_time
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        PlannerConfig::default().validate().unwrap();
    }

    #[test]
    fn risk_must_be_in_open_unit_interval() {
        for bad in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
            let c = PlannerConfig {
                risk: bad,
                ..Default::default()
            };
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("risk") && e.contains("(0, 1)"), "{e}");
        }
    }

    #[test]
    fn collision_inflation_must_be_within_the_inflation() {
        let mut c = PlannerConfig {
            inflation: 0.1,
            collision_inflation: Some(0.05),
            ..Default::default()
        };
        c.validate().unwrap();
        for bad in [0.2, -0.01, f64::NAN] {
            c.collision_inflation = Some(bad);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("collision_inflation"), "{e}");
        }
    }

    #[test]
    fn inconsistent_goal_sigma_is_rejected() {
        let mut c = PlannerConfig::default();
        c.uncertainty.sigma_scan = 0.5;
        assert!(matches!(c.validate(), Err(ConfigError::Inconsistent(_))));
    }
}
