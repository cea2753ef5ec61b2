//! Proprioceptive odometry: dead reckoning of the head's reference point from the screws'
//! rate readings (speed) and a yaw gyro on the head (heading). It never sees rapier's true
//! pose except through a scan. (The joint encoders are read by `FullBodyPlant::encoders`;
//! the pose estimate does not use them.)
//!
//! Error sources, all real for a screw snake on ice: slip (the drive's true ground speed
//! differs from the slip model's, more so under load, in turns, in contact and on ground
//! whose traction differs), noise on the rate readings, gyro bias (drawn per episode) and
//! gyro white noise; the draws come from the episode's [`EpisodeNoise`].

use bliss_planner::Vec2;

use super::controller::BelievedMotion;
use super::noise::EpisodeNoise;
use crate::robot::params::OdometryParams;

/// The estimated planar pose of the head.
#[derive(Debug, Clone)]
pub struct Odometry {
    params: OdometryParams,
    pub position: Vec2,
    /// Heading of the head's axis, rad (counter-clockwise from x).
    pub heading: f64,
    /// Gyro bias of this episode, rad/s.
    pub gyro_bias: f64,
    /// Distance travelled according to the odometry, m.
    pub distance: f64,
    /// The ground speed the odometry believes the body has, m/s: the slip model's steady
    /// speed through the lag (`OdometryParams::lag`).
    pub ground_speed: f64,
}

impl Odometry {
    /// Starts at a known pose with the episode's gyro bias (rad/s).
    pub fn new(params: OdometryParams, position: Vec2, heading: f64, gyro_bias: f64) -> Odometry {
        Odometry { params, position, heading, gyro_bias, distance: 0.0, ground_speed: 0.0 }
    }

    /// Replaces the slip model and noise levels (the ground under the estimate changed).
    pub fn set_params(&mut self, params: OdometryParams) {
        self.params = params;
    }

    /// Replaces the pose (a scan fix; the fix does not measure the speed, which the
    /// odometry keeps).
    pub fn reset(&mut self, position: Vec2, heading: f64) {
        self.position = position;
        self.heading = heading;
    }

    /// Ground speed the odometry infers from `screws` rate readings, all commanded to
    /// thread speed `thread_speed` and each read with its own noise, on a turn of
    /// commanded curvature `curvature` (1/m), through the slip model, m/s.
    pub fn speed_reading(&self, thread_speed: f64, curvature: f64, screws: usize, noise: &mut EpisodeNoise) -> f64 {
        if screws == 0 {
            return 0.0;
        }
        let sum: f64 = (0..screws)
            .map(|_| thread_speed * (1.0 + self.params.speed_noise * noise.speed_noise()))
            .sum();
        self.params.ground_speed(sum / screws as f64, curvature)
    }

    /// The share of the way from the believed ground speed to the steady one that the lag
    /// covers in `dt` seconds (1 without a lag).
    fn lag_share(&self, dt: f64) -> f64 {
        if self.params.lag > 0.0 {
            1.0 - (-dt / self.params.lag).exp()
        } else {
            1.0
        }
    }

    /// Integrates one time step: `true_yaw_rate` is what the gyro senses (the head's yaw
    /// rate, rad/s), `steady_speed` the speed reading through the slip model (m/s; the
    /// believed ground speed follows it through the lag), `thread_speed` the screws'
    /// commanded thread speed (m/s, for the slip model's crab).
    pub fn step(
        &mut self,
        dt: f64,
        true_yaw_rate: f64,
        steady_speed: f64,
        thread_speed: f64,
        noise: &mut EpisodeNoise,
    ) {
        self.ground_speed += (steady_speed - self.ground_speed) * self.lag_share(dt);
        let speed = self.ground_speed;
        let white = self.params.gyro_noise / dt.sqrt() * noise.gyro_noise();
        let rate = true_yaw_rate + self.gyro_bias + white;
        // Midpoint heading for the position update.
        let mid = self.heading + 0.5 * rate * dt;
        self.heading += rate * dt;
        let sideways = if speed > 0.0 {
            self.params.crab * thread_speed
        } else {
            0.0
        };
        let (c, s) = (mid.cos(), mid.sin());
        self.position = self.position + Vec2::new(c * speed - s * sideways, s * speed + c * sideways) * dt;
        self.distance += speed.abs() * dt;
    }

    /// What the odometry believes of the motion besides the pose (the controller's input).
    pub fn motion(&self) -> BelievedMotion {
        BelievedMotion { distance: self.distance, speed: self.ground_speed, lag: self.params.lag }
    }

    /// `duration` seconds standing with the threads stopped and not stepped one by one
    /// (a scan's hold): the believed speed decays through the lag and the position moves
    /// on by what it covers, straight along the heading (the exact integral of the lag's
    /// decay; the gyro's bias is not integrated over it, the head standing still and the
    /// hold not stepped).
    pub fn coast(&mut self, duration: f64) {
        if self.ground_speed == 0.0 || duration <= 0.0 {
            return;
        }
        let decay = 1.0 - self.lag_share(duration);
        let covered = self.ground_speed * self.params.lag * (1.0 - decay);
        self.position = self.position + Vec2::new(self.heading.cos(), self.heading.sin()) * covered;
        self.distance += covered.abs();
        self.ground_speed *= decay;
    }
}

#[cfg(test)]
mod tests {
    use super::super::noise::{NoiseLevels, NoiseMask};
    use super::*;

