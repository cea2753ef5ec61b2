//! Short-range tracking controller: follows the long-range plan's waypoints from the
//! *estimated* pose (never the true one).
//!
//! - Speed: the remaining distance to the current waypoint over the time left in its step,
//!   capped at the drive's top speed, so the robot keeps the plan's timing (the planner's σ
//!   grows with time).
//! - Grip: the screws push at most traction × g per unit mass, so the commanded speed
//!   changes by at most `grip_use` of that per second, slows on a turn to the speed whose
//!   centripetal acceleration it can hold, and brakes in time for the end of the known
//!   path ([`TrackingController::with_grip`]).
//! - Steering: pure pursuit of a carrot `lookahead` metres ahead along the plan; the head
//!   junction's yaw is set to curvature × junction spacing (within the joint limits).
//! - Body: follow-the-leader. Junction i takes the angle the head junction had when the
//!   head was i junction spacings further back (by odometry distance), so every segment
//!   follows the head's path.

use std::collections::VecDeque;

use bliss_planner::Vec2;

use super::mpc::{MpcSettings, MpcSteering};
use crate::robot::params::{ControllerParams, Steering};

/// What the odometry believes of the body's motion, besides its pose.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BelievedMotion {
    /// Distance travelled so far, m.
    pub distance: f64,
    /// Ground speed, m/s.
    pub speed: f64,
    /// The lag of the body's speed behind the commands, s (`OdometryParams::lag`).
    pub lag: f64,
}

impl BelievedMotion {
    /// Standing, `distance` metres travelled, no lag.
    pub fn at(distance: f64) -> Self {
        Self { distance, ..Default::default() }
    }

    /// How far the body still goes if the threads stop now, m.
    pub fn coast(&self) -> f64 {
        self.speed * self.lag
    }
}

/// What the controller asks of the robot for one physics step.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Speed the odometry should see, m/s (≥ 0).
    pub speed: f64,
    /// Turn of each junction, head first, rad: positive bends the part in front of the
    /// junction to the left of the part behind it.
    pub bend: Vec<f64>,
    /// Curvature the head is steered on, 1/m (its bend over the junction spacing; + left):
    /// what the odometry's slip model reads.
    pub curvature: f64,
}

#[derive(Debug, Clone)]
pub struct TrackingController {
    params: ControllerParams,
    /// Distance between neighbouring junctions, m.
    spacing: f64,
    /// Largest bend the junctions allow, rad, head first.
    bend_limits: Vec<f64>,
    /// Top speed the drive can give, as the odometry sees it, m/s.
    top_speed: f64,
    path: Vec<Vec2>,
    target: usize,
    /// The leg (`path[k − 1]` → `path[k]`) the head was last found on, at most `target`:
    /// a head behind the schedule follows the legs it has not yet driven, not the chord
    /// to the current waypoint.
    tracked: usize,
    /// (odometry distance, head bend), oldest first.
    history: VecDeque<(f64, f64)>,
    /// Acceleration the controller may ask of the body, m/s² (∞: no limit).
    grip_acceleration: f64,
    /// Time between commands, s.
    dt: f64,
    /// The last commanded speed, m/s.
    last_speed: f64,
    /// Length of the known path after the current waypoint, m (set with the waypoint).
    beyond_target: f64,
    /// The time the plan gives the current leg, s (set with the waypoint).
    leg_time: f64,
    /// The MPC steering, when the parameters ask for it.
    mpc: Option<MpcSteering>,
}

/// Distance from `p` to the segment `a`–`b`, m.
fn distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let len2 = ab.dot(ab);
    let t = if len2 > 1e-18 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

impl TrackingController {
    pub fn new(params: ControllerParams, spacing: f64, bend_limits: Vec<f64>, top_speed: f64) -> Self {
        let max_curvature = bend_limits.first().copied().unwrap_or(0.0) / spacing;
        let mpc = (params.steering == Steering::Mpc).then(|| MpcSteering::new(MpcSettings::default(), max_curvature));
        Self {
            mpc,
            params,
            spacing,
            bend_limits,
            top_speed,
            path: Vec::new(),
            target: 0,
            tracked: 1,
            history: VecDeque::new(),
            grip_acceleration: f64::INFINITY,
            dt: 0.0,
            last_speed: 0.0,
            beyond_target: 0.0,
            leg_time: 0.0,
        }
    }

