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
}

impl Odometry {
    /// Starts at a known pose with the episode's gyro bias (rad/s).
    pub fn new(params: OdometryParams, position: Vec2, heading: f64, gyro_bias: f64) -> Odometry {
        Odometry {
            params,
            position,
            heading,
            gyro_bias,
            distance: 0.0,
        }
    }

    /// Replaces the slip model and noise levels (the ground under the estimate changed).
    pub fn set_params(&mut self, params: OdometryParams) {
        self.params = params;
    }

    /// Replaces the pose (a scan fix).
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

    /// Integrates one time step: `true_yaw_rate` is what the gyro senses (the head's yaw
    /// rate, rad/s), `speed` the speed reading (m/s), `thread_speed` the screws' commanded
    /// thread speed (m/s, for the slip model's crab).
    pub fn step(&mut self, dt: f64, true_yaw_rate: f64, speed: f64, thread_speed: f64, noise: &mut EpisodeNoise) {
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
}
