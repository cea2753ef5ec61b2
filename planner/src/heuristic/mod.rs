//! Risk-aware path heuristic: a fast feasible plan with a single (final) scan, used as the
//! MILP's starting incumbent.
//!
//! A* on a grid where a cell reached after t seconds of blind motion is usable only if it
//! clears every (inflated) obstacle by κ·σ(t) plus a discretisation buffer. Arriving
//! earlier is never worse (σ grows with t), so the first arrival of A* is the one to keep.
//! The path is shortcut with the exact segment test under time-varying σ, resampled at
//! the MILP's step length and checked by the verifier.

use crate::geometry::Vec2;
use crate::grid_path::{Grid, GridPath};
use crate::plan::{Belief, Plan, Step};
use crate::risk::RiskAllocation;
use crate::verify::{segment_margin, verify_plan};
use crate::world::World;

mod schedule;
pub use schedule::scheduled_plan;

/// What every leg of a call shares: the obstacles, κ, the grid and its clearances.
struct LegPlanner<'w> {
    world: &'w World,
    obstacles: Vec<crate::geometry::ConvexPolygon>,
    kappa: f64,
    grid: Grid,
    clearance: Vec<f64>,
    /// Cell centres stand for the whole cell: ¾ of a cell more than κσ.
    buffer: f64,
    step_length: f64,
}

impl<'w> LegPlanner<'w> {
    fn new(world: &'w World, step_length: f64, horizon: usize) -> Self {
        let cfg = &world.planner;
        let obstacles = world.inflated_polygons();
        let kappa = RiskAllocation::new(cfg, obstacles.len(), horizon).kappa;
        let res = cfg.two_stage.grid_resolution;
        let grid = Grid::new(&world.bounds, res);
        let clearance: Vec<f64> = (0..grid.cells())
            .map(|c| crate::geometry::clearance(&obstacles, grid.center(c)))
            .collect();
        Self {
            world,
            obstacles,
            kappa,
            grid,
            clearance,
            buffer: 0.75 * res,
            step_length,
        }
    }

    /// Waypoints every step length (first = `from`, last = `to`) of a blind leg that
    /// starts with the clock at `tau0` and keeps every chance constraint (with the buffer)
    /// on the way; `None` if A* finds none.
    fn leg(&self, from: Vec2, tau0: f64, to: Vec2) -> Option<Vec<Vec2>> {
        let cfg = &self.world.planner;
        let model = cfg.uncertainty;
        let (kappa, buffer) = (self.kappa, self.buffer);
        let speed = self.step_length / cfg.step_time;
        let sigma_at = |dist: f64| model.sigma(tau0 + dist / speed);
        // Arriving earlier is never worse (σ grows with t), so A*'s first arrival is the
        // one to keep, and a cell's test only needs the arrival's path length.
        let raw = self
            .grid
            .astar(from, to, |c, cost| self.clearance[c] >= kappa * sigma_at(cost) + buffer)?;

        // Shortcut under time-varying σ: a jump is allowed if it keeps every chance
        // constraint (with the buffer) at the times it would be flown.
        let mut path = vec![raw[0]];
        let mut dist = 0.0;
        let mut i = 0;
        while i + 1 < raw.len() {
            let mut j = raw.len() - 1;
            loop {
                let len = (raw[j] - raw[i]).norm();
                let ok = self
                    .obstacles
                    .iter()
                    .all(|o| segment_margin(o, raw[i], raw[j], sigma_at(dist), sigma_at(dist + len), kappa) >= buffer);
                if ok || j == i + 1 {
                    break;
                }
                j -= 1;
            }
            dist += (raw[j] - raw[i]).norm();
            path.push(raw[j]);
            i = j;
        }
        Some(GridPath { points: path }.resample(self.step_length))
    }

    /// The plan through `scan_points` (a scan at each, then blind to the next), ending at
    /// the goal with a final scan if σ is then above the goal bound; verified.
    fn plan_through(&self, belief: &Belief, scan_points: &[Vec2], horizon: usize) -> Option<Plan> {
        let cfg = &self.world.planner;
        let model = cfg.uncertainty;
        let mut steps = Vec::new();
        let (mut from, mut t) = (belief.position, belief.time_since_scan);
        for (i, &to) in scan_points.iter().chain(std::iter::once(&self.world.goal)).enumerate() {
            let waypoints = self.leg(from, t, to)?;
            for w in &waypoints[1..] {
                t += cfg.step_time;
                steps.push(Step::Move {
                    to: *w,
                    sigma: model.sigma(t),
                });
            }
            if i < scan_points.len() || model.sigma(t) > cfg.goal_sigma {
                steps.push(Step::Scan);
                t = 0.0;
            }
            from = *waypoints.last().expect("a leg has its start");
            if steps.len() > horizon {
                return None;
            }
        }
        let plan = Plan::timed(*belief, steps, horizon, cfg);
        verify_plan(self.world, &plan).is_valid().then_some(plan)
    }
}

