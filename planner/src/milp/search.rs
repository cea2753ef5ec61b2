//! The MILP searches: one stage per scan count (`scan-staged`, default) or the whole edge
//! formulation at once (`monolithic`). Both return the optimum of the same formulation.
//!
//! Scan-staged. Every plan's objective is S·T_scan + M·Δt (S scans, M moves). For
//! S = S_min, S_min + 1, … the stage MILP fixes Σ sₖ = S; its horizon is the longest plan
//! with S scans that can still beat the incumbent (`steps_to_beat`), so no better plan is
//! lost. Stages stop once S·T_scan + M_min·Δt (M_min = moves of the straight dash) reaches
//! the incumbent. The LP relaxation of the monolithic model pays for the forced scans only
//! fractionally and cannot see that a second scan is needed; a fixed S makes each stage's
//! bound the move count, which is tight.
//!
//! Work is bounded by `solver.node_limit` branch-and-bound nodes over the whole call, shared
//! by its MILPs in order (deterministic); the wall clock (`solver.time_limit`, over the
//! whole call) is only a safety net.

use std::time::Instant;

use crate::config::MilpAlgorithm;
use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanStatus, Step};
use crate::planner::planning_horizon;
use crate::world::World;

use super::formulation::{build_stage_among, min_scans, Formulation, ScanCount};
use super::highs_backend::{solve, SolveOptions};
use super::move_bound::MoveBounds;
use super::reach::{reach_search, ReachOutcome, ReachQuery, ReachStats};
use super::relaxation::{scan_lower_bound, ScanBound, Tube, COARSE_CELLS, FINE_CELLS};
use super::seed::{certified_start, certify, heuristic_plans, inscribed_step};
use crate::heuristic::multi_scan_plan;
use crate::risk::RiskAllocation;

/// What a search returns: the best plan, its status, and the work it took.
#[derive(Debug, Clone)]
pub struct SearchOutcome {
    pub status: PlanStatus,
    pub plan: Option<Plan>,
    /// Proven relative gap of the plan (0 when optimal, NaN without a plan).
    pub gap: f64,
    /// Size of the largest model solved.
    pub horizon: usize,
    pub binaries: usize,
    pub continuous: usize,
    pub rows: usize,
    /// MILP solves and branch-and-bound nodes in all.
    pub solves: usize,
    pub nodes: u64,
    /// The scan count the relaxation proved necessary (scan-staged with `scan_bound`).
    pub scan_bound: Option<usize>,
    /// Wall time of the scan-count relaxation, s.
    pub bound_time: f64,
    /// One entry per MILP solved, in order.
    pub stages: Vec<StageLog>,
    /// A caller's start (`search_from`) was certified and became the incumbent.
    pub warm_started: bool,
    /// What the reachable-set search did (algorithm `reach`).
    pub reach: Option<ReachStats>,
}

/// One MILP solve of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct StageLog {
    pub scans: ScanCount,
    pub horizon: usize,
    pub binaries: usize,
    pub status: PlanStatus,
    pub objective: f64,
    pub bound: f64,
    pub nodes: u64,
    pub wall_time: f64,
    /// Obstacles whose chance constraints the model held (`solver.lazy_obstacles`: those
    /// found to matter so far).
    pub obstacles: usize,
}

/// A stage with an incumbent of its scan count is solved at once on its cap when the cap
/// is at most this many steps above the move bound's floor (else it deepens from the floor).
const CAP_SOLVE_STEPS: usize = 3;

/// Deepening goes straight to the cap when its next horizon would end at most this many
/// steps below it: the cap's model is hardly larger, and a stage that is infeasible all the
/// way is then proved so once instead of twice.
const CAP_JUMP_STEPS: usize = 4;

/// The deepening's next horizon after `n_try`: `grow` steps more, or the cap `n` when that
/// would end within `CAP_JUMP_STEPS` of it.
fn next_horizon(n_try: usize, grow: usize, n: usize) -> usize {
    let next = (n_try + grow).min(n);
    if n - next <= CAP_JUMP_STEPS {
        n
    } else {
        next
    }
}

/// Longest plan with `scans` scans that can still match `objective`: at most
/// (objective − scans·T_scan)/Δt moves.
pub fn steps_to_beat(cfg: &crate::config::PlannerConfig, objective: f64, scans: usize) -> usize {
    let moves = ((objective - scans as f64 * cfg.scan_time) / cfg.step_time + 1e-9)
        .floor()
        .max(0.0) as usize;
    moves + scans
}

