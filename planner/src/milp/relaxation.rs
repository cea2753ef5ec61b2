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
//! - if, for every earlier step j in a set J(k) (the previous step, steps 2ⁱ back, and
//!   the leg's start), its centre is within (k − j)·L + 2ρ of some cell kept at step j;
//! - and if, for every obstacle, one edge is cleared (by the ρ-lowered margins) both at it
//!   and at some cell kept at step k − 1 within L + 2ρ: the MILP's segment rows, so a move
//!   cannot cut a corner (module `grid`).
//!
//! By induction every feasible plan's mean after k moves lies in a kept cell, so if no kept
//! cell of the last leg meets the goal set while σ ≤ ε_Σ, no plan with that many scans
//! exists. The next leg may start from any cell kept in this one (a scan can happen after
//! any step). The horizon is dropped, which only weakens the bound. Distances to kept
//! cells come from an exact Euclidean distance transform. Module `move_bound` follows the
//! same legs with the scan count kept, for a lower bound on the moves per scan count.

use crate::geometry::Vec2;
use crate::plan::Belief;
use crate::world::World;

use super::grid::{follow_leg, CellGrid, Setting};

/// Cells along the longer side of the grid (the resolution coarsens beyond it): the
/// tube and the first scan bound use `COARSE_CELLS`; a bound below the incumbent's scan
/// count is retried with `FINE_CELLS` (a finer grid has less slack, so it proves more).
pub const COARSE_CELLS: usize = 200;
pub const FINE_CELLS: usize = 450;

/// What the relaxation proved about the scan count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanBound {
    /// Every plan needs at least this many scans.
    AtLeast(usize),
    /// No plan exists at all, whatever the number of scans.
    NoPlan,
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
            let leg = follow_leg(&set, sources, |_| need, cfg.step_length(), n_max, &|_| None);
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

    /// The cells from which the goal set may be reached within `moves` moves, if the tube
    /// was followed that far (`None`: no information).
    pub(super) fn may_reach_goal_within(&self, moves: usize) -> Option<&[bool]> {
        self.backward.get(moves).map(Vec::as_slice)
    }

    /// Whether the tube's cells are those of `grid` (its masks index that grid).
    pub(super) fn is_on(&self, grid: &CellGrid) -> bool {
        let g = &self.grid;
        (g.lo.x, g.lo.y, g.h, g.nx, g.ny) == (grid.lo.x, grid.lo.y, grid.h, grid.nx, grid.ny)
    }

    /// Fewest moves any plan needs: the first k whose forward cells meet the goal set.
    pub fn min_moves(&self) -> Option<usize> {
        let goal = &self.backward[0];
        self.forward
            .iter()
            .position(|f| f.iter().zip(goal).any(|(&a, &b)| a && b))
    }

    /// Per-step regions for k = 0..=n (n ≤ n_max) that hold the mean after k steps of
    /// every feasible plan of at most n steps; `None` when some step has no cell (no plan
    /// fits in n steps).
    pub fn regions(&self, n: usize) -> Option<Vec<StepRegion>> {
        let n = n.min(self.forward.len() - 1);
        // Half a cell, and a little more so that a point on a cell's edge (the start, say)
        // stays inside despite rounding.
        let half = 0.5 * self.grid.h + 1e-7;
        (0..=n)
            .map(|k| {
                let (f, b) = (&self.forward[k], &self.backward[n - k]);
                let centres: Vec<Vec2> = (0..self.grid.cells())
                    .filter(|&c| f[c] && b[c])
                    .map(|c| self.grid.centre(c))
                    .collect();
                let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
                let mut hi = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
                for p in &centres {
                    lo = Vec2::new(lo.x.min(p.x - half), lo.y.min(p.y - half));
                    hi = Vec2::new(hi.x.max(p.x + half), hi.y.max(p.y + half));
                }
                lo.x.is_finite().then_some(StepRegion { lo, hi, centres, half })
            })
            .collect()
    }

    /// Per-step boxes (lo, hi) of `regions(n)`.
    pub fn boxes(&self, n: usize) -> Option<Vec<(Vec2, Vec2)>> {
        self.regions(n).map(|r| r.iter().map(|s| (s.lo, s.hi)).collect())
    }
}

