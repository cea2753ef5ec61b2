//! The BLISS-TAMP chance-constrained MILP (paper §III–IV) with the corrections of
//! docs/paper-errata.md.
//!
//! Steps k = 0..N. State: mean pₖ = (xₖ, yₖ), time since scan τₖ (σₖ = σ₀ + r·τₖ).
//! Per step k < N: velocity uₖ, scan binary sₖ; per k ≤ N the goal indicator gₖ
//! (1 = outside the goal set).
//!
//! - Dynamics: pₖ₊₁ = pₖ + Δt·uₖ; uₖ = 0 while scanning (sₖ = 1) and once in the goal set
//!   (gₖ = 0): cⱼ·uₖ ≤ V(1 − sₖ), cⱼ·uₖ ≤ V·gₖ over the sides cⱼ of a polygon inscribed in
//!   the speed circle, so the *Euclidean* speed is bounded (erratum 9).
//! - Clock: τₖ₊₁ ≥ τₖ + Δt·gₖ − M·sₖ, τ ≥ 0: grows while moving, resets on a scan, stops in
//!   the goal set (erratum 8). Larger τ only tightens constraints, so no upper row is needed.
//! - Goal set: gₖ = 0 ⇒ |xₖ − x_g| + |yₖ − y_g| ≤ ε_g and σₖ ≤ ε_Σ; g_N = 0 (terminal
//!   condition, forces the final scan); sₖ ≤ gₖ.
//! - Chance constraints (errata 1–3): for each obstacle o and step k one binary per edge,
//!   z = 1 enforces nᵢ·p − bᵢ ≥ κσ at both k and k+1 (no corner cutting), Σᵢ z ≥ 1; big-M
//!   per row from the reachable box at that step.
//! - Objective: Σₖ Δt·gₖ + (T_scan − Δt)·sₖ, which equals the plan's execution time.
//!
//! Exact pruning: the segment pₖ–pₖ₊₁ lies in the disc of radius (k+1)·L around the start
//! and in the disc of radius (N−k)·L + ε_g around the goal (L = step length). If one edge
//! of the obstacle clears all of either disc by κ·σ_max, choosing that edge satisfies the
//! segment's rows whatever the MILP does, so they are left out. (A disc that merely misses
//! the grown obstacle is not enough: near a corner both ends can be clear by different
//! edges only, a corner cut the rows forbid, and the grid relaxation assumes they do.)

use crate::config::PlannerConfig;
use crate::geometry::{ConvexPolygon, Vec2};
use crate::plan::{Belief, Plan, Step};
use crate::risk::RiskAllocation;
use crate::world::World;

use super::model::{LinearModel, Var};
use super::relaxation::StepRegion;

/// Handles of the variables the plan is read from.
#[derive(Debug, Clone)]
pub struct Layout {
    pub horizon: usize,
    pub x: Vec<Var>,
    pub y: Vec<Var>,
    pub tau: Vec<Var>,
    pub ux: Vec<Var>,
    pub uy: Vec<Var>,
    pub scan: Vec<Var>,
    pub outside_goal: Vec<Var>,
    pub abs_x: Vec<Var>,
    pub abs_y: Vec<Var>,
    pub moves_left: Vec<Var>,
    /// With a start-up jump (σ_start > 0): whether the robot has moved since the last scan
    /// at each step, Jₖ ∈ [0, 1] (its lower bounds make it that indicator); empty without.
    pub moved: Vec<Var>,
    /// Edge binaries of each (step, obstacle) that kept its chance constraint.
    pub edge_choices: Vec<EdgeChoice>,
}

/// The edge binaries of obstacle `obstacle` on segment `step`–`step+1`.
#[derive(Debug, Clone)]
pub struct EdgeChoice {
    pub step: usize,
    pub obstacle: usize,
    /// (edge index, binary)
    pub edges: Vec<(usize, Var)>,
}

