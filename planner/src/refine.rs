//! Convex refinement of a plan on Clarabel (SOCP): the same scans, steps and obstacle
//! edges, the most clearance, and a path the snake can follow.
//!
//! Once a planner has fixed its discrete choices (which steps scan, how many steps, and
//! for every Move and obstacle the edge the segment keeps clear of), what is left is
//! convex. With the Move endpoints p₁…p_m and a slack t as variables:
//!
//! - **speed** ‖pⱼ − pⱼ₋₁‖ ≤ v·Δt exactly (second-order cones; the MILP's 16-gon is inside);
//! - **chance constraints** nₑ·p − bₑ ≥ κσ + t at both ends of every Move, for its kept edge
//!   e of every obstacle, with the plan's κ and the σ of its schedule (which the scans fix);
//! - **turning** ‖pⱼ₊₁ − 2pⱼ + pⱼ₋₁‖ ≤ L²/R_min between consecutive Moves (L = v·Δt), the
//!   chord form of curvature ≤ 1/R_min, scans in between included (the body cannot turn
//!   on the spot);
//! - **goal set** |p_m − goal|₁ ≤ tolerance, the bounds, and 0 ≤ t ≤ 1 m;
//!
//! maximising t (the smallest clearance slack over the plan) plus a small pull towards the
//! input path, so that the optimum is unique. The plan's steps, hence its execution time,
//! do not change. A plan that is not feasible for these rows (a corner tighter than R_min)
//! is reported as such, with no plan.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus, SupportedConeT,
};

use crate::geometry::Vec2;
use crate::plan::{Plan, Step};
use crate::world::World;

/// Weight of the pull towards the input path, 1/m (against 1 per metre of slack).
const PULL: f64 = 1e-3;
/// The largest slack asked for, m (it bounds the problem in an open world).
const MAX_SLACK: f64 = 1.0;

/// What a refinement gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Refined {
    /// The refined plan (same steps) and its smallest slack t, m.
    Plan { plan: Plan, slack: f64 },
    /// No path with these choices meets the rows: the turning limit (or the speed, with
    /// the kept edges) cannot be met.
    Infeasible,
    /// The solver stopped without an answer (iterations, numerics): its status.
    Unsolved(String),
}

/// Rows of A x + s = b, s in a cone, collected as triplets.
struct Rows {
    triplets: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    fn row(&mut self, terms: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(c, v) in terms {
            if v != 0.0 {
                self.triplets.push((r, c, v));
            }
        }
        self.b.push(b);
    }

    fn matrix(&self, columns: usize) -> CscMatrix<f64> {
        let mut t = self.triplets.clone();
        t.sort_by(|x, y| (x.1, x.0).cmp(&(y.1, y.0)));
        let mut colptr = vec![0usize; columns + 1];
        for &(_, c, _) in &t {
            colptr[c + 1] += 1;
        }
        for c in 0..columns {
            colptr[c + 1] += colptr[c];
        }
        CscMatrix::new(
            self.b.len(),
            columns,
            colptr,
            t.iter().map(|x| x.0).collect(),
            t.iter().map(|x| x.2).collect(),
        )
    }
}

/// A point of the path: a fixed position or Move endpoint j (columns 2j, 2j + 1).
#[derive(Clone, Copy)]
enum Point {
    Fixed(Vec2),
    Var(usize),
}

impl Point {
    /// Terms of a·p and the constant part a·p of a fixed point.
    fn dot(self, a: Vec2) -> (Vec<(usize, f64)>, f64) {
        match self {
            Point::Fixed(p) => (Vec::new(), a.dot(p)),
            Point::Var(j) => (vec![(2 * j, a.x), (2 * j + 1, a.y)], 0.0),
        }
    }
}