/// Where the tube keeps the mean at one step: square cells (centres, half side) and
/// their bounding box.
#[derive(Debug, Clone)]
pub struct StepRegion {
    pub lo: Vec2,
    pub hi: Vec2,
    pub centres: Vec<Vec2>,
    /// Half the cell side (a hair more, for rounding), m.
    pub half: f64,
}

impl StepRegion {
    /// The largest value of a·p over the region (an upper bound: over the cells).
    pub fn max_along(&self, a: Vec2) -> f64 {
        let corner = self.half * (a.x.abs() + a.y.abs());
        self.centres.iter().map(|c| a.dot(*c)).fold(f64::NEG_INFINITY, f64::max) + corner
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
    let set = Setting::new(world, belief, risk_horizon, cells_per_side);
    let (grid, rho, kappa) = (&set.grid, set.rho, set.kappa);
    let goal_cells: Vec<usize> = (0..grid.cells()).filter(|&c| set.goal[c]).collect();
    let step = cfg.step_length();
    let sigma = |tau: f64| cfg.uncertainty.sigma(tau);

    let mut sources = vec![false; grid.cells()];
    sources[grid.cell_of(belief.position)] = true;
    let mut tau_start = belief.time_since_scan;
    let mut scans = 0;
    loop {
        let leg = follow_leg(
            &set,
            &sources,
            |k| kappa * sigma(tau_start + k as f64 * cfg.step_time) - rho,
            step,
            max_leg_steps,
            &|_| None,
        );
        let arrives = leg.fronts.iter().enumerate().any(|(k, front)| {
            sigma(tau_start + k as f64 * cfg.step_time) <= cfg.goal_sigma + 1e-12
                && goal_cells.iter().any(|&c| front[c])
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

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::milp::MilpPlanner;
    use crate::planner::{planning_horizon, Planner};

    /// An 8 m dash along x (map −1…9 × −3…3) with `obstacles` and `planner` settings.
    pub(in crate::milp) fn world(obstacles: &str, planner: &str) -> World {
        let text = format!(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [8.0, 0.0]\nbounds = {{ min = [-1.0, -3.0], max = [9.0, 3.0] }}\n{obstacles}\n[planner]\n{planner}\n"
        );
        World::from_toml_str(&text, "test").unwrap()
    }

    /// A wall across the map with a 0.6 m gap at x = 6: blind all the way, σ at the gap is
    /// far too large; the optimum scans before the gap and at the goal.
    pub(in crate::milp) const GAP: &str =
        "[[obstacles]]\nvertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 3.0], [6.0, 3.0]]\n\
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
        let p = MilpPlanner
            .plan(&w, &Belief::scanned_at(w.start))
            .unwrap()
            .plan
            .unwrap();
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
        // A wall across the map: no leg gets past it (the segment rows also keep a move
        // from hopping over a wall thinner than a step).
        let wall = "[[obstacles]]\nvertices = [[4.5, -3.0], [5.5, -3.0], [5.5, 3.0], [4.5, 3.0]]\n";
        assert_eq!(bound(&world(wall, "")), ScanBound::NoPlan);
    }

    #[test]
    fn tight_tube_holds_the_optimal_plan() {
        // σ constant: the optimum hugs the block's corners at κσ₀. With the horizon equal to
        // the plan's length the tube is tight around the obstacle, and every waypoint must
        // still lie in its step's cells and box.
        let block = "[[obstacles]]\nvertices = [[3.5, -1.0], [4.5, -1.0], [4.5, 1.0], [3.5, 1.0]]\n";
        let w = world(
            block,
            "goal_sigma = 0.5\n[planner.uncertainty]\nsigma_rate = 0.0\nsigma_scan = 0.1\n",
        );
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
}

#[cfg(test)]
mod region_tests {
    use super::*;
    use crate::milp::formulation::{build_stage, ScanCount};
    use crate::milp::highs_backend::{solve, SolveOptions};
    use crate::planner::planning_horizon;

    /// A diagonal dash past a block that sits in the corner of the tube's boxes but off its
    /// cells: the cells rule out the block's edges (or the whole block) where the boxes
    /// cannot, and the optimum stays the same.
    #[test]
    fn tube_cells_rule_out_edges_their_boxes_keep() {
        // A diamond on the diagonal (the plan goes around it) and one beside the band.
        let text = "name = \"diag\"\nstart = [0.0, 0.0]\ngoal = [6.0, 6.0]\n\
                    bounds = { min = [-1.0, -1.0], max = [7.0, 7.0] }\n\
                    [[obstacles]]\nvertices = [[3.0, 2.5], [3.5, 3.0], [3.0, 3.5], [2.5, 3.0]]\n\
                    [[obstacles]]\nvertices = [[1.0, 2.6], [1.4, 3.0], [1.0, 3.4], [0.6, 3.0]]\n\
                    [planner]\ngoal_sigma = 0.5\n[planner.uncertainty]\nsigma_rate = 0.0\nsigma_scan = 0.05\n";
        let w = World::from_toml_str(text, "test").unwrap();
        let b = Belief::scanned_at(w.start);
        let n_full = planning_horizon(&w, &b);
        let tube = Tube::new(&w, &b, n_full, n_full);
        let n = tube.min_moves().unwrap() + 2;
        let regions = tube.regions(n).unwrap();
        // The same boxes, filled with cells.
        let filled: Vec<StepRegion> = regions
            .iter()
            .map(|r| {
                let h = 2.0 * r.half;
                let (nx, ny) = (
                    ((r.hi.x - r.lo.x) / h).round() as usize,
                    ((r.hi.y - r.lo.y) / h).round() as usize,
                );
                let centres = (0..nx * ny)
                    .map(|c| {
                        Vec2::new(
                            r.lo.x + ((c % nx) as f64 + 0.5) * h,
                            r.lo.y + ((c / nx) as f64 + 0.5) * h,
                        )
                    })
                    .collect();
                StepRegion { centres, ..r.clone() }
            })
            .collect();
        let objective = |regions: &[StepRegion]| {
            let f = build_stage(&w, &b, n, n_full, ScanCount::Exactly(0), Some(regions));
            let r = solve(&f.model, &w.planner.solver, SolveOptions::default()).unwrap();
            (f.model.binaries(), r.objective)
        };
        let (with_cells, best) = objective(&regions);
        let (with_boxes, best_boxes) = objective(&filled);
        let plain = {
            let f = build_stage(&w, &b, n, n_full, ScanCount::Exactly(0), None);
            solve(&f.model, &w.planner.solver, SolveOptions::default())
                .unwrap()
                .objective
        };
        assert!(
            with_cells < with_boxes,
            "cells keep {with_cells} binaries, boxes {with_boxes}"
        );
        assert!(
            (best - plain).abs() < 1e-6 && (best_boxes - plain).abs() < 1e-6,
            "{best} / {best_boxes} vs {plain}"
        );
    }

    #[test]
    fn max_along_bounds_every_point_of_the_cells() {
        let r = StepRegion {
            lo: Vec2::new(0.0, 0.0),
            hi: Vec2::new(2.0, 1.0),
            centres: vec![Vec2::new(0.25, 0.25), Vec2::new(1.75, 0.75)],
            half: 0.25,
        };
        for a in [Vec2::new(1.0, 0.0), Vec2::new(-0.6, 0.8), Vec2::new(0.0, -1.0)] {
            let corners = r.centres.iter().flat_map(|c| {
                [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
                    .map(|(sx, sy)| *c + Vec2::new(sx * r.half, sy * r.half))
            });
            let exact = corners.map(|p| a.dot(p)).fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (r.max_along(a) - exact).abs() < 1e-12,
                "{a:?}: {} vs {exact}",
                r.max_along(a)
            );
        }
    }
}
