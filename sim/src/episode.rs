//! One closed-loop episode: plan → verify → execute until a scan → re-plan from the new
//! belief (receding horizon), on any [`Plant`].

use bliss_planner::recovery::recovery_plan;
use bliss_planner::{
    plan_risk, verify_plan, Belief, Plan, PlanReport, PlanStatus, Planner, RefineSettings, RiskSearch, RiskSemantics,
    SolveStats, Step, Vec2, World,
};
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use bliss_planner::serde_float;

use crate::plant::{Collision, PhysicsStats, Plant, PlantError};
use crate::refinement::{refine_for, settings_for, RefineLog, RefineMode};

/// Episode limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeSettings {
    /// Planning calls before the episode is abandoned. Default 20.
    pub max_plans: usize,
    /// End the episode at the first collision. Default true.
    pub stop_on_collision: bool,
    /// Keep the per-step trace in the outcome. Default false.
    pub record_trace: bool,
    /// Recovery moves allowed per episode when no plan meets Δc. Default 5.
    pub max_recoveries: usize,
    /// A robot–obstacle distance at or below this is a collision, for every plant, m.
    /// Default 0: touching or penetrating (a near miss is not a collision; it shows in
    /// `min_clearance`).
    #[serde(default)]
    pub collision_distance: f64,
    /// Under `episode` risk semantics, what each re-plan may spend. Default `carried`.
    #[serde(default)]
    pub risk_budget: RiskBudget,
    /// Under `episode` semantics, the calls of the risk search after the uniform one
    /// (`bliss_planner::RiskSearch`): each plan spends its Δc where its steps are tight
    /// instead of splitting it evenly. 0: the uniform split only. Default 3.
    #[serde(default = "default_risk_search_steps")]
    pub risk_search_steps: usize,
    /// Refine every plan before it is sent (`bliss_planner::refine_plan`: exact speed,
    /// the plant's turning radius, the most clearance). Default auto: on for the full body,
    /// off for the point mass.
    #[serde(default)]
    pub refine: RefineMode,
    /// The refinement's turning radius, m, instead of the plant's. Default None.
    #[serde(default)]
    pub turning_radius: Option<f64>,
    /// Moves the refinement may add to a plan to round a corner. Default 4.
    #[serde(default = "default_max_added_moves")]
    pub max_added_moves: usize,
}

fn default_max_added_moves() -> usize {
    RefineSettings::default().max_added_moves
}

fn default_risk_search_steps() -> usize {
    RiskSearch::default().steps
}

/// How the risk tolerance Δc is shared between the plans of one episode under `episode`
/// semantics (per-step semantics bound each step on its own and are not affected).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RiskBudget {
    /// Each plan gets what the executed steps of the earlier plans left (Δc − spent) as
    /// the bound on its own total risk, so the union bound over every executed planned
    /// step and obstacle, and with it the episode's collision probability under the
    /// planner's model, stays ≤ Δc. A step spends its risk under its plan's model
    /// (`bliss_planner::plan_risk`: Φ(−κ*) per obstacle; a scan none). Recovery
    /// moves (made when no plan meets the budget, counted in `recoveries`) are outside
    /// the chance constraints and not charged: an episode with one is not covered.
    #[default]
    Carried,
    /// Every plan gets the whole Δc over its own horizon (the paper's receding horizon):
    /// the executed steps of all plans together can carry more than Δc.
    PerPlan,
}

/// A carried budget with less than this share of Δc left is spent. The call is still
/// made (with this share), because a robot already in the goal set needs no risk for the
/// empty plan; any other plan ends the episode as `PlannerFailed` with status
/// [`BUDGET_SPENT`], so the executed steps never spend more than Δc.
pub const MIN_BUDGET_SHARE: f64 = 1e-6;

/// The status of an episode whose carried risk budget ran out before the goal.
pub const BUDGET_SPENT: &str = "risk-budget-spent";

/// The world a planning call sees: `world` itself, or under carried `episode` budgets the
/// same world with Δc set to what the executed steps left; and whether that budget is
/// spent.
fn budget_world<'w>(world: &'w World, budget: RiskBudget, spent: f64) -> Result<(Cow<'w, World>, bool), String> {
    let cfg = &world.planner;
    if cfg.risk_semantics != RiskSemantics::Episode || budget == RiskBudget::PerPlan || spent <= 0.0 {
        return Ok((Cow::Borrowed(world), false));
    }
    let floor = cfg.risk * MIN_BUDGET_SHARE;
    let left = cfg.risk - spent;
    let w = world.with_risk(left.max(floor)).map_err(|e| e.to_string())?;
    Ok((Cow::Owned(w), left <= floor))
}