/// A built MILP with its layout and the risk allocation it used.
#[derive(Debug, Clone)]
pub struct Formulation {
    pub model: LinearModel,
    /// Some step's reachable box is empty: the goal cannot be reached within N steps
    /// (the model is still built, with an empty bound range).
    pub unreachable: bool,
    pub layout: Layout,
    pub risk: RiskAllocation,
}

/// Reachable axis-aligned box at step k (bounds ∩ start box ∩ goal box).
fn reachable_box(world: &World, start: Vec2, k: usize, n: usize, cfg: &PlannerConfig) -> (Vec2, Vec2) {
    let l = cfg.step_length();
    let from_start = k as f64 * l;
    let to_goal = (n - k) as f64 * l + cfg.goal_tolerance;
    // Bounds grown to contain the start: an estimate after a scan may lie just outside
    // the map, and the plan must be able to leave from there (the verifier uses the same
    // rule).
    let (lo, hi) = world.bounds.grown_to(start);
    let lo = Vec2::new(
        lo.x.max(start.x - from_start).max(world.goal.x - to_goal),
        lo.y.max(start.y - from_start).max(world.goal.y - to_goal),
    );
    let hi = Vec2::new(
        hi.x.min(start.x + from_start).min(world.goal.x + to_goal),
        hi.y.min(start.y + from_start).min(world.goal.y + to_goal),
    );
    (lo, hi)
}

/// Largest value of `offset − normal·p` over the box `lo..hi`.
fn max_inside_depth(normal: Vec2, offset: f64, lo: Vec2, hi: Vec2) -> f64 {
    let px = if normal.x > 0.0 { lo.x } else { hi.x };
    let py = if normal.y > 0.0 { lo.y } else { hi.y };
    offset - normal.dot(Vec2::new(px, py))
}

/// Fewest scans any plan from `belief` needs: one if even the straight dash to the goal
/// ends with σ above the goal bound.
pub fn min_scans(world: &World, belief: &Belief) -> usize {
    let cfg = &world.planner;
    let moves = (((world.goal - belief.position).norm() - cfg.goal_tolerance) / cfg.step_length())
        .ceil()
        .max(0.0);
    usize::from(cfg.uncertainty.sigma(belief.time_since_scan + moves * cfg.step_time) > cfg.goal_sigma + 1e-12)
}

/// What the model requires of the number of scans Σ sₖ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanCount {
    /// Σ sₖ ≥ k (a valid cut: k = `min_scans`).
    AtLeast(usize),
    /// Σ sₖ = k (one stage of the scan-staged search).
    Exactly(usize),
}

/// Builds the MILP for planning from `belief` in `world` with horizon `n` (risk allocated
/// over `n` steps, at least `min_scans` scans).
pub fn build(world: &World, belief: &Belief, n: usize) -> Formulation {
    build_stage(world, belief, n, n, ScanCount::AtLeast(min_scans(world, belief)), None)
}

/// Builds the MILP with horizon `n`, the risk allocated as for a plan of `risk_horizon`
/// steps (so that shortening the horizon does not change κ), and the scan count `scans`.
/// `tube`, when given, holds a box per step k = 0..=n that every feasible plan's mean
/// stays in (`relaxation::Tube::regions`): its boxes are intersected with the reachable boxes,
/// and its cells bound the big-Ms and rule out edges no reachable mean can clear.
pub fn build_stage(
    world: &World,
    belief: &Belief,
    n: usize,
    risk_horizon: usize,
    scans: ScanCount,
    tube: Option<&[StepRegion]>,
) -> Formulation {
    build_stage_among(world, belief, n, risk_horizon, scans, tube, None)
}