/// A plan that moves blind from `belief` to the goal and scans once there, keeping every
/// chance constraint; `None` if the heuristic finds none. `step_length` is the distance of
/// one Move (at most the speed limit × step time), `horizon` the plan's N (it sets the
/// risk allocation and the longest plan allowed).
pub fn single_scan_plan(world: &World, belief: &Belief, step_length: f64, horizon: usize) -> Option<Plan> {
    LegPlanner::new(world, step_length, horizon).plan_through(belief, &[], horizon)
}

/// The heuristic plan that scans at each of `scan_points` in turn (blind legs as in
/// `single_scan_plan` between them), then at the goal if σ is above the goal bound there;
/// verified, or `None`.
pub fn plan_through(
    world: &World,
    belief: &Belief,
    step_length: f64,
    horizon: usize,
    scan_points: &[Vec2],
) -> Option<Plan> {
    LegPlanner::new(world, step_length, horizon).plan_through(belief, scan_points, horizon)
}

/// The best verified plan with exactly `scans` scans (at least 2: `scans − 1` on the way
/// and one at the goal) among a fixed family: the scan points sit on the shortest path
/// (obstacles grown by κσ_scan) at arc-length fractions, 0.10, 0.15, … 0.90 for one scan
/// on the way, equally spaced with a common shift of −0.4 … 0.4 spacings for more, each
/// also moved 0.4 and 0.8 m to either side. Each leg is planned as in `single_scan_plan`.
/// `None` if no member verifies.
pub fn multi_scan_plan(world: &World, belief: &Belief, step_length: f64, horizon: usize, scans: usize) -> Option<Plan> {
    if scans < 2 {
        return None;
    }
    let cfg = &world.planner;
    let legs = LegPlanner::new(world, step_length, horizon);
    let grown: Vec<_> = legs
        .obstacles
        .iter()
        .map(|o| o.offset(legs.kappa * cfg.uncertainty.sigma_scan))
        .collect();
    let path = crate::grid_path::shortest_path(
        &grown,
        &world.bounds,
        belief.position,
        world.goal,
        cfg.two_stage.grid_resolution,
    )?;
    let along = |fraction: f64, lateral: f64| {
        let (p, tangent) = point_at(&path, fraction * path.length());
        p + Vec2::new(-tangent.y, tangent.x).scale(lateral)
    };
    let inner = scans - 1;
    let families: Vec<Vec<f64>> = if inner == 1 {
        (2..=18).map(|i| vec![i as f64 * 0.05]).collect()
    } else {
        (-4..=4)
            .map(|shift| {
                (1..=inner)
                    .map(|i| ((i as f64 + 0.1 * shift as f64) / (inner + 1) as f64).clamp(0.02, 0.98))
                    .collect()
            })
            .collect()
    };
    // A scan point on the path hugs the obstacles at κσ_scan, but is reached with σ grown:
    // try it moved sideways too.
    let laterals = [0.0, 0.4, -0.4, 0.8, -0.8];
    let mut candidates: Vec<Vec<Vec2>> = families
        .iter()
        .flat_map(|fractions| laterals.iter().map(move |&lateral| (fractions, lateral)))
        .map(|(fractions, lateral)| fractions.iter().map(|&f| along(f, lateral)).collect())
        .collect();
    if inner == 1 {
        candidates.extend(
            detour_scan_points(&legs, belief.position, path.length())
                .into_iter()
                .map(|p| vec![p]),
        );
    }
    candidates
        .iter()
        .filter_map(|points| legs.plan_through(belief, points, horizon))
        .filter(|p| p.scans() == scans)
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
}