    fn noise(seed: u64) -> EpisodeNoise {
        EpisodeNoise::new(
            seed,
            NoiseLevels {
                efficiency_spread: 0.0,
                gyro_bias: 0.0,
                ground: Default::default(),
            },
            NoiseMask::ALL_ON,
            &super::super::noise::NoiseTilt::none(),
        )
    }

    #[test]
    fn noiseless_odometry_integrates_exactly() {
        let params = OdometryParams {
            gyro_noise: 0.0,
            gyro_bias: 0.0,
            speed_noise: 0.0,
            speed_factor: 1.0,
            load_slip: 0.0,
            curvature_slip: 0.0,
            crab: 0.0,
            lag: 0.0,
        };
        let mut n = noise(1);
        let mut o = Odometry::new(params, Vec2::new(0.0, 0.0), 0.0, 0.0);
        // A quarter circle of radius 1 at 0.5 m/s.
        let dt = 0.001;
        let rate = 0.5;
        let steps = (std::f64::consts::FRAC_PI_2 / rate / dt).round() as usize;
        for _ in 0..steps {
            let v = o.speed_reading(0.5, 1.0, 2, &mut n);
            o.step(dt, rate, v, 0.5, &mut n);
        }
        let turned = steps as f64 * rate * dt;
        assert!((o.heading - turned).abs() < 1e-9);
        let exact = Vec2::new(turned.sin(), 1.0 - turned.cos());
        assert!((o.position - exact).norm() < 1e-6, "{:?}", o.position);
    }

    #[test]
    fn gyro_bias_makes_heading_drift() {
        let params = OdometryParams {
            gyro_noise: 0.0,
            ..Default::default()
        };
        let mut n = noise(3);
        let mut o = Odometry::new(params, Vec2::new(0.0, 0.0), 0.0, 0.002);
        for _ in 0..1000 {
            o.step(0.01, 0.0, 0.0, 0.0, &mut n);
        }
        assert!((o.heading - 10.0 * 0.002).abs() < 1e-9);
    }

    /// The slip model: less ground speed in turns and a load slip off the top; the
    /// controller's inverse gives back the thread speed.
    #[test]
    fn the_slip_model_reads_turns_and_load_and_inverts() {
        let params = OdometryParams {
            speed_factor: 0.9,
            load_slip: 0.02,
            curvature_slip: 0.1,
            speed_noise: 0.0,
            ..Default::default()
        };
        let mut n = noise(1);
        let o = Odometry::new(params.clone(), Vec2::new(0.0, 0.0), 0.0, 0.0);
        let straight = o.speed_reading(0.3, 0.0, 3, &mut n);
        assert!((straight - (0.9 * 0.3 - 0.02)).abs() < 1e-12);
        let turning = o.speed_reading(0.3, -1.0, 3, &mut n);
        assert!(
            (turning - (0.8 * 0.3 - 0.02)).abs() < 1e-12,
            "|κ| either way: {turning}"
        );
        assert_eq!(
            o.speed_reading(0.01, 0.0, 3, &mut n),
            0.0,
            "below the load slip: standing"
        );
        for (v, k) in [(0.25, 0.0), (0.1, 1.5), (0.01, -0.5)] {
            let u = params.thread_speed_for(v, k);
            assert!((params.ground_speed(u, k) - v).abs() < 1e-12);
        }
        assert_eq!(params.thread_speed_for(0.0, 0.0), 0.0);
    }

    /// With a lag the believed speed rises towards the reading and, the threads stopped,
    /// decays while the position coasts on by speed × lag; `coast` over a skipped stretch
    /// lands where stepping it does.
    #[test]
    fn a_lagged_odometry_coasts_and_a_skipped_stretch_lands_where_stepping_does() {
        let params = OdometryParams { lag: 2.0, gyro_noise: 0.0, ..Default::default() };
        let mut n = noise(2);
        let mut stepped = Odometry::new(params, Vec2::new(0.0, 0.0), 0.0, 0.0);
        let dt = 0.01;
        for _ in 0..200 {
            stepped.step(dt, 0.0, 0.3, 0.3, &mut n);
        }
        // After one lag the speed is 1 − 1/e of the way.
        assert!((stepped.ground_speed - 0.3 * (1.0 - (-1.0f64).exp())).abs() < 1e-3, "{}", stepped.ground_speed);
        let mut skipped = stepped.clone();
        let (v, x) = (stepped.ground_speed, stepped.position.x);
        for _ in 0..3000 {
            stepped.step(dt, 0.0, 0.0, 0.0, &mut n);
        }
        skipped.coast(30.0);
        assert!((stepped.position.x - x - v * 2.0).abs() < 2e-3, "coasted {}", stepped.position.x - x);
        assert!((skipped.position.x - stepped.position.x).abs() < 2e-3);
        assert!(skipped.ground_speed < 1e-6 && stepped.ground_speed < 1e-6);
        assert!((stepped.motion().coast() - stepped.ground_speed * 2.0).abs() < 1e-12);
        // Without a lag nothing coasts.
        let mut prompt = Odometry::new(OdometryParams::default(), Vec2::new(0.0, 0.0), 0.0, 0.0);
        prompt.step(dt, 0.0, 0.3, 0.3, &mut n);
        assert_eq!(prompt.ground_speed, 0.3);
        prompt.step(dt, 0.0, 0.0, 0.0, &mut n);
        assert_eq!(prompt.ground_speed, 0.0);
    }
}
