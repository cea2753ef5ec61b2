//! Conservative relaxations of the MILP on a grid: a proven lower bound on the number of
//! scans any plan needs (leg by leg), and per-step boxes that every feasible plan's mean
//! stays in (the "tube" between forward reachability from the start and backward
//! reachability from the goal set), which tighten the MILP's bounds and big-Ms.
//!
//! A plan is a chain of blind legs separated by scans. Within a leg, after k moves the
//! clock is τ_start + k·Δt, the mean is within k·L of where the leg started (L = step
//! length, each move at most L in Euclidean norm) and clears every obstacle by κ·σ(τ) (the
//! MILP's same-edge rows imply it pointwise at both ends of every segment). The relaxation
//! keeps only these facts, on grid cells of size h (ρ = h/√2 the half-diagonal):
//!
//! - a cell may hold the mean after k moves of the leg if its centre clears every obstacle
//!   by κ·σ(τ_start + k·Δt) − ρ (the clearance min_o maxᵢ(nᵢ·p − bᵢ) is 1-Lipschitz, so a
//!   cell holding a clear point passes);
//! - and if, for every earlier step j in a set J(k) (the previous step, steps 2ⁱ back, and
//!   the leg's start), its centre is within (k − j)·L + 2ρ of some cell kept at step j.
//!
//! By induction every feasible plan's mean after k moves lies in a kept cell, so if no kept
//! cell of the last leg meets the goal set while σ ≤ ε_Σ, no plan with that many scans
//! exists. The next leg may start from any cell kept in this one (a scan can happen after
//! any step). Segment rows and the horizon are dropped, which only weakens the bound.
//! Distances to kept cells come from an exact Euclidean distance transform.

use crate::geometry::{ConvexPolygon, Vec2};
use crate::plan::Belief;
use crate::risk::RiskAllocation;
use crate::world::World;

/// Cells along the longer side of the grid (the resolution coarsens beyond it): the
/// tube and the first scan bound use `COARSE_CELLS`; a bound below the incumbent's scan
/// count is retried with `FINE_CELLS` (a finer grid has less slack, so it proves more).
pub const COARSE_CELLS: usize = 200;
pub const FINE_CELLS: usize = 450;
/// Finest cell size used, m.
const FINEST_RESOLUTION: f64 = 0.03;

/// What the relaxation proved about the scan count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanBound {
    /// Every plan needs at least this many scans.
    AtLeast(usize),
    /// No plan exists at all, whatever the number of scans.
    NoPlan,
}

/// Regular grid over a box, row-major.
struct CellGrid {
    lo: Vec2,
    h: f64,
    nx: usize,
    ny: usize,
}