/// `build_stage` with the chance constraints of the obstacles that `active` marks only
/// (all with `None`). κ is still allocated over every obstacle, so the model is a
/// relaxation of the full one with the same objective: if its optimum violates none of
/// the left-out obstacles (`Formulation::violated_obstacles`), it is the full model's.
pub fn build_stage_among(
    world: &World,
    belief: &Belief,
    n: usize,
    risk_horizon: usize,
    scans: ScanCount,
    tube: Option<&[StepRegion]>,
    active: Option<&[bool]>,
) -> Formulation {
    let cfg = &world.planner;
    let boxes: Vec<(Vec2, Vec2)> = (0..=n)
        .map(|k| {
            let (lo, hi) = reachable_box(world, belief.position, k, n, cfg);
            match tube.and_then(|t| t.get(k)) {
                Some(r) => (
                    Vec2::new(lo.x.max(r.lo.x), lo.y.max(r.lo.y)),
                    Vec2::new(hi.x.min(r.hi.x), hi.y.min(r.hi.y)),
                ),
                None => (lo, hi),
            }
        })
        .collect();
    // Largest value of offset − a·p over the reachable points of step j: over its box,
    // and over the tube's cells where there is a tube (both hold every feasible mean).
    let max_depth = |a: Vec2, offset: f64, j: usize| {
        let (blo, bhi) = boxes[j];
        let over_box = max_inside_depth(a, offset, blo, bhi);
        match tube.and_then(|t| t.get(j)) {
            Some(r) => over_box.min(offset + r.max_along(-a)),
            None => over_box,
        }
    };
    let dt = cfg.step_time;
    let model_u = cfg.uncertainty;
    let (sigma0, rate) = (model_u.sigma_scan, model_u.sigma_rate);
    let start = belief.position;
    let tau0 = belief.time_since_scan;
    // σ's start-up jump (`UncertaintyModel::sigma_start`): σ_start·Jⱼ with Jⱼ whether the
    // robot has moved since the last scan (`Layout::moved`); at step 0 the belief's.
    // `jump_at(j)` is its largest value, for the big-Ms. Without a jump no J is made, so
    // that the model is unchanged.
    let sigma_start = model_u.sigma_start;
    let jump0 = if tau0 > 0.0 { sigma_start } else { 0.0 };
    let jump_at = |j: usize| if j == 0 { jump0 } else { sigma_start };
    let tau_max = tau0 + (n + 1) as f64 * dt;
    let polygons: Vec<ConvexPolygon> = world.inflated_polygons();
    let risk = RiskAllocation::new(cfg, polygons.len(), risk_horizon);
    let kappa = risk.kappa;
    let v = cfg.max_speed;
    let sides = cfg.speed_polygon_sides;
    let v_in = v * (std::f64::consts::PI / sides as f64).cos();

    let mut m = LinearModel::default();
    let mut layout = Layout {
        horizon: n,
        x: Vec::new(),
        y: Vec::new(),
        tau: Vec::new(),
        ux: Vec::new(),
        uy: Vec::new(),
        scan: Vec::new(),
        outside_goal: Vec::new(),
        abs_x: Vec::new(),
        abs_y: Vec::new(),
        moves_left: Vec::new(),
        moved: Vec::new(),
        edge_choices: Vec::new(),
    };
    let mut abs_x = Vec::new();
    let mut abs_y = Vec::new();
    let mut unreachable = false;
    for (k, &(blo, bhi)) in boxes.iter().enumerate().take(n + 1) {
        unreachable |= blo.x > bhi.x || blo.y > bhi.y;
        layout.x.push(m.continuous(format!("x_{k}"), blo.x, bhi.x));
        layout.y.push(m.continuous(format!("y_{k}"), blo.y, bhi.y));
        layout
            .tau
            .push(m.continuous(format!("tau_{k}"), 0.0, tau0 + k as f64 * dt));
        let g = m.binary(format!("g_{k}"));
        if k < n {
            m.set_cost(g, dt);
        }
        layout.outside_goal.push(g);
        abs_x.push(m.continuous(format!("ex_{k}"), 0.0, f64::INFINITY));
        abs_y.push(m.continuous(format!("ey_{k}"), 0.0, f64::INFINITY));
    }
    m.fix(layout.x[0], start.x);
    m.fix(layout.y[0], start.y);
    m.fix(layout.tau[0], tau0);
    m.fix(layout.outside_goal[n], 0.0);
    // No step before this one can be in the goal set: too far to have arrived.
    let first_arrival = super::search::min_moves(world, belief);
    for k in 0..first_arrival.min(n) {
        m.fix(layout.outside_goal[k], 1.0);
    }
    for k in 0..n {
        layout.ux.push(m.continuous(format!("ux_{k}"), -v, v));
        layout.uy.push(m.continuous(format!("uy_{k}"), -v, v));
        let s = m.binary(format!("s_{k}"));
        m.set_cost(s, cfg.scan_time - dt);
        layout.scan.push(s);
    }
    if sigma_start > 0.0 {
        // J₀ the belief's; Jⱼ ≥ (a Move at j−1: g − s) and Jⱼ ≥ J_{j−1} − s_{j−1} (kept
        // until a scan). Only lower bounds: the rows it enters want it small.
        let first = m.continuous("moved_0", 0.0, 1.0);
        m.fix(first, if tau0 > 0.0 { 1.0 } else { 0.0 });
        layout.moved.push(first);
        for j in 1..=n {
            let jv = m.continuous(format!("moved_{j}"), 0.0, 1.0);
            let (g, s, before) = (layout.outside_goal[j - 1], layout.scan[j - 1], layout.moved[j - 1]);
            m.ge(format!("moved_by_move_{j}"), vec![(jv, 1.0), (g, -1.0), (s, 1.0)], 0.0);
            m.ge(format!("moved_kept_{j}"), vec![(jv, 1.0), (before, -1.0), (s, 1.0)], 0.0);
            layout.moved.push(jv);
        }
    }

    let goal = world.goal;
    for k in 0..=n {
        let (x, y, g) = (layout.x[k], layout.y[k], layout.outside_goal[k]);
        let (blo, bhi) = boxes[k];
        let max_l1 =
            (goal.x - blo.x).abs().max((bhi.x - goal.x).abs()) + (goal.y - blo.y).abs().max((bhi.y - goal.y).abs());
        let m_goal = (max_l1 - cfg.goal_tolerance).max(0.0);
        let m_sigma = (rate * (tau0 + k as f64 * dt) + jump_at(k) - (cfg.goal_sigma - sigma0)).max(0.0);
        m.ge(format!("absx_pos_{k}"), vec![(abs_x[k], 1.0), (x, -1.0)], -goal.x);
        m.ge(format!("absx_neg_{k}"), vec![(abs_x[k], 1.0), (x, 1.0)], goal.x);
        m.ge(format!("absy_pos_{k}"), vec![(abs_y[k], 1.0), (y, -1.0)], -goal.y);
        m.ge(format!("absy_neg_{k}"), vec![(abs_y[k], 1.0), (y, 1.0)], goal.y);
        m.le(
            format!("goal_pos_{k}"),
            vec![(abs_x[k], 1.0), (abs_y[k], 1.0), (g, -m_goal)],
            cfg.goal_tolerance,
        );
        // rate·τₖ + σ_start·Jₖ − M g ≤ σ_goal − σ₀
        let mut row = vec![(layout.tau[k], rate), (g, -m_sigma)];
        if let Some(&jv) = layout.moved.get(k) {
            row.push((jv, sigma_start));
        }
        m.le(format!("goal_sigma_{k}"), row, cfg.goal_sigma - sigma0);
    }

    for k in 0..n {
        let (s, g) = (layout.scan[k], layout.outside_goal[k]);
        let (ux, uy) = (layout.ux[k], layout.uy[k]);
        m.equal(
            format!("dyn_x_{k}"),
            vec![(layout.x[k + 1], 1.0), (layout.x[k], -1.0), (ux, -dt)],
            0.0,
        );
        m.equal(
            format!("dyn_y_{k}"),
            vec![(layout.y[k + 1], 1.0), (layout.y[k], -1.0), (uy, -dt)],
            0.0,
        );
        for j in 0..sides {
            let a = std::f64::consts::TAU * j as f64 / sides as f64;
            let (c, sn) = (a.cos(), a.sin());
            m.le(format!("speed_scan_{k}_{j}"), vec![(ux, c), (uy, sn), (s, v_in)], v_in);
            m.le(format!("speed_goal_{k}_{j}"), vec![(ux, c), (uy, sn), (g, -v_in)], 0.0);
        }
        // A scan must be able to reset any τₖ ≤ τ₀ + k·Δt.
        let m_clock = tau0 + (k + 1) as f64 * dt;
        m.ge(
            format!("clock_{k}"),
            vec![(layout.tau[k + 1], 1.0), (layout.tau[k], -1.0), (g, -dt), (s, m_clock)],
            0.0,
        );
        m.le(format!("scan_outside_goal_{k}"), vec![(s, 1.0), (g, -1.0)], 0.0);
        // Once in the goal set, stay (valid: the robot is stopped there, and staying is free).
        m.le(
            format!("goal_monotone_{k}"),
            vec![(layout.outside_goal[k + 1], 1.0), (g, -1.0)],
            0.0,
        );
    }

    // Scan-count cut: the LP relaxation would otherwise pay for the forced final scan
    // only fractionally.
    let scan_terms: Vec<(Var, f64)> = layout.scan.iter().map(|&s| (s, 1.0)).collect();
    match scans {
        ScanCount::AtLeast(0) => {}
        ScanCount::AtLeast(k) => m.ge("min_scans", scan_terms, k as f64),
        ScanCount::Exactly(k) => m.equal("scan_count", scan_terms, k as f64),
    }

    // Distance-to-go cuts. Rₖ = number of Move steps from k on; every direction c gives
    // c·(goal − pₖ) ≤ ε_g + L·Rₖ, because each Move covers at most L and p_N ends within
    // ε_g of the goal. They make the LP bound count the steps still needed.
    let l = cfg.step_length();
    let remaining: Vec<Var> = (0..=n)
        .map(|k| m.continuous(format!("moves_left_{k}"), 0.0, (n - k) as f64))
        .collect();
    m.fix(remaining[n], 0.0);
    layout.moves_left = remaining.clone();
    const CUT_DIRECTIONS: usize = 8;
    for k in 0..n {
        m.equal(
            format!("moves_left_rec_{k}"),
            vec![
                (remaining[k], 1.0),
                (remaining[k + 1], -1.0),
                (layout.outside_goal[k], -1.0),
                (layout.scan[k], 1.0),
            ],
            0.0,
        );
        for j in 0..CUT_DIRECTIONS {
            let a = std::f64::consts::TAU * j as f64 / CUT_DIRECTIONS as f64;
            let c = Vec2::new(a.cos(), a.sin());
            // L·Rₖ + c·pₖ ≥ c·goal − ε_g
            m.ge(
                format!("dist_to_go_{k}_{j}"),
                vec![(remaining[k], l), (layout.x[k], c.x), (layout.y[k], c.y)],
                c.dot(goal) - cfg.goal_tolerance,
            );
        }
    }

    // Chance constraints.
    for (o, poly) in polygons.iter().enumerate() {
        if active.is_some_and(|a| !a[o]) {
            continue;
        }
        for k in 0..n {
            let sigma_max = sigma0 + sigma_start + rate * (tau0 + (k + 1) as f64 * dt).min(tau_max);
            let reach_start = (k + 1) as f64 * l;
            let reach_goal = (n - k) as f64 * l + cfg.goal_tolerance;
            // One edge clears the whole disc by κσ_max: z = 1 on it satisfies the rows.
            let one_edge_clears = |centre: Vec2, radius: f64| {
                poly.edges()
                    .iter()
                    .any(|e| e.outside_distance(centre) - radius >= kappa * sigma_max + 1e-9)
            };
            if one_edge_clears(start, reach_start) || one_edge_clears(goal, reach_goal) {
                continue;
            }
            let ends = [k, k + 1];
            let tau_caps = ends.map(|j| (tau0 + j as f64 * dt).min(tau_max));
            // Big-M per edge and end: the most any reachable point can violate the edge.
            let big_m: Vec<[f64; 2]> = poly
                .edges()
                .iter()
                .map(|e| {
                    [0, 1].map(|end| {
                        max_depth(e.normal, e.offset, ends[end]) + kappa * (sigma0 + jump_at(ends[end]) + rate * tau_caps[end])
                    })
                })
                .collect();
            // An edge that every reachable point clears needs no binary: the obstacle is
            // then irrelevant at this step.
            if big_m.iter().any(|mm| mm[0] <= 0.0 && mm[1] <= 0.0) {
                continue;
            }
            // An edge that no reachable point can clear by κσ₀ at one of the ends can never
            // be the chosen edge.
            let usable: Vec<bool> = poly
                .edges()
                .iter()
                .map(|e| {
                    ends.iter()
                        .all(|&j| max_depth(-e.normal, -e.offset, j) >= kappa * sigma0)
                })
                .collect();
            let mut zs = Vec::with_capacity(poly.edges().len());
            let mut choice = EdgeChoice {
                step: k,
                obstacle: o,
                edges: Vec::new(),
            };
            for (i, e) in poly.edges().iter().enumerate() {
                if !usable[i] {
                    continue;
                }
                let z = m.binary(format!("z_{k}_{o}_{i}"));
                zs.push((z, 1.0));
                choice.edges.push((i, z));
                for (end, &j) in ends.iter().enumerate() {
                    let mm = big_m[i][end].max(0.0);
                    // nᵢ·pⱼ − κ r τⱼ − κ σ_start Jⱼ − M z ≥ bᵢ + κσ₀ − M
                    let mut row = vec![
                        (layout.x[j], e.normal.x),
                        (layout.y[j], e.normal.y),
                        (layout.tau[j], -kappa * rate),
                        (z, -mm),
                    ];
                    if let Some(&jv) = layout.moved.get(j) {
                        row.push((jv, -kappa * sigma_start));
                    }
                    m.ge(format!("cc_{k}_{o}_{i}_{end}"), row, e.offset + kappa * sigma0 - mm);
                }
            }
            // With no usable edge this row is 0 ≥ 1: infeasible, as it should be.
            m.equal(format!("edge_choice_{k}_{o}"), zs, 1.0);
            layout.edge_choices.push(choice);
        }
    }
    layout.abs_x = abs_x;
    layout.abs_y = abs_y;

    Formulation {
        model: m,
        unreachable,
        layout,
        risk,
    }
}

