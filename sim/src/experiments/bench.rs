//! `sim bench`: planning time of the formulation's search algorithms (reach, scan-staged,
//! monolithic) against the number of obstacles and the horizon N.
//!
//! Worlds come from the seeded random generator (k convex quadrilaterals between (0,0) and
//! (10,10)); each obstacle count is measured on `worlds` seeds (seed, seed+1, …). For the
//! horizon sweep the speed limit is scaled so that the shortest path takes
//! N / `horizon_factor` steps, and σ_rate with it (same σ per metre): every N is then the
//! same geometric problem with the same slack as the automatic horizon, just finer or
//! coarser in time. A row gives the median and maximum time of the planning calls, the
//! worst proven gap, the largest model solved and how the calls ended.

use std::fmt::Write as _;
use std::time::Instant;

use bliss_planner::generator::{random_world, RandomWorldParams};
use bliss_planner::grid_path::shortest_path;
use bliss_planner::milp::formulation::ScanCount;
use bliss_planner::milp::search::{search, StageLog};
use bliss_planner::risk_search::plan_kappa;
use bliss_planner::{refine_plan, Belief, MilpAlgorithm, MilpPlanner, Planner, RefineSettings, World};
use serde::Serialize;

/// One measured configuration: an algorithm on `worlds` worlds.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub algorithm: String,
    pub obstacles: usize,
    /// Horizon requested (the automatic one when `None`).
    pub horizon: Option<usize>,
    pub worlds: usize,
    /// Largest model solved: binaries and rows.
    pub binaries: usize,
    pub rows: usize,
    pub median_time: f64,
    pub max_time: f64,
    /// Worst proven relative gap over the worlds (0 = all optimal).
    pub max_gap: f64,
    /// Calls that ended proven optimal.
    pub optimal: usize,
    /// Statuses other than optimal, e.g. "node-limit ×1".
    pub others: String,
    /// Mean objective over the worlds with a plan, s.
    pub mean_objective: f64,
}

/// Bench settings.
#[derive(Debug, Clone)]
pub struct BenchSettings {
    pub algorithms: Vec<MilpAlgorithm>,
    pub obstacle_counts: Vec<usize>,
    pub horizons: Vec<usize>,
    pub horizon_obstacles: usize,
    pub worlds: usize,
    pub seed: u64,
    pub time_limit: f64,
    pub node_limit: Option<u64>,
    /// Relative gap at which a call may stop (None: the planner's default).
    pub mip_gap: Option<f64>,
}

fn world_with(obstacles: usize, seed: u64, s: &BenchSettings, algorithm: MilpAlgorithm) -> Result<World, String> {
    let params = RandomWorldParams {
        obstacles,
        ..Default::default()
    };
    let mut spec = random_world(seed, &params).map_err(|e| e.to_string())?;
    spec.planner.solver.time_limit = s.time_limit;
    spec.planner.solver.algorithm = algorithm;
    if let Some(n) = s.node_limit {
        spec.planner.solver.node_limit = n;
    }
    if let Some(g) = s.mip_gap {
        spec.planner.solver.mip_gap = g;
    }
    World::from_spec(spec, "bench").map_err(|e| e.to_string())
}

fn with_horizon(base: &World, n: usize) -> Result<World, String> {
    let length = shortest_path(&base.inflated_polygons(), &base.bounds, base.start, base.goal, 0.1)
        .map(|p| p.length())
        .ok_or("bench world has no path")?;
    let mut cfg = base.planner.clone();
    cfg.horizon = Some(n);
    let moves = n as f64 / cfg.horizon_factor;
    let speed = length / (moves * cfg.step_time);
    // Same σ per metre travelled, so only the time discretisation changes.
    cfg.uncertainty.sigma_rate *= speed / cfg.max_speed;
    cfg.max_speed = speed;
    base.with_planner(cfg).map_err(|e| e.to_string())
}

