//! Planning calls shared by the episodes of one batch cell.
//!
//! Every episode of a cell starts from the same belief (the world's start, just scanned:
//! the plants place the robot exactly there), and a deterministic planner's answer depends
//! only on the world and the belief. So the first plan, by far the most expensive call
//! (tens of seconds on the random maps against well under a second for a re-plan), is the
//! same in every episode: the cache computes it once per cell, and the other episodes
//! wait for it and take a copy. Results are bit for bit those of uncached runs.
//!
//! The copy keeps the original call's `stats.wall_time`, and the episode counts a call's
//! compute time as at least that, so CT still reports what the robot would spend
//! planning; the saving shows in the batch's wall time. Only `plan` is cached (the first
//! call and the call after a recovery move), not `replan`, whose beliefs differ between
//! episodes. Planners that are not deterministic (`Planner::deterministic`) and errors are
//! passed through uncached, and so are calls the wall-clock safety net ended (`time-limit`:
//! machine-dependent, each episode computes its own).

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use bliss_planner::{Belief, Plan, PlanReport, PlanStatus, Planner, PlannerError, World};

/// (Δc, risk semantics, belief): within one cell the world differs between calls only in
/// Δc (an episode's carried risk budget, `RiskBudget::Carried`) and, for the calls of the
/// risk search, in its semantics.
type Key = (u64, bool, u64, u64, u64);
fn key(world: &World, belief: &Belief) -> Key {
    (
        world.planner.risk.to_bits(),
        world.planner.risk_semantics == bliss_planner::RiskSemantics::Episode,
        belief.position.x.to_bits(),
        belief.position.y.to_bits(),
        belief.time_since_scan.to_bits(),
    )
}

/// A planner whose `plan` calls are memoised by belief (one cell: one world, one planner).
pub struct PlanCache<'a> {
    inner: &'a dyn Planner,
    entries: Mutex<HashMap<Key, Arc<OnceLock<Option<PlanReport>>>>>,
    hits: std::sync::atomic::AtomicUsize,
}

