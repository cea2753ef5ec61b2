//! The BLISS-TAMP chance-constrained MILP (paper §III–IV) with the corrections of
//! DESIGN.md.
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
//! and in the disc of radius (N−k)·L + ε_g around the goal (L = step length). If either disc
//! misses the obstacle grown by κ·σ_max, every point of the segment is clear of it whatever
//! the MILP does, so those rows are left out.

use crate::config::PlannerConfig;
use crate::geometry::{ConvexPolygon, Vec2};
use crate::plan::Belief;
use crate::risk::RiskAllocation;
use crate::world::World;

use super::model::{LinearModel, Var};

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
    let lo = world.bounds.lo();
    let hi = world.bounds.hi();
    let lo = Vec2::new(
        lo.x.min(start.x).max(start.x - from_start).max(world.goal.x - to_goal),
        lo.y.min(start.y).max(start.y - from_start).max(world.goal.y - to_goal),
    );
    let hi = Vec2::new(
        hi.x.max(start.x).min(start.x + from_start).min(world.goal.x + to_goal),
        hi.y.max(start.y).min(start.y + from_start).min(world.goal.y + to_goal),
    );
    (lo, hi)
}

/// Largest value of `offset − normal·p` over the box `lo..hi`.
fn max_inside_depth(normal: Vec2, offset: f64, lo: Vec2, hi: Vec2) -> f64 {
    let px = if normal.x > 0.0 { lo.x } else { hi.x };
    let py = if normal.y > 0.0 { lo.y } else { hi.y };
    offset - normal.dot(Vec2::new(px, py))
}