/// Fewest moves any plan needs: the straight dash into the goal set.
pub fn min_moves(world: &World, belief: &Belief) -> usize {
    let cfg = &world.planner;
    (((belief.position - world.goal).norm() - cfg.goal_tolerance) / cfg.step_length())
        .ceil()
        .max(0.0) as usize
}

/// Reads the plan out of a solution: steps until the goal indicator drops to 0.
pub fn extract_plan(world: &World, belief: &Belief, f: &Formulation, values: &[f64], objective: f64) -> Plan {
    let cfg = &world.planner;
    let l = &f.layout;
    let mut steps = Vec::new();
    let mut t = belief.time_since_scan;
    for k in 0..l.horizon {
        if values[l.outside_goal[k].0] < 0.5 {
            break;
        }
        if values[l.scan[k].0] > 0.5 {
            steps.push(Step::Scan);
            t = 0.0;
        } else {
            t += cfg.step_time;
            let to = crate::geometry::Vec2::new(values[l.x[k + 1].0], values[l.y[k + 1].0]);
            steps.push(Step::Move {
                to,
                sigma: cfg.uncertainty.sigma(t),
            });
        }
    }
    Plan {
        start: *belief,
        steps,
        horizon: l.horizon,
        objective,
    }
}

/// One MILP solve and what it proved.
struct Stage {
    status: PlanStatus,
    plan: Option<Plan>,
    /// Proven lower bound on every plan of this model (∞ when infeasible).
    bound: f64,
    time_limited: bool,
}

/// Running state of a search.
struct Search<'a> {
    world: &'a World,
    belief: &'a Belief,
    risk_horizon: usize,
    deadline: Instant,
    /// Reachability tube that tightens every stage's boxes (scan-staged only).
    tube: Option<Tube>,
    /// Move lower bounds per scan count (scan-staged only).
    move_bounds: Option<MoveBounds<'a>>,
    best: Option<Plan>,
    out: SearchOutcome,
    time_limited: bool,
    /// Obstacles in the stage models (`solver.lazy_obstacles`), grown over the call.
    active: Vec<bool>,
}

