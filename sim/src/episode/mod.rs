//! One closed-loop episode: plan → verify → execute until a scan → re-plan from the new
//! belief (receding horizon), on any [`Plant`].

pub mod outcome;
pub mod recording;
pub mod refinement;
pub mod settings;

pub use outcome::{BodyOutline, EpisodeEnd, PlanLogEntry, RunOutcome, ScanCorrection, TracePoint, OUTLINE_INTERVAL};
pub use settings::{EpisodeSettings, RiskBudget, BUDGET_SPENT, MIN_BUDGET_SHARE};

use bliss_planner::recovery::recovery_plan;
use bliss_planner::{
    predicted_risk, verify_plan, Belief, Plan, PlanStatus, Planner, RiskMeasure, RiskSearch, RiskSemantics, Step, World,
};
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::episode::refinement::{refine_for, settings_for};
use crate::plants::{Collision, Plant, PlantError};

/// What a carried budget of Δc `risk` has left after `spent`: in the probability measure
/// the next plan's P with 1 − (1 − spent)(1 − P) = Δc (its scan intervals have their own
/// error draws), in the union bound Δc − spent.
pub fn budget_left(risk: f64, spent: f64, measure: RiskMeasure) -> f64 {
    match measure {
        RiskMeasure::Probability => 1.0 - (1.0 - risk) / (1.0 - spent),
        RiskMeasure::UnionBound => risk - spent,
    }
}

/// The world a planning call sees: `world` itself, or under carried `episode` budgets the
/// same world with Δc set to what the executed steps left; and whether that budget is
/// spent.
fn budget_world<'w>(world: &'w World, budget: RiskBudget, spent: f64) -> Result<(Cow<'w, World>, bool), String> {
    let cfg = &world.planner;
    if cfg.risk_semantics != RiskSemantics::Episode || budget == RiskBudget::PerPlan || spent <= 0.0 {
        return Ok((Cow::Borrowed(world), false));
    }
    let floor = cfg.risk * MIN_BUDGET_SHARE;
    let left = budget_left(cfg.risk, spent, cfg.risk_measure);
    let w = world.with_risk(left.max(floor)).map_err(|e| e.to_string())?;
    Ok((Cow::Owned(w), left <= floor))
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
        scan_corrections: Vec::new(),
        risk_spent: 0.0,
        predicted_risk: 0.0,
        predicted_hazard: 0.0,
        physics: None,
        noise: None,
        plan_log: Vec::new(),
        trace: Vec::new(),
        sent_plans: Vec::new(),
        outlines: Vec::new(),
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
    // Direction of the last planned Move: the path frame of a scan's correction.
    let mut path_direction: Option<bliss_planner::Vec2> = None;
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
            if out.outlines.last().is_none_or(|o| time - o.time >= OUTLINE_INTERVAL) {
                let links = plant.outline();
                if !links.is_empty() {
                    out.outlines.push(BodyOutline { time, links });
                }
            }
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
        // The plan runs to its first scan (then the episode re-plans): its first interval.
        let first_interval = match &check.predicted {
            Some(p) => p.per_interval[0],
            None => predicted_risk(world, &plan).per_interval[0],
        };
        out.predicted_risk = 1.0 - (1.0 - out.predicted_risk) * (1.0 - first_interval);
        out.predicted_hazard += first_interval;
        // Held to the probability, the budget is charged the interval's as it starts.
        let charge_probability =
            cfg.risk_semantics == RiskSemantics::Episode && cfg.risk_measure == RiskMeasure::Probability;
        if charge_probability {
            out.risk_spent = out.predicted_risk;
        }
        if settings.record_trace {
            out.sent_plans.push(plan.clone());
        }
        // What each step spends: its risk under the plan's model, as verified.
        let step_risks = check.risk.per_step;
        let mut t_blind = belief.time_since_scan;
        let mut waypoint = plan.start.position;
        for (step, &step_risk) in plan.steps.iter().zip(&step_risks) {
            if stopped() {
                out.end = EpisodeEnd::Interrupted;
                break 'episode;
            }
            match *step {
                Step::Move { to, .. } => {
                    if (to - waypoint).norm() > 1e-9 {
                        path_direction = Some((to - waypoint) * (1.0 / (to - waypoint).norm()));
                    }
                    waypoint = to;
                    let r = match plant.execute_move(to, cfg.step_time) {
                        Ok(r) => r,
                        Err(e) => {
                            out.end = plant_failed(e);
                            break 'episode;
                        }
                    };
                    time += cfg.step_time;
                    t_blind += cfg.step_time;
                    if !charge_probability {
                        out.risk_spent += step_risk;
                    }
                    out.moves += 1;
                    out.max_tracking_error = out.max_tracking_error.max(r.tracking_error);
                    out.execution_time += cfg.step_time;
                    record(&mut out, plant, time, cfg.uncertainty.sigma(t_blind), false);
                    if take_contacts(&mut out, r.collisions, r.min_clearance, settings) {
                        break 'episode;
                    }
                }
                Step::Scan => {
                    out.scan_corrections
                        .push(ScanCorrection::before_scan(plant, time, path_direction, world));
                    let scan = match plant.execute_scan(cfg.scan_time) {
                        Ok(m) => m,
                        Err(e) => {
                            out.end = plant_failed(e);
                            break 'episode;
                        }
                    };
                    time += cfg.scan_time;
                    if !charge_probability {
                        out.risk_spent += step_risk;
                    }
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
    if settings.record_trace && out.outlines.last().is_some_and(|o| o.time < time) {
        out.outlines.push(BodyOutline {
            time,
            links: plant.outline(),
        });
    }
    out.physics = plant.physics_stats();
    out.noise = plant.noise();
    out.success = out.end == EpisodeEnd::Reached && out.collisions.is_empty();
    out
}

#[cfg(test)]
mod tests;
