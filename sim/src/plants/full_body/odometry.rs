//! Proprioceptive odometry: dead reckoning of the head's reference point from the screws'
//! rate readings (speed) and a yaw gyro on the head (heading). It never sees rapier's true
//! pose except through a scan. (The joint encoders are read by `FullBodyPlant::encoders`;
//! the pose estimate does not use them.)
//!
//! Error sources, all real for a screw snake on ice: slip (the drive's true ground speed
//! differs from `speed_factor × thread speed`, more so under load, in turns and in contact),
//! the episode's terrain factor, noise on the rate readings, gyro bias (drawn per episode)
//! and gyro white noise.

use bliss_planner::Vec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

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
    /// Starts at a known pose; draws the episode's gyro bias.
    pub fn new(params: OdometryParams, position: Vec2, heading: f64, rng: &mut ChaCha8Rng) -> Odometry {
        let bias = params.gyro_bias * rng.sample::<f64, _>(StandardNormal);
        Odometry {
            params,
            position,
            heading,
            gyro_bias: bias,
            distance: 0.0,
        }
    }

    /// Replaces the pose (a scan fix).
    pub fn reset(&mut self, position: Vec2, heading: f64) {
        self.position = position;
        self.heading = heading;
    }

    /// Speed the odometry infers from `screws` rate readings, all commanded to thread speed
    /// `thread_speed` and each read with its own noise, m/s.
    pub fn speed_reading(&self, thread_speed: f64, screws: usize, rng: &mut ChaCha8Rng) -> f64 {
        if screws == 0 {
            return 0.0;
        }
        let sum: f64 = (0..screws)
            .map(|_| thread_speed * (1.0 + self.params.speed_noise * rng.sample::<f64, _>(StandardNormal)))
            .sum();
        self.params.speed_factor * sum / screws as f64
    }

    /// Integrates one time step: `true_yaw_rate` is what the gyro senses (the head's yaw
    /// rate, rad/s), `speed` the speed reading (m/s).
    pub fn step(&mut self, dt: f64, true_yaw_rate: f64, speed: f64, rng: &mut ChaCha8Rng) {
        let noise = self.params.gyro_noise / dt.sqrt() * rng.sample::<f64, _>(StandardNormal);
        let rate = true_yaw_rate + self.gyro_bias + noise;
        // Midpoint heading for the position update.
        let mid = self.heading + 0.5 * rate * dt;
        self.heading += rate * dt;
        self.position = self.position + Vec2::new(mid.cos(), mid.sin()) * (speed * dt);
        self.distance += speed.abs() * dt;
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn noiseless_odometry_integrates_exactly() {
        let params = OdometryParams {
            gyro_noise: 0.0,
            gyro_bias: 0.0,
            speed_noise: 0.0,
            speed_factor: 1.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut o = Odometry::new(params, Vec2::new(0.0, 0.0), 0.0, &mut rng);
        // A quarter circle of radius 1 at 0.5 m/s.
        let dt = 0.001;
        let rate = 0.5;
        let steps = (std::f64::consts::FRAC_PI_2 / rate / dt).round() as usize;
        for _ in 0..steps {
            let v = o.speed_reading(0.5, 2, &mut rng);
            o.step(dt, rate, v, &mut rng);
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
            gyro_bias: 0.01,
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut o = Odometry::new(params, Vec2::new(0.0, 0.0), 0.0, &mut rng);
        let bias = o.gyro_bias;
        assert!(bias != 0.0);
        for _ in 0..1000 {
            o.step(0.01, 0.0, 0.0, &mut rng);
        }
        assert!((o.heading - 10.0 * bias).abs() < 1e-9);
    }
}