    /// Limits the speed commands to what a grip of `acceleration` (m/s²) can give the body,
    /// one command every `dt` seconds: the speed changes by at most `acceleration · dt`
    /// per command, on a pure-pursuit arc of curvature κ it is at most
    /// √(`acceleration` / κ), and d metres before the end of the known path (the next
    /// scan, or the plan's end) at most √(2 · `acceleration` · d).
    pub fn with_grip(mut self, acceleration: f64, dt: f64) -> Self {
        assert!(
            acceleration >= 0.0 && dt.is_finite() && dt >= 0.0,
            "grip {acceleration} m/s², dt {dt} s"
        );
        self.grip_acceleration = acceleration;
        self.dt = dt;
        self
    }

    /// `speed` within the grip: on a turn of `curvature` (1/m), slow enough to stop within
    /// `to_stop` metres (less the distance the body coasts), within one step's change of the
    /// last command, and, with a lag, within a · lag of the body's believed speed: the body
    /// follows a command through the lag at (command − speed) / lag, which then stays within
    /// the grip, and the screws, never asked for much more or less than the body does, keep
    /// the grip's linear range (a screw that slips at its full grip has no pull left to
    /// change, and the roll hold works by changing the pulls).
    fn within_grip(&mut self, speed: f64, curvature: f64, to_stop: f64, motion: BelievedMotion) -> f64 {
        let a = self.grip_acceleration;
        let mut v = speed;
        if curvature.abs() > 1e-9 {
            v = v.min((a / curvature.abs()).sqrt());
        }
        v = v.min((2.0 * a * (to_stop - motion.coast()).max(0.0)).sqrt());
        if a.is_finite() {
            let step = a * self.dt;
            v = v.clamp(self.last_speed - step, self.last_speed + step).max(0.0);
            if motion.lag > 0.0 {
                let reach = a * motion.lag;
                v = v.clamp(motion.speed - reach, motion.speed + reach).max(0.0);
            }
        }
        self.last_speed = v;
        v
    }

    /// Forgets the path and the body shape history (new episode or after a scan).
    pub fn clear_path(&mut self) {
        self.path.clear();
        self.target = 0;
        self.tracked = 1;
        if let Some(m) = &mut self.mpc {
            m.reset();
        }
    }

    /// The plan ahead, starting at the estimate it was made from.
    pub fn set_path(&mut self, points: Vec<Vec2>) {
        self.path = points;
        self.target = 0;
        self.tracked = 1;
    }

    /// Makes `to` the current waypoint, to be reached in `duration` seconds: the next
    /// occurrence in the known path, or a fresh one-leg path from `from`.
    pub fn set_target(&mut self, from: Vec2, to: Vec2, duration: f64) {
        self.leg_time = duration;
        let found = (self.target.max(1)..self.path.len()).find(|&i| self.path[i] == to);
        match found {
            Some(i) => self.target = i,
            None => {
                self.path = vec![from, to];
                self.target = 1;
                self.tracked = 1;
            }
        }
        self.beyond_target = self.path[self.target..].windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    }

    /// The current waypoint, if any.
    pub fn waypoint(&self) -> Option<Vec2> {
        if self.target == 0 {
            return None;
        }
        self.path.get(self.target).copied()
    }

    /// Distance from `p` to the known path near the current waypoint (the legs into the
    /// previous waypoint, into the current one and out of it), m: the cross-track error.
    /// 0 without a waypoint.
    pub fn cross_track(&self, p: Vec2) -> f64 {
        if self.target == 0 || self.target >= self.path.len() {
            return 0.0;
        }
        let first = self.target.saturating_sub(2).max(1);
        let last = (self.target + 1).min(self.path.len() - 1);
        (first..=last)
            .map(|i| distance_to_segment(p, self.path[i - 1], self.path[i]))
            .fold(f64::INFINITY, f64::min)
    }

    /// The point of the path nearest to `p` on the legs from the tracked one to the current
    /// one, and its leg (the later leg on a tie).
    fn nearest_on_path(&self, p: Vec2) -> (Vec2, usize) {
        let first = self.tracked.clamp(1, self.target);
        (first..=self.target)
            .map(|k| (self.on_leg(k, p), k))
            .reduce(|best, next| if (next.0 - p).norm() <= (best.0 - p).norm() { next } else { best })
            .expect("a target has a leg")
    }

