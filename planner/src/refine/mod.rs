//! Convex refinement of a plan on Clarabel: the same scans and obstacle edges, the most
//! clearance, and a path the snake can follow.
//!
//! A planner fixes the discrete choices (which steps scan, the number of steps, the edge
//! each segment keeps clear of); [`refine_plan`] then solves the SOCP of [`socp`] over the
//! Move ends: exact speed cones, the same chance constraints at the plan's κ, the turning
//! limit of the robot, and the largest smallest clearance slack as the objective.
//!
//! When the turning limit admits no path with these choices (a corner too sharp for
//! R_min, or a first step against the body's heading), the refinement changes one
//! discrete choice itself: it adds a Move at the sharpest corner (after any scan there,
//! where σ is smallest), so that two shorter bends replace one, and solves again, up to
//! [`RefineSettings::max_added_moves`] times. Each added Move costs one step time; a plan
//! that needs more is sent as it came and reported [`RefineStatus::Untrackable`].
//!
//! Every refined plan is checked by the verifier in the caller's world (under `episode`
//! semantics that includes the plan's total risk, which the far pairs, pulled closer, can
//! raise); one that fails is not used ([`RefineStatus::Rejected`]).

pub mod socp;

use serde::{Deserialize, Serialize};

use crate::geometry::Vec2;
use crate::plan::{Plan, Step};
use crate::verify::{segment_margin, verify_plan};
use crate::world::World;
use socp::{Problem, Solved};

/// Settings of the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefineSettings {
    /// The smallest turning radius the robot can follow, m (None: no turning limit; only
    /// speed and clearance are refined). Default None; the full-body plant gives its own.
    pub turning_radius: Option<f64>,
    /// Moves the refinement may add to round corners the turning limit forbids. Default 4.
    pub max_added_moves: usize,
}

impl Default for RefineSettings {
    fn default() -> Self {
        Self {
            turning_radius: None,
            max_added_moves: 4,
        }
    }
}

/// What became of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RefineStatus {
    /// The refined plan is the one to send (same steps, or with added Moves).
    Refined,
    /// No path within the turning limit, even with the added Moves: the input plan is sent.
    Untrackable,
    /// The refined plan failed the verifier: the input plan is sent.
    Rejected,
    /// The solver stopped without an answer: the input plan is sent.
    Unsolved,
}

impl RefineStatus {
    pub fn label(self) -> &'static str {
        match self {
            RefineStatus::Refined => "refined",
            RefineStatus::Untrackable => "untrackable",
            RefineStatus::Rejected => "rejected",
            RefineStatus::Unsolved => "unsolved",
        }
    }
}

/// The plan to send and what the refinement did.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// The refined plan, or the input when the status is not `Refined`.
    pub plan: Plan,
    pub status: RefineStatus,
    /// Smallest chance-constraint margin nᵢ·p − bᵢ − κσ of the input plan, m.
    pub margin_before: f64,
    /// The same of the plan sent, m. The first Move's margin includes the start, which
    /// the refinement cannot move: `slack` is the margin over the points it can.
    pub margin_after: f64,
    /// The SOCP's t: the smallest margin over every Move's end (NaN when not refined), m.
    pub slack: f64,
    /// Moves added to round corners.
    pub added_moves: usize,
    /// SOCP solves made.
    pub solves: usize,
    /// Why the input was kept (the verifier's violations, the solver's status).
    pub detail: Option<String>,
}

/// Smallest segment margin of `plan` over its Moves and the obstacles at safety factor
/// `kappa`, m (∞ without Moves or obstacles).
pub fn smallest_margin(world: &World, plan: &Plan, kappa: f64) -> f64 {
    let cfg = &world.planner;
    let polygons = world.inflated_polygons();
    let (mut p, mut t) = (plan.start.position, plan.start.time_since_scan);
    let mut smallest = f64::INFINITY;
    for s in &plan.steps {
        match *s {
            Step::Scan => t = 0.0,
            Step::Move { to, .. } => {
                let (sa, sb) = (cfg.uncertainty.sigma(t), cfg.uncertainty.sigma(t + cfg.step_time));
                for poly in &polygons {
                    smallest = smallest.min(segment_margin(poly, p, to, sa, sb, kappa));
                }
                p = to;
                t += cfg.step_time;
            }
        }
    }
    smallest
}

/// The path's points (the point one step behind the start along `heading` when given,
/// the start, every Move's end) with, for each, the index of the step before which a Move
/// leaving it would be inserted (None for the point behind the start).
fn corners(world: &World, plan_start: Vec2, steps: &[Step], heading: Option<f64>) -> Vec<(Vec2, Option<usize>)> {
    let step = world.planner.step_length();
    let mut points: Vec<(Vec2, Option<usize>)> = Vec::new();
    if let Some(h) = heading {
        points.push((plan_start - Vec2::new(h.cos(), h.sin()) * step, None));
    }
    points.push((plan_start, Some(0)));
    for (k, s) in steps.iter().enumerate() {
        if let Step::Move { to, .. } = *s {
            match points.last_mut() {
                // A Move that goes nowhere (or a scan) keeps the corner: a Move leaving it
                // goes after them.
                Some(last) if (last.0 - to).norm() < 1e-9 => last.1 = Some(k + 1),
                _ => points.push((to, Some(k + 1))),
            }
        } else if let Some(last) = points.last_mut() {
            last.1 = Some(k + 1);
        }
    }
    points
}

