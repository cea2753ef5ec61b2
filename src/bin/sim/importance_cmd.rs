//! `sim eval --estimator is`: each world's episode collision probability by importance
//! sampling (`bliss_sim::experiments::importance`), with its interval and the episodes it
//! took.

use anyhow::{bail, Context, Result};
use bliss_sim::experiments::batch::progress_bar;
use bliss_sim::experiments::importance::{estimate, ImportanceEstimate, Target};
use bliss_sim::{EpisodeSettings, Plant};
use bliss_planner::World;

use crate::args::{EstimatorArgs, RunArgs};
use crate::output::write_output;
use crate::planner_of;

/// Runs the estimator on every world × planner of `a` and prints one row each.
pub fn run(
    a: &RunArgs,
    e: &EstimatorArgs,
    worlds: &[World],
    make_plant: &(dyn Fn() -> Box<dyn Plant> + Sync),
    settings: &EpisodeSettings,
) -> Result<()> {
    if a.runs != 1 || a.replay.is_some() {
        bail!("--estimator is sets its own episode counts (--is-stage-runs, --is-stages, --is-final-runs): drop --runs and --replay");
    }
    if a.batch.shard.is_some() || a.batch.stream.is_some() || a.batch.resume.is_some() {
        bail!("--estimator is runs on one machine: it takes no --shard, --stream or --resume");
    }
    if a.csv.is_some() || a.mcap.is_some() || a.plot.is_some() {
        bail!("--estimator is writes its estimates with --json only (no --csv, --mcap or --plot)");
    }
    let is = e.settings();
    is.validate()?;
    let most = is.stage_runs * is.max_stages + is.final_runs;
    let mut rows = Vec::new();
    for world in worlds {
        for &kind in &a.planner {
            let planner = planner_of(kind);
            let target = Target {
                world,
                planner: planner.as_ref(),
                make_plant,
            };
            let bar = (!a.quiet).then(|| progress_bar(most as u64, &world.name));
            let result = estimate(&target, &is, settings, a.seed, &crate::STOP, bar.as_ref());
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            if crate::STOP.load(std::sync::atomic::Ordering::Relaxed) {
                bail!(crate::Interrupted(format!(
                    "stopped during {}: importance sampling keeps no partial estimate ({} of {} worlds done)",
                    world.name,
                    rows.len(),
                    worlds.len() * a.planner.len()
                )));
            }
            let est = result.with_context(|| format!("importance sampling on {}", world.name))?;
            rows.push(Row {
                world: world.name.clone(),
                planner: planner.name().to_string(),
                risk: world.planner.risk,
                estimate: est,
            });
        }
    }
    report!("{}", table(&rows));
    if let Some(path) = &a.json {
        let rows: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "world": r.world, "planner": r.planner, "risk": r.risk, "estimate": r.estimate,
                })
            })
            .collect();
        let json = serde_json::to_string_pretty(&rows).context("estimates as JSON")?;
        write_output(path, &(json + "\n"))?;
    }
    Ok(())
}

struct Row {
    world: String,
    planner: String,
    risk: f64,
    estimate: ImportanceEstimate,
}

fn table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<12} {:<10} {:>6} {:>9} {:>21} {:>7} {:>9} {:>6} {:>7} {:>9} {:>10}\n",
        "world", "planner", "Δc", "IS %", "95 % interval", "±rel", "pred %", "hits", "ESS", "episodes", "plain MC"
    );
    for r in rows {
        let e = &r.estimate;
        out += &format!(
            "{:<12} {:<10} {:>6} {:>9.4} {:>21} {:>7} {:>9.4} {:>6} {:>7.0} {:>9} {:>10}\n",
            r.world,
            r.planner,
            r.risk,
            100.0 * e.probability,
            format!("[{:.4}, {:.4}]", 100.0 * e.lower, 100.0 * e.upper),
            if e.relative_half_width().is_finite() {
                format!("{:.0} %", 100.0 * e.relative_half_width())
            } else {
                "-".into()
            },
            100.0 * e.predicted_rate,
            format!("{}/{}", e.hits, e.final_episodes),
            e.effective_sample_size,
            e.episodes,
            if e.plain_equivalent().is_finite() {
                format!("{:.0}", e.plain_equivalent())
            } else {
                "-".into()
            },
        );
        if e.unjudged > 0 {
            out += &format!("  ({}: {} estimating episodes ended without a verdict, counted as not collided)\n", r.world, e.unjudged);
        }
    }
    out += "IS %: the weighted estimate over the estimating stage; ±rel: its 95 % half-width over it; \
            pred %: the planner model's rate re-weighted alike; hits: collided estimating episodes; \
            ESS: (Σw)²/Σw²; episodes: every one run (stages included); plain MC: the episodes plain \
            Monte Carlo needs for the same standard error.\n";
    out
}