impl Search<'_> {
    fn objective_lattice(&self) -> Option<f64> {
        let cfg = &self.world.planner;
        let ratio = cfg.scan_time / cfg.step_time;
        ((ratio - ratio.round()).abs() < 1e-9).then_some(cfg.step_time)
    }

    /// Builds and solves one model with the chance constraints of the obstacles `active`
    /// marks (all with `None`); records its size and work. Returns the stage and the
    /// left-out obstacles its solution violates (none when all are in the model), so each
    /// round of obstacle generation adds at least one and the rounds end.
    fn solve_model(
        &mut self,
        n: usize,
        scans: ScanCount,
        active: Option<&[bool]>,
    ) -> Result<Option<(Stage, Vec<usize>)>, PlannerError> {
        let tube = match &self.tube {
            Some(t) => match t.regions(n) {
                Some(b) => Some(b),
                // No cell sequence of n steps reaches the goal set.
                None => return Ok(None),
            },
            None => None,
        };
        let f = build_stage_among(
            self.world,
            self.belief,
            n,
            self.risk_horizon,
            scans,
            tube.as_deref(),
            active,
        );
        if f.unreachable {
            return Ok(None);
        }
        let o = &mut self.out;
        if f.model.binaries() >= o.binaries {
            o.horizon = f.layout.horizon;
            o.binaries = f.model.binaries();
            o.continuous = f.model.columns.len() - f.model.binaries();
            o.rows = f.model.rows.len();
        }
        let start = match &self.best {
            Some(p) if p.steps.len() <= n => certified_start(&f, self.world, p)?,
            _ => None,
        };
        // Every objective is a whole number of Move-step costs when the scan time is a
        // whole number of steps; then a gap just under one step proves optimality.
        let lattice = self.objective_lattice();
        let remaining = self.deadline.saturating_duration_since(Instant::now()).as_secs_f64();
        let nodes_left = self
            .world
            .planner
            .solver
            .node_limit
            .saturating_sub(self.out.nodes)
            .max(1);
        let options = SolveOptions {
            absolute_gap: lattice.map(|l| 0.999 * l),
            start,
            time_limit: Some(remaining),
            node_limit: Some(nodes_left),
        };
        let r = solve(&f.model, &self.world.planner.solver, options)?;
        self.out.solves += 1;
        self.out.nodes += r.nodes;
        let binaries = f.model.binaries();
        let violated = match (&r.values, active) {
            (Some(v), Some(active)) => f.violated_obstacles(self.world, v, active),
            _ => Vec::new(),
        };
        // A solution that breaks a left-out obstacle is no plan (its bound still holds).
        let plan = r
            .values
            .as_ref()
            .filter(|_| violated.is_empty())
            .map(|v| extract_plan(self.world, self.belief, &f, v, r.objective));
        // On the lattice, a bound within one step of the objective rounds up to it.
        let bound = match (lattice, r.status) {
            (_, PlanStatus::Infeasible) => f64::INFINITY,
            (Some(l), _) if r.dual_bound.is_finite() => {
                let lifted = (r.dual_bound / l - 1e-6).ceil() * l;
                if plan.is_some() && lifted >= r.objective - 1e-9 {
                    r.objective
                } else {
                    lifted
                }
            }
            (_, PlanStatus::Optimal) => r.objective,
            _ => r.dual_bound,
        };
        self.out.stages.push(StageLog {
            scans,
            horizon: n,
            binaries,
            status: r.status,
            objective: r.objective,
            bound,
            nodes: r.nodes,
            wall_time: r.wall_time,
            obstacles: active.map_or(self.world.obstacles.len(), |a| a.iter().filter(|&&x| x).count()),
        });
        let status = if plan.is_none() && r.status.has_plan() {
            PlanStatus::NoSolution
        } else {
            r.status
        };
        Ok(Some((
            Stage {
                status,
                plan,
                bound,
                time_limited: r.time_limited,
            },
            violated,
        )))
    }

    /// Solves the stage model of horizon `n`. With `solver.lazy_obstacles`, by obstacle
    /// generation: the model holds the obstacles found to matter so far in this call, and
    /// while its solution breaks a left-out obstacle, that obstacle joins and the model is
    /// solved again. Each model is a relaxation of the full one with the same objective, so
    /// its infeasibility or bound holds for the full model, and a solution that breaks
    /// nothing is the full model's optimum (exact).
    fn solve(&mut self, n: usize, scans: ScanCount) -> Result<Option<Stage>, PlannerError> {
        if !self.world.planner.solver.lazy_obstacles {
            return Ok(self.solve_model(n, scans, None)?.map(|(stage, _)| stage));
        }
        loop {
            let active = self.active.clone();
            let Some((stage, violated)) = self.solve_model(n, scans, Some(&active))? else {
                return Ok(None);
            };
            let out_of_work = stage.time_limited || self.out.nodes >= self.world.planner.solver.node_limit;
            if violated.is_empty() || out_of_work {
                return Ok(Some(stage));
            }
            for o in violated {
                self.active[o] = true;
            }
        }
    }

    /// Offers the multi-scan heuristic plan with exactly `scans` scans, once certified.
    fn try_multi_scan(&mut self, scans: usize) -> Result<(), PlannerError> {
        let step = inscribed_step(&self.world.planner);
        if let Some(p) = multi_scan_plan(self.world, self.belief, step, self.risk_horizon, scans) {
            if let Some(p) = certify(self.world, self.belief, &p, self.risk_horizon)? {
                self.offer(Some(p));
            }
        }
        Ok(())
    }

    fn offer(&mut self, plan: Option<Plan>) {
        if let Some(p) = plan {
            if self.best.as_ref().is_none_or(|b| p.objective < b.objective - 1e-9) {
                self.best = Some(p);
            }
        }
    }

    /// Final status from the best plan and the proven lower bound.
    fn finish(mut self, lower_bound: f64, all_resolved: bool) -> SearchOutcome {
        let cfg = &self.world.planner;
        self.out.status = match &self.best {
            None if all_resolved => PlanStatus::Infeasible,
            None => PlanStatus::NoSolution,
            Some(p) => {
                let gap = if lower_bound >= p.objective - 1e-9 {
                    0.0
                } else {
                    ((p.objective - lower_bound.max(0.0)) / p.objective.abs().max(1e-12)).max(0.0)
                };
                self.out.gap = gap;
                if gap == 0.0 {
                    PlanStatus::Optimal
                } else if gap <= cfg.solver.mip_gap + 1e-9 {
                    PlanStatus::WithinGap { gap }
                } else if self.time_limited {
                    PlanStatus::TimeLimit { gap }
                } else {
                    PlanStatus::NodeLimit { gap }
                }
            }
        };
        // The plan's N is the one its risk was allocated over, so the verifier checks the
        // same κ as the planner used.
        let risk_horizon = self.risk_horizon;
        self.out.plan = self.best.map(|mut p| {
            p.horizon = risk_horizon.max(p.steps.len());
            p
        });
        self.out
    }
}