impl Formulation {
    /// The obstacles left out of this model (`active` false; indices into
    /// `world.obstacles`) whose chance constraint the solution `values` breaks at some
    /// step: no edge cleared by κσ at both ends of the move, σ from the exact clock (the
    /// smallest τ the full model allows, so a solution that passes here is a feasible
    /// point of the full model). Obstacles in the model are not checked: its rows hold
    /// them, and a tolerance-sized miss there must not send obstacle generation round again.
    pub fn violated_obstacles(&self, world: &World, values: &[f64], active: &[bool]) -> Vec<usize> {
        /// Rows hold to HiGHS's feasibility tolerance; a break must be larger than this, m.
        const TOL: f64 = 1e-6;
        let cfg = &world.planner;
        let l = &self.layout;
        let n = l.horizon;
        let mut tau = Vec::with_capacity(n + 1);
        let mut t = values[l.tau[0].0];
        tau.push(t);
        for k in 0..n {
            t = if values[l.scan[k].0] > 0.5 {
                0.0
            } else if values[l.outside_goal[k].0] > 0.5 {
                t + cfg.step_time
            } else {
                t
            };
            tau.push(t);
        }
        let at = |k: usize| Vec2::new(values[l.x[k].0], values[l.y[k].0]);
        let margin = |k: usize| self.risk.kappa * cfg.uncertainty.sigma(tau[k]);
        world
            .inflated_polygons()
            .iter()
            .enumerate()
            .filter(|&(o, poly)| {
                !active[o]
                    && (0..n).any(|k| {
                        let (a, b, ma, mb) = (at(k), at(k + 1), margin(k), margin(k + 1));
                        !poly
                            .edges()
                            .iter()
                            .any(|e| e.outside_distance(a) >= ma - TOL && e.outside_distance(b) >= mb - TOL)
                    })
            })
            .map(|(o, _)| o)
            .collect()
    }

