//! The planner's position error along a plan: its matrix M (error = M·z, one z ~ N(0, I₂)
//! per scan interval) at both ends of every Move.
//!
//! Isotropic (no `path_frame`): M = σ·I with σ the uncertainty model's σ(t), or, with
//! `ground_rates`, σ grown within each Move at the rate of the ground at its midpoint.
//! With `path_frame`: M grows by the direction of each Move ([`crate::path_frame`]), at the
//! same ground rate scaled by the table's reference rate. A plan that starts blind
//! (`time_since_scan` > 0) does not know the path that led there: it starts from the
//! isotropic σ_scan + the larger growth of the two axes. The start-up jump
//! (`UncertaintyModel::sigma_start`) is isotropic and made along the first Move after a
//! scan.

use crate::geometry::Vec2;
use crate::path_frame::Sym2;
use crate::plan::{Belief, Step};
use crate::world::World;

/// One Move of a plan with the error at its ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveError {
    /// Index of the Move in the plan's steps.
    pub step: usize,
    /// Scan interval it belongs to (0 before the first Scan, then one more per Scan).
    pub interval: usize,
    pub from: Vec2,
    pub to: Vec2,
    /// Seconds since the scan at its start.
    pub time: f64,
    /// M at its start and at its end.
    pub start: Sym2,
    pub end: Sym2,
}

/// Every Move of `steps` from `start` in `world` with M at its ends.
pub fn move_errors(world: &World, start: &Belief, steps: &[Step]) -> Vec<MoveError> {
    let cfg = &world.planner;
    let u = cfg.uncertainty;
    let mut p = start.position;
    let mut t = start.time_since_scan;
    let mut shape = match &cfg.path_frame {
        None => Sym2::scalar(u.sigma(t)),
        Some(frame) => {
            let (a, c) = frame.growth(t);
            Sym2::scalar(u.sigma_scan + u.jump(t) + a.max(c) * cfg.uncertainty.sigma_rate / frame.reference_rate)
        }
    };
    let mut interval = 0;
    let mut out = Vec::new();
    for (k, step) in steps.iter().enumerate() {
        match *step {
            Step::Scan => {
                interval += 1;
                t = 0.0;
                shape = Sym2::scalar(u.sigma_scan);
            }
            Step::Move { to, .. } => {
                let dt = cfg.step_time;
                // The start-up jump, made along the first Move after a scan.
                let jump = Sym2::scalar(u.jump(t + dt) - u.jump(t));
                let end = match (&cfg.path_frame, &cfg.ground_rates) {
                    (None, None) => Sym2::scalar(u.sigma(t + dt)),
                    (None, Some(_)) => Sym2::scalar(shape.xx + world.sigma_rate_at((p + to).scale(0.5)) * dt) + jump,
                    (Some(frame), _) => shape + frame.increment(to - p, t, dt, world.sigma_rate_at((p + to).scale(0.5))) + jump,
                };
                let start = match (&cfg.path_frame, &cfg.ground_rates) {
                    (None, None) => Sym2::scalar(u.sigma(t)),
                    _ => shape,
                };
                out.push(MoveError {
                    step: k,
                    interval,
                    from: p,
                    to,
                    time: t,
                    start,
                    end,
                });
                shape = end;
                p = to;
                t += dt;
            }
        }
    }
    out
}

/// Scan intervals of `steps`: one more than its Scans.
pub fn interval_count(steps: &[Step]) -> usize {
    1 + steps.iter().filter(|s| matches!(s, Step::Scan)).count()
}