/// Runs the configured search from `belief`.
pub fn search(world: &World, belief: &Belief) -> Result<SearchOutcome, PlannerError> {
    search_from(world, belief, &[])
}

/// Runs the configured search from `belief` with `starts` as candidate incumbents (e.g. the
/// rest of the previous plan, `warm_start::continuations`). A candidate is used only once
/// certified against the MILP's rows, so the optimum does not depend on them; a good one
/// shortens every stage's horizon and lets stages close without a MILP.
pub fn search_from(world: &World, belief: &Belief, starts: &[Plan]) -> Result<SearchOutcome, PlannerError> {
    let cfg = &world.planner;
    let n_full = planning_horizon(world, belief);
    let mut s = Search {
        world,
        belief,
        risk_horizon: n_full,
        deadline: Instant::now() + std::time::Duration::from_secs_f64(cfg.solver.time_limit),
        tube: None,
        move_bounds: None,
        best: None,
        out: SearchOutcome {
            status: PlanStatus::NoSolution,
            plan: None,
            gap: f64::NAN,
            horizon: n_full,
            binaries: 0,
            continuous: 0,
            rows: 0,
            solves: 0,
            nodes: 0,
            scan_bound: None,
            bound_time: 0.0,
            stages: Vec::new(),
            warm_started: false,
            reach: None,
        },
        time_limited: false,
        active: vec![false; world.obstacles.len()],
    };
    // The cheapest heuristic plan that certifies is the incumbent; the cheapest one that
    // only verifies is the fallback.
    let heuristics = heuristic_plans(world, belief, n_full);
    let mut verified_only = None;
    for p in heuristics {
        match certify(world, belief, &p, n_full)? {
            Some(certified) => {
                s.best = Some(certified);
                break;
            }
            None => {
                verified_only.get_or_insert(p);
            }
        }
    }
    for p in starts.iter().filter(|p| p.start == *belief && p.steps.len() <= n_full) {
        if s.best.as_ref().is_none_or(|b| p.objective < b.objective - 1e-9) {
            if let Some(certified) = certify(world, belief, p, n_full)? {
                s.offer(Some(certified));
                s.out.warm_started = true;
            }
        }
    }
    let mut out = match cfg.solver.algorithm {
        MilpAlgorithm::Monolithic => monolithic(s, n_full),
        MilpAlgorithm::ScanStaged => staged(s, n_full),
        MilpAlgorithm::Reach => reach_first(s, n_full),
    }?;
    // Fallback: the MILP found nothing (work limit, or its same-edge rows are stricter than
    // the verifier's pointwise check), but the heuristic plan passes the verifier: return it
    // without any optimality claim rather than fail.
    if out.plan.is_none() {
        if let Some(p) = verified_only {
            out.status = PlanStatus::Feasible;
            out.gap = f64::NAN;
            out.plan = Some(p);
        }
    }
    Ok(out)
}

/// The reachable-set search (`reach`); the scan-staged search if it runs out of pieces or
/// its plan fails certification against the MILP's rows (rounding at a knife edge).
fn reach_first(mut s: Search, n_full: usize) -> Result<SearchOutcome, PlannerError> {
    let cfg = &s.world.planner;
    let kappa = RiskAllocation::new(cfg, s.world.inflated_polygons().len(), s.risk_horizon).kappa;
    // The incumbent's cost recomputed from its steps: a caller's start carries the
    // objective it was given, and a wrong one would cut the pieces too hard.
    let incumbent = s.best.as_ref().map_or(f64::INFINITY, |p| p.execution_time(cfg));
    let t0 = Instant::now();
    let query = ReachQuery {
        belief: s.belief,
        horizon: n_full,
        kappa,
        incumbent,
        piece_limit: cfg.solver.reach_pieces,
        deadline: Some(s.deadline),
    };
    let outcome = reach_search(s.world, query);
    let (plan, mut stats) = match outcome {
        ReachOutcome::Finished { plan, stats } => (Some(plan), stats),
        ReachOutcome::OutOfWork { stats } => (None, stats),
    };
    stats.wall_time = t0.elapsed().as_secs_f64();
    s.out.reach = Some(stats);
    match plan {
        // Nothing beats the incumbent (or, without one, nothing reaches the goal set).
        Some(None) => {
            let bound = s.best.as_ref().map_or(f64::INFINITY, |p| p.objective);
            Ok(s.finish(bound, true))
        }
        Some(Some(p)) => match certify(s.world, s.belief, &p, s.risk_horizon)? {
            Some(certified) => {
                let bound = certified.objective;
                s.offer(Some(certified));
                Ok(s.finish(bound, true))
            }
            None => staged(s, n_full),
        },
        None => staged(s, n_full),
    }
}