impl Default for EpisodeSettings {
    fn default() -> Self {
        Self {
            max_plans: 20,
            stop_on_collision: true,
            record_trace: false,
            max_recoveries: 5,
            collision_distance: 0.0,
            risk_budget: RiskBudget::Carried,
            risk_search_steps: default_risk_search_steps(),
            refine: RefineMode::Auto,
            turning_radius: None,
            max_added_moves: default_max_added_moves(),
        }
    }
}

/// How an episode ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "end", rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// The estimate reached the goal set and the plan is done.
    Reached,
    /// Stopped at a collision (with `stop_on_collision`).
    Collided,
    /// A planning call returned no plan.
    PlannerFailed { status: String },
    /// The verifier rejected a plan; it was not executed.
    PlanRejected { violations: Vec<String> },
    /// Too many planning calls.
    PlanLimit,
    /// The physics went unstable (NaN, explosion, sinking): the episode is void.
    Unstable { message: String },
    /// The planner or the plant failed.
    Error { message: String },
    /// Stopped by an interrupt (SIGINT, SIGTERM) before it ended; a batch does not record
    /// it, and `--resume` runs it again.
    Interrupted,
}

/// Adds a step's contacts and clearance to the outcome; true when the episode must end at
/// this collision (`stop_on_collision`), with its end set.
fn take_contacts(out: &mut RunOutcome, collisions: Vec<Collision>, clearance: f64, settings: &EpisodeSettings) -> bool {
    out.min_clearance = out.min_clearance.min(clearance);
    let hit = !collisions.is_empty();
    out.collisions.extend(collisions);
    if hit && settings.stop_on_collision {
        out.end = EpisodeEnd::Collided;
        return true;
    }
    false
}

fn plant_failed(e: PlantError) -> EpisodeEnd {
    match e {
        PlantError::Unstable { .. } => EpisodeEnd::Unstable { message: e.to_string() },
        other => EpisodeEnd::Error {
            message: other.to_string(),
        },
    }
}

/// One sample of the trace (after each step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Episode time, s.
    #[serde(with = "serde_float")]
    pub time: f64,
    pub truth: Vec2,
    pub estimate: Vec2,
    /// Planner's σ at this point, m.
    #[serde(with = "serde_float")]
    pub sigma: f64,
    pub scan: bool,
}

/// Everything measured in one episode. Serialised losslessly (NaN and ∞ included), so a
/// results file reads back bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    pub seed: u64,
    pub end: EpisodeEnd,
    /// Reached the goal with no collision.
    pub success: bool,
    pub collisions: Vec<Collision>,
    /// Execution time: moves × step time + scans × scan time, s.
    #[serde(with = "serde_float")]
    pub execution_time: f64,
    /// Total planning wall time (including verification), s.
    #[serde(with = "serde_float")]
    pub compute_time: f64,
    pub moves: usize,
    pub scans: usize,
    pub plans: usize,
    /// Recovery moves made because no plan met Δc from the belief.
    pub recoveries: usize,
    /// Largest ‖truth − estimate‖ seen, m.
    #[serde(with = "serde_float")]
    pub max_drift: f64,
    /// ‖truth − goal‖ at the end, m.
    #[serde(with = "serde_float")]
    pub final_goal_error: f64,
    /// Smallest verifier margin over the executed plans, m.
    #[serde(with = "serde_float")]
    pub min_plan_margin: f64,
    /// Smallest true distance between the robot's body and an obstacle over the executed
    /// moves, m (∞ without obstacles).
    #[serde(with = "serde_float")]
    pub min_clearance: f64,
    /// Largest distance between the estimate and the planned path over the executed
    /// moves (the tracking controller's cross-track error), m: 0 for the point mass; NaN
    /// in records older than it.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub max_tracking_error: f64,
    /// The union bound on the episode's collision probability under the planner's model:
    /// the sum over the executed planned steps of their risk under their plan's model
    /// (`bliss_planner::plan_risk`; recovery moves are not charged). Under `episode`
    /// semantics with carried budgets it is at most Δc; under per-step semantics each
    /// step is held to Δc on its own. Records written before the risk search charged
    /// δ × obstacles per step (scans included); NaN in records older than that.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub risk_spent: f64,
    /// Physics speed (full-body plant only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<PhysicsStats>,
    /// One entry per planning call.
    pub plan_log: Vec<PlanLogEntry>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TracePoint>,
}

fn not_recorded() -> f64 {
    f64::NAN
}

impl RunOutcome {
    /// Sets every wall-clock measurement to 0 (planning time, per-call solve time, physics
    /// wall time): what is left depends only on the inputs and the seed.
    pub fn strip_timing(&mut self) {
        self.compute_time = 0.0;
        for p in &mut self.plan_log {
            p.stats.wall_time = 0.0;
        }
        if let Some(p) = &mut self.physics {
            p.wall_time = 0.0;
        }
    }
}

