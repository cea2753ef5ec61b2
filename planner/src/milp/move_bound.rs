//! A proven lower bound on the moves of any plan with exactly S scans (the grid
//! relaxation of module `relaxation`, followed leg by leg with the scan count kept).
//!
//! A plan with S scans is S + 1 blind legs: leg s starts where scan s happened (the start
//! for s = 0) with the clock at 0 (τ₀ for s = 0), and its margin after k moves is
//! κ·σ(τ_start + k·Δt). Let Q_s(m) be the cells that may hold the mean at a scan that
//! ends level s − 1 with at most m moves made in all (Q₀(0) = the start cell). Following
//! leg s from Q_s(m) (module `grid`, `follow_leg`), its cells after k moves hold every
//! plan's mean after m + k moves or fewer at level s; the union over m, k of those at
//! m + k ≤ t is Q_{s+1}(t). The first m + k at which a level-S cell meets the goal set
//! with σ(τ_start + k·Δt) ≤ ε_Σ bounds the moves of every S-scan plan from below (a
//! final scan at the goal is a leg of zero moves at level S). Cells that cannot reach the
//! goal set within the moves left (the tube's backward sets) are dropped as they go.
//!
//! The stage search starts its horizon deepening at this bound instead of at the straight
//! dash, so the horizons below it, each an infeasibility proof for the MILP, are skipped;
//! a stage whose bound does not exist is skipped altogether.

use crate::plan::Belief;
use crate::world::World;

use super::grid::{follow_leg, Setting};
use super::relaxation::Tube;

/// One level of the leg-by-leg relaxation (s scans made).
struct Level {
    /// Moves cap it was computed with.
    cap: usize,
    /// Legs followed to the cap (not only as far as the goal's σ bound allows, which is
    /// enough for the bound but not for the levels above).
    full: bool,
    /// Fewest moves of a plan with exactly s scans (None: none within `cap`).
    bound: Option<usize>,
    /// arrivals[t]: cells this level's legs may hold after t moves in all (read cumulatively).
    arrivals: Vec<Vec<bool>>,
}

/// Move lower bounds per scan count, computed level by level on demand.
pub struct MoveBounds<'w> {
    world: &'w World,
    belief: Belief,
    set: Setting,
    levels: Vec<Level>,
}

impl<'w> MoveBounds<'w> {
    pub fn new(world: &'w World, belief: &Belief, risk_horizon: usize, cells_per_side: usize) -> Self {
        Self {
            world,
            belief: *belief,
            set: Setting::new(world, belief, risk_horizon, cells_per_side),
            levels: Vec::new(),
        }
    }

    /// Fewest moves any plan with exactly `scans` scans and at most `cap` moves can have
    /// (`None`: no such plan). `tube`, when given, prunes cells that cannot reach the goal
    /// in time; it must come from the same world and belief (a tube on another grid is
    /// not used). Levels below `scans` are
    /// computed first (and kept); a level is recomputed only for a larger cap.
    pub fn moves(&mut self, scans: usize, cap: usize, tube: Option<&Tube>) -> Option<usize> {
        let tube = tube.filter(|t| t.is_on(&self.set.grid));
        for s in 0..=scans {
            let full = s < scans;
            let fresh = self.levels.get(s).is_some_and(|l| l.cap >= cap && (l.full || !full));
            if !fresh {
                let level = self.level(s, cap, full, tube);
                self.levels.truncate(s);
                self.levels.push(level);
            }
        }
        self.levels[scans].bound.filter(|&b| b <= cap)
    }