/// The whole formulation as one MILP, on the horizon that can still beat the incumbent.
fn monolithic(mut s: Search, n_full: usize) -> Result<SearchOutcome, PlannerError> {
    let cfg = &s.world.planner;
    let at_least = min_scans(s.world, s.belief);
    let n = match &s.best {
        Some(p) => n_full.min(steps_to_beat(cfg, p.objective, at_least)).max(p.steps.len()),
        None => n_full,
    };
    let Some(stage) = s.solve(n, ScanCount::AtLeast(at_least))? else {
        return Ok(s.finish(f64::INFINITY, true));
    };
    s.time_limited |= stage.time_limited;
    s.offer(stage.plan);
    Ok(s.finish(stage.bound, true))
}

/// One stage per scan count, each on the horizon that can beat the best plan so far.
fn staged(mut s: Search, n_full: usize) -> Result<SearchOutcome, PlannerError> {
    let cfg = &s.world.planner;
    let moves_min = min_moves(s.world, s.belief);
    let step_cost = cfg.step_time;
    let mut scans = min_scans(s.world, s.belief);
    if cfg.solver.scan_bound {
        let t0 = Instant::now();
        let mut bound = scan_lower_bound(s.world, s.belief, s.risk_horizon, n_full, COARSE_CELLS);
        // Below the incumbent's scan count (or without an incumbent): a finer grid may
        // prove more, and saves stages whose infeasibility the MILP would have to prove.
        if let ScanBound::AtLeast(k) = bound {
            if s.best.as_ref().is_none_or(|p| p.scans() > k.max(scans)) {
                bound = scan_lower_bound(s.world, s.belief, s.risk_horizon, n_full, FINE_CELLS);
            }
        }
        s.tube = Some(Tube::new(s.world, s.belief, n_full, s.risk_horizon));
        s.move_bounds = Some(MoveBounds::new(s.world, s.belief, s.risk_horizon, COARSE_CELLS));
        s.out.bound_time = t0.elapsed().as_secs_f64();
        match bound {
            ScanBound::AtLeast(k) => {
                s.out.scan_bound = Some(k);
                scans = scans.max(k);
            }
            // The relaxation proves that no plan exists (heuristic plans would contradict
            // it, so there are none).
            ScanBound::NoPlan if s.best.is_none() => return Ok(s.finish(f64::INFINITY, true)),
            ScanBound::NoPlan => {}
        }
    }
    // Lowest bound over the stages that could not be closed within the work limit.
    let mut open_bound = f64::INFINITY;
    let mut resolved = true;
    // A floor within the relative gap of the incumbent closes what it bounds (with the
    // default gap, 1e-4, below one step: only a floor that reaches the incumbent does).
    let gap = cfg.solver.mip_gap;
    let closes = |floor: f64, best: Option<f64>| best.is_some_and(|b| floor >= b * (1.0 - gap) - 1e-9);
    let floor_of = |scans: usize, moves: usize| scans as f64 * cfg.scan_time + moves as f64 * step_cost;
    loop {
        let stage_floor = floor_of(scans, moves_min);
        let target = s.best.as_ref().map(|p| p.objective);
        if closes(stage_floor, target) {
            // No plan with this many scans (or more) can beat the incumbent.
            return Ok(s.finish(open_bound.min(stage_floor), resolved));
        }
        let n = match target {
            Some(b) => n_full.min(steps_to_beat(cfg, b, scans)),
            None => n_full,
        };
        if n < scans + moves_min {
            // Not even the straight dash fits with this many scans: neither does more.
            return Ok(s.finish(open_bound.min(stage_floor), resolved));
        }
        // Horizon deepening: with S fixed the objective grows with the number of steps,
        // so the first horizon at which the stage is feasible, solved to optimality, holds
        // the stage's optimum. Each infeasible horizon proves one more move is needed.
        let moves_lo = match s.move_bounds.as_mut() {
            Some(b) => match b.moves(scans, n - scans, s.tube.as_ref()) {
                Some(m) => m.max(moves_min),
                // No plan with this many scans fits in the horizon.
                None => {
                    scans += 1;
                    continue;
                }
            },
            None => moves_min,
        };
        // Every plan of this stage has at least `moves_lo` moves.
        if closes(floor_of(scans, moves_lo), target) {
            open_bound = open_bound.min(floor_of(scans, moves_lo));
            scans += 1;
            continue;
        }
        // The stage will be solved: a heuristic plan with exactly this many scans, if
        // certified, is its start; a new incumbent reruns the checks above (once: the
        // incumbent then has this scan count).
        if s.best.as_ref().is_none_or(|p| p.scans() != scans) && !s.time_limited {
            let before = s.best.as_ref().map(|p| p.objective);
            s.try_multi_scan(scans)?;
            if s.best.as_ref().map(|p| p.objective) != before {
                continue;
            }
        }
        // With an incumbent of this scan count within `CAP_SOLVE_STEPS` of the floor, one
        // solve at the cap (the incumbent as its start) beats proving each shorter horizon
        // infeasible (narrow, point mass: 1.9 s against 8.5 s deepening over N = 40, 41,
        // 43); farther away the cap solve has to close the gap over every longer plan
        // (random-05, point mass: 79.6 s at the cap against 18 s deepening). Deepen then.
        let bottom = (scans + moves_lo).min(n);
        let incumbent_here = s.best.as_ref().is_some_and(|p| p.scans() == scans);
        let mut n_try = if incumbent_here && n - bottom <= CAP_SOLVE_STEPS {
            n
        } else {
            bottom
        };
        let mut grow = 1;
        loop {
            let outcome = s.solve(n_try, ScanCount::Exactly(scans))?;
            let feasible_elsewhere = n_try < n;
            // No plan of this stage fits in n_try steps: it has at least n_try + 1 − S moves.
            let longer_floor = floor_of(scans, n_try + 1 - scans);
            let Some(stage) = outcome else {
                if !feasible_elsewhere {
                    break;
                }
                if closes(longer_floor, target) {
                    open_bound = open_bound.min(longer_floor);
                    break;
                }
                n_try = next_horizon(n_try, grow, n);
                grow *= 2;
                continue;
            };
            s.time_limited |= stage.time_limited;
            // Plans longer than n_try have at least n_try + 1 − S moves.
            let longer = if feasible_elsewhere {
                longer_floor
            } else {
                f64::INFINITY
            };
            match stage.status {
                PlanStatus::Infeasible if feasible_elsewhere && closes(longer_floor, target) => {
                    open_bound = open_bound.min(longer_floor);
                }
                PlanStatus::Infeasible if feasible_elsewhere => {
                    n_try = next_horizon(n_try, grow, n);
                    grow *= 2;
                    continue;
                }
                PlanStatus::Optimal | PlanStatus::Infeasible => {}
                PlanStatus::WithinGap { .. } => open_bound = open_bound.min(stage.bound),
                _ => {
                    resolved = false;
                    open_bound = open_bound.min(stage.bound.max(stage_floor).min(longer));
                }
            }
            s.offer(stage.plan);
            break;
        }
        // Out of work (nodes, deterministic) or out of time (safety net): the stages not
        // yet tried are bounded by the next scan count's floor.
        if s.time_limited || s.out.nodes >= cfg.solver.node_limit {
            let next_floor = (scans + 1) as f64 * cfg.scan_time + moves_min as f64 * step_cost;
            return Ok(s.finish(open_bound.min(next_floor), false));
        }
        scans += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deepening grows by 1, 2, 4, … steps and goes to the cap once the next horizon would
    /// end within `CAP_JUMP_STEPS` of it (random-04 robot: 37 → 49, not 45 → 49).
    #[test]
    fn deepening_jumps_to_the_cap_when_it_gets_close() {
        assert_eq!(next_horizon(30, 1, 49), 31);
        assert_eq!(next_horizon(33, 4, 49), 37);
        assert_eq!(next_horizon(37, 8, 49), 49);
        assert_eq!(next_horizon(40, 4, 49), 44, "5 below the cap: not close enough");
        assert_eq!(next_horizon(41, 4, 49), 49, "4 below the cap: straight there");
        assert_eq!(next_horizon(46, 16, 49), 49, "never past the cap");
    }
}