    /// The carrot: `lookahead` along the path from `point` on leg `k` (the head's nearest
    /// point on it).
    fn carrot(&self, point: Vec2, k: usize, heading: f64) -> Vec2 {
        self.walk(point, k, self.params.lookahead, heading)
    }

    /// Distance from `p` to the current waypoint along the path from leg `k`: along leg k
    /// to its end (0 past it; behind its start the gap counts, as the snake must cover it),
    /// then the legs after it, m.
    fn to_target(&self, p: Vec2, k: usize) -> f64 {
        let (a, b) = (self.path[k - 1], self.path[k]);
        let leg = b - a;
        let along = if leg.norm() > 1e-9 { (b - p).dot(leg) / leg.norm() } else { (b - p).norm() };
        let rest: f64 = (k + 1..=self.target).map(|i| (self.path[i] - self.path[i - 1]).norm()).sum();
        along.max(0.0) + rest
    }

    /// The projection of `p` on the leg `path[k − 1]` → `path[k]` (its end if the leg has
    /// no length).
    fn on_leg(&self, k: usize, p: Vec2) -> Vec2 {
        let (a, b) = (self.path[k - 1], self.path[k]);
        let ab = b - a;
        let len2 = ab.dot(ab);
        if len2 > 1e-18 {
            a + ab * ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
        } else {
            b
        }
    }

    /// From `point` on the leg ending at `path[k]`, the point `distance` further along the
    /// path (past its end, straight on the way it last went; `heading` if it never went).
    fn walk(&self, mut point: Vec2, mut k: usize, distance: f64, heading: f64) -> Vec2 {
        let mut left = distance;
        let ab = self.path[k] - self.path[k - 1];
        let mut last_dir = if ab.norm() > 1e-9 {
            ab * (1.0 / ab.norm())
        } else {
            Vec2::new(heading.cos(), heading.sin())
        };
        while k < self.path.len() {
            let to = self.path[k];
            let d = (to - point).norm();
            if d >= left {
                return point + (to - point) * (left / d);
            }
            if d > 1e-9 {
                last_dir = (to - point) * (1.0 / d);
            }
            left -= d;
            point = to;
            k += 1;
        }
        // Past the end of the known path: keep going the way the path last went.
        point + last_dir * left
    }

    /// The MPC's reference: `n` points `step` apart along the path from `point` on leg
    /// `leg` (the head's nearest point: a head that lags behind the schedule's waypoint
    /// tracks the path where it is, not from the leg's start ahead of it).
    fn reference(&self, point: Vec2, leg: usize, heading: f64, n: usize, step: f64) -> Vec<Vec2> {
        (1..=n)
            .map(|k| self.walk(point, leg, k as f64 * step, heading))
            .collect()
    }

    /// The command for one step, from the estimated pose, the time left in the current
    /// step (s) and the odometry's belief of the motion (its distance so far, and its
    /// speed and lag: the brake for the end of the known path starts earlier by what the
    /// body coasts).
    pub fn command(&mut self, p: Vec2, heading: f64, time_left: f64, motion: BelievedMotion) -> Command {
        let distance = motion.distance;
        if self.waypoint().is_none() {
            return self.hold(motion);
        }
        // Where the head is on the path (on a leg it has not yet driven, if it is behind the
        // schedule), and the path distance still to go to the waypoint (zero once it is
        // passed: the snake cannot back up, and the next step's waypoint is ahead).
        let (on_path, leg_index) = self.nearest_on_path(p);
        self.tracked = leg_index;
        let remaining = self.to_target(p, leg_index);
        let carrot = self.carrot(on_path, leg_index, heading);
        let d = carrot - p;
        let alpha = wrap(d.y.atan2(d.x) - heading);
        let limit = self.bend_limits.first().copied().unwrap_or(0.0);
        let pursuit = 2.0 * alpha.sin() / d.norm().max(1e-6);
        // The MPC's linearisation holds near the path; with the carrot behind the head
        // (far off after a skid) pure pursuit's full lock brings it round.
        let near = alpha.abs() <= std::f64::consts::FRAC_PI_2;
        let planned = self.mpc.as_ref().filter(|_| near).map(|m| m.settings).and_then(|s| {
            let reference = self.reference(on_path, leg_index, heading, s.horizon, s.step);
            self.mpc.as_mut().and_then(|m| {
                m.seed(pursuit);
                m.curvature(p, heading, &reference)
            })
        });
        let (curvature, head_bend) = match planned {
            Some(k) => (k, (k * self.spacing).clamp(-limit, limit)),
            None if alpha.abs() > std::f64::consts::FRAC_PI_2 => (pursuit, limit * alpha.signum()),
            None => (pursuit, (pursuit * self.spacing).clamp(-limit, limit)),
        };
        let mut speed = self.schedule_speed(remaining, time_left, motion).min(self.top_speed);
        if alpha.abs() > std::f64::consts::FRAC_PI_3 {
            // Turning on the spot is not possible; creep while the head comes round.
            speed = speed.min(0.5 * self.params.cruise_speed);
        }
        // The known path ends where the robot must stand (its next scan, or the plan's
        // end): brake in time for it.
        let speed = self.within_grip(speed, curvature, remaining + self.beyond_target, motion);
        self.record(distance, head_bend);
        Command {
            speed,
            bend: self.bends(distance),
            curvature: head_bend / self.spacing,
        }
    }