/// Refines `plan` in `world` at safety factor `kappa` with turning radius `turning_radius`
/// (m; `None`: no turning limit).
pub fn refine(world: &World, plan: &Plan, kappa: f64, turning_radius: Option<f64>) -> Refined {
    let cfg = &world.planner;
    let polygons = world.inflated_polygons();
    let step = cfg.step_length();
    // The path: start, then one point per Move (scans repeat the last one); σ at each.
    let mut points = vec![Point::Fixed(plan.start.position)];
    let mut originals = vec![plan.start.position];
    // (from, to) point indices and σ at both ends of every Move (a scan restarts σ).
    let mut moves: Vec<(usize, usize, f64, f64)> = Vec::new();
    let mut t = plan.start.time_since_scan;
    for s in &plan.steps {
        match *s {
            Step::Scan => t = 0.0,
            Step::Move { to, .. } => {
                points.push(Point::Var(points.len() - 1));
                originals.push(to);
                let (sa, sb) = (cfg.uncertainty.sigma(t), cfg.uncertainty.sigma(t + cfg.step_time));
                moves.push((points.len() - 2, points.len() - 1, sa, sb));
                t += cfg.step_time;
            }
        }
    }
    let m = points.len() - 1;
    if m == 0 {
        return Refined::Plan {
            plan: plan.clone(),
            slack: f64::INFINITY,
        };
    }
    let slack = 2 * m;
    let columns = 2 * m + 1;
    let mut rows = Rows {
        triplets: Vec::new(),
        b: Vec::new(),
        cones: Vec::new(),
    };
    // Clarabel's rows are s = b − A x with s in a cone: the linear rows first (one
    // nonnegative cone), then the second-order cones.
    // Chance constraints: s = n·p − offset − κσ − t ≥ 0, i.e. A = (−n for p, +1 for t) and
    // b = n·(a fixed p) − offset − κσ.
    for &(from, to, sa, sb) in &moves {
        let (pa, pb) = (originals[from], originals[to]);
        for poly in &polygons {
            // The kept edge: the one that clears the input segment best.
            let edge = poly
                .edges()
                .iter()
                .max_by(|e, f| {
                    let m = |h: &crate::geometry::HalfPlane| {
                        (h.outside_distance(pa) - kappa * sa).min(h.outside_distance(pb) - kappa * sb)
                    };
                    m(e).total_cmp(&m(f))
                })
                .expect("polygons have edges");
            for (point, sigma) in [(points[from], sa), (points[to], sb)] {
                let (terms, constant) = point.dot(edge.normal);
                let mut a: Vec<(usize, f64)> = terms.iter().map(|&(c, v)| (c, -v)).collect();
                a.push((slack, 1.0));
                rows.row(&a, constant - edge.offset - kappa * sigma);
            }
        }
    }
    // Goal set: ±(x − gx) ± (y − gy) ≤ tolerance at the last point.
    let last = points[m];
    for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let (terms, constant) = last.dot(Vec2::new(sx, sy));
        rows.row(
            &terms,
            cfg.goal_tolerance + sx * world.goal.x + sy * world.goal.y - constant,
        );
    }
    // Bounds (grown to contain the start, as the verifier's).
    let (lo, hi) = world.bounds.grown_to(plan.start.position);
    for j in 0..m {
        rows.row(&[(2 * j, 1.0)], hi.x);
        rows.row(&[(2 * j + 1, 1.0)], hi.y);
        rows.row(&[(2 * j, -1.0)], -lo.x);
        rows.row(&[(2 * j + 1, -1.0)], -lo.y);
    }
    rows.row(&[(slack, 1.0)], MAX_SLACK);
    // t ≥ 0: every chance constraint met (else the choices admit no trackable plan).
    rows.row(&[(slack, -1.0)], 0.0);
    rows.cones.push(NonnegativeConeT(rows.b.len()));
    // A 3-row cone (r; d) with r ≥ ‖d‖, d = Σ cᵢ pᵢ (points with coefficients).
    let cone = |rows: &mut Rows, radius: f64, combo: &[(Point, f64)]| {
        rows.row(&[], radius);
        for axis in 0..2 {
            let mut terms = Vec::new();
            let mut constant = 0.0;
            for &(p, c) in combo {
                match p {
                    Point::Fixed(q) => constant += c * if axis == 0 { q.x } else { q.y },
                    Point::Var(j) => terms.push((2 * j + axis, -c)),
                }
            }
            rows.row(&terms, constant);
        }
        rows.cones.push(SecondOrderConeT(3));
    };
    for &(from, to, _, _) in &moves {
        cone(&mut rows, step, &[(points[to], 1.0), (points[from], -1.0)]);
    }
    if let Some(r) = turning_radius {
        for j in 1..m {
            cone(
                &mut rows,
                step * step / r,
                &[(points[j + 1], 1.0), (points[j], -2.0), (points[j - 1], 1.0)],
            );
        }
    }
    // Objective: −t + PULL Σ ‖pⱼ − pⱼ⁰‖² (½xᵀPx + qᵀx with P = 2·PULL on the points).
    let mut q = vec![0.0; columns];
    for j in 0..m {
        q[2 * j] = -2.0 * PULL * originals[j + 1].x;
        q[2 * j + 1] = -2.0 * PULL * originals[j + 1].y;
    }
    q[slack] = -1.0;
    let p_matrix = CscMatrix::new(
        columns,
        columns,
        (0..=columns).map(|c| c.min(2 * m)).collect(),
        (0..2 * m).collect(),
        vec![2.0 * PULL; 2 * m],
    );
    let a_matrix = rows.matrix(columns);
    let settings = match DefaultSettingsBuilder::default().verbose(false).max_iter(200).build() {
        Ok(s) => s,
        Err(e) => return Refined::Unsolved(format!("settings: {e:?}")),
    };
    let mut solver = match DefaultSolver::new(&p_matrix, &q, &a_matrix, &rows.b, &rows.cones, settings) {
        Ok(s) => s,
        Err(e) => return Refined::Unsolved(format!("{e:?}")),
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Refined::Infeasible,
        other => return Refined::Unsolved(format!("{other:?}")),
    }
    let x = &solver.solution.x;
    let mut steps = Vec::with_capacity(plan.steps.len());
    let mut j = 0;
    for s in &plan.steps {
        match *s {
            Step::Scan => steps.push(Step::Scan),
            Step::Move { sigma, .. } => {
                steps.push(Step::Move {
                    to: Vec2::new(x[2 * j], x[2 * j + 1]),
                    sigma,
                });
                j += 1;
            }
        }
    }
    Refined::Plan {
        plan: Plan {
            start: plan.start,
            steps,
            horizon: plan.horizon,
            objective: plan.objective,
        },
        slack: x[slack],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::block_world;
    use crate::milp::MilpPlanner;
    use crate::plan::Belief;
    use crate::planner::Planner;
    use crate::risk::RiskAllocation;
    use crate::verify::verify_plan;

    fn milp_plan(w: &World) -> (Plan, f64) {
        let plan = MilpPlanner.plan(w, &Belief::scanned_at(w.start)).unwrap().plan.unwrap();
        let kappa = RiskAllocation::new(&w.planner, w.obstacles.len(), plan.horizon).kappa;
        (plan, kappa)
    }

    /// max ‖pⱼ₊₁ − 2pⱼ + pⱼ₋₁‖ over the path (start and Move endpoints).
    fn largest_bend(plan: &Plan) -> f64 {
        let p = plan.waypoints();
        let mut path = vec![plan.start.position];
        for q in p {
            if path.last() != Some(&q) {
                path.push(q);
            }
        }
        path.windows(3)
            .map(|w| (w[2] - w[1] * 2.0 + w[0]).norm())
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_refined_plan_keeps_its_steps_passes_the_verifier_and_gains_clearance() {
        let w = block_world();
        let (plan, kappa) = milp_plan(&w);
        let before = verify_plan(&w, &plan).min_margin;
        let Refined::Plan { plan: refined, slack } = refine(&w, &plan, kappa, None) else {
            panic!("no refinement");
        };
        assert_eq!((refined.moves(), refined.scans()), (plan.moves(), plan.scans()));
        let check = verify_plan(&w, &refined);
        assert!(check.is_valid(), "{:?}", check.violations);
        assert!(slack >= before - 1e-6, "slack {slack} against the MILP's {before}");
        assert!(
            check.min_margin >= slack - 1e-6,
            "verified {} < slack {slack}",
            check.min_margin
        );
        assert!(slack > before + 1e-3, "nothing gained: {slack} vs {before}");
    }

    #[test]
    fn a_turning_limit_bounds_every_bend() {
        let w = block_world();
        let (plan, kappa) = milp_plan(&w);
        let step = w.planner.step_length();
        let radius = 2.0;
        let Refined::Plan { plan: refined, .. } = refine(&w, &plan, kappa, Some(radius)) else {
            panic!("no refinement with R = {radius} m");
        };
        assert!(verify_plan(&w, &refined).is_valid());
        let limit = step * step / radius;
        assert!(
            largest_bend(&refined) <= limit * (1.0 + 1e-6) + 1e-9,
            "{} > {limit}",
            largest_bend(&refined)
        );
        assert!(
            largest_bend(&plan) > limit,
            "the MILP plan bent less than the limit already"
        );
    }

    #[test]
    fn a_corner_too_sharp_for_the_radius_is_infeasible() {
        // The block stands between start and goal: a path with (almost) no bend cannot pass.
        let w = block_world();
        let (plan, kappa) = milp_plan(&w);
        assert_eq!(refine(&w, &plan, kappa, Some(1e4)), Refined::Infeasible);
    }

    #[test]
    fn a_plan_without_moves_is_its_own_refinement() {
        let w = block_world();
        let plan = Plan {
            start: Belief::scanned_at(w.goal),
            steps: vec![Step::Scan],
            horizon: 1,
            objective: 100.0,
        };
        assert!(matches!(refine(&w, &plan, 2.0, Some(0.4)), Refined::Plan { .. }));
    }
}