/// Where to add a Move: before the step that leaves the sharpest corner of the path.
fn sharpest_corner(world: &World, start: Vec2, steps: &[Step], heading: Option<f64>) -> Option<usize> {
    let points = corners(world, start, steps, heading);
    points
        .windows(3)
        .filter_map(|w| {
            let (a, b) = (w[1].0 - w[0].0, w[2].0 - w[1].0);
            let turn = a.cross(b).atan2(a.dot(b)).abs();
            w[1].1.map(|at| (turn, at))
        })
        .max_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, at)| at)
}

/// `steps` with the Moves' ends replaced by `ends` (in order) and σ recomputed.
fn with_ends(world: &World, plan: &Plan, steps: &[Step], ends: &[Vec2]) -> Vec<Step> {
    let cfg = &world.planner;
    let mut t = plan.start.time_since_scan;
    let mut ends = ends.iter();
    steps
        .iter()
        .map(|s| match s {
            Step::Scan => {
                t = 0.0;
                Step::Scan
            }
            Step::Move { .. } => {
                t += cfg.step_time;
                Step::Move {
                    to: *ends.next().expect("one end per Move"),
                    sigma: cfg.uncertainty.sigma(t),
                }
            }
        })
        .collect()
}

/// Refines `plan` in `world` at safety factor `kappa` (the plan's own), for a robot whose
/// heading at the plan's start is `heading` (rad from +x; None: unknown or free).
pub fn refine_plan(
    world: &World,
    plan: &Plan,
    kappa: f64,
    heading: Option<f64>,
    settings: &RefineSettings,
) -> Refinement {
    let margin_before = smallest_margin(world, plan, kappa);
    let kept = |status, solves, added_moves, detail| Refinement {
        plan: plan.clone(),
        status,
        margin_before,
        margin_after: margin_before,
        slack: f64::NAN,
        added_moves,
        solves,
        detail,
    };
    let mut steps = plan.steps.clone();
    let mut solves = 0;
    for added in 0..=settings.max_added_moves {
        solves += 1;
        let problem = Problem {
            world,
            start: plan.start,
            steps: &steps,
            kappa,
            turning_radius: settings.turning_radius,
            heading: heading.filter(|_| settings.turning_radius.is_some()),
        };
        match socp::solve(&problem) {
            Solved::Path { ends, slack } => {
                let refined = Plan {
                    start: plan.start,
                    steps: with_ends(world, plan, &steps, &ends),
                    horizon: plan.horizon.max(steps.len()),
                    objective: plan.objective + added as f64 * world.planner.step_time,
                };
                let check = verify_plan(world, &refined);
                if !check.is_valid() {
                    let why = check
                        .violations
                        .iter()
                        .map(|v| v.to_string())
                        .collect::<Vec<_>>()
                        .join("; ");
                    return kept(RefineStatus::Rejected, solves, 0, Some(why));
                }
                return Refinement {
                    margin_after: smallest_margin(world, &refined, kappa),
                    plan: refined,
                    status: RefineStatus::Refined,
                    margin_before,
                    slack,
                    added_moves: added,
                    solves,
                    detail: None,
                };
            }
            Solved::Unsolved(status) => return kept(RefineStatus::Unsolved, solves, 0, Some(status)),
            Solved::Infeasible if settings.turning_radius.is_none() => {
                // Without a turning limit the input itself is a solution: κ was not the plan's.
                return kept(
                    RefineStatus::Unsolved,
                    solves,
                    0,
                    Some(format!("infeasible without a turning limit at κ = {kappa}")),
                );
            }
            Solved::Infeasible => {
                let Some(at) = sharpest_corner(world, plan.start.position, &steps, problem.heading) else {
                    break;
                };
                let here = steps[..at]
                    .iter()
                    .rev()
                    .find_map(|s| match s {
                        Step::Move { to, .. } => Some(*to),
                        Step::Scan => None,
                    })
                    .unwrap_or(plan.start.position);
                steps.insert(at, Step::Move { to: here, sigma: 0.0 });
                // A Move more after the last scan ends the plan blind for longer: past the
                // goal set's σ no placement of the ends can pass the verifier.
                let (sigma, limit) = (
                    end_sigma(world, plan.start.time_since_scan, &steps),
                    world.planner.goal_sigma,
                );
                if sigma > limit {
                    return kept(
                        RefineStatus::Untrackable,
                        solves,
                        0,
                        Some(format!(
                            "a corner too sharp for the turning radius, and a Move more would end the plan with σ {sigma:.3} m above the goal set's {limit:.3} m"
                        )),
                    );
                }
            }
        }
    }
    kept(
        RefineStatus::Untrackable,
        solves,
        0,
        Some(format!(
            "no path within the turning radius with {} added Moves",
            settings.max_added_moves
        )),
    )
}

/// σ at the end of `steps` from a start `time_since_scan` s after its scan, m.
fn end_sigma(world: &World, time_since_scan: f64, steps: &[Step]) -> f64 {
    let cfg = &world.planner;
    let t = steps.iter().fold(time_since_scan, |t, s| match s {
        Step::Scan => 0.0,
        Step::Move { .. } => t + cfg.step_time,
    });
    cfg.uncertainty.sigma(t)
}

#[cfg(test)]
mod tests;
