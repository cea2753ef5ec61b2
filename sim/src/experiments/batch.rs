//! Monte Carlo batches: many episodes in parallel (rayon), one seed per run derived from
//! the batch seed, results in run order whatever the thread count. A panicking episode is
//! reported as a failed run; the batch goes on. An interrupt stops the batch between
//! steps and keeps every episode that finished.

use std::panic::AssertUnwindSafe;

use bliss_planner::{Planner, World};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use std::sync::atomic::{AtomicBool, Ordering};

use crate::episode::{run_episode_until, EpisodeEnd, EpisodeSettings, RunOutcome};
use crate::experiments::plan_cache::PlanCache;
use crate::plants::Plant;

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
    let cell = Cell {
        world,
        planner,
        make_plant,
        seed: base_seed,
    };
    let episodes: Vec<(usize, usize)> = (0..runs).map(|r| (0, r)).collect();
    let never = AtomicBool::new(false);
    run_episodes(&[cell], &episodes, settings, &never, progress, &|_, _, _| {})
        .into_iter()
        .map(|(_, _, o)| o)
        .collect()
}

/// One cell of a batch: a planner on a world with a plant; run r has seed
/// `run_seed(seed, r)`.
pub struct Cell<'a> {
    pub world: &'a World,
    pub planner: &'a dyn Planner,
    pub make_plant: &'a (dyn Fn() -> Box<dyn Plant> + Sync),
    pub seed: u64,
}

/// Runs the given episodes (cell, run) of `cells` in parallel; `on_done` sees each as it
/// finishes (from a worker thread). Once `stop` is set no further episode starts and those
/// in progress end at their next step; the interrupted ones are not returned. Returns the
/// finished episodes in the order of `episodes`, whatever the thread count.
pub fn run_episodes(
    cells: &[Cell],
    episodes: &[(usize, usize)],
    settings: &EpisodeSettings,
    stop: &AtomicBool,
    progress: Option<&ProgressBar>,
    on_done: &(dyn Fn(usize, usize, &RunOutcome) + Sync),
) -> Vec<(usize, usize, RunOutcome)> {
    // The first plan of a cell is the same in every episode: computed once (`plan_cache`).
    let planners: Vec<PlanCache> = cells.iter().map(|c| PlanCache::new(c.planner)).collect();
    episodes
        .par_iter()
        .filter_map(|&(c, r)| {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let cell = &cells[c];
            let seed = run_seed(cell.seed, r as u64);
            let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut plant = (cell.make_plant)();
                run_episode_until(cell.world, &planners[c], plant.as_mut(), seed, settings, stop)
            }));
            let outcome = result.unwrap_or_else(|panic| {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                failed_run(seed, format!("episode panicked: {message}"))
            });
            if outcome.end == EpisodeEnd::Interrupted {
                return None;
            }
            if let Some(p) = progress {
                p.inc(1);
            }
            on_done(c, r, &outcome);
            Some((c, r, outcome))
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
        max_tracking_error: f64::NAN,
        scan_corrections: Vec::new(),
        risk_spent: f64::NAN,
        predicted_risk: f64::NAN,
        predicted_hazard: f64::NAN,
        physics: None,
        noise: None,
        plan_log: Vec::new(),
        trace: Vec::new(),
        sent_plans: Vec::new(),
        outlines: Vec::new(),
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

    /// Counts the planning calls that reach the MILP.
    struct Counted {
        calls: std::sync::atomic::AtomicUsize,
    }

    impl Planner for Counted {
        fn name(&self) -> &'static str {
            "counted-milp"
        }
        fn deterministic(&self) -> bool {
            true
        }
        fn plan(
            &self,
            world: &World,
            belief: &bliss_planner::Belief,
        ) -> Result<bliss_planner::PlanReport, bliss_planner::PlannerError> {
            self.calls.fetch_add(1, Ordering::SeqCst);
            bliss_planner::MilpPlanner.plan(world, belief)
        }
        fn replan(
            &self,
            world: &World,
            belief: &bliss_planner::Belief,
            previous: &bliss_planner::Plan,
        ) -> Result<bliss_planner::PlanReport, bliss_planner::PlannerError> {
            bliss_planner::MilpPlanner.replan(world, belief, previous)
        }
    }

    /// The episodes of a batch share their first plan (computed once, `plan_cache`), and
    /// each episode is bit for bit the one run alone with its seed (CT aside).
    #[test]
    fn a_batch_plans_its_common_start_once_and_changes_no_result() {
        let w = World::from_toml_str(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [6.0, 0.0]\nbounds = { min = [-1.0, -3.0], max = [7.0, 3.0] }\n\
             [[obstacles]]\nvertices = [[2.5, -0.8], [3.5, -0.8], [3.5, 0.8], [2.5, 0.8]]\n",
            "t",
        )
        .unwrap();
        let planner = Counted {
            calls: std::sync::atomic::AtomicUsize::new(0),
        };
        let make =
            || -> Box<dyn Plant> { Box::new(crate::plants::point_mass::PointMassPlant::new(Default::default())) };
        let settings = EpisodeSettings::default();
        let runs = run_batch(&w, &planner, &make, 4, 9, &settings, None);
        // `plan` is called for each episode's first plan only (re-plans go to `replan`).
        assert!(runs.iter().all(|r| r.plans >= 1 && r.recoveries == 0));
        assert_eq!(
            planner.calls.load(Ordering::SeqCst),
            1,
            "the first plan was computed more than once"
        );
        let strip = |r: &RunOutcome| {
            let mut r = r.clone();
            r.compute_time = 0.0;
            for e in &mut r.plan_log {
                e.stats.wall_time = 0.0;
            }
            r
        };
        for (i, batched) in runs.iter().enumerate() {
            let mut plant = crate::plants::point_mass::PointMassPlant::new(Default::default());
            let alone = crate::episode::run_episode(
                &w,
                &bliss_planner::MilpPlanner,
                &mut plant,
                run_seed(9, i as u64),
                &settings,
            );
            assert_eq!(strip(batched), strip(&alone), "run {i}");
            assert!(
                batched.compute_time >= batched.plan_log[0].stats.wall_time,
                "CT counts the shared call"
            );
        }
    }
}
