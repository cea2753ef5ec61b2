//! Warm starts across re-plans: after a scan, what is left of the plan being executed is
//! nearly a plan from the new belief.
//!
//! The episode re-plans after every scan. The previous plan's steps after that scan were
//! planned from the *predicted* scan point; the new belief starts at the scan *fix*, a few
//! centimetres to decimetres away. [`continuations`] turns the rest into candidate plans
//! from the fix: as planned, rigidly shifted by the fix's offset, and with its first leg
//! re-walked from the fix. None of them is trusted: a planner offers a candidate as a
//! start only after checking it against its own constraints (the MILP certifies it
//! against its rows, so its optimum is unchanged; see `milp::search`).

use crate::geometry::Vec2;
use crate::grid_path::GridPath;
use crate::plan::{Belief, Plan, Step};
use crate::world::World;

/// One blind leg of a plan: the Move targets, and whether a scan ends it.
#[derive(Debug, Clone, PartialEq)]
struct Leg {
    points: Vec<Vec2>,
    scan: bool,
}

/// The legs of `previous` after its first scan and the position that scan was planned at;
/// `None` when it has no scan, or nothing follows it.
fn rest_after_first_scan(previous: &Plan) -> Option<(Vec2, Vec<Leg>)> {
    let first = previous.steps.iter().position(|s| matches!(s, Step::Scan))?;
    let scanned_at = previous.waypoints()[first];
    let rest = &previous.steps[first + 1..];
    if rest.is_empty() {
        return None;
    }
    let mut legs = vec![Leg {
        points: Vec::new(),
        scan: false,
    }];
    for step in rest {
        let leg = legs.last_mut().expect("at least one leg");
        match *step {
            Step::Move { to, .. } => leg.points.push(to),
            Step::Scan => {
                leg.scan = true;
                legs.push(Leg {
                    points: Vec::new(),
                    scan: false,
                });
            }
        }
    }
    if legs.last().is_some_and(|l| l.points.is_empty() && !l.scan) {
        legs.pop();
    }
    Some((scanned_at, legs))
}

/// The plan from `belief` through `legs`, σ of every Move from `belief`'s clock, its
/// objective the execution time.
fn plan_from_legs(world: &World, belief: &Belief, legs: &[Leg], horizon: usize) -> Plan {
    let cfg = &world.planner;
    let mut steps = Vec::new();
    let mut t = belief.time_since_scan;
    for leg in legs {
        for &to in &leg.points {
            t += cfg.step_time;
            steps.push(Step::Move {
                to,
                sigma: cfg.uncertainty.sigma(t),
            });
        }
        if leg.scan {
            steps.push(Step::Scan);
            t = 0.0;
        }
    }
    Plan::timed(*belief, steps, horizon, cfg)
}

fn in_goal_set(world: &World, p: Vec2) -> bool {
    (p - world.goal).l1() <= world.planner.goal_tolerance
}