    /// The speed that keeps the plan's schedule, `remaining` metres along the leg with
    /// `time_left` seconds of it left.
    ///
    /// Without a lag: that distance over that time, at once (0 at the waypoint). With a lag
    /// τ the body cannot make up lateness within a step, and chasing it step by step rings:
    /// the controller closes the lateness (`remaining` less the leg's reference speed ×
    /// `time_left`) over T = max(`time_left`, 2τ) on top of the reference speed, and leads
    /// the believed speed by τ / (T/4) where that is above 1, so that the lagged body
    /// closes it critically damped (a second-order loop with velocity time constant T/4).
    /// At τ → 0 this is the law without a lag.
    fn schedule_speed(&self, remaining: f64, time_left: f64, motion: BelievedMotion) -> f64 {
        let time_left = time_left.max(1e-3);
        let leg = match (self.target, self.path.get(self.target)) {
            (t, Some(&to)) if t > 0 => (to - self.path[t - 1]).norm(),
            _ => 0.0,
        };
        if motion.lag <= 0.0 || self.leg_time <= 0.0 {
            return if remaining < 0.005 { 0.0 } else { remaining / time_left };
        }
        let reference = leg / self.leg_time;
        let lateness = remaining - reference * time_left;
        let horizon = time_left.max(2.0 * motion.lag);
        let desired = (reference + lateness / horizon).max(0.0);
        let lead = (4.0 * motion.lag / horizon).max(1.0);
        (motion.speed + lead * (desired - motion.speed)).max(0.0)
    }

    /// Standing still: speed zero (reached as fast as the grip allows), the body keeps its
    /// shape.
    pub fn hold(&mut self, motion: BelievedMotion) -> Command {
        Command { speed: self.within_grip(0.0, 0.0, 0.0, motion), bend: self.bends(motion.distance), curvature: 0.0 }
    }

    fn record(&mut self, s: f64, bend: f64) {
        match self.history.back_mut() {
            Some(last) if s - last.0 < 1e-3 => last.1 = bend,
            _ => self.history.push_back((s, bend)),
        }
        let keep = s - (self.bend_limits.len() as f64 + 1.0) * self.spacing;
        while self.history.len() > 2 && self.history[1].0 < keep {
            self.history.pop_front();
        }
    }

    fn bend_at(&self, s: f64) -> f64 {
        let h = &self.history;
        if h.is_empty() || s < h[0].0 {
            return 0.0;
        }
        // Binary search for the last entry at or before s, then interpolate.
        let idx = h.partition_point(|e| e.0 <= s);
        if idx >= h.len() {
            return h[h.len() - 1].1;
        }
        let (s0, b0) = h[idx - 1];
        let (s1, b1) = h[idx];
        b0 + (b1 - b0) * ((s - s0) / (s1 - s0))
    }

    fn bends(&self, s: f64) -> Vec<f64> {
        self.bend_limits
            .iter()
            .enumerate()
            .map(|(i, &lim)| self.bend_at(s - i as f64 * self.spacing).clamp(-lim, lim))
            .collect()
    }
}

#[cfg(test)]
mod tests;