impl<'a> PlanCache<'a> {
    pub fn new(inner: &'a dyn Planner) -> Self {
        Self {
            inner,
            entries: Mutex::new(HashMap::new()),
            hits: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    /// Calls answered from the cache so far.
    pub fn hits(&self) -> usize {
        self.hits.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl Planner for PlanCache<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn deterministic(&self) -> bool {
        self.inner.deterministic()
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        if !self.inner.deterministic() {
            return self.inner.plan(world, belief);
        }
        let slot = {
            let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            entries.entry(key(world, belief)).or_default().clone()
        };
        let mut error = None;
        let mut computed = false;
        let mut time_limited = None;
        // The first episode to get here computes; the others block until it is done.
        let cached = slot.get_or_init(|| {
            computed = true;
            match self.inner.plan(world, belief) {
                // The wall clock decided this one: not shared (each episode would have
                // drawn its own), the others compute for themselves.
                Ok(r) if matches!(r.status, PlanStatus::TimeLimit { .. }) => {
                    time_limited = Some(r);
                    None
                }
                Ok(r) => Some(r),
                Err(e) => {
                    error = Some(e);
                    None
                }
            }
        });
        if let Some(e) = error {
            return Err(e);
        }
        if let Some(r) = time_limited {
            return Ok(r);
        }
        match cached {
            Some(r) => {
                if !computed {
                    self.hits.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
                Ok(r.clone())
            }
            // The computing episode got an error: this one tries for itself.
            None => self.inner.plan(world, belief),
        }
    }

    fn replan(&self, world: &World, belief: &Belief, previous: &Plan) -> Result<PlanReport, PlannerError> {
        self.inner.replan(world, belief, previous)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bliss_planner::{SolveStats, Vec2};
    use std::sync::atomic::{AtomicUsize, Ordering};

    struct Counting {
        calls: AtomicUsize,
        deterministic: bool,
        status: PlanStatus,
    }

    impl Counting {
        fn new(deterministic: bool, status: PlanStatus) -> Self {
            Self {
                calls: AtomicUsize::new(0),
                deterministic,
                status,
            }
        }
    }

    impl Planner for Counting {
        fn name(&self) -> &'static str {
            "counting"
        }
        fn deterministic(&self) -> bool {
            self.deterministic
        }
        fn plan(&self, _world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
            let n = self.calls.fetch_add(1, Ordering::SeqCst);
            Ok(PlanReport {
                status: self.status,
                plan: None,
                stats: SolveStats {
                    wall_time: 7.0 + n as f64,
                    horizon: (belief.position.x * 10.0) as usize,
                    ..Default::default()
                },
            })
        }
    }

    fn world() -> World {
        World::from_toml_str(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [4.0, 0.0]\nbounds = { min = [-1.0, -1.0], max = [5.0, 1.0] }\n",
            "t",
        )
        .unwrap()
    }

    #[test]
    fn a_belief_is_planned_once_and_shared_across_threads() {
        let inner = Counting::new(true, PlanStatus::Feasible);
        let cache = PlanCache::new(&inner);
        let w = world();
        let start = Belief::scanned_at(Vec2::new(0.0, 0.0));
        let reports: Vec<PlanReport> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4).map(|_| s.spawn(|| cache.plan(&w, &start).unwrap())).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(inner.calls.load(Ordering::SeqCst), 1);
        assert_eq!(cache.hits(), 3);
        // Every copy is the first call's, its wall time included (CT stays honest).
        assert!(reports.iter().all(|r| *r == reports[0] && r.stats.wall_time == 7.0));
        // Another belief is another call.
        let other = cache.plan(&w, &Belief::scanned_at(Vec2::new(0.5, 0.0))).unwrap();
        assert_eq!(other.stats.horizon, 5);
        assert_eq!(inner.calls.load(Ordering::SeqCst), 2);
    }

    /// The risk search asks the same belief under per-step semantics with a Δc that an
    /// episode call may also have: they are different calls.
    #[test]
    fn the_same_risk_under_other_semantics_is_another_call() {
        let inner = Counting::new(true, PlanStatus::Feasible);
        let cache = PlanCache::new(&inner);
        let w = world();
        let start = Belief::scanned_at(Vec2::new(0.0, 0.0));
        cache.plan(&w, &start).unwrap();
        let other = if w.planner.risk_semantics == bliss_planner::RiskSemantics::Episode {
            bliss_planner::RiskSemantics::PerStep
        } else {
            bliss_planner::RiskSemantics::Episode
        };
        let w2 = w.with_risk_semantics(w.planner.risk, other).unwrap();
        cache.plan(&w2, &start).unwrap();
        assert_eq!(inner.calls.load(Ordering::SeqCst), 2);
        cache.plan(&w2, &start).unwrap();
        assert_eq!((inner.calls.load(Ordering::SeqCst), cache.hits()), (2, 1));
    }

    #[test]
    fn a_planner_that_is_not_deterministic_is_not_cached() {
        let inner = Counting::new(false, PlanStatus::Feasible);
        let cache = PlanCache::new(&inner);
        let w = world();
        let start = Belief::scanned_at(Vec2::new(0.0, 0.0));
        cache.plan(&w, &start).unwrap();
        cache.plan(&w, &start).unwrap();
        assert_eq!(inner.calls.load(Ordering::SeqCst), 2);
        assert_eq!(cache.hits(), 0);
    }

    /// A call the wall clock ended depends on the machine: every episode computes its own.
    #[test]
    fn a_time_limited_call_is_not_shared() {
        let inner = Counting::new(true, PlanStatus::TimeLimit { gap: 0.5 });
        let cache = PlanCache::new(&inner);
        let w = world();
        let start = Belief::scanned_at(Vec2::new(0.0, 0.0));
        let first = cache.plan(&w, &start).unwrap();
        let second = cache.plan(&w, &start).unwrap();
        assert_eq!(inner.calls.load(Ordering::SeqCst), 2);
        assert_eq!(cache.hits(), 0);
        assert!(matches!(first.status, PlanStatus::TimeLimit { .. }) && second.stats.wall_time == 8.0);
    }
}
