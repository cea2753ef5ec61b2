//! Where to scan, found on the grid: a label search over (cell, clock) with a scan as an
//! action, for a heuristic plan whose scan count and scan points are chosen by the
//! search instead of taken from a fixed family.
//!
//! A label is a cell reached at time `cost` (moves at the leg planner's speed plus
//! T_scan per scan) with the clock at `tau` (time since the last scan). Moving to a
//! neighbour adds its length over the speed to both; entering needs the cell's clearance
//! ≥ κ·σ(τ) plus the leg planner's buffer, as in `LegPlanner::leg`. Scanning in a cell
//! adds T_scan and resets τ to 0. At the goal cell a final scan is added if σ(τ) is above
//! the goal bound. Labels are expanded in order of cost plus the straight-line time to the
//! goal (admissible), ties by smaller τ; a label is kept only if its τ is below that of
//! every label already expanded in its cell (by more than `TAU_TOLERANCE` cells of travel),
//! since those cost no more. The first goal label expanded is the cheapest schedule on the
//! grid; its scan cells are handed to `LegPlanner::plan_through`, which replans each blind
//! leg, resamples it at the step length and verifies the plan.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::Vec2;
use crate::plan::{Belief, Plan};
use crate::world::World;

use super::LegPlanner;

/// Labels in one cell must differ in τ by more than this many cells of travel.
const TAU_TOLERANCE: f64 = 0.5;
/// Work cap (labels created), so that a pathological map cannot stall a planning call; a
/// count, so that the result never depends on the machine.
const MAX_LABELS: usize = 4_000_000;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Start,
    Move,
    Scan,
    /// At the goal cell, with the final scan (if needed) paid.
    Arrived,
}

#[derive(Debug, Clone, Copy)]
struct Label {
    cost: f64,
    tau: f64,
    cell: usize,
    parent: usize,
    kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    priority: f64,
    tau: f64,
    label: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on priority, then on τ, then on the label index (deterministic).
        other
            .priority
            .total_cmp(&self.priority)
            .then_with(|| other.tau.total_cmp(&self.tau))
            .then_with(|| other.label.cmp(&self.label))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl LegPlanner<'_> {
    /// The scan points on the way (not the final scan at the goal) of the cheapest scan
    /// schedule on the grid from `belief`, or `None` if the goal cell cannot be reached
    /// (or the work cap is hit).
    pub(super) fn scan_schedule(&self, belief: &Belief) -> Option<Vec<Vec2>> {
        let cfg = &self.world.planner;
        let model = cfg.uncertainty;
        let speed = self.step_length / cfg.step_time;
        let resolution = self.grid.center(1).x - self.grid.center(0).x;
        let tolerance = TAU_TOLERANCE * resolution / speed;
        let goal = self.world.goal;
        let goal_cell = self.grid.cell_of(goal);
        let start_cell = self.grid.cell_of(belief.position);
        let to_goal = |c: usize| (self.grid.center(c) - goal).norm() / speed;
        let enterable =
            |c: usize, tau: f64| c == goal_cell || self.clearance[c] >= self.kappa * model.sigma(tau) + self.buffer;

        // As in `Grid::astar`, the walk starts with the way to the start cell's centre.
        let lead_in = (self.grid.center(start_cell) - belief.position).norm() / speed;
        let mut labels = vec![Label {
            cost: lead_in,
            tau: belief.time_since_scan + lead_in,
            cell: start_cell,
            parent: usize::MAX,
            kind: Kind::Start,
        }];
        let mut heap = BinaryHeap::new();
        heap.push(Open {
            priority: lead_in + to_goal(start_cell),
            tau: labels[0].tau,
            label: 0,
        });
        let mut settled_tau = vec![f64::INFINITY; self.grid.cells()];
        let push = |labels: &mut Vec<Label>, heap: &mut BinaryHeap<Open>, label: Label, priority: f64| {
            labels.push(label);
            heap.push(Open {
                priority,
                tau: label.tau,
                label: labels.len() - 1,
            });
        };
        let arrived = loop {
            let Open { label: at, .. } = heap.pop()?;
            let here = labels[at];
            if here.kind == Kind::Arrived {
                break at;
            }
            if here.tau >= settled_tau[here.cell] - tolerance {
                continue;
            }
            settled_tau[here.cell] = here.tau;
            if labels.len() > MAX_LABELS {
                return None;
            }
            if here.cell == goal_cell {
                let final_scan = if model.sigma(here.tau) > cfg.goal_sigma {
                    cfg.scan_time
                } else {
                    0.0
                };
                let cost = here.cost + final_scan;
                let label = Label {
                    cost,
                    parent: at,
                    kind: Kind::Arrived,
                    ..here
                };
                push(&mut labels, &mut heap, label, cost);
                continue;
            }
            if here.tau > 0.0 {
                let label = Label {
                    cost: here.cost + cfg.scan_time,
                    tau: 0.0,
                    parent: at,
                    kind: Kind::Scan,
                    ..here
                };
                push(&mut labels, &mut heap, label, label.cost + to_goal(here.cell));
            }
            for (next, length, sides) in self.grid.neighbours(here.cell) {
                let dt = length / speed;
                let tau = here.tau + dt;
                if !enterable(next, tau) || sides.is_some_and(|(a, b)| !(enterable(a, tau) && enterable(b, tau))) {
                    continue;
                }
                let label = Label {
                    cost: here.cost + dt,
                    tau,
                    cell: next,
                    parent: at,
                    kind: Kind::Move,
                };
                if tau < settled_tau[next] - tolerance {
                    push(&mut labels, &mut heap, label, label.cost + to_goal(next));
                }
            }
        };

        // Scan cells on the way, from the start: every Scan label except one in the goal
        // cell (the final scan is added by `plan_through` when σ needs it).
        let mut points = Vec::new();
        let mut at = labels[arrived].parent;
        while at != usize::MAX {
            let l = labels[at];
            if l.kind == Kind::Scan && l.cell != goal_cell {
                points.push(self.grid.center(l.cell));
            }
            at = l.parent;
        }
        points.reverse();
        Some(points)
    }
}

