//! The SOCP of the refinement: with the plan's discrete choices fixed (which steps scan,
//! how many Moves, and for every Move and obstacle the edge the segment keeps clear of),
//! what is left is convex. With the Move endpoints p₁…p_m and a slack t as variables:
//!
//! - **speed** ‖pⱼ − pⱼ₋₁‖ ≤ L = v·Δt exactly (second-order cones; the MILP's 16-gon is
//!   inside);
//! - **chance constraints** nₑ·p − bₑ ≥ κσ + t at both ends of every Move, for its kept
//!   edge e of every obstacle (the edge that clears the input segment best), with the
//!   plan's κ and the σ of its schedule (which the scans fix). Both ends on one edge, with
//!   σ linear in between, keep the whole segment κσ clear (no corner cutting). The start
//!   is fixed, so its rows are left out (the input plan meets them);
//! - **turning** ‖pⱼ₊₁ − 2pⱼ + pⱼ₋₁‖ ≤ L²/R_min over consecutive path points (the start,
//!   the point one step behind it along the robot's heading when that is known, and every
//!   Move's end; scans in between included: the body cannot turn on the spot). For
//!   steps of length L this is the chord form of curvature ≤ 1/R_min: the heading turns
//!   by at most 2·asin(L / 2R_min) per step;
//! - **goal set** |p_m − goal|₁ ≤ tolerance, the bounds, and 0 ≤ t ≤ 1 m;
//!
//! maximising t (the smallest clearance slack over the plan) plus a small pull towards the
//! input path, so that the optimum is unique. The number of steps, hence the execution
//! time, does not change.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus, SupportedConeT,
};

use crate::error_shape::move_errors;
use crate::geometry::{HalfPlane, Vec2};
use crate::path_frame::Sym2;
use crate::plan::{Belief, Step};
use crate::world::World;

/// σ of the error along an edge's outward normal `n` (unit): |M n|, or M's scalar itself
/// when M is isotropic.
pub(crate) fn edge_sigma(m: Sym2, n: Vec2) -> f64 {
    if m.is_scalar() {
        m.xx
    } else {
        m.sigma_along(n)
    }
}

/// Weight of the pull towards the input path, 1/m (against 1 per metre of slack).
const PULL: f64 = 1e-3;
/// The largest slack asked for, m (it bounds the problem in an open world).
const MAX_SLACK: f64 = 1.0;

/// What one SOCP solve gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Solved {
    /// Every Move's new end, in step order, and the smallest clearance slack t, m.
    Path { ends: Vec<Vec2>, slack: f64 },
    /// No path with these choices meets the rows (a corner tighter than R_min, or a
    /// heading the first steps cannot turn from).
    Infeasible,
    /// The solver stopped without an answer (iterations, numerics): its status.
    Unsolved(String),
}

/// The problem: the plan's start and steps (the Moves' ends are the input path), its κ,
/// and the turning limit.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    pub world: &'a World,
    pub start: Belief,
    pub steps: &'a [Step],
    pub kappa: f64,
    /// Smallest turning radius, m (None: no turning limit).
    pub turning_radius: Option<f64>,
    /// The robot's heading at the start, rad from +x (None: free).
    pub heading: Option<f64>,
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

/// Solves `problem`.
pub fn solve(problem: &Problem) -> Solved {
    let Problem {
        world,
        start,
        steps,
        kappa,
        turning_radius,
        heading,
    } = *problem;
    let cfg = &world.planner;
    let polygons = world.inflated_polygons();
    let step = cfg.step_length();
    // The path: start, then one point per Move (scans repeat the last one).
    let mut points = vec![Point::Fixed(start.position)];
    let mut originals = vec![start.position];
    // (from, to) point indices and the error matrix at both ends of every Move (a scan
    // restarts it), from the input plan's directions.
    let errors = move_errors(world, &start, steps);
    let mut moves: Vec<(usize, usize, Sym2, Sym2)> = Vec::new();
    for e in &errors {
        points.push(Point::Var(points.len() - 1));
        originals.push(e.to);
        moves.push((points.len() - 2, points.len() - 1, e.start, e.end));
    }
    let m = points.len() - 1;
    if m == 0 {
        return Solved::Path {
            ends: Vec::new(),
            slack: MAX_SLACK,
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
    for &(from, to, ma, mb) in &moves {
        let (pa, pb) = (originals[from], originals[to]);
        for poly in &polygons {
            let clears =
                |h: &HalfPlane| (h.outside_distance(pa) - kappa * edge_sigma(ma, h.normal)).min(h.outside_distance(pb) - kappa * edge_sigma(mb, h.normal));
            let edge = poly
                .edges()
                .iter()
                .max_by(|e, f| clears(e).total_cmp(&clears(f)))
                .expect("polygons have edges");
            // The start is fixed: its row is a constant that no choice of the ends changes,
            // and it would cap t.
            for (point, shape) in [(points[from], ma), (points[to], mb)] {
                if matches!(point, Point::Fixed(_)) {
                    continue;
                }
                let sigma = edge_sigma(shape, edge.normal);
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
    let (lo, hi) = world.bounds.grown_to(start.position);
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
        // The point one step behind the start along the heading: the first Move turns from
        // the way the body lies.
        let behind = heading.map(|h| Point::Fixed(start.position - Vec2::new(h.cos(), h.sin()) * step));
        let path: Vec<Point> = behind.into_iter().chain(points.iter().copied()).collect();
        for w in path.windows(3) {
            cone(&mut rows, step * step / r, &[(w[2], 1.0), (w[1], -2.0), (w[0], 1.0)]);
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
        Err(e) => return Solved::Unsolved(format!("settings: {e:?}")),
    };
    let mut solver = match DefaultSolver::new(&p_matrix, &q, &a_matrix, &rows.b, &rows.cones, settings) {
        Ok(s) => s,
        Err(e) => return Solved::Unsolved(format!("{e:?}")),
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Solved::Infeasible,
        other => return Solved::Unsolved(format!("{other:?}")),
    }
    let x = &solver.solution.x;
    Solved::Path {
        ends: (0..m).map(|j| Vec2::new(x[2 * j], x[2 * j + 1])).collect(),
        slack: x[slack],
    }
}