fn measure(
    algorithm: MilpAlgorithm,
    obstacles: usize,
    horizon: Option<usize>,
    worlds: &[World],
) -> Result<BenchRow, String> {
    let mut times = Vec::new();
    let mut row = BenchRow {
        algorithm: algorithm.to_string(),
        obstacles,
        horizon,
        worlds: worlds.len(),
        binaries: 0,
        rows: 0,
        median_time: f64::NAN,
        max_time: f64::NAN,
        max_gap: 0.0,
        optimal: 0,
        others: String::new(),
        mean_objective: f64::NAN,
    };
    let mut others: Vec<(String, usize)> = Vec::new();
    let mut objectives = Vec::new();
    for w in worlds {
        let r = MilpPlanner
            .plan(w, &Belief::scanned_at(w.start))
            .map_err(|e| e.to_string())?;
        times.push(r.stats.wall_time);
        row.binaries = row.binaries.max(r.stats.binaries);
        row.rows = row.rows.max(r.stats.rows);
        if r.stats.gap.is_finite() {
            row.max_gap = row.max_gap.max(r.stats.gap);
        }
        match r.status.label() {
            "optimal" => row.optimal += 1,
            other => match others.iter_mut().find(|(s, _)| s == other) {
                Some((_, n)) => *n += 1,
                None => others.push((other.to_string(), 1)),
            },
        }
        if let Some(p) = r.plan {
            objectives.push(p.objective);
        }
    }
    times.sort_by(f64::total_cmp);
    if !times.is_empty() {
        row.median_time = median(&times);
        row.max_time = times[times.len() - 1];
    }
    row.others = others
        .iter()
        .map(|(s, n)| format!("{s} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ");
    if !objectives.is_empty() {
        row.mean_objective = objectives.iter().sum::<f64>() / objectives.len() as f64;
    }
    Ok(row)
}

/// Obstacle sweep (automatic horizon) then horizon sweep (at `horizon_obstacles`
/// obstacles), for every algorithm; `on_row` sees each row as it is measured.
pub fn run_bench(s: &BenchSettings, mut on_row: impl FnMut(&BenchRow)) -> Result<Vec<BenchRow>, String> {
    let mut rows = Vec::new();
    let seeds: Vec<u64> = (0..s.worlds.max(1) as u64).map(|i| s.seed + i).collect();
    for &k in &s.obstacle_counts {
        for &a in &s.algorithms {
            let worlds = seeds
                .iter()
                .map(|&seed| world_with(k, seed, s, a))
                .collect::<Result<Vec<_>, _>>()?;
            let row = measure(a, k, None, &worlds)?;
            on_row(&row);
            rows.push(row);
        }
    }
    for &n in &s.horizons {
        for &a in &s.algorithms {
            let worlds = seeds
                .iter()
                .map(|&seed| world_with(s.horizon_obstacles, seed, s, a).and_then(|w| with_horizon(&w, n)))
                .collect::<Result<Vec<_>, _>>()?;
            let row = measure(a, s.horizon_obstacles, Some(n), &worlds)?;
            on_row(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// Median of sorted values (the mean of the middle two for an even count).
fn median(sorted: &[f64]) -> f64 {
    let mid = sorted.len() / 2;
    if sorted.len() % 2 == 1 {
        sorted[mid]
    } else {
        0.5 * (sorted[mid - 1] + sorted[mid])
    }
}

/// Text table of bench rows.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>9} {:>5} {:>6} {:>8} {:>6} {:>10} {:>9} {:>8} {:>7} {:>10}  other",
        "algorithm",
        "obstacles",
        "N",
        "worlds",
        "binaries",
        "rows",
        "median s",
        "max s",
        "max gap",
        "optimal",
        "objective"
    );
    for r in rows {
        let n = r.horizon.map_or("auto".to_string(), |n| n.to_string());
        let _ = writeln!(
            s,
            "{:<12} {:>9} {:>5} {:>6} {:>8} {:>6} {:>10.3} {:>9.3} {:>7.2}% {:>7} {:>10.2}  {}",
            r.algorithm,
            r.obstacles,
            n,
            r.worlds,
            r.binaries,
            r.rows,
            r.median_time,
            r.max_time,
            100.0 * r.max_gap,
            r.optimal,
            r.mean_objective,
            r.others
        );
    }
    s
}

/// One planning call from the start of a world file.
#[derive(Debug, Clone, Serialize)]
pub struct FirstPlanRow {
    pub world: String,
    /// `point-mass` (the world's own settings) or `robot` (the robot's planner settings).
    pub settings: String,
    pub algorithm: String,
    pub status: String,
    pub time: f64,
    pub gap: f64,
    pub objective: f64,
    pub scans: usize,
    pub binaries: usize,
    pub nodes: usize,
    /// Convex pieces the reachable-set search made (algorithm `reach`; 0 otherwise).
    pub pieces: usize,
    /// Wall time of the relaxation bounds (scan count, tube, move bounds), s.
    pub bound_time: f64,
    /// One entry per MILP the search solved, in order.
    pub stages: Vec<StageRow>,
    /// What the refinement on Clarabel made of the plan (None: no plan with moves).
    pub refine: Option<RefineRow>,
    /// The plan's collision probability under the planner's model
    /// (`bliss_planner::predicted_risk`), its union bound (`plan_risk`), and the wall time
    /// of computing the probability, s (NaN without a plan).
    pub predicted_risk: f64,
    pub union_bound: f64,
    pub predicted_time: f64,
}

/// The refinement of a first plan (`bliss_planner::refine_plan`), as an episode would run
/// it: to the turning radius of the entry, from the heading towards the goal.
#[derive(Debug, Clone, Serialize)]
pub struct RefineRow {
    pub status: String,
    /// Wall time of `refine_plan` (every SOCP solve and the verification), s.
    pub time: f64,
    pub solves: usize,
    pub added_moves: usize,
    /// Smallest chance-constraint margin before and after, m.
    pub margin_before: f64,
    pub margin_after: f64,
}

/// A world of `sim bench W.toml …`: its planner settings and how its plans are refined.
#[derive(Debug, Clone)]
pub struct FirstPlanWorld {
    pub name: String,
    /// `point-mass` or `robot`.
    pub settings: String,
    pub world: World,
    /// Turning radius of the refinement, m (None: clearance and exact speed only).
    pub turning_radius: Option<f64>,
    /// Heading at the start the first bend turns from (None: free).
    pub heading: Option<f64>,
}

/// Refines `plan` of `w` as an episode does, timed.
fn refine_row(w: &World, entry: &FirstPlanWorld, plan: &bliss_planner::Plan) -> RefineRow {
    let kappa = plan_kappa(w, plan);
    let settings = RefineSettings {
        turning_radius: entry.turning_radius,
        ..RefineSettings::default()
    };
    let t0 = Instant::now();
    let r = refine_plan(w, plan, kappa, entry.heading, &settings);
    RefineRow {
        status: r.status.label().to_string(),
        time: t0.elapsed().as_secs_f64(),
        solves: r.solves,
        added_moves: r.added_moves,
        margin_before: r.margin_before,
        margin_after: r.margin_after,
    }
}

/// One MILP solve of a first-plan call.
#[derive(Debug, Clone, Serialize)]
pub struct StageRow {
    /// Scan count the stage fixes (`=S`) or requires (`>=S`).
    pub scans: String,
    pub horizon: usize,
    pub binaries: usize,
    pub status: String,
    pub objective: f64,
    pub bound: f64,
    pub nodes: u64,
    pub time: f64,
    /// Obstacles in the model (fewer with `solver.lazy_obstacles`).
    pub obstacles: usize,
}

impl StageRow {
    fn from_log(l: &StageLog) -> Self {
        StageRow {
            scans: match l.scans {
                ScanCount::Exactly(k) => format!("={k}"),
                ScanCount::AtLeast(k) => format!(">={k}"),
            },
            horizon: l.horizon,
            binaries: l.binaries,
            status: l.status.label().to_string(),
            objective: l.objective,
            bound: l.bound,
            nodes: l.nodes,
            time: l.wall_time,
            obstacles: l.obstacles,
        }
    }
}

/// The first planning call on each world, with each algorithm and settings, and the
/// refinement of its plan.
pub fn first_plans(
    worlds: &[FirstPlanWorld],
    algorithms: &[MilpAlgorithm],
    mut on_row: impl FnMut(&FirstPlanRow),
) -> Result<Vec<FirstPlanRow>, String> {
    let mut rows = Vec::new();
    for entry in worlds {
        let (name, settings, w) = (&entry.name, &entry.settings, &entry.world);
        for &a in algorithms {
            let mut cfg = w.planner.clone();
            cfg.solver.algorithm = a;
            let w = w.with_planner(cfg).map_err(|e| e.to_string())?;
            let t0 = Instant::now();
            let r = search(&w, &Belief::scanned_at(w.start)).map_err(|e| e.to_string())?;
            let t1 = Instant::now();
            let predicted = r.plan.as_ref().map(|p| bliss_planner::predicted_risk(&w, p).total);
            let predicted_time = predicted.map_or(f64::NAN, |_| t1.elapsed().as_secs_f64());
            let row = FirstPlanRow {
                predicted_risk: predicted.unwrap_or(f64::NAN),
                union_bound: r.plan.as_ref().map_or(f64::NAN, |p| bliss_planner::plan_risk(&w, p).total),
                predicted_time,
                world: name.clone(),
                settings: settings.clone(),
                algorithm: a.to_string(),
                status: r.status.label().to_string(),
                time: t0.elapsed().as_secs_f64(),
                gap: r.gap,
                objective: r.plan.as_ref().map_or(f64::NAN, |p| p.objective),
                scans: r.plan.as_ref().map_or(0, |p| p.scans()),
                binaries: r.binaries,
                nodes: r.nodes as usize,
                pieces: r.reach.map_or(0, |x| x.pieces),
                bound_time: r.bound_time,
                stages: r.stages.iter().map(StageRow::from_log).collect(),
                refine: r
                    .plan
                    .as_ref()
                    .filter(|p| p.moves() > 0)
                    .map(|p| refine_row(&w, entry, p)),
            };
            on_row(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// Text table of first-plan rows, with the median and maximum time per algorithm.
pub fn first_plan_table(rows: &[FirstPlanRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<14} {:<10} {:<12} {:>11} {:>8} {:>7} {:>9} {:>5} {:>8} {:>7} {:>8} {:>11} {:>8} {:>15} {:>10} {:>10} {:>6}",
        "world",
        "settings",
        "algorithm",
        "status",
        "time s",
        "gap",
        "objective",
        "scans",
        "binaries",
        "nodes",
        "pieces",
        "refine",
        "refine s",
        "margin [m]",
        "P computed",
        "P bound",
        "P ms"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<14} {:<10} {:<12} {:>11} {:>8.3} {:>6.2}% {:>9.2} {:>5} {:>8} {:>7} {:>8} {:>11} {:>8} {:>15} {:>10.2e} {:>10.2e} {:>6.2}",
            r.world,
            r.settings,
            r.algorithm,
            r.status,
            r.time,
            100.0 * if r.gap.is_finite() { r.gap } else { 0.0 },
            r.objective,
            r.scans,
            r.binaries,
            r.nodes,
            r.pieces,
            r.refine.as_ref().map_or("-", |f| f.status.as_str()),
            r.refine.as_ref().map_or("-".to_string(), |f| format!("{:.3}", f.time)),
            r.refine.as_ref().map_or("-".to_string(), |f| format!(
                "{:.3} → {:.3}",
                f.margin_before, f.margin_after
            )),
            r.predicted_risk,
            r.union_bound,
            1e3 * r.predicted_time
        );
    }
    let mut algorithms: Vec<&str> = rows.iter().map(|r| r.algorithm.as_str()).collect();
    algorithms.dedup();
    algorithms.sort();
    algorithms.dedup();
    for a in algorithms {
        let mut t: Vec<f64> = rows.iter().filter(|r| r.algorithm == a).map(|r| r.time).collect();
        t.sort_by(f64::total_cmp);
        let optimal = rows
            .iter()
            .filter(|r| r.algorithm == a && r.status == "optimal")
            .count();
        let _ = writeln!(
            s,
            "{a}: {} calls, median {:.3} s, max {:.3} s, {optimal} proven optimal",
            t.len(),
            median(&t),
            t[t.len() - 1]
        );
        let mut rt: Vec<f64> = rows
            .iter()
            .filter(|r| r.algorithm == a)
            .filter_map(|r| r.refine.as_ref().map(|f| f.time))
            .collect();
        rt.sort_by(f64::total_cmp);
        if let Some(&max) = rt.last() {
            let _ = writeln!(
                s,
                "{a}: {} refinements, median {:.3} s, max {max:.3} s",
                rt.len(),
                median(&rt)
            );
        }
    }
    s
}

/// Text table of every MILP solved by each first-plan call.
pub fn stage_table(rows: &[FirstPlanRow]) -> String {
    let mut s = String::new();
    for r in rows {
        let _ = writeln!(
            s,
            "{} {} {}: relaxation bounds {:.3} s, {} MILPs",
            r.world,
            r.settings,
            r.algorithm,
            r.bound_time,
            r.stages.len()
        );
        for st in &r.stages {
            let _ = writeln!(
                s,
                "  scans {:<4} N {:>3} obstacles {:>2} binaries {:>4} {:>11} objective {:>8.2} bound {:>8.2} nodes {:>6} {:>8.3} s",
                st.scans, st.horizon, st.obstacles, st.binaries, st.status, st.objective, st.bound, st.nodes, st.time
            );
        }
    }
    s
}

#[cfg(test)]
mod tests;