/// The heuristic plan with the cheapest scan schedule on the grid (scan count and scan
/// points chosen by the label search), its legs planned as in `single_scan_plan`;
/// verified, or `None`.
pub fn scheduled_plan(world: &World, belief: &Belief, step_length: f64, horizon: usize) -> Option<Plan> {
    let legs = LegPlanner::new(world, step_length, horizon);
    let points = legs.scan_schedule(belief)?;
    legs.plan_through(belief, &points, horizon)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::verify_plan;

    fn world(toml: &str) -> World {
        World::from_toml_str(toml, "t").unwrap()
    }

    /// A wall with a 0.6 m gap 6 m out (as in `scans_before_a_narrow_gap`): the schedule
    /// scans once before the gap, and its plan is no worse than the best of the fixed
    /// two-scan family.
    #[test]
    fn schedules_a_scan_before_a_narrow_gap() {
        let w = super::super::tests::narrow_gap_world();
        let b = Belief::scanned_at(w.start);
        let plan = scheduled_plan(&w, &b, 0.49, 60).expect("a scheduled plan");
        assert!(verify_plan(&w, &plan).is_valid());
        assert_eq!(plan.scans(), 2);
        let family = super::super::multi_scan_plan(&w, &b, 0.49, 60, 2).unwrap();
        assert!(
            plan.objective <= family.objective + 1e-9,
            "{} vs {}",
            plan.objective,
            family.objective
        );
    }

    /// Open ground: no scan on the way, only the final one.
    #[test]
    fn open_ground_needs_only_the_final_scan() {
        let w = world(
            r#"name = "open"
start = [0.0, 0.0]
goal = [6.0, 0.0]
bounds = { min = [-1.0, -3.0], max = [7.0, 3.0] }
"#,
        );
        let b = Belief::scanned_at(w.start);
        let plan = scheduled_plan(&w, &b, 0.49, 60).unwrap();
        assert_eq!(plan.scans(), 1);
        assert!(verify_plan(&w, &plan).is_valid());
    }

    /// Two 0.8 m gaps 5.5 m apart, each too narrow for σ after 5 m blind: one scan before
    /// each gap and the final one (a scan just behind the first gap, which the grid's
    /// buffer can force when the gaps are tighter, would be a fourth).
    #[test]
    fn a_scan_before_each_of_two_gaps() {
        let w = world(
            r#"name = "two gaps"
start = [0.0, 0.0]
goal = [13.0, 0.0]
bounds = { min = [-1.0, -3.0], max = [14.0, 3.0] }
[[obstacles]]
vertices = [[5.0, 0.4], [5.5, 0.4], [5.5, 3.0], [5.0, 3.0]]
[[obstacles]]
vertices = [[5.0, -3.0], [5.5, -3.0], [5.5, -0.4], [5.0, -0.4]]
[[obstacles]]
vertices = [[10.5, 0.4], [11.0, 0.4], [11.0, 3.0], [10.5, 3.0]]
[[obstacles]]
vertices = [[10.5, -3.0], [11.0, -3.0], [11.0, -0.4], [10.5, -0.4]]
"#,
        );
        let b = Belief::scanned_at(w.start);
        let plan = scheduled_plan(&w, &b, 0.49, 80).expect("a scheduled plan");
        assert!(verify_plan(&w, &plan).is_valid());
        assert_eq!(plan.scans(), 3, "{plan:?}");
    }
}