    /// Level `s` for plans of at most `cap` moves; with `full` false its legs stop once σ
    /// exceeds the goal bound (no arrival after that, so the bound is the same) and it
    /// keeps no arrivals for the level above.
    fn level(&self, s: usize, cap: usize, full: bool, tube: Option<&Tube>) -> Level {
        let cfg = &self.world.planner;
        let set = &self.set;
        let cells = set.grid.cells();
        let tau_start = if s == 0 { self.belief.time_since_scan } else { 0.0 };
        let sigma = |k: usize| cfg.uncertainty.sigma(tau_start + k as f64 * cfg.step_time);
        // Moves after which σ is still within the goal bound (σ only grows in a leg).
        let arrival_window = (0..=cap).take_while(|&k| sigma(k) <= cfg.goal_sigma + 1e-12).count();
        if !full && arrival_window == 0 {
            return Level {
                cap,
                full,
                bound: None,
                arrivals: Vec::new(),
            };
        }
        // Q_s(m) for m = 0..=cap, as the cumulative union of the level below's arrivals.
        let mut sources = vec![false; cells];
        if s == 0 {
            sources[set.grid.cell_of(self.belief.position)] = true;
        }
        let mut arrivals = if full {
            vec![vec![false; cells]; cap + 1]
        } else {
            Vec::new()
        };
        let mut bound: Option<usize> = None;
        let mut changed = s == 0;
        for m in 0..=cap {
            if s > 0 {
                let below = &self.levels[s - 1].arrivals;
                if let Some(a) = below.get(m) {
                    for (q, &b) in sources.iter_mut().zip(a) {
                        if b && !*q {
                            *q = true;
                            changed = true;
                        }
                    }
                }
            }
            // A leg from the same sources as at m − 1 only repeats that leg one move later.
            if !changed {
                continue;
            }
            changed = false;
            // Arrivals after m + k moves must still reach the goal set within cap − m − k.
            let keep = |k: usize| tube.and_then(|t| t.may_reach_goal_within(cap.checked_sub(m + k)?));
            let leg = follow_leg(
                set,
                &sources,
                |k| set.kappa * sigma(k) - set.rho,
                cfg.step_length(),
                if full {
                    cap - m
                } else {
                    (cap - m).min(arrival_window - 1)
                },
                &keep,
            );
            for (k, front) in leg.fronts.iter().enumerate() {
                let t = m + k;
                let arrives = sigma(k) <= cfg.goal_sigma + 1e-12 && front.iter().zip(&set.goal).any(|(&a, &g)| a && g);
                if arrives && bound.is_none_or(|b| t < b) {
                    bound = Some(t);
                }
                if let Some(at) = arrivals.get_mut(t) {
                    for (a, &f) in at.iter_mut().zip(front) {
                        *a |= f;
                    }
                }
            }
        }
        Level {
            cap,
            full,
            bound,
            arrivals,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::relaxation::tests::{world, GAP};
    use crate::milp::relaxation::COARSE_CELLS;
    use crate::milp::MilpPlanner;
    use crate::planner::{planning_horizon, Planner};

    #[test]
    fn bounds_hold_the_optimum_and_see_the_scans() {
        // A wall with a 0.6 m gap: no plan with one scan passes it (σ there is too large),
        // and the two-scan bound must not exceed the optimum's moves.
        let w = world(GAP, "");
        let b = Belief::scanned_at(w.start);
        let n = planning_horizon(&w, &b);
        let tube = Tube::new(&w, &b, n, n);
        let mut bounds = MoveBounds::new(&w, &b, n, COARSE_CELLS);
        assert_eq!(bounds.moves(0, n, Some(&tube)), None);
        assert_eq!(bounds.moves(1, n, Some(&tube)), None);
        let two = bounds.moves(2, n, Some(&tube)).expect("two scans pass the gap");
        let p = MilpPlanner.plan(&w, &b).unwrap().plan.unwrap();
        assert_eq!(p.scans(), 2);
        assert!(two <= p.moves(), "bound {two} above the optimum's {} moves", p.moves());
        // The straight dash is 16 moves; the scan before the gap costs no move.
        assert!(two >= 16, "{two}");
        // Without the tube's pruning the bound is the same or weaker, never stronger.
        let mut loose = MoveBounds::new(&w, &b, n, COARSE_CELLS);
        assert!(loose.moves(2, n, None).unwrap() <= two);
        // A cap below the bound leaves no plan.
        assert_eq!(bounds.moves(2, two - 1, Some(&tube)), None);
        // A tube on another grid is not used (its masks index other cells).
        let mut finer = MoveBounds::new(&w, &b, n, 2 * COARSE_CELLS);
        let alone = MoveBounds::new(&w, &b, n, 2 * COARSE_CELLS).moves(2, n, None);
        assert_eq!(finer.moves(2, n, Some(&tube)), alone);
    }

    #[test]
    fn growing_sigma_costs_moves_around_a_wall() {
        // The gap is open at σ_scan (the tube goes through it) but not after 12 blind
        // moves; with the final scan only, the plan goes round the top of the wall. The
        // bound sees the detour and stays at or below the optimum.
        let walls = "[[obstacles]]\nvertices = [[6.0, 0.3], [6.5, 0.3], [6.5, 2.5], [6.0, 2.5]]\n\
                     [[obstacles]]\nvertices = [[6.0, -3.0], [6.5, -3.0], [6.5, -0.3], [6.0, -0.3]]\n";
        let text = format!(
            "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [8.0, 0.0]\nbounds = {{ min = [-1.0, -3.0], max = [9.0, 6.0] }}\n{walls}"
        );
        let w = World::from_toml_str(&text, "test").unwrap();
        let b = Belief::scanned_at(w.start);
        let n = planning_horizon(&w, &b);
        let tube = Tube::new(&w, &b, n, n);
        let p = MilpPlanner.plan(&w, &b).unwrap().plan.unwrap();
        assert_eq!(p.scans(), 1, "going round is cheaper than a scan before the gap");
        let mut bounds = MoveBounds::new(&w, &b, n, COARSE_CELLS);
        let bound = bounds.moves(1, n, Some(&tube)).unwrap();
        let through_gap = tube.min_moves().unwrap();
        assert!(bound <= p.moves(), "bound {bound} above the optimum's {}", p.moves());
        assert!(
            bound >= through_gap + 3,
            "bound {bound} does not see the detour (tube {through_gap})"
        );
    }
}