/// What one planning call returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanLogEntry {
    pub status: String,
    pub stats: SolveStats,
    /// Objective of the returned plan (NaN without one), s.
    #[serde(with = "serde_float")]
    pub objective: f64,
    pub moves: usize,
    pub scans: usize,
    /// The plan's collision risk under the planner's model (`plan_risk`; NaN without a
    /// plan or in records older than it).
    #[serde(with = "serde_float", default = "not_recorded")]
    pub risk: f64,
    /// Planner calls of the risk search behind this plan (1: no search).
    #[serde(default = "one")]
    pub search_calls: usize,
    /// The plan was planned with every (step, obstacle) pair at this multiple of the uniform
    /// split's δ (1: the uniform split).
    #[serde(with = "serde_float", default = "one_f64")]
    pub risk_scale: f64,
    /// What the refinement did to the plan (None: not refined). The entry's moves, scans,
    /// objective and risk are those of the plan sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<RefineLog>,
}

fn one() -> usize {
    1
}

fn one_f64() -> f64 {
    1.0
}

impl PlanLogEntry {
    /// The entry of one planning call's report in `world`, after `calls` calls of the risk
    /// search that chose `scale`.
    fn of(report: &PlanReport, world: &World, calls: usize, scale: f64) -> Self {
        Self {
            status: report.status.label().to_string(),
            stats: report.stats,
            objective: report.plan.as_ref().map_or(f64::NAN, |p| p.objective),
            moves: report.plan.as_ref().map_or(0, |p| p.moves()),
            scans: report.plan.as_ref().map_or(0, |p| p.scans()),
            risk: report.plan.as_ref().map_or(f64::NAN, |p| plan_risk(world, p).total),
            search_calls: calls,
            risk_scale: scale,
            refine: None,
        }
    }
}

/// Runs one episode of `planner` on `plant` in `world` with noise seed `seed`.
pub fn run_episode(
    world: &World,
    planner: &dyn Planner,
    plant: &mut dyn Plant,
    seed: u64,
    settings: &EpisodeSettings,
) -> RunOutcome {
    run_episode_until(world, planner, plant, seed, settings, &AtomicBool::new(false))
}

