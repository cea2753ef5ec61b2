//! Output of batch results: a text table (the paper's Table II columns), CSV and JSON.

use std::fmt::Write as _;

use crate::episode::RunOutcome;
use crate::report::summary::Summary;

/// Fixed-width table, one row per summary.
pub fn table(rows: &[Summary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:<10} {:<10} {:>5} {:>4} {:>6} {:>4} {:>4} {:>18} {:>16} {:>12} {:>12} {:>4}",
        "world",
        "planner",
        "plant",
        "Δc",
        "runs",
        "SR %",
        "coll",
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

/// A fraction as a percentage with 2 significant decimals, or "-" when not recorded.
fn percent(p: f64) -> String {
    if p.is_nan() {
        "-".to_string()
    } else {
        format!("{:.2}", 100.0 * p)
    }
}

/// The evaluation table: collision rate with its 95 % Wilson interval, the rate the
/// planner's model predicts, then SR, ET, CT.
pub fn eval_table(rows: &[Summary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:<10} {:<10} {:<10} {:>5} {:>4} {:>20} {:>7} {:>6} {:>7} {:>4} {:>18} {:>16} {:>12} {:>12} {:>4} {:>6} {:>12} {:>12} {:>5}",
        "world",
        "planner",
        "plant",
        "Δc sem",
        "Δc",
        "runs",
        "collision % [95% CI]",
        "pred %",
        "SR %",
        "goal %",
        "fail",
        "ET [s]",
        "CT [s]",
        "scans",
        "drift [m]",
        "rec",
        "refine",
        "clear [m]",
        "track [m]",
        "untrk"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<12} {:<10} {:<10} {:<10} {:>5} {:>4} {:>20} {:>7} {:>6.1} {:>7} {:>4} {:>18.2} {:>16.3} {:>12.2} {:>12.2} {:>4} {:>6} {:>12.3} {:>12.3} {:>5}",
            r.world,
            r.planner,
            r.plant,
            r.semantics_label(),
            r.risk,
            r.runs,
            r.collision_rate.to_string(),
            percent(r.predicted_rate),
            r.success_rate,
            percent(r.in_goal.rate),
            r.failed_runs,
            r.execution_time,
            r.compute_time,
            r.scans,
            r.max_drift,
            r.recovered_runs,
            r.refine,
            r.min_clearance,
            r.tracking_error,
            r.untrackable_plans
        );
    }
    s
}

/// CSV of the summaries (one line per row, a header first).
pub fn summaries_csv(rows: &[Summary]) -> String {
    let mut s = String::from(
        "world,planner,plant,risk_semantics,risk_measure,risk,runs,success_rate,collided_runs,collision_rate,collision_lo95,collision_hi95,predicted_rate,failed_runs,et_mean,et_sd,ct_mean,ct_sd,scans_mean,drift_mean,recovered_runs,refine,clearance_mean,clearance_sd,tracking_error_mean,tracking_error_sd,untrackable_plans,in_goal_rate\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.world,
            r.planner,
            r.plant,
            r.risk_semantics,
            r.risk_measure,
            r.risk,
            r.runs,
            r.success_rate,
            r.collided_runs,
            r.collision_rate.rate,
            r.collision_rate.lower,
            r.collision_rate.upper,
            r.predicted_rate,
            r.failed_runs,
            r.execution_time.mean,
            r.execution_time.sd,
            r.compute_time.mean,
            r.compute_time.sd,
            r.scans.mean,
            r.max_drift.mean,
            r.recovered_runs,
            r.refine,
            r.min_clearance.mean,
            r.min_clearance.sd,
            r.tracking_error.mean,
            r.tracking_error.sd,
            r.untrackable_plans,
            r.in_goal.rate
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
            "{world},{planner},{plant},{},{end},{},{},{},{},{},{},{},{},{},{},{}",
            r.seed,
            r.success,
            r.collisions.len(),
            r.execution_time,
            r.compute_time,
            r.scans,
            r.plans,
            r.max_drift,
            r.final_goal_error,
            r.recoveries,
            r.min_clearance,
            r.max_tracking_error
        );
    }
    s
}

/// Header of [`runs_csv`].
pub const RUNS_CSV_HEADER: &str =
    "world,planner,plant,seed,end,success,collisions,execution_time,compute_time,scans,plans,max_drift,final_goal_error,recoveries,min_clearance,max_tracking_error\n";

/// Upper edges of the clearance bins of [`clearance_histogram`], m (the last bin is open).
pub const CLEARANCE_BINS: [f64; 5] = [0.0, 0.01, 0.02, 0.05, 0.1];

/// Episodes per bin of their minimum true clearance (robot to obstacles): a collision is
/// the first bin (distance ≤ the collision distance, by default 0); the next ones are the
/// near misses. One line per batch; episodes without a measured clearance are left out.
pub fn clearance_histogram(batches: &[(String, String, Vec<RunOutcome>)]) -> String {
    let mut s =
        String::from("minimum clearance per episode (episodes):        ≤0  0–1 cm  1–2 cm  2–5 cm  5–10 cm  >10 cm\n");
    for (world, planner, runs) in batches {
        let mut counts = [0usize; CLEARANCE_BINS.len() + 1];
        for r in runs.iter().filter(|r| !r.min_clearance.is_nan()) {
            let bin = CLEARANCE_BINS
                .iter()
                .position(|&edge| r.min_clearance <= edge)
                .unwrap_or(CLEARANCE_BINS.len());
            counts[bin] += 1;
        }
        let _ = writeln!(
            s,
            "  {:<44} {:>5} {:>7} {:>7} {:>7} {:>8} {:>7}",
            format!("{world} / {planner}"),
            counts[0],
            counts[1],
            counts[2],
            counts[3],
            counts[4],
            counts[5]
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::batch::failed_run;

    #[test]
    fn clearances_fall_in_their_bins() {
        let runs: Vec<RunOutcome> = [0.0, -0.01, 0.005, 0.01, 0.015, 0.03, 0.07, 0.5, f64::INFINITY, f64::NAN]
            .iter()
            .map(|&c| {
                let mut r = failed_run(1, String::new());
                r.min_clearance = c;
                r
            })
            .collect();
        let h = clearance_histogram(&[("w".into(), "p".into(), runs)]);
        let counts: Vec<&str> = h.lines().nth(1).unwrap().split_whitespace().skip(3).collect();
        assert_eq!(counts, ["2", "2", "1", "1", "1", "2"], "{h}");
    }
}
