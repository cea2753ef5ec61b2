//! Monte Carlo batches: many episodes in parallel (rayon), one seed per run derived from
//! the batch seed, results in run order whatever the thread count. A panicking episode is
//! reported as a failed run; the batch goes on.

use std::panic::AssertUnwindSafe;

use bliss_planner::{Planner, World};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::episode::{run_episode, EpisodeEnd, EpisodeSettings, RunOutcome};
use crate::plant::Plant;

/// Seed of run `index` in a batch seeded with `base` (SplitMix64 of both).
pub fn run_seed(base: u64, index: u64) -> u64 {
    let mut z = base.wrapping_add(index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs `runs` episodes. `make_plant` builds one plant per episode.
pub fn run_batch(
    world: &World,
    planner: &dyn Planner,
    make_plant: &(dyn Fn() -> Box<dyn Plant> + Sync),
    runs: usize,
    base_seed: u64,
    settings: &EpisodeSettings,
    progress: Option<&ProgressBar>,
) -> Vec<RunOutcome> {
    (0..runs)
        .into_par_iter()
        .map(|i| {
            let seed = run_seed(base_seed, i as u64);
            let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut plant = make_plant();
                run_episode(world, planner, plant.as_mut(), seed, settings)
            }));
            if let Some(p) = progress {
                p.inc(1);
            }
            result.unwrap_or_else(|panic| {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                failed_run(seed, format!("episode panicked: {message}"))
            })
        })
        .collect()
}

pub(crate) fn failed_run(seed: u64, message: String) -> RunOutcome {
    RunOutcome {
        seed,
        end: EpisodeEnd::Error { message },
        success: false,
        collisions: Vec::new(),
        execution_time: f64::NAN,
        compute_time: f64::NAN,
        moves: 0,
        scans: 0,
        plans: 0,
        recoveries: 0,
        max_drift: f64::NAN,
        final_goal_error: f64::NAN,
        min_plan_margin: f64::NAN,
        min_clearance: f64::NAN,
        physics: None,
        plan_log: Vec::new(),
        trace: Vec::new(),
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress_bar(total: u64, label: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:30}] {pos}/{len} episodes, {elapsed} elapsed, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_distinct_and_stable() {
        let s: Vec<u64> = (0..1000).map(|i| run_seed(42, i)).collect();
        let mut sorted = s.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 1000);
        assert_eq!(run_seed(42, 0), s[0]);
        assert_ne!(run_seed(43, 0), s[0]);
    }
}