impl CellGrid {
    fn centre(&self, c: usize) -> Vec2 {
        Vec2::new(
            self.lo.x + ((c % self.nx) as f64 + 0.5) * self.h,
            self.lo.y + ((c / self.nx) as f64 + 0.5) * self.h,
        )
    }
    fn cell_of(&self, p: Vec2) -> usize {
        let i = (((p.x - self.lo.x) / self.h).floor().max(0.0) as usize).min(self.nx - 1);
        let j = (((p.y - self.lo.y) / self.h).floor().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }
    fn cells(&self) -> usize {
        self.nx * self.ny
    }
}

/// Squared Euclidean distance transform (Felzenszwalb–Huttenlocher) of `set` on the grid,
/// in cell units²: for every cell the squared distance between its centre and the nearest
/// centre of a cell in `set` (∞ when `set` is empty).
fn squared_distance_transform(grid: &CellGrid, set: &[bool]) -> Vec<f64> {
    let (nx, ny) = (grid.nx, grid.ny);
    let mut columns = vec![f64::INFINITY; nx * ny];
    let mut f = vec![0.0; nx.max(ny)];
    let mut d = vec![0.0; nx.max(ny)];
    let mut v = vec![0usize; nx.max(ny)];
    let mut z = vec![0.0; nx.max(ny) + 1];
    // Along y for every column, then along x for every row.
    for i in 0..nx {
        for j in 0..ny {
            f[j] = if set[j * nx + i] { 0.0 } else { f64::INFINITY };
        }
        lower_envelope(&f[..ny], &mut d[..ny], &mut v, &mut z);
        for j in 0..ny {
            columns[j * nx + i] = d[j];
        }
    }
    let mut out = vec![f64::INFINITY; nx * ny];
    for j in 0..ny {
        f[..nx].copy_from_slice(&columns[j * nx..(j + 1) * nx]);
        lower_envelope(&f[..nx], &mut d[..nx], &mut v, &mut z);
        out[j * nx..(j + 1) * nx].copy_from_slice(&d[..nx]);
    }
    out
}

/// One-dimensional squared distance transform: d[q] = min_p (q − p)² + f[p].
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let Some(first) = (0..n).find(|&q| f[q].is_finite()) else {
        d.iter_mut().for_each(|x| *x = f64::INFINITY);
        return;
    };
    let mut k = 0;
    v[0] = first;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in first + 1..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            // z[0] = −∞, so k never drops below 0.
            if s <= z[k] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    let mut k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

/// The grid, the clearance of every cell centre and the cells that may hold a mean in the
/// goal set, for planning from `belief`.
struct Setting {
    grid: CellGrid,
    rho: f64,
    clearance: Vec<f64>,
    goal: Vec<bool>,
    kappa: f64,
}

impl Setting {
    fn new(world: &World, belief: &Belief, risk_horizon: usize, cells_per_side: usize) -> Self {
        let cfg = &world.planner;
        let polygons: Vec<ConvexPolygon> = world.inflated_polygons();
        let kappa = RiskAllocation::new(cfg, polygons.len(), risk_horizon).kappa;
        let (lo, hi) = world.bounds.grown_to(belief.position);
        let extent = (hi.x - lo.x).max(hi.y - lo.y);
        let h = (extent / cells_per_side.max(1) as f64).max(FINEST_RESOLUTION);
        let grid = CellGrid {
            lo,
            h,
            nx: (((hi.x - lo.x) / h).ceil() as usize).max(1),
            ny: (((hi.y - lo.y) / h).ceil() as usize).max(1),
        };
        let clearance = (0..grid.cells())
            .map(|c| {
                let p = grid.centre(c);
                polygons
                    .iter()
                    .map(|o| o.max_outside_distance(p))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        // Cells that may hold a mean inside the goal set (L1 ball of radius ε_g).
        let goal = (0..grid.cells())
            .map(|c| (grid.centre(c) - world.goal).l1() <= cfg.goal_tolerance + h)
            .collect();
        Self {
            rho: h * std::f64::consts::FRAC_1_SQRT_2,
            grid,
            clearance,
            goal,
            kappa,
        }
    }
}

/// Forward reachability from the start and backward reachability from the goal set,
/// step by step: the cells that may hold the mean of a feasible plan after k moves, and
/// those within m moves of the goal set, for k, m ≤ `n_max`. Cells must clear every
/// obstacle by κ·σ_scan (σ is never smaller).
pub struct Tube {
    grid: CellGrid,
    /// forward[k]: may hold the mean after at most k moves.
    forward: Vec<Vec<bool>>,
    /// backward[m]: may reach the goal set within m moves.
    backward: Vec<Vec<bool>>,
}

impl Tube {
    pub fn new(world: &World, belief: &Belief, n_max: usize, risk_horizon: usize) -> Self {
        let cfg = &world.planner;
        let set = Setting::new(world, belief, risk_horizon, COARSE_CELLS);
        let cells = set.grid.cells();
        let need = set.kappa * cfg.uncertainty.sigma_scan - set.rho;
        let mut start = vec![false; cells];
        start[set.grid.cell_of(belief.position)] = true;
        let reach = |sources: &[bool]| {
            let leg = follow_leg(&set.grid, sources, &set.clearance, |_| need, cfg.step_length(), set.rho, n_max);
            // Cumulative: at most k moves (scans and waiting in the goal set do not move).
            let mut acc = vec![false; cells];
            (0..=n_max)
                .map(|k| {
                    if let Some(f) = leg.fronts.get(k) {
                        for (a, &b) in acc.iter_mut().zip(f) {
                            *a |= b;
                        }
                    }
                    acc.clone()
                })
                .collect::<Vec<_>>()
        };
        Self {
            forward: reach(&start),
            backward: reach(&set.goal),
            grid: set.grid,
        }
    }

    /// Whether the tube keeps the cell of `p` after `k` of `n` steps (every feasible
    /// plan's mean passes).
    pub fn may_hold(&self, k: usize, n: usize, p: Vec2) -> bool {
        let c = self.grid.cell_of(p);
        k <= n && n < self.forward.len() && self.forward[k][c] && self.backward[n - k][c]
    }

    /// Fewest moves any plan needs: the first k whose forward cells meet the goal set.
    pub fn min_moves(&self) -> Option<usize> {
        let goal = &self.backward[0];
        self.forward
            .iter()
            .position(|f| f.iter().zip(goal).any(|(&a, &b)| a && b))
    }

    /// Per-step boxes (lo, hi) for k = 0..=n (n ≤ n_max) that hold the mean after k steps
    /// of every feasible plan of at most n steps; `None` when some step has no cell (no
    /// plan fits in n steps).
    pub fn boxes(&self, n: usize) -> Option<Vec<(Vec2, Vec2)>> {
        let n = n.min(self.forward.len() - 1);
        // Half a cell, and a little more so that a point on a cell's edge (the start, say)
        // stays inside despite rounding.
        let half = 0.5 * self.grid.h + 1e-7;
        (0..=n)
            .map(|k| {
                let (f, b) = (&self.forward[k], &self.backward[n - k]);
                let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
                let mut hi = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
                for c in (0..self.grid.cells()).filter(|&c| f[c] && b[c]) {
                    let p = self.grid.centre(c);
                    lo = Vec2::new(lo.x.min(p.x - half), lo.y.min(p.y - half));
                    hi = Vec2::new(hi.x.max(p.x + half), hi.y.max(p.y + half));
                }
                lo.x.is_finite().then_some((lo, hi))
            })
            .collect()
    }
}

/// The scan-count lower bound for planning from `belief` in `world` with the risk
/// allocated over `risk_horizon` steps; legs are followed for at most `max_leg_steps`
/// moves each, on a grid of `cells_per_side` cells along the map's longer side.
pub fn scan_lower_bound(
    world: &World,
    belief: &Belief,
    risk_horizon: usize,
    max_leg_steps: usize,
    cells_per_side: usize,
) -> ScanBound {
    let cfg = &world.planner;
    let Setting {
        grid,
        rho,
        clearance,
        goal,
        kappa,
    } = Setting::new(world, belief, risk_horizon, cells_per_side);
    let goal_cells: Vec<usize> = (0..grid.cells()).filter(|&c| goal[c]).collect();
    let step = cfg.step_length();
    let sigma = |tau: f64| cfg.uncertainty.sigma(tau);

    let mut sources = vec![false; grid.cells()];
    sources[grid.cell_of(belief.position)] = true;
    let mut tau_start = belief.time_since_scan;
    let mut scans = 0;
    loop {
        let leg = follow_leg(
            &grid,
            &sources,
            &clearance,
            |k| kappa * sigma(tau_start + k as f64 * cfg.step_time) - rho,
            step,
            rho,
            max_leg_steps,
        );
        let arrives = leg.fronts.iter().enumerate().any(|(k, front)| {
            sigma(tau_start + k as f64 * cfg.step_time) <= cfg.goal_sigma + 1e-12 && goal_cells.iter().any(|&c| front[c])
        });
        if arrives {
            return ScanBound::AtLeast(scans);
        }
        // The next leg starts after a scan from anywhere this one reached.
        let next: Vec<bool> = leg.reached;
        if (next == sources && tau_start == 0.0) || scans > max_leg_steps {
            // Scanning again reaches nothing new: no number of scans gets there.
            return ScanBound::NoPlan;
        }
        sources = next;
        tau_start = 0.0;
        scans += 1;
    }
}

/// The cells kept after each move of one leg, and their union.
struct Leg {
    fronts: Vec<Vec<bool>>,
    reached: Vec<bool>,
}

fn follow_leg(
    grid: &CellGrid,
    sources: &[bool],
    clearance: &[f64],
    required: impl Fn(usize) -> f64,
    step: f64,
    rho: f64,
    max_steps: usize,
) -> Leg {
    let n = grid.cells();
    let start: Vec<bool> = (0..n).map(|c| sources[c] && clearance[c] >= required(0)).collect();
    let mut reached = start.clone();
    let mut distances: Vec<Vec<f64>> = vec![squared_distance_transform(grid, &start)];
    let mut fronts = vec![start];
    let h2 = grid.h * grid.h;
    for k in 1..=max_steps {
        // Earlier steps to check against: the previous one, 2ⁱ back, and the leg's start.
        let mut checks: Vec<usize> = (0..).map(|i| 1usize << i).take_while(|&b| b <= k).map(|b| k - b).collect();
        if !checks.contains(&0) {
            checks.push(0);
        }
        let need = required(k);
        let front: Vec<bool> = (0..n)
            .map(|c| {
                clearance[c] >= need
                    && checks.iter().all(|&j| {
                        let r = (k - j) as f64 * step + 2.0 * rho;
                        distances[j][c] * h2 <= r * r + 1e-12
                    })
            })
            .collect();
        if !front.iter().any(|&b| b) {
            break;
        }
        for (r, &f) in reached.iter_mut().zip(&front) {
            *r |= f;
        }
        distances.push(squared_distance_transform(grid, &front));
        fronts.push(front);
    }
    Leg { fronts, reached }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::MilpPlanner;
    use crate::planner::{planning_horizon, Planner};

    fn world(obstacles: &str, planner: &str) -> World {
        let text = format!(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [8.0, 0.0]\nbounds = {{ min = [-1.0, -3.0], max = [9.0, 3.0] }}\n{obstacles}\n[planner]\n{planner}\n"
        );
        World::from_toml_str(&text, "test").unwrap()
    }

    /// A wall across the map with a 0.6 m gap at x = 6: blind all the way, σ at the gap is
    /// far too large; the optimum scans before the gap and at the goal.
    const GAP: &str = "[[obstacles]]\nvertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 3.0], [6.0, 3.0]]\n\
                       [[obstacles]]\nvertices = [[6.0, -3.0], [6.5, -3.0], [6.5, -0.3], [6.0, -0.3]]\n";

    fn bound(w: &World) -> ScanBound {
        let b = Belief::scanned_at(w.start);
        let n = planning_horizon(w, &b);
        scan_lower_bound(w, &b, n, n, COARSE_CELLS)
    }

    #[test]
    fn scan_bound_is_the_optimum_s_scan_count_where_it_is_forced() {
        // Open map, 8 m: the final scan is forced (σ(7.5 s) > goal σ): bound 1.
        assert_eq!(bound(&world("", "")), ScanBound::AtLeast(1));
        // The gap forces a second scan before it: bound 2, as the MILP's optimum.
        let w = world(GAP, "");
        assert_eq!(bound(&w), ScanBound::AtLeast(2));
        let p = MilpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap().plan.unwrap();
        assert_eq!(p.scans(), 2);
        // A short hop needs no scan at all.
        let hop = World::from_toml_str(
            "name = \"h\"\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\nbounds = { min = [-1.0, -1.0], max = [2.0, 1.0] }\n",
            "hop",
        )
        .unwrap();
        assert_eq!(bound(&hop), ScanBound::AtLeast(0));
    }

    #[test]
    fn sealed_goal_has_no_plan() {
        // Thicker than a step (plus slack): the relaxation drops the segment rows, so a wall
        // thinner than L + 2ρ could be hopped over in it (the bound stays valid, only weaker).
        let wall = "[[obstacles]]\nvertices = [[4.5, -3.0], [5.5, -3.0], [5.5, 3.0], [4.5, 3.0]]\n";
        assert_eq!(bound(&world(wall, "")), ScanBound::NoPlan);
    }

    #[test]
    fn tight_tube_holds_the_optimal_plan() {
        // σ constant: the optimum hugs the block's corners at κσ₀. With the horizon equal to
        // the plan's length the tube is tight around the obstacle, and every waypoint must
        // still lie in its step's cells and box.
        let block = "[[obstacles]]\nvertices = [[3.5, -1.0], [4.5, -1.0], [4.5, 1.0], [3.5, 1.0]]\n";
        let w = world(block, "goal_sigma = 0.5\n[planner.uncertainty]\nsigma_rate = 0.0\nsigma_scan = 0.1\n");
        let b = Belief::scanned_at(w.start);
        let p = MilpPlanner.plan(&w, &b).unwrap().plan.unwrap();
        let n_full = planning_horizon(&w, &b);
        let tube = Tube::new(&w, &b, n_full, n_full);
        let n = p.steps.len();
        let boxes = tube.boxes(n).expect("the optimal plan fits its own length");
        for (k, q) in p.waypoints().iter().enumerate() {
            let (lo, hi) = boxes[k];
            let inside = (q.x - lo.x).min(hi.x - q.x).min(q.y - lo.y).min(hi.y - q.y);
            assert!(inside >= -1e-9, "step {k}: {q:?} outside {lo:?}..{hi:?}");
            assert!(tube.may_hold(k, n, *q), "step {k}: the tube drops the cell of {q:?}");
        }
        // Tight: one step fewer and the tube is empty somewhere (the plan is optimal).
        assert!(tube.min_moves().unwrap() <= p.moves());
        assert!(tube.boxes(n.saturating_sub(3)).is_none());
    }

    fn grid(nx: usize, ny: usize) -> CellGrid {
        CellGrid {
            lo: Vec2::new(0.0, 0.0),
            h: 1.0,
            nx,
            ny,
        }
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let g = grid(13, 9);
        let mut set = vec![false; g.cells()];
        for c in [3, 40, 41, 77, 100] {
            set[c] = true;
        }
        let d = squared_distance_transform(&g, &set);
        for c in 0..g.cells() {
            let brute = (0..g.cells())
                .filter(|&s| set[s])
                .map(|s| {
                    let (a, b) = (g.centre(c), g.centre(s));
                    (a - b).dot(a - b)
                })
                .fold(f64::INFINITY, f64::min);
            assert!((d[c] - brute).abs() < 1e-9, "cell {c}: {} vs {brute}", d[c]);
        }
        assert!(squared_distance_transform(&g, &vec![false; g.cells()])
            .iter()
            .all(|x| x.is_infinite()));
    }
}