/// [`run_episode`] that ends early, as [`EpisodeEnd::Interrupted`], once `stop` is set
/// (checked before every planning call and every step; a planning call in progress is
/// finished first). The plant is left as it was, so a log it writes can be finalised.
pub fn run_episode_until(
    world: &World,
    planner: &dyn Planner,
    plant: &mut dyn Plant,
    seed: u64,
    settings: &EpisodeSettings,
    stop: &AtomicBool,
) -> RunOutcome {
    let stopped = || stop.load(Ordering::Relaxed);
    let cfg = &world.planner;
    plant.set_collision_distance(settings.collision_distance);
    let reset = plant.reset(world, seed);
    let mut out = RunOutcome {
        seed,
        end: EpisodeEnd::PlanLimit,
        success: false,
        collisions: Vec::new(),
        execution_time: 0.0,
        compute_time: 0.0,
        moves: 0,
        scans: 0,
        plans: 0,
        recoveries: 0,
        max_drift: 0.0,
        final_goal_error: f64::NAN,
        min_plan_margin: f64::INFINITY,
        min_clearance: f64::INFINITY,
        max_tracking_error: 0.0,
        risk_spent: 0.0,
        physics: None,
        plan_log: Vec::new(),
        trace: Vec::new(),
    };
    if let Err(e) = reset {
        out.end = plant_failed(e);
        return out;
    }
    let refine = settings_for(
        settings.refine,
        settings.turning_radius,
        settings.max_added_moves,
        plant,
    );
    let mut belief = Belief::scanned_at(plant.estimate());
    let mut time = 0.0;
    let record = |out: &mut RunOutcome, plant: &dyn Plant, time: f64, sigma: f64, scan: bool| {
        out.max_drift = out.max_drift.max((plant.truth() - plant.estimate()).norm());
        if settings.record_trace {
            out.trace.push(TracePoint {
                time,
                truth: plant.truth(),
                estimate: plant.estimate(),
                sigma,
                scan,
            });
        }
    };
    record(&mut out, plant, time, cfg.uncertainty.sigma(0.0), true);

    // The plan whose scan the robot just made (the next call re-plans from its fix).
    let mut previous: Option<Plan> = None;
    'episode: while out.plans < settings.max_plans {
        if stopped() {
            out.end = EpisodeEnd::Interrupted;
            break;
        }
        out.plans += 1;
        let t0 = std::time::Instant::now();
        let (call_world, budget_spent) = match budget_world(world, settings.risk_budget, out.risk_spent) {
            Ok(w) => w,
            Err(message) => {
                out.end = EpisodeEnd::Error { message };
                break;
            }
        };
        let world: &World = &call_world;
        // After a scan the rest of the plan being executed is a warm start.
        let search = RiskSearch {
            steps: settings.risk_search_steps,
        };
        let searched = match search.plan(planner, world, &belief, previous.take().as_ref()) {
            Ok(r) => r,
            Err(e) => {
                out.end = EpisodeEnd::Error { message: e.to_string() };
                break;
            }
        };
        let (mut report, search_calls, risk_scale, kappa) =
            (searched.report, searched.calls, searched.scale, searched.kappa);
        // A call answered from a batch's plan cache took its original wall time for the
        // robot: CT counts that, not the copy's (zero for a call computed here).
        out.compute_time += (report.stats.wall_time - t0.elapsed().as_secs_f64()).max(0.0);
        // A spent budget allows only the empty plan (already in the goal set): no
        // recovery move, whatever the call returned.
        let at_goal = report.status.has_plan() && report.plan.as_ref().is_some_and(|p| p.steps.is_empty());
        if budget_spent && !at_goal {
            out.plan_log
                .push(PlanLogEntry::of(&report, world, search_calls, risk_scale));
            out.compute_time += t0.elapsed().as_secs_f64();
            out.end = EpisodeEnd::PlannerFailed {
                status: BUDGET_SPENT.to_string(),
            };
            break;
        }
        // No plan meets Δc from here (e.g. a scan fix right at a wall): back away, re-plan.
        let recovering = matches!(report.status, PlanStatus::Infeasible | PlanStatus::NoSolution)
            && out.recoveries < settings.max_recoveries;
        if recovering {
            if let Some(p) = recovery_plan(world, &belief) {
                report.status = PlanStatus::Recovery;
                report.plan = Some(p);
            }
        }
        // The planner's plan, refined for the body (a recovery move is not).
        let mut refined = None;
        if let (Some(r), Some(plan)) = (&refine, report.plan.as_mut().filter(|_| report.status.has_plan())) {
            if report.status != PlanStatus::Recovery && plan.moves() > 0 {
                let (sent, log) = refine_for(world, plan, kappa, plant, r);
                *plan = sent;
                refined = Some(log);
            }
        }
        out.plan_log.push(PlanLogEntry {
            refine: refined,
            ..PlanLogEntry::of(&report, world, search_calls, risk_scale)
        });
        if report.status == PlanStatus::Recovery {
            let Some(Step::Move { to, .. }) = report.plan.as_ref().map(|p| p.steps[0]) else {
                unreachable!("a recovery plan is one move");
            };
            out.compute_time += t0.elapsed().as_secs_f64();
            out.recoveries += 1;
            let r = match plant.execute_move(to, cfg.step_time) {
                Ok(r) => r,
                Err(e) => {
                    out.end = plant_failed(e);
                    break;
                }
            };
            time += cfg.step_time;
            out.moves += 1;
            out.execution_time += cfg.step_time;
            out.max_tracking_error = out.max_tracking_error.max(r.tracking_error);
            belief = Belief {
                position: to,
                time_since_scan: belief.time_since_scan + cfg.step_time,
            };
            record(
                &mut out,
                plant,
                time,
                cfg.uncertainty.sigma(belief.time_since_scan),
                false,
            );
            if take_contacts(&mut out, r.collisions, r.min_clearance, settings) {
                break;
            }
            continue;
        }
        let Some(plan) = report.plan.filter(|_| report.status.has_plan()) else {
            out.compute_time += t0.elapsed().as_secs_f64();
            out.end = EpisodeEnd::PlannerFailed {
                status: report.status.label().to_string(),
            };
            break;
        };
        let check = verify_plan(world, &plan);
        out.compute_time += t0.elapsed().as_secs_f64();
        if !check.is_valid() {
            out.end = EpisodeEnd::PlanRejected {
                violations: check.violations.iter().map(|v| v.to_string()).collect(),
            };
            break;
        }
        out.min_plan_margin = out.min_plan_margin.min(check.min_margin);
        if plan.steps.is_empty() {
            out.end = EpisodeEnd::Reached;
            break;
        }
        plant.observe_plan(&plan, world);
        // What each step spends: its risk under the plan's model, as verified.
        let step_risks = check.risk.per_step;
        let mut t_blind = belief.time_since_scan;
        for (step, &step_risk) in plan.steps.iter().zip(&step_risks) {
            if stopped() {
                out.end = EpisodeEnd::Interrupted;
                break 'episode;
            }
            match *step {
                Step::Move { to, .. } => {
                    let r = match plant.execute_move(to, cfg.step_time) {
                        Ok(r) => r,
                        Err(e) => {
                            out.end = plant_failed(e);
                            break 'episode;
                        }
                    };
                    time += cfg.step_time;
                    t_blind += cfg.step_time;
                    out.risk_spent += step_risk;
                    out.moves += 1;
                    out.max_tracking_error = out.max_tracking_error.max(r.tracking_error);
                    out.execution_time += cfg.step_time;
                    record(&mut out, plant, time, cfg.uncertainty.sigma(t_blind), false);
                    if take_contacts(&mut out, r.collisions, r.min_clearance, settings) {
                        break 'episode;
                    }
                }
                Step::Scan => {
                    let scan = match plant.execute_scan(cfg.scan_time) {
                        Ok(m) => m,
                        Err(e) => {
                            out.end = plant_failed(e);
                            break 'episode;
                        }
                    };
                    time += cfg.scan_time;
                    out.risk_spent += step_risk;
                    out.scans += 1;
                    out.execution_time += cfg.scan_time;
                    belief = Belief::scanned_at(scan.measured);
                    record(&mut out, plant, time, cfg.uncertainty.sigma(0.0), true);
                    // Contacts while scanning count like a Move's (the final scan's too).
                    if take_contacts(&mut out, scan.collisions, scan.min_clearance, settings) {
                        break 'episode;
                    }
                    // Receding horizon: re-plan from the new belief.
                    previous = Some(plan.clone());
                    continue 'episode;
                }
            }
        }
        // The plan ran to its end without a further scan: the estimate is in the goal set.
        out.end = EpisodeEnd::Reached;
        break;
    }
    out.final_goal_error = (plant.truth() - world.goal).norm();
    out.physics = plant.physics_stats();
    out.success = out.end == EpisodeEnd::Reached && out.collisions.is_empty();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Collision, MoveResult, ScanResult};
    use bliss_planner::{Plan, PlanReport, PlannerError, RefineStatus};

    /// Goes straight to the goal set, scans there (the final scan), then is done.
    struct FinalScan;

    impl Planner for FinalScan {
        fn name(&self) -> &'static str {
            "final-scan"
        }
        fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
            let cfg = &world.planner;
            let steps = if belief.time_since_scan == 0.0 && (belief.position - world.goal).norm() < 1e-9 {
                Vec::new()
            } else {
                vec![
                    Step::Move {
                        to: world.goal,
                        sigma: cfg.uncertainty.sigma(cfg.step_time),
                    },
                    Step::Scan,
                ]
            };
            Ok(PlanReport {
                status: PlanStatus::Feasible,
                plan: Some(Plan {
                    start: *belief,
                    steps,
                    horizon: 2,
                    objective: 0.0,
                }),
                stats: SolveStats::default(),
            })
        }
    }

    /// Exact, and touches an obstacle while it scans.
    struct TouchesWhileScanning {
        at: Vec2,
    }

    impl Plant for TouchesWhileScanning {
        fn name(&self) -> &'static str {
            "toucher"
        }
        fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
            self.at = world.start;
            Ok(())
        }
        fn set_collision_distance(&mut self, _distance: f64) {}
        fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
            self.at = to;
            Ok(MoveResult::default())
        }
        fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
            Ok(ScanResult {
                measured: self.at,
                collisions: vec![Collision {
                    time: 1.0,
                    link: "head".into(),
                    obstacle: "rock".into(),
                    point: self.at,
                }],
                min_clearance: 0.0,
            })
        }
        fn estimate(&self) -> Vec2 {
            self.at
        }
        fn truth(&self) -> Vec2 {
            self.at
        }
    }

    /// Stands at the goal: each call plans `moves[i]` zero-length moves and a scan with
    /// risk horizon `horizons[i]`, records the Δc its world had and the plan, and after
    /// the script returns the empty plan.
    struct Scripted {
        moves: Vec<usize>,
        horizons: Vec<usize>,
        seen: std::sync::Mutex<Vec<(f64, Plan)>>,
    }

    impl Planner for Scripted {
        fn name(&self) -> &'static str {
            "scripted"
        }
        fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
            let cfg = &world.planner;
            let mut seen = self.seen.lock().unwrap();
            let call = seen.len();
            let (steps, horizon) = match (self.moves.get(call), self.horizons.get(call)) {
                (Some(&k), Some(&h)) => {
                    let mut steps: Vec<Step> = (1..=k)
                        .map(|j| Step::Move {
                            to: belief.position,
                            sigma: cfg.uncertainty.sigma(belief.time_since_scan + j as f64 * cfg.step_time),
                        })
                        .collect();
                    steps.push(Step::Scan);
                    (steps, h)
                }
                _ => (Vec::new(), 1),
            };
            let plan = Plan {
                start: *belief,
                steps,
                horizon,
                objective: 0.0,
            };
            seen.push((cfg.risk, plan.clone()));
            Ok(PlanReport {
                status: PlanStatus::Feasible,
                plan: Some(plan),
                stats: SolveStats::default(),
            })
        }
    }

    /// Moves exactly as told, sees exactly where it is.
    struct Exact(Vec2);

    impl Plant for Exact {
        fn name(&self) -> &'static str {
            "exact"
        }
        fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
            self.0 = world.start;
            Ok(())
        }
        fn set_collision_distance(&mut self, _distance: f64) {}
        fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
            self.0 = to;
            Ok(MoveResult::default())
        }
        fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
            Ok(ScanResult {
                measured: self.0,
                collisions: Vec::new(),
                min_clearance: f64::INFINITY,
            })
        }
        fn estimate(&self) -> Vec2 {
            self.0
        }
        fn truth(&self) -> Vec2 {
            self.0
        }
    }

    /// Start and goal at (0.1, 0); `obstacles` blocks to the east, the nearest 0.4 m away,
    /// so a robot standing at the goal takes a risk that grows with its blind time.
    fn budget_world(risk: f64, semantics: &str, obstacles: usize) -> World {
        let mut text = format!(
            "name='t'\nstart=[0.1,0.0]\ngoal=[0.1,0.0]\nbounds={{min=[-1.0,-1.0],max=[20.0,20.0]}}\n[planner]\nrisk={risk}\nrisk_semantics='{semantics}'\n"
        );
        for i in 0..obstacles {
            let x = 0.5 + 0.3 * i as f64;
            text.push_str(&format!(
                "[[obstacles]]\nname='o{i}'\nvertices=[[{x},-1.0],[{},-1.0],[{},1.0],[{x},1.0]]\n",
                x + 0.2,
                x + 0.2
            ));
        }
        World::from_toml_str(&text, "t").unwrap()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Under episode semantics with carried budgets, call i sees Δc minus what the
        /// executed steps of calls 0..i spent (each its risk under its plan's model,
        /// `plan_risk`), a plan over what is left is rejected, and the episode never spends
        /// more than Δc. With per-plan budgets every call sees the whole Δc; per-step
        /// semantics are not touched.
        #[test]
        fn the_episode_budget_carries_what_executed_steps_spent(
            script in proptest::collection::vec((0usize..12, 0usize..30), 1..6),
            risk in 0.01f64..0.5,
            obstacles in 0usize..4,
        ) {
            let moves: Vec<usize> = script.iter().map(|s| s.0).collect();
            // A plan's horizon holds its steps (moves + the scan) and maybe more.
            let horizons: Vec<usize> = script.iter().map(|s| s.0 + 1 + s.1).collect();
            for (semantics, budget) in [("episode", RiskBudget::Carried), ("episode", RiskBudget::PerPlan), ("per-step", RiskBudget::Carried)] {
                let w = budget_world(risk, semantics, obstacles);
                let planner = Scripted { moves: moves.clone(), horizons: horizons.clone(), seen: Default::default() };
                // The scripted planner ignores Δc: no search, one call per plan.
                let settings = EpisodeSettings { risk_budget: budget, risk_search_steps: 0, ..Default::default() };
                let r = run_episode(&w, &planner, &mut Exact(Vec2::new(0.1, 0.0)), 1, &settings);
                let carried = semantics == "episode" && budget == RiskBudget::Carried;
                let seen = planner.seen.lock().unwrap().clone();
                let mut spent = 0.0;
                let mut ended = None;
                for (i, (call_risk, plan)) in seen.iter().enumerate() {
                    let left = risk - spent;
                    let expected = if carried { left.max(risk * MIN_BUDGET_SHARE) } else { risk };
                    proptest::prop_assert!((call_risk - expected).abs() <= 1e-12, "call {}: Δc {} expected {}", i, call_risk, expected);
                    if i >= moves.len() {
                        break;
                    }
                    if carried && spent > 0.0 && left <= risk * MIN_BUDGET_SHARE {
                        // Spent, and this call's plan has steps: the episode ends unexecuted.
                        ended = Some(EpisodeEnd::PlannerFailed { status: BUDGET_SPENT.to_string() });
                        break;
                    }
                    let call_world = w.with_risk(*call_risk).unwrap();
                    let check = verify_plan(&call_world, plan);
                    if !check.is_valid() {
                        ended = Some(EpisodeEnd::PlanRejected { violations: check.violations.iter().map(|v| v.to_string()).collect() });
                        break;
                    }
                    spent += plan_risk(&w, plan).total;
                }
                match ended {
                    Some(end) => {
                        proptest::prop_assert_eq!(&r.end, &end);
                    }
                    None => {
                        proptest::prop_assert_eq!(&r.end, &EpisodeEnd::Reached);
                        proptest::prop_assert_eq!(seen.len(), moves.len() + 1);
                    }
                }
                proptest::prop_assert!((r.risk_spent - spent).abs() <= 1e-12, "spent {} expected {}", r.risk_spent, spent);
                if carried {
                    proptest::prop_assert!(r.risk_spent <= risk * (1.0 + 1e-12), "spent {} of Δc {}", r.risk_spent, risk);
                }
            }
        }
    }

    /// A budget spent by the first plan (one move beside a wall that takes all of Δc but
    /// 1e-7 of it): the second call's Infeasible ends the episode as risk-budget-spent, with
    /// no uncharged recovery move; with per-plan budgets the same call gets the whole Δc and
    /// recovers.
    #[test]
    fn a_spent_budget_ends_the_episode_without_recovery_moves() {
        struct SpendsAllThenInfeasible(std::sync::Mutex<usize>);
        impl Planner for SpendsAllThenInfeasible {
            fn name(&self) -> &'static str {
                "spends-all"
            }
            fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
                let mut calls = self.0.lock().unwrap();
                *calls += 1;
                let cfg = &world.planner;
                if *calls == 1 {
                    let steps = vec![
                        Step::Move {
                            to: belief.position,
                            sigma: cfg.uncertainty.sigma(cfg.step_time),
                        },
                        Step::Scan,
                    ];
                    return Ok(PlanReport {
                        status: PlanStatus::Feasible,
                        plan: Some(Plan {
                            start: *belief,
                            steps,
                            horizon: 2,
                            objective: 0.0,
                        }),
                        stats: SolveStats::default(),
                    });
                }
                Ok(PlanReport {
                    status: PlanStatus::Infeasible,
                    plan: None,
                    stats: SolveStats::default(),
                })
            }
        }
        let sigma = bliss_planner::UncertaintyModel::default().sigma(0.5);
        let taken = 0.1 * (1.0 - 1e-7);
        let wall = sigma * bliss_planner::risk::normal_quantile(1.0 - taken) - bliss_planner::verify::VERIFY_TOL;
        let w = World::from_toml_str(
            &format!(
                "name='t'\nstart=[0.0,0.0]\ngoal=[0.0,0.0]\nbounds={{min=[-1.0,-1.0],max=[2.0,1.0]}}\n\
                 [planner]\nrisk=0.1\nrisk_semantics='episode'\n\
                 [[obstacles]]\nname='wall'\nvertices=[[{wall},-1.0],[1.5,-1.0],[1.5,1.0],[{wall},1.0]]\n"
            ),
            "t",
        )
        .unwrap();
        let planner = SpendsAllThenInfeasible(Default::default());
        let r = run_episode(&w, &planner, &mut Exact(Vec2::ZERO), 1, &EpisodeSettings::default());
        assert_eq!(
            r.end,
            EpisodeEnd::PlannerFailed {
                status: BUDGET_SPENT.to_string()
            }
        );
        assert_eq!((r.recoveries, r.plans), (0, 2));
        assert!((r.risk_spent - taken).abs() < 1e-9, "{}", r.risk_spent);
        let per_plan = EpisodeSettings {
            risk_budget: RiskBudget::PerPlan,
            max_plans: 3,
            ..Default::default()
        };
        let planner = SpendsAllThenInfeasible(Default::default());
        let r = run_episode(&w, &planner, &mut Exact(Vec2::ZERO), 1, &per_plan);
        assert!(r.recoveries > 0, "per-plan budgets recover: {r:?}");
    }

    /// Episodes use the risk search: on a wall gap that the uniform split can only pass
    /// after a scan, the searched episode is faster, spends at most Δc and logs its calls.
    #[test]
    fn episodes_spend_their_budget_where_the_plan_is_tight() {
        let w = World::from_toml_str(
            "name='gap'\nstart=[0.0,0.0]\ngoal=[6.0,0.0]\nbounds={min=[-1.0,-3.0],max=[7.0,3.0]}\n\
             [planner]\nrisk=0.05\nrisk_semantics='episode'\nuncertainty={sigma_scan=0.02,sigma_rate=0.03}\n\
             [[obstacles]]\nname='south'\nvertices=[[3.0,-3.0],[3.4,-3.0],[3.4,-0.35],[3.0,-0.35]]\n\
             [[obstacles]]\nname='north'\nvertices=[[3.0,0.35],[3.4,0.35],[3.4,3.0],[3.0,3.0]]\n",
            "gap",
        )
        .unwrap();
        let run = |steps: usize| {
            let settings = EpisodeSettings {
                risk_search_steps: steps,
                ..Default::default()
            };
            run_episode(&w, &bliss_planner::MilpPlanner, &mut Exact(w.start), 1, &settings)
        };
        let (uniform, searched) = (run(0), run(3));
        assert_eq!(
            (&uniform.end, &searched.end),
            (&EpisodeEnd::Reached, &EpisodeEnd::Reached)
        );
        assert!(
            searched.execution_time < uniform.execution_time,
            "{} vs {}",
            searched.execution_time,
            uniform.execution_time
        );
        assert!(
            searched.risk_spent <= 0.05 * (1.0 + 1e-12) && searched.risk_spent > uniform.risk_spent,
            "{} vs {}",
            searched.risk_spent,
            uniform.risk_spent
        );
        assert_eq!(searched.plan_log[0].search_calls, 4);
        assert!(searched.plan_log[0].risk_scale > 1.0 && uniform.plan_log[0].risk_scale == 1.0);
    }

    #[test]
    fn contacts_during_the_final_scan_are_counted() {
        let w = World::from_toml_str(
            "name='t'\nstart=[0.0,0.0]\ngoal=[0.3,0.0]\nbounds={min=[-1.0,-1.0],max=[1.0,1.0]}\n",
            "t",
        )
        .unwrap();
        let mut plant = TouchesWhileScanning { at: Vec2::ZERO };
        let settings = EpisodeSettings {
            stop_on_collision: false,
            ..Default::default()
        };
        let r = run_episode(&w, &FinalScan, &mut plant, 1, &settings);
        assert_eq!(r.scans, 1);
        assert_eq!(r.collisions.len(), 1, "the final scan's contact was lost: {r:?}");
        assert!(!r.success && r.min_clearance == 0.0);
        let stop = run_episode(&w, &FinalScan, &mut plant, 1, &EpisodeSettings::default());
        assert_eq!(stop.end, EpisodeEnd::Collided);
    }

    /// Moves exactly as told like [`Exact`], with a body that turns no tighter than
    /// `radius` and lies along `heading` at the start; records where it was sent.
    struct Bendy {
        at: Vec2,
        radius: f64,
        heading: f64,
        sent: Vec<Vec2>,
    }

    impl Plant for Bendy {
        fn name(&self) -> &'static str {
            "bendy"
        }
        fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
            self.at = world.start;
            self.sent.clear();
            Ok(())
        }
        fn set_collision_distance(&mut self, _distance: f64) {}
        fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
            self.at = to;
            self.sent.push(to);
            Ok(MoveResult::default())
        }
        fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
            Ok(ScanResult {
                measured: self.at,
                collisions: Vec::new(),
                min_clearance: f64::INFINITY,
            })
        }
        fn estimate(&self) -> Vec2 {
            self.at
        }
        fn truth(&self) -> Vec2 {
            self.at
        }
        fn heading(&self) -> Option<f64> {
            Some(self.heading)
        }
        fn turning_radius(&self) -> Option<f64> {
            Some(self.radius)
        }
    }

    #[test]
    fn plans_are_refined_to_the_turning_radius_of_a_plant_that_has_one() {
        let w = World::from_toml_str(
            "name='t'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n\
             [[obstacles]]\nname='block'\nvertices=[[3.5,3.5],[6.5,3.5],[6.5,6.5],[3.5,6.5]]\n",
            "t",
        )
        .unwrap();
        let step = w.planner.step_length();
        let (radius, heading) = (1.2 * step, -2.0);
        let mut bendy = Bendy {
            at: Vec2::ZERO,
            radius,
            heading,
            sent: Vec::new(),
        };
        let milp = bliss_planner::MilpPlanner;
        let refined = run_episode(&w, &milp, &mut bendy, 1, &EpisodeSettings::default());
        assert_eq!(refined.end, EpisodeEnd::Reached, "{refined:?}");
        let log = refined.plan_log[0].refine.as_ref().expect("the first plan was refined");
        assert_eq!((log.status, log.turning_radius), (RefineStatus::Refined, Some(radius)));
        assert!(log.added_moves > 0, "turning round from the heading takes extra moves");
        // What the body was sent bends within the limit, from its heading on.
        let mut path = vec![w.start - Vec2::new(heading.cos(), heading.sin()) * step, w.start];
        path.extend(bendy.sent.iter().copied());
        path.dedup();
        let limit = step * step / radius;
        let bend = path
            .windows(3)
            .map(|p| (p[2] - p[1] * 2.0 + p[0]).norm())
            .fold(0.0, f64::max);
        assert!(bend <= limit * (1.0 + 1e-6), "a bend of {bend} m against {limit} m");
        let sent_refined = bendy.sent.clone();
        // Off, or a plant without a turning radius under auto: the planner's plans as they are.
        let off = EpisodeSettings {
            refine: RefineMode::Off,
            ..Default::default()
        };
        let planned = run_episode(&w, &milp, &mut bendy, 1, &off);
        assert!(planned.plan_log.iter().all(|e| e.refine.is_none()));
        assert_ne!(bendy.sent, sent_refined);
        let mut exact = Exact(Vec2::ZERO);
        let point = run_episode(&w, &milp, &mut exact, 1, &EpisodeSettings::default());
        assert!(point.plan_log.iter().all(|e| e.refine.is_none()));
        assert_eq!(point.execution_time, planned.execution_time);
        assert_eq!(
            refined.execution_time,
            planned.execution_time + log.added_moves as f64 * w.planner.step_time,
            "only the added moves cost time"
        );
    }
}