/// Candidate plans from `belief` that carry on with `previous` after its first scan (the
/// scan that produced `belief`), each with `horizon` as its N:
///
/// 1. the rest as planned (its first Move then starts from the fix);
/// 2. the rest shifted by the fix's offset from the planned scan point, with one more Move
///    to the goal when the shift took the end out of the goal set;
/// 3. the first leg re-walked from the fix along the planned points at `step_length`
///    (the later legs as planned).
///
/// Duplicates are left out. The candidates are not checked: the caller must verify or
/// certify them before using one.
pub fn continuations(world: &World, belief: &Belief, previous: &Plan, step_length: f64, horizon: usize) -> Vec<Plan> {
    let Some((scanned_at, legs)) = rest_after_first_scan(previous) else {
        return Vec::new();
    };
    let mut candidates = vec![legs.clone()];

    let offset = belief.position - scanned_at;
    let mut shifted: Vec<Leg> = legs
        .iter()
        .map(|l| Leg {
            points: l.points.iter().map(|&p| p + offset).collect(),
            scan: l.scan,
        })
        .collect();
    let end = shifted.iter().rev().find_map(|l| l.points.last().copied());
    if end.is_some_and(|e| !in_goal_set(world, e)) {
        if let Some(last) = shifted.iter_mut().rev().find(|l| !l.points.is_empty()) {
            last.points.push(world.goal);
        }
    }
    candidates.push(shifted);

    if step_length > 0.0 && !legs[0].points.is_empty() {
        let mut rewalked = legs.clone();
        let polyline: Vec<Vec2> = std::iter::once(belief.position)
            .chain(legs[0].points.iter().copied())
            .collect();
        rewalked[0].points = GridPath { points: polyline }.resample(step_length)[1..].to_vec();
        candidates.push(rewalked);
    }

    let mut plans: Vec<Plan> = Vec::new();
    for legs in candidates {
        let plan = plan_from_legs(world, belief, &legs, horizon);
        if !plans.iter().any(|p| p.steps == plan.steps) {
            plans.push(plan);
        }
    }
    plans
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::from_toml_str(
            r#"name = "t"
start = [0.0, 0.0]
goal = [4.0, 0.0]
bounds = { min = [-1.0, -2.0], max = [5.0, 2.0] }
"#,
            "t",
        )
        .unwrap()
    }

    fn mv(x: f64, y: f64) -> Step {
        Step::Move {
            to: Vec2::new(x, y),
            sigma: 0.0,
        }
    }

    /// Start, two moves, a scan at (1, 0), three moves to the goal, a final scan.
    fn previous(w: &World) -> Plan {
        Plan {
            start: Belief::scanned_at(w.start),
            steps: vec![
                mv(0.5, 0.0),
                mv(1.0, 0.0),
                Step::Scan,
                mv(2.0, 0.0),
                mv(3.0, 0.0),
                mv(4.0, 0.0),
                Step::Scan,
            ],
            horizon: 7,
            objective: 0.0,
        }
    }

    #[test]
    fn the_rest_after_the_scan_starts_from_the_fix() {
        let w = world();
        let fix = Belief::scanned_at(Vec2::new(1.1, 0.3));
        let plans = continuations(&w, &fix, &previous(&w), 0.5, 9);
        assert_eq!(plans.len(), 3);
        let cfg = &w.planner;
        for p in &plans {
            assert_eq!(p.start, fix);
            assert_eq!(p.horizon, 9);
            assert_eq!(p.scans(), 1, "only the final scan is left");
            assert!(matches!(p.steps.last(), Some(Step::Scan)));
            assert_eq!(p.objective, p.execution_time(cfg));
            // σ restarts from the fix's clock.
            let Step::Move { sigma, .. } = p.steps[0] else {
                panic!("a move first")
            };
            assert_eq!(sigma, cfg.uncertainty.sigma(cfg.step_time));
        }
        // As planned: the same targets.
        assert_eq!(
            plans[0].waypoints()[1..4],
            [Vec2::new(2.0, 0.0), Vec2::new(3.0, 0.0), Vec2::new(4.0, 0.0)]
        );
        // Shifted by the fix's offset (0.1, 0.3): the end leaves the goal set (tolerance
        // 0.25 in L1), so one more move goes to the goal.
        let shifted = plans[1].waypoints();
        assert!((shifted[1] - Vec2::new(2.1, 0.3)).norm() < 1e-12);
        assert_eq!(plans[1].moves(), 4);
        assert_eq!(shifted[4], w.goal);
        // Re-walked: every move at most the step length, ending where the leg ended.
        let walked = plans[2].waypoints();
        for pair in walked.windows(2) {
            assert!((pair[1] - pair[0]).norm() <= 0.5 + 1e-9);
        }
        assert_eq!(*walked.last().unwrap(), Vec2::new(4.0, 0.0));
    }

    #[test]
    fn nothing_to_continue_without_a_scan_or_after_the_final_one() {
        let w = world();
        let fix = Belief::scanned_at(Vec2::new(4.0, 0.0));
        let mut p = previous(&w);
        p.steps.truncate(2);
        assert!(continuations(&w, &fix, &p, 0.5, 5).is_empty());
        let last_scan = Plan {
            steps: vec![mv(4.0, 0.0), Step::Scan],
            ..previous(&w)
        };
        assert!(continuations(&w, &fix, &last_scan, 0.5, 5).is_empty());
    }
}
