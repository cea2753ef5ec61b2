//! BLISS-TAMP MILP planner: build the formulation, solve it with HiGHS, read the plan.

pub mod formulation;
pub mod grid;
pub mod highs_backend;
pub mod model;
pub mod move_bound;
pub mod reach;
pub mod relaxation;
pub mod search;
pub mod seed;

use std::path::Path;
use std::time::Instant;

use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanReport, SolveStats};
use crate::planner::{planning_horizon, Planner};
use crate::world::World;

use formulation::{build_stage, min_scans, Formulation, ScanCount};
pub use search::{search, search_from, steps_to_beat, SearchOutcome};

/// The paper's planner: a chance-constrained MILP over Move/Scan steps.
#[derive(Debug, Clone, Copy, Default)]
pub struct MilpPlanner;

impl MilpPlanner {
    /// Builds the monolithic MILP this planner would solve from `belief` (for export or
    /// inspection), with the heuristic plan that seeds it, if any.
    ///
    /// The horizon is the automatic (or configured) one, shortened to the longest plan
    /// that could still beat the heuristic's when that plan is a feasible point of the
    /// MILP (which loses nothing: see `steps_to_beat`). The risk is allocated over the
    /// automatic horizon, so shortening does not change κ.
    pub fn formulate_with_start(&self, world: &World, belief: &Belief) -> (Formulation, Option<Plan>) {
        let cfg = &world.planner;
        let n_full = planning_horizon(world, belief);
        let at_least = min_scans(world, belief);
        let seed = seed::certified_heuristic(world, belief, n_full).ok().flatten();
        let n = match &seed {
            Some(p) => n_full.min(steps_to_beat(cfg, p.objective, at_least)).max(p.steps.len()),
            None => n_full,
        };
        let f = build_stage(world, belief, n, n_full, ScanCount::AtLeast(at_least), None);
        let seed = seed.map(|mut p| {
            p.horizon = n;
            p
        });
        (f, seed)
    }

    /// The MILP this planner would solve from `belief`.
    pub fn formulate(&self, world: &World, belief: &Belief) -> Formulation {
        self.formulate_with_start(world, belief).0
    }

    /// Writes the MILP for `belief` to `path` (`.mps` or `.lp`).
    pub fn export_model(&self, world: &World, belief: &Belief, path: &Path) -> Result<(), PlannerError> {
        highs_backend::export(&self.formulate(world, belief).model, path)
    }
}

impl Planner for MilpPlanner {
    fn name(&self) -> &'static str {
        "milp"
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        self.plan_from(world, belief, &[])
    }

    /// Deterministic: work is bounded by branch-and-bound nodes; the wall clock is only a
    /// safety net (a call it ends says `time-limit`).
    fn deterministic(&self) -> bool {
        true
    }

    /// The rest of `previous` (three variants, `warm_start::continuations`) are candidate
    /// incumbents when `solver.warm_start` is on.
    fn replan(&self, world: &World, belief: &Belief, previous: &Plan) -> Result<PlanReport, PlannerError> {
        let cfg = &world.planner;
        if !cfg.solver.warm_start {
            return self.plan(world, belief);
        }
        let starts = crate::warm_start::continuations(
            world,
            belief,
            previous,
            seed::inscribed_step(cfg),
            planning_horizon(world, belief),
        );
        self.plan_from(world, belief, &starts)
    }
}

