//! Output of batch results: a text table (the paper's Table II columns), CSV and JSON.

use std::fmt::Write as _;

use crate::episode::RunOutcome;
use crate::summary::Summary;

/// Fixed-width table, one row per summary.
pub fn table(rows: &[Summary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:<10} {:<10} {:>5} {:>4} {:>6} {:>4} {:>4} {:>18} {:>16} {:>12} {:>12} {:>4}",
        "world", "planner", "plant", "Δc", "runs", "SR %", "coll", "fail", "ET [s]", "CT [s]", "scans", "drift [m]", "rec"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<12} {:<10} {:<10} {:>5} {:>4} {:>6.1} {:>4} {:>4} {:>18.2} {:>16.3} {:>12.2} {:>12.2} {:>4}",
            r.world,
            r.planner,
            r.plant,
            r.risk,
            r.runs,
            r.success_rate,
            r.collided_runs,
            r.failed_runs,
            r.execution_time,
            r.compute_time,
            r.scans,
            r.max_drift,
            r.recovered_runs
        );
    }
    s
}

/// The evaluation table: collision rate with its 95 % Wilson interval, then SR, ET, CT.
pub fn eval_table(rows: &[Summary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:<10} {:<10} {:<8} {:>5} {:>4} {:>20} {:>6} {:>4} {:>18} {:>16} {:>12} {:>12} {:>4}",
        "world",
        "planner",
        "plant",
        "Δc sem",
        "Δc",
        "runs",
        "collision % [95% CI]",
        "SR %",
        "fail",
        "ET [s]",
        "CT [s]",
        "scans",
        "drift [m]",
        "rec"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<12} {:<10} {:<10} {:<8} {:>5} {:>4} {:>20} {:>6.1} {:>4} {:>18.2} {:>16.3} {:>12.2} {:>12.2} {:>4}",
            r.world,
            r.planner,
            r.plant,
            r.risk_semantics,
            r.risk,
            r.runs,
            r.collision_rate.to_string(),
            r.success_rate,
            r.failed_runs,
            r.execution_time,
            r.compute_time,
            r.scans,
            r.max_drift,
            r.recovered_runs
        );
    }
    s
}

/// CSV of the summaries (one line per row, a header first).
pub fn summaries_csv(rows: &[Summary]) -> String {
    let mut s = String::from(
        "world,planner,plant,risk_semantics,risk,runs,success_rate,collided_runs,collision_rate,collision_lo95,collision_hi95,failed_runs,et_mean,et_sd,ct_mean,ct_sd,scans_mean,drift_mean,recovered_runs\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.world,
            r.planner,
            r.plant,
            r.risk_semantics,
            r.risk,
            r.runs,
            r.success_rate,
            r.collided_runs,
            r.collision_rate.rate,
            r.collision_rate.lower,
            r.collision_rate.upper,
            r.failed_runs,
            r.execution_time.mean,
            r.execution_time.sd,
            r.compute_time.mean,
            r.compute_time.sd,
            r.scans.mean,
            r.max_drift.mean,
            r.recovered_runs
        );
    }
    s
}

/// CSV with one line per episode.
pub fn runs_csv(world: &str, planner: &str, plant: &str, runs: &[RunOutcome]) -> String {
    let mut s = String::new();
    for r in runs {
        let end = serde_json::to_value(&r.end)
            .ok()
            .and_then(|v| v["end"].as_str().map(String::from))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "{world},{planner},{plant},{},{end},{},{},{},{},{},{},{},{},{}",
            r.seed,
            r.success,
            r.collisions.len(),
            r.execution_time,
            r.compute_time,
            r.scans,
            r.plans,
            r.max_drift,
            r.final_goal_error,
            r.recoveries
        );
    }
    s
}

/// Header of [`runs_csv`].
pub const RUNS_CSV_HEADER: &str =
    "world,planner,plant,seed,end,success,collisions,execution_time,compute_time,scans,plans,max_drift,final_goal_error,recoveries\n";