/// Builds the MILP for planning from `belief` in `world` with horizon `n`.
pub fn build(world: &World, belief: &Belief, n: usize) -> Formulation {
    let cfg = &world.planner;
    let dt = cfg.step_time;
    let model_u = cfg.uncertainty;
    let (sigma0, rate) = (model_u.sigma_scan, model_u.sigma_rate);
    let start = belief.position;
    let tau0 = belief.time_since_scan;
    let tau_max = tau0 + (n + 1) as f64 * dt;
    let polygons: Vec<ConvexPolygon> = world.inflated_polygons();
    let risk = RiskAllocation::new(cfg, polygons.len(), n);
    let kappa = risk.kappa;
    let v = cfg.max_speed;
    let sides = cfg.speed_polygon_sides;
    let v_in = v * (std::f64::consts::PI / sides as f64).cos();
    let (lo, hi) = (world.bounds.lo(), world.bounds.hi());
    let (lo, hi) = (
        Vec2::new(lo.x.min(start.x), lo.y.min(start.y)),
        Vec2::new(hi.x.max(start.x), hi.y.max(start.y)),
    );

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
    };
    let mut abs_x = Vec::new();
    let mut abs_y = Vec::new();
    let mut unreachable = false;
    for k in 0..=n {
        let (blo, bhi) = reachable_box(world, start, k, n, cfg);
        unreachable |= blo.x > bhi.x || blo.y > bhi.y;
        layout.x.push(m.continuous(format!("x_{k}"), blo.x, bhi.x));
        layout.y.push(m.continuous(format!("y_{k}"), blo.y, bhi.y));
        layout.tau.push(m.continuous(format!("tau_{k}"), 0.0, tau_max));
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
    for k in 0..n {
        layout.ux.push(m.continuous(format!("ux_{k}"), -v, v));
        layout.uy.push(m.continuous(format!("uy_{k}"), -v, v));
        let s = m.binary(format!("s_{k}"));
        m.set_cost(s, cfg.scan_time - dt);
        layout.scan.push(s);
    }

    let goal = world.goal;
    let max_l1 = (hi.x - lo.x) + (hi.y - lo.y);
    let m_goal = (max_l1 - cfg.goal_tolerance).max(0.0);
    let m_sigma = (rate * tau_max - (cfg.goal_sigma - sigma0)).max(0.0);
    for k in 0..=n {
        let (x, y, g) = (layout.x[k], layout.y[k], layout.outside_goal[k]);
        m.ge(format!("absx_pos_{k}"), vec![(abs_x[k], 1.0), (x, -1.0)], -goal.x);
        m.ge(format!("absx_neg_{k}"), vec![(abs_x[k], 1.0), (x, 1.0)], goal.x);
        m.ge(format!("absy_pos_{k}"), vec![(abs_y[k], 1.0), (y, -1.0)], -goal.y);
        m.ge(format!("absy_neg_{k}"), vec![(abs_y[k], 1.0), (y, 1.0)], goal.y);
        m.le(format!("goal_pos_{k}"), vec![(abs_x[k], 1.0), (abs_y[k], 1.0), (g, -m_goal)], cfg.goal_tolerance);
        m.le(
            format!("goal_sigma_{k}"),
            vec![(layout.tau[k], rate), (g, -m_sigma)],
            cfg.goal_sigma - sigma0,
        );
    }

    for k in 0..n {
        let (s, g) = (layout.scan[k], layout.outside_goal[k]);
        let (ux, uy) = (layout.ux[k], layout.uy[k]);
        m.equal(format!("dyn_x_{k}"), vec![(layout.x[k + 1], 1.0), (layout.x[k], -1.0), (ux, -dt)], 0.0);
        m.equal(format!("dyn_y_{k}"), vec![(layout.y[k + 1], 1.0), (layout.y[k], -1.0), (uy, -dt)], 0.0);
        for j in 0..sides {
            let a = std::f64::consts::TAU * j as f64 / sides as f64;
            let (c, sn) = (a.cos(), a.sin());
            m.le(format!("speed_scan_{k}_{j}"), vec![(ux, c), (uy, sn), (s, v_in)], v_in);
            m.le(format!("speed_goal_{k}_{j}"), vec![(ux, c), (uy, sn), (g, -v_in)], 0.0);
        }
        m.ge(
            format!("clock_{k}"),
            vec![(layout.tau[k + 1], 1.0), (layout.tau[k], -1.0), (g, -dt), (s, tau_max + dt)],
            0.0,
        );
        m.le(format!("scan_outside_goal_{k}"), vec![(s, 1.0), (g, -1.0)], 0.0);
    }

    // Chance constraints.
    let l = cfg.step_length();
    for (o, poly) in polygons.iter().enumerate() {
        for k in 0..n {
            let sigma_max = sigma0 + rate * (tau0 + (k + 1) as f64 * dt).min(tau_max);
            let grown = poly.offset(kappa * sigma_max);
            let reach_start = (k + 1) as f64 * l;
            let reach_goal = (n - k) as f64 * l + cfg.goal_tolerance;
            if grown.distance_to_point(start) > reach_start + 1e-9
                || grown.distance_to_point(goal) > reach_goal + 1e-9
            {
                continue;
            }
            let ends = [k, k + 1];
            let boxes = ends.map(|j| reachable_box(world, start, j, n, cfg));
            let tau_caps = ends.map(|j| (tau0 + j as f64 * dt).min(tau_max));
            // Big-M per edge and end: the most any reachable point can violate the edge.
            let big_m: Vec<[f64; 2]> = poly
                .edges()
                .iter()
                .map(|e| {
                    [0, 1].map(|end| {
                        let (blo, bhi) = boxes[end];
                        max_inside_depth(e.normal, e.offset, blo, bhi) + kappa * (sigma0 + rate * tau_caps[end])
                    })
                })
                .collect();
            // An edge that every reachable point clears needs no binary: the obstacle is
            // then irrelevant at this step.
            if big_m.iter().any(|mm| mm[0] <= 0.0 && mm[1] <= 0.0) {
                continue;
            }
            let mut zs = Vec::with_capacity(poly.edges().len());
            for (i, e) in poly.edges().iter().enumerate() {
                let z = m.binary(format!("z_{k}_{o}_{i}"));
                zs.push((z, 1.0));
                for (end, &j) in ends.iter().enumerate() {
                    let mm = big_m[i][end].max(0.0);
                    // nᵢ·pⱼ − κ r τⱼ − M z ≥ bᵢ + κσ₀ − M
                    m.ge(
                        format!("cc_{k}_{o}_{i}_{end}"),
                        vec![
                            (layout.x[j], e.normal.x),
                            (layout.y[j], e.normal.y),
                            (layout.tau[j], -kappa * rate),
                            (z, -mm),
                        ],
                        e.offset + kappa * sigma0 - mm,
                    );
                }
            }
            m.ge(format!("edge_choice_{k}_{o}"), zs, 1.0);
        }
    }

    Formulation { model: m, unreachable, layout, risk }
}