impl MilpPlanner {
    fn plan_from(&self, world: &World, belief: &Belief, starts: &[Plan]) -> Result<PlanReport, PlannerError> {
        let t0 = Instant::now();
        let out = search::search_from(world, belief, starts)?;
        let stats = SolveStats {
            wall_time: t0.elapsed().as_secs_f64(),
            horizon: out.horizon,
            binaries: out.binaries,
            continuous: out.continuous,
            rows: out.rows,
            gap: out.gap,
            iterations: out.nodes as usize,
            pieces: out.reach.map_or(0, |r| r.pieces),
        };
        Ok(PlanReport {
            status: out.status,
            plan: out.plan,
            stats,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;
    use crate::plan::{PlanStatus, Step};
    use crate::verify::verify_plan;

    fn world(goal: [f64; 2], obstacles: &str, planner: &str) -> World {
        let text = format!(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [{}, {}]\nbounds = {{ min = [-1.0, -3.0], max = [9.0, 3.0] }}\n{obstacles}\n[planner]\n{planner}\n",
            goal[0], goal[1]
        );
        World::from_toml_str(&text, "test").unwrap()
    }

    fn plan(w: &World) -> PlanReport {
        MilpPlanner.plan(w, &Belief::scanned_at(w.start)).unwrap()
    }

    /// Moves needed along +x: the speed polygon has a face normal to x, so one step covers
    /// L·cos(π/M).
    fn straight_moves(w: &World, distance: f64) -> f64 {
        let c = &w.planner;
        ((distance - c.goal_tolerance)
            / (c.step_length() * (std::f64::consts::PI / c.speed_polygon_sides as f64).cos()))
        .ceil()
    }

    #[test]
    fn empty_world_straight_line_closed_form() {
        let w = world([4.0, 0.0], "", "");
        let r = plan(&w);
        assert_eq!(r.status, PlanStatus::Optimal);
        let p = r.plan.unwrap();
        // ceil(3.75 / 0.4904) = 8 moves, then σ(4 s) = 0.22 > 0.1 forces one scan.
        let moves = straight_moves(&w, 4.0);
        assert_eq!(moves, 8.0);
        assert_eq!(p.moves(), 8);
        assert_eq!(p.scans(), 1);
        assert!((p.objective - (moves * 0.5 + 100.0)).abs() < 1e-6, "{}", p.objective);
        assert!((p.execution_time(&w.planner) - p.objective).abs() < 1e-9);
        assert!(verify_plan(&w, &p).is_valid());
    }

    #[test]
    fn short_hop_needs_no_scan() {
        let w = world([1.0, 0.0], "", "");
        let p = plan(&w).plan.unwrap();
        // 2 moves; σ(1 s) = 0.07 ≤ 0.1, so no scan.
        assert_eq!((p.moves(), p.scans()), (2, 0));
        assert!((p.objective - 1.0).abs() < 1e-6);
    }

    #[test]
    fn one_obstacle_detour_between_closed_form_bounds() {
        // A 1 m × 2 m block across the line; with σ held constant (rate 0) the mean must
        // clear its corners by κσ₀. The shortest path passes (3.5 − m, 1 + m)–(4.5 + m, 1 + m)
        // (or the mirror), m = κσ₀ + … ; its steps are bounded by the exact polyline length
        // over the longest and the shortest step.
        let obstacle = "[[obstacles]]\nvertices = [[3.5, -1.0], [4.5, -1.0], [4.5, 1.0], [3.5, 1.0]]\n";
        let w = world(
            [8.0, 0.0],
            obstacle,
            "goal_sigma = 0.5\n[planner.uncertainty]\nsigma_rate = 0.0\nsigma_scan = 0.1\n",
        );
        let r = plan(&w);
        assert_eq!(r.status, PlanStatus::Optimal);
        let p = r.plan.unwrap();
        assert_eq!(p.scans(), 0);
        let m = crate::risk::normal_quantile(0.9) * 0.1;
        let (a, b) = (Vec2::new(3.5, 1.0 + m), Vec2::new(4.5, 1.0 + m));
        let exact = a.norm() + (b - a).norm() + (Vec2::new(8.0, 0.0) - b).norm() - w.planner.goal_tolerance;
        let (long_step, short_step) = (0.5, 0.5 * (std::f64::consts::PI / 16.0).cos());
        let moves = p.moves() as f64;
        assert!(
            moves >= (exact / long_step).floor() && moves <= (exact / short_step).ceil() + 1.0,
            "{moves} moves, path {exact}"
        );
        assert!(moves > straight_moves(&w, 8.0), "the block must cost a detour");
        assert!(verify_plan(&w, &p).is_valid());
    }

    /// A dash past the tip of a thin spike, just over two steps from the start: each end
    /// of the second move clears the spike, but by different edges only (the move passes
    /// in front of the tip, cutting its corner). The disc test used to drop that move's
    /// rows because the disc misses the spike, so the MILP accepted the cut that the grid
    /// relaxation (and the formulation everywhere else) forbids.
    #[test]
    fn rows_far_from_the_start_still_forbid_corner_cuts() {
        let tan = 4f64.to_radians().tan();
        let spike = format!(
            "[[obstacles]]\nvertices = [[0.0, 0.0], [-3.0, {:.6}], [-3.0, {:.6}]]\n",
            3.0 * tan,
            -3.0 * tan
        );
        let text = format!(
            "name = \"spike\"\nstart = [0.70, -0.76]\ngoal = [0.70, 1.94]\nbounds = {{ min = [-4.0, -2.0], max = [2.0, 3.0] }}\n\
             {spike}[planner]\n[planner.uncertainty]\nsigma_scan = 0.001\nsigma_rate = 0.0\n"
        );
        let w = World::from_toml_str(&text, "spike").unwrap();
        let b = Belief::scanned_at(w.start);
        let steps: Vec<Step> = (1..=6)
            .map(|i| Step::Move {
                to: Vec2::new(0.70, -0.76 + 0.45 * i as f64),
                sigma: 0.001,
            })
            .collect();
        let dash = Plan {
            start: b,
            horizon: 6,
            objective: 3.0,
            steps,
        };
        // The first move's ends share the lower edge; the second's share no edge.
        let poly = &w.inflated_polygons()[0];
        let ends = [dash.waypoints()[1], dash.waypoints()[2]];
        let shared = poly
            .edges()
            .iter()
            .any(|e| ends.iter().all(|&p| e.outside_distance(p) > 0.01));
        assert!(!shared, "the second move cuts the corner");
        let kappa = crate::risk::RiskAllocation::new(&w.planner, 1, 6).kappa;
        let grown = poly.offset(kappa * 0.001);
        assert!(
            grown.distance_to_point(w.start) > 2.0 * w.planner.step_length(),
            "far enough for the old disc test"
        );
        let f = build_stage(&w, &b, 6, 6, ScanCount::Exactly(0), None);
        assert!(
            f.layout.edge_choices.iter().any(|c| c.step == 1 && c.obstacle == 0),
            "the second move has no edge rows"
        );
        let v = f.assignment(&w, &dash).expect("the dash fits the horizon");
        assert!(
            f.model.max_violation(&v) > 0.05,
            "the MILP's rows accept the corner cut"
        );
    }

    #[test]
    fn narrow_gap_forces_a_scan_before_it() {
        // A wall from bound to bound with a 0.6 m gap at y = 0, 6 m from the start: at
        // σ(6 s) = 0.32 the gap is far too narrow (needs 2·1.64·σ), right after a scan it
        // is wide enough. So the optimum scans before the gap and at the goal.
        let obstacles = "[[obstacles]]\nvertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 3.0], [6.0, 3.0]]\n\
                         [[obstacles]]\nvertices = [[6.0, -3.0], [6.5, -3.0], [6.5, -0.3], [6.0, -0.3]]\n";
        let w = world([8.0, 0.0], obstacles, "");
        let r = plan(&w);
        assert!(r.status.has_plan(), "{:?}", r.status);
        let p = r.plan.unwrap();
        assert_eq!(p.scans(), 2);
        let first_scan = p.steps.iter().position(|s| matches!(s, Step::Scan)).unwrap();
        let before = p.waypoints()[first_scan];
        assert!(before.x < 6.0, "scan before entering the gap, at x = {}", before.x);
        assert!(verify_plan(&w, &p).is_valid());
    }

    /// After the scan before the gap, the fix lies 3 cm off the planned scan point: the
    /// re-plan certifies the rest of the plan as its start (`warm_started`) and still
    /// returns the optimum from the fix (the same objective as a search from scratch).
    #[test]
    fn a_replan_starts_from_the_rest_of_the_plan() {
        let obstacles = "[[obstacles]]\nvertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 3.0], [6.0, 3.0]]\n\
                         [[obstacles]]\nvertices = [[6.0, -3.0], [6.5, -3.0], [6.5, -0.3], [6.0, -0.3]]\n";
        let w = world([8.0, 0.0], obstacles, "");
        let previous = plan(&w).plan.unwrap();
        let k = previous.steps.iter().position(|s| matches!(s, Step::Scan)).unwrap();
        let fix = Belief::scanned_at(previous.waypoints()[k] + Vec2::new(0.02, -0.022));
        let n = planning_horizon(&w, &fix);
        let starts = crate::warm_start::continuations(&w, &fix, &previous, seed::inscribed_step(&w.planner), n);
        let warm = search::search_from(&w, &fix, &starts).unwrap();
        assert!(warm.warm_started, "the rest of the plan was not used");
        let cold = search(&w, &fix).unwrap();
        assert!(!cold.warm_started);
        assert_eq!(warm.status, PlanStatus::Optimal);
        assert_eq!(cold.status, PlanStatus::Optimal);
        let (wp, cp) = (warm.plan.unwrap(), cold.plan.unwrap());
        assert!(
            (wp.objective - cp.objective).abs() < 1e-9,
            "{} vs {}",
            wp.objective,
            cp.objective
        );
        assert!(verify_plan(&w, &wp).is_valid());
        // The planner's re-plan reaches the same optimum.
        let r = MilpPlanner.replan(&w, &fix, &previous).unwrap();
        assert_eq!(r.plan.unwrap().objective, wp.objective);
    }

    #[test]
    fn sealed_goal_is_infeasible() {
        let wall = "[[obstacles]]\nvertices = [[5.0, -3.0], [5.5, -3.0], [5.5, 3.0], [5.0, 3.0]]\n";
        let w = world([8.0, 0.0], wall, "horizon = 30");
        let r = plan(&w);
        assert_eq!(r.status, PlanStatus::Infeasible);
        assert!(r.plan.is_none());
    }

    #[test]
    fn horizon_too_short_is_infeasible() {
        let w = world([8.0, 0.0], "", "horizon = 5");
        assert_eq!(plan(&w).status, PlanStatus::Infeasible);
    }

    #[test]
    fn exported_model_solves_to_the_same_objective() {
        let w = world(
            [4.0, 0.0],
            "[[obstacles]]\nvertices = [[2.0, -0.5], [2.5, -0.5], [2.5, 0.5], [2.0, 0.5]]\n",
            "",
        );
        let b = Belief::scanned_at(w.start);
        let ours = plan(&w).plan.unwrap().objective;
        let path = std::env::temp_dir().join(format!("bliss-milp-{}.mps", std::process::id()));
        MilpPlanner.export_model(&w, &b, &path).unwrap();
        let mut h = highs::Model::new(highs::RowProblem::default());
        h.make_quiet();
        let c = std::ffi::CString::new(path.to_string_lossy().as_bytes()).unwrap();
        assert_eq!(unsafe { highs_sys::Highs_readModel(h.as_mut_ptr(), c.as_ptr()) }, 0);
        let solved = h.solve();
        assert!(
            (solved.objective_value() - ours).abs() < 1e-6,
            "{} vs {ours}",
            solved.objective_value()
        );
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn episode_semantics_is_more_conservative() {
        let obstacle = "[[obstacles]]\nvertices = [[2.0, -1.0], [3.0, -1.0], [3.0, 1.0], [2.0, 1.0]]\n";
        let per_step = world([6.0, 0.0], obstacle, "");
        let episode = world([6.0, 0.0], obstacle, "risk_semantics = \"episode\"");
        let a = plan(&per_step).plan.unwrap();
        let b = plan(&episode).plan.unwrap();
        let ma = verify_plan(&per_step, &a);
        let mb = verify_plan(&episode, &b);
        assert!(mb.kappa > ma.kappa + 0.5);
        assert!(b.objective >= a.objective);
        assert!(mb.is_valid() && ma.is_valid());
    }

    /// Obstacle generation returns the full model's optimum, starts without obstacles and
    /// ends with only those that matter: a block across the way joins, a block beside it
    /// that the optimal path never comes near does not. Off, every model holds both.
    #[test]
    fn obstacle_generation_keeps_the_optimum_and_models_only_what_matters() {
        let blocks = "[[obstacles]]\nvertices = [[3.5, -1.0], [4.5, -1.0], [4.5, 1.0], [3.5, 1.0]]\n\
                      [[obstacles]]\nvertices = [[3.0, -2.9], [6.0, -2.9], [6.0, -2.4], [3.0, -2.4]]\n";
        let staged = "solver.algorithm = \"scan-staged\"\n";
        let lazy = world([8.0, 0.0], blocks, staged);
        let full = world([8.0, 0.0], blocks, &format!("{staged}solver.lazy_obstacles = false\n"));
        assert!(lazy.planner.solver.lazy_obstacles && !full.planner.solver.lazy_obstacles);
        let b = Belief::scanned_at(lazy.start);
        let (l, f) = (search(&lazy, &b).unwrap(), search(&full, &b).unwrap());
        assert_eq!(l.status, PlanStatus::Optimal);
        assert_eq!(f.status, PlanStatus::Optimal);
        let (lp, fp) = (l.plan.unwrap(), f.plan.unwrap());
        assert!(
            (lp.objective - fp.objective).abs() < 1e-6,
            "{} vs {}",
            lp.objective,
            fp.objective
        );
        assert!(verify_plan(&lazy, &lp).is_valid());
        assert!(f.stages.iter().all(|s| s.obstacles == 2), "{:?}", f.stages);
        let last = l.stages.last().expect("a MILP was solved");
        assert_eq!(last.obstacles, 1, "{:?}", l.stages);
        assert_eq!(
            l.stages[0].obstacles, 0,
            "the first model has no obstacle: {:?}",
            l.stages
        );
    }
}

#[cfg(test)]
mod edge_of_map_tests {
    use super::*;
    use crate::verify::verify_plan;

    #[test]
    fn replans_from_an_estimate_just_outside_the_bounds() {
        // After a final scan the estimate can land outside the map (the goal is 1 m from
        // the edge); the plan must still lead back into the goal set.
        let w = World::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/narrow.toml")).unwrap();
        let b = Belief::scanned_at(crate::geometry::Vec2::new(11.6, 9.78));
        let r = MilpPlanner.plan(&w, &b).unwrap();
        assert!(r.status.has_plan(), "{:?}", r.status);
        let p = r.plan.unwrap();
        assert!(verify_plan(&w, &p).is_valid(), "{:?}", verify_plan(&w, &p).violations);
        assert!(p.moves() >= 3);
    }
}

#[cfg(test)]
mod exactness_tests;

#[cfg(test)]
mod determinism_tests {
    use super::*;
    use crate::plan::PlanStatus;

    /// A node limit that binds decides the result, not the clock: two calls give the same
    /// plan bit for bit, and the status says node-limit (never time-limit) with its gap.
    #[test]
    fn node_limited_results_are_reproducible() {
        let w = World::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/random-02.toml")).unwrap();
        let mut cfg = w.planner.clone();
        cfg.solver.node_limit = 2;
        cfg.solver.algorithm = crate::config::MilpAlgorithm::ScanStaged;
        let w = w.with_planner(cfg).unwrap();
        let b = Belief::scanned_at(w.start);
        let a = MilpPlanner.plan(&w, &b).unwrap();
        let c = MilpPlanner.plan(&w, &b).unwrap();
        assert!(matches!(a.status, PlanStatus::NodeLimit { .. }), "{:?}", a.status);
        assert_eq!(a.status, c.status);
        assert_eq!(a.plan, c.plan, "same inputs, same plan");
        assert_eq!(a.stats.iterations, c.stats.iterations, "same number of nodes");
        if let PlanStatus::NodeLimit { gap } = a.status {
            assert!(gap > 0.0 && gap < 1.0, "proven gap reported: {gap}");
        }
    }

    /// With a 1 % gap the search may stop at a plan the relaxation proves within 1 % of
    /// every plan: on standard the heuristic plan is, so no MILP is solved at all; the
    /// reported gap bounds the true one (against the exact search's optimum).
    #[test]
    fn a_gap_closes_stages_without_a_milp_and_reports_an_honest_gap() {
        let w = World::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/standard.toml")).unwrap();
        let mut cfg = w.planner.clone();
        cfg.solver.algorithm = crate::config::MilpAlgorithm::ScanStaged;
        let w = w.with_planner(cfg).unwrap();
        let b = Belief::scanned_at(w.start);
        let exact = search(&w, &b).unwrap();
        assert_eq!(exact.status, PlanStatus::Optimal);
        assert!(exact.solves > 0);
        let mut cfg = w.planner.clone();
        cfg.solver.mip_gap = 0.01;
        let loose = w.with_planner(cfg).unwrap();
        let out = search(&loose, &b).unwrap();
        let PlanStatus::WithinGap { gap } = out.status else {
            panic!("expected within-gap, got {:?}", out.status);
        };
        assert_eq!(out.solves, 0, "the relaxation's floor closes the only stage");
        assert!(gap > 0.0 && gap <= 0.01, "{gap}");
        let (optimum, found) = (exact.plan.unwrap().objective, out.plan.unwrap().objective);
        assert!(found >= optimum - 1e-9);
        assert!(
            (found - optimum) / found <= gap + 1e-12,
            "true gap above the reported {gap}"
        );
    }
}
