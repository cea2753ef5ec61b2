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

/// What the controller asks of the robot for one physics step.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Speed the odometry should see, m/s (≥ 0).
    pub speed: f64,
    /// Turn of each junction, head first, rad: positive bends the part in front of the
    /// junction to the left of the part behind it.
    pub bend: Vec<f64>,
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
            history: VecDeque::new(),
            grip_acceleration: f64::INFINITY,
            dt: 0.0,
            last_speed: 0.0,
            beyond_target: 0.0,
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
    /// `to_stop` metres, and within one step's change of the last command.
    fn within_grip(&mut self, speed: f64, curvature: f64, to_stop: f64) -> f64 {
        let a = self.grip_acceleration;
        let mut v = speed;
        if curvature.abs() > 1e-9 {
            v = v.min((a / curvature.abs()).sqrt());
        }
        v = v.min((2.0 * a * to_stop.max(0.0)).sqrt());
        if a.is_finite() {
            let step = a * self.dt;
            v = v.clamp(self.last_speed - step, self.last_speed + step).max(0.0);
        }
        self.last_speed = v;
        v
    }

    /// Forgets the path and the body shape history (new episode or after a scan).
    pub fn clear_path(&mut self) {
        self.path.clear();
        self.target = 0;
        if let Some(m) = &mut self.mpc {
            m.reset();
        }
    }

    /// The plan ahead, starting at the estimate it was made from.
    pub fn set_path(&mut self, points: Vec<Vec2>) {
        self.path = points;
        self.target = 0;
    }

    /// Makes `to` the current waypoint: the next occurrence in the known path, or a fresh
    /// one-leg path from `from`.
    pub fn set_target(&mut self, from: Vec2, to: Vec2) {
        let found = (self.target.max(1)..self.path.len()).find(|&i| self.path[i] == to);
        match found {
            Some(i) => self.target = i,
            None => {
                self.path = vec![from, to];
                self.target = 1;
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

    /// The carrot: `lookahead` along the path from the projection of `p` on the current leg.
    fn carrot(&self, p: Vec2, heading: f64) -> Vec2 {
        self.ahead(p, heading, self.params.lookahead)
    }

    /// The point `distance` along the path from the projection of `p` on the current leg
    /// (past the path's end, straight on the way it last went).
    fn ahead(&self, p: Vec2, heading: f64, distance: f64) -> Vec2 {
        let i = self.target;
        let (a, b) = (self.path[i - 1], self.path[i]);
        let ab = b - a;
        let len = ab.norm();
        let point = if len > 1e-9 {
            a + ab * ((p - a).dot(ab) / (len * len)).clamp(0.0, 1.0)
        } else {
            b
        };
        self.walk(point, i, distance, heading)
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

    /// The MPC's reference: `n` points `step` apart along the path from the point of the
    /// path nearest to `p` (on the current leg or the legs before it: a head that lags
    /// behind the schedule's waypoint tracks the path where it is, not from the leg's start
    /// ahead of it).
    fn reference(&self, p: Vec2, heading: f64, n: usize, step: f64) -> Vec<Vec2> {
        let (point, leg) = (self.target.saturating_sub(2).max(1)..=self.target)
            .map(|k| {
                let (a, b) = (self.path[k - 1], self.path[k]);
                let ab = b - a;
                let len2 = ab.dot(ab);
                let q = if len2 > 1e-18 {
                    a + ab * ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
                } else {
                    b
                };
                (q, k)
            })
            .min_by(|x, y| (x.0 - p).norm().total_cmp(&(y.0 - p).norm()))
            .expect("a target has a leg");
        (1..=n)
            .map(|k| self.walk(point, leg, k as f64 * step, heading))
            .collect()
    }

    /// The command for one step, from the estimated pose, the time left in the current
    /// step (s) and the odometry distance so far (m).
    pub fn command(&mut self, p: Vec2, heading: f64, time_left: f64, distance: f64) -> Command {
        let Some(to) = self.waypoint() else {
            return self.hold(distance);
        };
        // Distance still to go along the current leg (zero once the waypoint is passed: the
        // snake cannot back up, and the next step's waypoint is ahead).
        let from = self.path[self.target - 1];
        let leg = to - from;
        let remaining = if leg.norm() > 1e-9 {
            (to - p).dot(leg) / leg.norm()
        } else {
            (to - p).norm()
        }
        .max(0.0);
        let carrot = self.carrot(p, heading);
        let d = carrot - p;
        let alpha = wrap(d.y.atan2(d.x) - heading);
        let limit = self.bend_limits.first().copied().unwrap_or(0.0);
        let pursuit = 2.0 * alpha.sin() / d.norm().max(1e-6);
        // The MPC's linearisation holds near the path; with the carrot behind the head
        // (far off after a skid) pure pursuit's full lock brings it round.
        let near = alpha.abs() <= std::f64::consts::FRAC_PI_2;
        let planned = self.mpc.as_ref().filter(|_| near).map(|m| m.settings).and_then(|s| {
            let reference = self.reference(p, heading, s.horizon, s.step);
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
        let mut speed = if remaining < 0.005 {
            0.0
        } else {
            (remaining / time_left.max(1e-3)).min(self.top_speed)
        };
        if alpha.abs() > std::f64::consts::FRAC_PI_3 {
            // Turning on the spot is not possible; creep while the head comes round.
            speed = speed.min(0.5 * self.params.cruise_speed);
        }
        // The known path ends where the robot must stand (its next scan, or the plan's
        // end): brake in time for it.
        let speed = self.within_grip(speed, curvature, remaining + self.beyond_target);
        self.record(distance, head_bend);
        Command {
            speed,
            bend: self.bends(distance),
        }
    }

    /// Standing still: speed zero (reached as fast as the grip allows), the body keeps its
    /// shape.
    pub fn hold(&mut self, distance: f64) -> Command {
        Command {
            speed: self.within_grip(0.0, 0.0, 0.0),
            bend: self.bends(distance),
        }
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
mod tests {
    use super::*;

    fn ctrl() -> TrackingController {
        TrackingController::new(ControllerParams::default(), 0.2, vec![0.6; 4], 0.3)
    }

    #[test]
    fn steers_towards_a_waypoint_on_the_left() {
        let mut c = ctrl();
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        let cmd = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0);
        assert!(cmd.bend[0] > 0.0, "{cmd:?}");
        let mut c = ctrl();
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(1.0, -1.0));
        assert!(c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0).bend[0] < 0.0);
    }

    #[test]
    fn speed_keeps_the_schedule_and_stops_at_the_waypoint() {
        let mut c = ctrl();
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0));
        let cmd = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0);
        assert!((cmd.speed - 0.1).abs() < 1e-9);
        // Far behind schedule: capped at top speed.
        assert_eq!(c.command(Vec2::new(-5.0, 0.0), 0.0, 1.0, 0.0).speed, 0.3);
        assert_eq!(c.command(Vec2::new(0.2, 0.0), 0.0, 1.0, 0.0).speed, 0.0);
    }

    /// With a grip of a = 0.5 m/s² and commands every 0.1 s, the speed rises by 0.05 m/s
    /// per command, holds on a tight arc at √(a/κ), and falls by 0.05 per command to a stop.
    #[test]
    fn speed_changes_no_faster_than_the_grip_allows() {
        let mut c = ctrl().with_grip(0.5, 0.1);
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0));
        let speeds: Vec<f64> = (0..8)
            .map(|_| c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0).speed)
            .collect();
        for (k, v) in speeds.iter().enumerate() {
            let expected = (0.05 * (k + 1) as f64).min(0.3);
            assert!((v - expected).abs() < 1e-12, "command {k}: {v}, expected {expected}");
        }
        let stops: Vec<f64> = (0..3).map(|_| c.hold(0.0).speed).collect();
        assert!(
            (stops[0] - 0.25).abs() < 1e-12 && (stops[2] - 0.15).abs() < 1e-12,
            "{stops:?}"
        );
        // A waypoint 45° to the left at 0.4 m: the pursuit arc has κ = 2 sin 45° / 0.4 m.
        // (A = 0.1 m/s² and a 10 s command period, so that only the turn binds.)
        let mut c = ctrl().with_grip(0.1, 10.0);
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(2.0, 2.0));
        let v = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0).speed;
        let kappa = 2.0 * std::f64::consts::FRAC_PI_4.sin() / 0.4;
        assert!((v - (0.1 / kappa).sqrt()).abs() < 1e-12, "{v} on κ = {kappa}");
        // Braking for the end of the known path: 0.2 m before it, at most √(2 a d).
        let mut c = ctrl().with_grip(0.1, 10.0);
        c.set_path(vec![Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0)]);
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0));
        let v = c.command(Vec2::new(0.0, 0.0), 0.0, 0.1, 0.0).speed;
        assert!((v - (2.0f64 * 0.1 * 0.2).sqrt()).abs() < 1e-12, "{v}");
        // With another leg after the waypoint it may go faster (here: the top speed).
        let mut c = ctrl().with_grip(0.1, 10.0);
        c.set_path(vec![Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0), Vec2::new(1.2, 0.0)]);
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0));
        assert_eq!(c.command(Vec2::new(0.0, 0.0), 0.0, 0.1, 0.0).speed, 0.3);
        // Without a grip limit the first command is the schedule's speed at once.
        let mut free = ctrl();
        free.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0));
        assert_eq!(free.command(Vec2::new(0.0, 0.0), 0.0, 2.0, 0.0).speed, 0.3);
    }

    #[test]
    fn body_follows_the_head_with_a_delay_of_one_spacing_per_junction() {
        let mut c = ctrl();
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 3.0));
        let first = c.command(Vec2::new(0.0, 0.0), 0.0, 10.0, 0.0);
        assert!(first.bend[0] > 0.0);
        assert_eq!(first.bend[1], 0.0, "the next junction has not reached the bend yet");
        // Straight afterwards (the carrot dead ahead).
        let heading = 3.0f64.atan2(10.0);
        for k in 1..=30 {
            let s = k as f64 * 0.01;
            let cmd = c.command(Vec2::new(s * heading.cos(), s * heading.sin()), heading, 10.0, s);
            assert!(cmd.bend[0].abs() < 0.5 * first.bend[0], "the head straightens");
        }
        // After one spacing (0.2 m) the second junction bends as the head did at s = 0,
        // after two the third.
        assert!((c.bends(0.2)[1] - first.bend[0]).abs() < 1e-9);
        assert!((c.bends(0.4)[2] - first.bend[0]).abs() < 1e-9);
        assert_eq!(c.bends(0.3)[1], c.bend_at(0.1));
    }

    #[test]
    fn known_path_is_followed_waypoint_by_waypoint() {
        let mut c = ctrl();
        let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)];
        c.set_path(pts.clone());
        c.set_target(pts[0], pts[1]);
        assert_eq!(c.target, 1);
        // Near the corner, the carrot already turns up the next leg.
        let carrot = c.carrot(Vec2::new(0.9, 0.0), 0.0);
        assert!(carrot.y > 0.0 && (carrot.x - 1.0).abs() < 1e-9, "{carrot:?}");
        c.set_target(pts[1], pts[2]);
        assert_eq!(c.target, 2);
    }

    #[test]
    fn cross_track_error_is_the_distance_to_the_legs_around_the_waypoint() {
        let mut c = ctrl();
        assert_eq!(c.cross_track(Vec2::new(5.0, 5.0)), 0.0, "no path, no error");
        let pts = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(5.0, 1.0),
        ];
        c.set_path(pts.clone());
        c.set_target(pts[0], pts[1]);
        assert!((c.cross_track(Vec2::new(0.5, 0.1)) - 0.1).abs() < 1e-12);
        // Cutting the corner: nearer the next leg than the current one.
        assert!((c.cross_track(Vec2::new(0.95, 0.3)) - 0.05).abs() < 1e-12);
        // Beyond the start of the path, the distance to its first point.
        assert!((c.cross_track(Vec2::new(-0.3, -0.4)) - 0.5).abs() < 1e-12);
        // The legs far ahead do not count.
        assert!(c.cross_track(Vec2::new(4.0, 1.0)) > 2.9);
        c.set_target(pts[2], pts[3]);
        assert!(c.cross_track(Vec2::new(4.0, 1.0)) < 1e-12);
    }

    /// Largest cross-track error of a kinematic head (its heading turns at the head bend
    /// over the spacing) driven along a quarter circle of radius 0.6 m between straights.
    fn largest_error_round_a_bend(steering: Steering) -> f64 {
        let params = ControllerParams {
            steering,
            ..ControllerParams::default()
        };
        let mut c = TrackingController::new(params, 0.2, vec![0.6; 4], 0.3);
        let mut pts = vec![Vec2::new(-1.0, 0.0)];
        pts.extend((0..=12).map(|k| {
            let a = k as f64 / 12.0 * std::f64::consts::FRAC_PI_2;
            Vec2::new(0.6 * a.sin(), 0.6 * (1.0 - a.cos()))
        }));
        pts.push(Vec2::new(0.6, 2.0));
        c.set_path(pts.clone());
        let (mut p, mut heading, mut s) = (Vec2::new(-1.0, 0.0), 0.0f64, 0.0);
        let mut leg = 1;
        c.set_target(pts[0], pts[1]);
        let mut worst: f64 = 0.0;
        for _ in 0..4000 {
            let (a, b) = (pts[leg - 1], pts[leg]);
            if (p - b).dot(b - a) >= 0.0 {
                if leg + 1 == pts.len() {
                    break;
                }
                leg += 1;
                c.set_target(pts[leg - 1], pts[leg]);
            }
            let cmd = c.command(p, heading, 1.0, s);
            let ds = 0.005;
            p = p + Vec2::new(heading.cos(), heading.sin()) * ds;
            heading += cmd.bend[0] / 0.2 * ds;
            s += ds;
            worst = worst.max(c.cross_track(p));
        }
        assert!(p.y > 1.9, "it went round: {p:?}");
        worst
    }

    /// The MPC option earns its place: it keeps closer to a bend the body can follow than
    /// the pure-pursuit arc to a point 0.4 m ahead, which cuts the corner.
    #[test]
    fn mpc_steering_stays_closer_to_a_bend_than_pure_pursuit() {
        let pursuit = largest_error_round_a_bend(Steering::PurePursuit);
        let mpc = largest_error_round_a_bend(Steering::Mpc);
        assert!(mpc < 0.8 * pursuit, "mpc {mpc} m, pure pursuit {pursuit} m");
    }

    /// A head that lags behind the schedule (its waypoint's leg starts ahead of it) gets
    /// the MPC's reference from where it is on the path, not from the leg's start.
    #[test]
    fn the_mpc_reference_starts_at_the_nearest_point_of_the_path() {
        let mut c = ctrl();
        let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(2.0, 2.0)];
        c.set_path(pts.clone());
        c.set_target(pts[1], pts[2]);
        let r = c.reference(Vec2::new(1.0, 0.1), 0.0, 3, 0.1);
        for (k, q) in r.iter().enumerate() {
            let want = Vec2::new(1.0 + 0.1 * (k + 1) as f64, 0.0);
            assert!((*q - want).norm() < 1e-12, "point {k}: {q:?}, want {want:?}");
        }
        // Pure pursuit's carrot still walks from the current leg.
        assert!((c.carrot(Vec2::new(1.0, 0.1), 0.0) - Vec2::new(2.0, 0.5)).norm() < 1e-12);
        // On the current leg both agree; past the corner the reference turns with the path.
        let r = c.reference(Vec2::new(1.95, 0.0), 0.0, 2, 0.1);
        assert!(
            (r[0] - Vec2::new(2.0, 0.05)).norm() < 1e-12 && (r[1] - Vec2::new(2.0, 0.15)).norm() < 1e-12,
            "{r:?}"
        );
    }
}
