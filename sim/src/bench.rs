//! `sim bench`: MILP solve time against the number of obstacles and the horizon N.
//!
//! Worlds come from the seeded random generator (k convex quadrilaterals between (0,0) and
//! (10,10)). For the horizon sweep the speed limit is scaled so that the shortest path
//! takes N / `horizon_factor` steps, and σ_rate with it (same σ per metre): every N is then
//! the same geometric problem with the same slack as the automatic horizon, just finer or
//! coarser in time. The planner may still shorten N below the request (lossless, from its
//! MIP start); the table shows the N solved.

use std::fmt::Write as _;

use bliss_planner::generator::{random_world, RandomWorldParams};
use bliss_planner::grid_path::shortest_path;
use bliss_planner::{Belief, MilpPlanner, Planner, World};
use serde::Serialize;

/// One measured configuration.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub obstacles: usize,
    pub horizon: usize,
    pub binaries: usize,
    pub rows: usize,
    /// Median solve wall time over the repeats, s.
    pub median_time: f64,
    pub min_time: f64,
    pub status: String,
    pub objective: f64,
}

fn world_with(obstacles: usize, seed: u64, time_limit: f64) -> Result<World, String> {
    let params = RandomWorldParams {
        obstacles,
        ..Default::default()
    };
    let mut spec = random_world(seed, &params).map_err(|e| e.to_string())?;
    spec.planner.solver.time_limit = time_limit;
    World::from_spec(spec, "bench").map_err(|e| e.to_string())
}

fn measure(world: &World, repeats: usize) -> Result<BenchRow, String> {
    let belief = Belief::scanned_at(world.start);
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let r = MilpPlanner.plan(world, &belief).map_err(|e| e.to_string())?;
        times.push(r.stats.wall_time);
        last = Some(r);
    }
    let r = last.expect("at least one repeat");
    times.sort_by(f64::total_cmp);
    Ok(BenchRow {
        obstacles: world.obstacles.len(),
        horizon: r.stats.horizon,
        binaries: r.stats.binaries,
        rows: r.stats.rows,
        median_time: times[times.len() / 2],
        min_time: times[0],
        status: r.status.label().into(),
        objective: r.plan.map(|p| p.objective).unwrap_or(f64::NAN),
    })
}

/// Obstacle sweep (auto horizon) then horizon sweep (at `horizon_obstacles` obstacles).
pub fn run_bench(
    obstacle_counts: &[usize],
    horizons: &[usize],
    horizon_obstacles: usize,
    repeats: usize,
    seed: u64,
    time_limit: f64,
    mut on_row: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, String> {
    let mut rows = Vec::new();
    for &k in obstacle_counts {
        let row = measure(&world_with(k, seed, time_limit)?, repeats)?;
        on_row(&row);
        rows.push(row);
    }
    let base = world_with(horizon_obstacles, seed, time_limit)?;
    let length = shortest_path(&base.inflated_polygons(), &base.bounds, base.start, base.goal, 0.1)
        .map(|p| p.length())
        .ok_or("bench world has no path")?;
    for &n in horizons {
        let mut cfg = base.planner.clone();
        cfg.horizon = Some(n);
        let moves = n as f64 / cfg.horizon_factor;
        let speed = length / (moves * cfg.step_time);
        // Same σ per metre travelled, so only the time discretisation changes.
        cfg.uncertainty.sigma_rate *= speed / cfg.max_speed;
        cfg.max_speed = speed;
        let w = base.with_planner(cfg).map_err(|e| e.to_string())?;
        let row = measure(&w, repeats)?;
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// Text table of bench rows.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>9} {:>7} {:>8} {:>6} {:>10} {:>10} {:>10} {:>9}",
        "obstacles", "N", "binaries", "rows", "median s", "min s", "status", "objective"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:>9} {:>7} {:>8} {:>6} {:>10.3} {:>10.3} {:>10} {:>9.2}",
            r.obstacles, r.horizon, r.binaries, r.rows, r.median_time, r.min_time, r.status, r.objective
        );
    }
    s
}