/// Scan points off the shortest path: cells of a lattice (every `STRIDE` cells) whose
/// distance from the start plus distance to the goal (8-connected, obstacles grown by
/// κσ_scan) is within 15 % of `shortest`, best first, at most `COUNT`.
fn detour_scan_points(legs: &LegPlanner, start: Vec2, shortest: f64) -> Vec<Vec2> {
    const STRIDE: usize = 4;
    const COUNT: usize = 40;
    let cfg = &legs.world.planner;
    let need = legs.kappa * cfg.uncertainty.sigma_scan + legs.buffer;
    let enter = |c: usize| legs.clearance[c] >= need;
    let from_start = legs.grid.distance_field(start, enter);
    let to_goal = legs.grid.distance_field(legs.world.goal, enter);
    let nx = legs.grid.columns();
    let mut cells: Vec<(f64, usize)> = (0..legs.grid.cells())
        .filter(|&c| (c % nx).is_multiple_of(STRIDE) && (c / nx).is_multiple_of(STRIDE))
        .map(|c| (from_start[c] + to_goal[c], c))
        .filter(|&(d, _)| d <= 1.15 * shortest + 1e-9)
        .collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    cells
        .into_iter()
        .take(COUNT)
        .map(|(_, c)| legs.grid.center(c))
        .collect()
}

/// The point at arc length `s` along `path` and the unit tangent there.
fn point_at(path: &GridPath, s: f64) -> (Vec2, Vec2) {
    let mut left = s;
    let mut tangent = Vec2::new(1.0, 0.0);
    for w in path.points.windows(2) {
        let seg = (w[1] - w[0]).norm();
        if seg <= 0.0 {
            continue;
        }
        tangent = (w[1] - w[0]).scale(1.0 / seg);
        if left <= seg {
            return (w[0].lerp(w[1], left / seg), tangent);
        }
        left -= seg;
    }
    (*path.points.last().expect("non-empty path"), tangent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_verified_plan_around_a_block() {
        let w = World::from_toml_str(
            r#"name = "t"
start = [0.0, 0.0]
goal = [10.0, 10.0]
bounds = { min = [-1.0, -1.0], max = [11.0, 11.0] }
[[obstacles]]
vertices = [[3.5, 3.5], [6.5, 3.5], [6.5, 6.5], [3.5, 6.5]]
"#,
            "t",
        )
        .unwrap();
        let plan = single_scan_plan(&w, &Belief::scanned_at(w.start), 0.49, 60).unwrap();
        assert_eq!(plan.scans(), 1);
        assert!(matches!(plan.steps.last(), Some(Step::Scan)));
        assert!(verify_plan(&w, &plan).is_valid());
    }

    /// A wall across the way with a 0.6 m gap 6 m out (shared with the schedule's tests).
    pub(crate) fn narrow_gap_world() -> World {
        World::from_toml_str(
            r#"name = "gap"
start = [0.0, 0.0]
goal = [8.0, 0.0]
bounds = { min = [-1.0, -3.0], max = [9.0, 3.0] }
[[obstacles]]
vertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 3.0], [6.0, 3.0]]
[[obstacles]]
vertices = [[6.0, -3.0], [6.5, -3.0], [6.5, -0.3], [6.0, -0.3]]
"#,
            "gap",
        )
        .unwrap()
    }

    /// The narrow gap: blind all the way, σ at the gap is too large, so no single-scan
    /// plan exists; the two-scan family scans before the gap.
    #[test]
    fn scans_before_a_narrow_gap() {
        let w = narrow_gap_world();
        let b = Belief::scanned_at(w.start);
        assert!(single_scan_plan(&w, &b, 0.49, 60).is_none());
        let plan = multi_scan_plan(&w, &b, 0.49, 60, 2).expect("a two-scan plan");
        assert_eq!(plan.scans(), 2);
        assert!(verify_plan(&w, &plan).is_valid());
        // The scan on the way is before the wall, close enough for σ to pass the gap.
        let mut at = b.position;
        let first_scan = plan
            .steps
            .iter()
            .find_map(|s| match s {
                Step::Move { to, .. } => {
                    at = *to;
                    None
                }
                Step::Scan => Some(at),
            })
            .unwrap();
        assert!(first_scan.x < 6.0 && first_scan.x > 3.0, "{first_scan:?}");
        // Three scans are a different plan, never cheaper here.
        let three = multi_scan_plan(&w, &b, 0.49, 60, 3).expect("a three-scan plan");
        assert_eq!(three.scans(), 3);
        assert!(three.objective > plan.objective);
    }
}
