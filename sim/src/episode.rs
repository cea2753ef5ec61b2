//! One closed-loop episode: plan → verify → execute until a scan → re-plan from the new
//! belief (receding horizon), on any [`Plant`].

use bliss_planner::recovery::recovery_plan;
use bliss_planner::{verify_plan, Belief, Plan, PlanStatus, Planner, SolveStats, Step, Vec2, World};
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use bliss_planner::serde_float;

use crate::plant::{Collision, PhysicsStats, Plant, PlantError};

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
}

impl Default for EpisodeSettings {
    fn default() -> Self {
        Self {
            max_plans: 20,
            stop_on_collision: true,
            record_trace: false,
            max_recoveries: 5,
            collision_distance: 0.0,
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
    /// Physics speed (full-body plant only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<PhysicsStats>,
    /// One entry per planning call.
    pub plan_log: Vec<PlanLogEntry>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TracePoint>,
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
        physics: None,
        plan_log: Vec::new(),
        trace: Vec::new(),
    };
    if let Err(e) = reset {
        out.end = plant_failed(e);
        return out;
    }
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
        // After a scan the rest of the plan being executed is a warm start.
        let replanned = match previous.take() {
            Some(p) => planner.replan(world, &belief, &p),
            None => planner.plan(world, &belief),
        };
        let mut report = match replanned {
            Ok(r) => r,
            Err(e) => {
                out.end = EpisodeEnd::Error { message: e.to_string() };
                break;
            }
        };
        // A call answered from a batch's plan cache took its original wall time for the
        // robot: CT counts that, not the copy's (zero for a call computed here).
        out.compute_time += (report.stats.wall_time - t0.elapsed().as_secs_f64()).max(0.0);
        // No plan meets Δc from here (e.g. a scan fix right at a wall): back away, re-plan.
        let recovering = matches!(report.status, PlanStatus::Infeasible | PlanStatus::NoSolution)
            && out.recoveries < settings.max_recoveries;
        if recovering {
            if let Some(p) = recovery_plan(world, &belief) {
                report.status = PlanStatus::Recovery;
                report.plan = Some(p);
            }
        }
        out.plan_log.push(PlanLogEntry {
            status: report.status.label().to_string(),
            stats: report.stats,
            objective: report.plan.as_ref().map_or(f64::NAN, |p| p.objective),
            moves: report.plan.as_ref().map_or(0, |p| p.moves()),
            scans: report.plan.as_ref().map_or(0, |p| p.scans()),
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
            belief = Belief {
                position: to,
                time_since_scan: belief.time_since_scan + cfg.step_time,
            };
            record(&mut out, plant, time, cfg.uncertainty.sigma(belief.time_since_scan), false);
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
        let mut t_blind = belief.time_since_scan;
        for step in &plan.steps {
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
                    out.moves += 1;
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
    use bliss_planner::{Plan, PlanReport, PlannerError};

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
}