    /// A full column assignment for `plan` (a MIP start), or `None` if the plan is longer
    /// than N. Each (step, obstacle) gets the edge with the best margin; where no single
    /// edge clears both ends the assignment violates that row slightly, and HiGHS repairs
    /// it by solving the LP with these binaries fixed.
    pub fn assignment(&self, world: &World, plan: &Plan) -> Option<Vec<f64>> {
        let cfg = &world.planner;
        let l = &self.layout;
        let n = l.horizon;
        if plan.steps.len() > n {
            return None;
        }
        let mut v = vec![0.0; self.model.columns.len()];
        let mut p = plan.start.position;
        let mut t = plan.start.time_since_scan;
        let mut points = vec![(p, t)];
        for k in 0..n {
            let step = plan.steps.get(k);
            let (g, s) = match step {
                Some(Step::Scan) => (1.0, 1.0),
                Some(Step::Move { .. }) => (1.0, 0.0),
                None => (0.0, 0.0),
            };
            v[l.outside_goal[k].0] = g;
            v[l.scan[k].0] = s;
            let mut next = p;
            match step {
                Some(Step::Scan) => t = 0.0,
                Some(Step::Move { to, .. }) => {
                    next = *to;
                    t += cfg.step_time;
                }
                None => {}
            }
            v[l.ux[k].0] = (next.x - p.x) / cfg.step_time;
            v[l.uy[k].0] = (next.y - p.y) / cfg.step_time;
            p = next;
            points.push((p, t));
        }
        let mut moves_left = 0.0;
        for k in (0..=n).rev() {
            let (pk, tk) = points[k];
            v[l.x[k].0] = pk.x;
            v[l.y[k].0] = pk.y;
            v[l.tau[k].0] = tk;
            if let Some(jv) = l.moved.get(k) {
                v[jv.0] = if tk > 0.0 { 1.0 } else { 0.0 };
            }
            v[l.abs_x[k].0] = (pk.x - world.goal.x).abs();
            v[l.abs_y[k].0] = (pk.y - world.goal.y).abs();
            if k < n && matches!(plan.steps.get(k), Some(Step::Move { .. })) {
                moves_left += 1.0;
            }
            v[l.moves_left[k].0] = moves_left;
        }
        let polygons = world.inflated_polygons();
        let model = cfg.uncertainty;
        for c in &l.edge_choices {
            let poly = &polygons[c.obstacle];
            let ((a, ta), (b, tb)) = (points[c.step], points[c.step + 1]);
            let best = c.edges.iter().max_by(|(i, _), (j, _)| {
                let margin = |e: usize| {
                    let h = poly.edges()[e];
                    (h.outside_distance(a) - self.risk.kappa * model.sigma(ta))
                        .min(h.outside_distance(b) - self.risk.kappa * model.sigma(tb))
                };
                margin(*i).total_cmp(&margin(*j))
            })?;
            v[best.1 .0] = 1.0;
        }
        Some(v)
    }
}
