//! Screw-drive model: the force each segment's screw puts into the ground.
//!
//! A segment in ground contact with thread speed `u` (m/s, = screw rate × lead / 2π) pushes
//! along its own axis `a` (projected into the ground plane) and resists sideways motion:
//!
//! ```text
//! F = k_axial · (η·ε·u − v·a) · a  −  k_lateral · (v·n) · n
//! ```
//!
//! `v` is the segment's velocity, `n` the in-plane normal to `a`, `η` the nominal efficiency
//! (the part of the thread speed the threads carry into ice) and `ε` the episode's terrain
//! factor (drawn around 1). The axial term is a slip law: the screw pulls until the segment
//! moves at the thread's ground speed; the lateral term is the threads' resistance to being
//! dragged sideways, which makes the body follow its head like a train on rails. Ground
//! Coulomb friction (the world's `ground_friction`) acts on top through rapier's contacts.
//! Each linear law is applied in its exact step form: over a step of `dt` the force
//! `m/dt · (1 − e^(−k·dt/m)) · (target − v)` moves the velocity exactly as the continuous
//! law `m·dv/dt = k·(target − v)` would (alone), so the drive neither overshoots at large
//! steps nor changes with `dt` (for k·dt/m ≪ 1 it is k·(target − v)).

use rapier3d::prelude::*;

use crate::robot::params::DriveParams;

/// Thread speed (m/s) for a screw rate (rad/s).
pub fn thread_speed(params: &DriveParams, screw_rate: f64) -> f64 {
    screw_rate * params.lead / std::f64::consts::TAU
}

/// Largest thread speed the drive can produce, m/s.
pub fn max_thread_speed(params: &DriveParams) -> f64 {
    thread_speed(params, params.max_screw_rate)
}

/// The drive force on one segment, N (world frame, in the ground plane).
pub fn screw_force(
    params: &DriveParams,
    terrain: f64,
    thread_speed: f64,
    axis: Vector,
    velocity: Vector,
    mass: f32,
    dt: f32,
) -> Vector {
    let a = Vector::new(axis.x, axis.y, 0.0);
    let len = a.length();
    if len < 1e-3 {
        // Standing on end: the screw does not bite.
        return Vector::ZERO;
    }
    let a = a / len;
    let n = Vector::new(-a.y, a.x, 0.0);
    let k_axial = exact_step_gain(params.axial_gain as f32, mass, dt);
    let k_lateral = exact_step_gain(params.lateral_gain as f32, mass, dt);
    let ground_speed = (params.efficiency * terrain * thread_speed) as f32;
    a * (k_axial * (ground_speed - velocity.dot(a))) - n * (k_lateral * velocity.dot(n))
}

/// The gain that applies the linear law with gain `k` exactly over one step of `dt` on a
/// body of `mass`: m/dt · (1 − e^(−k·dt/m)) (→ k for small steps; below m/dt always).
fn exact_step_gain(k: f32, mass: f32, dt: f32) -> f32 {
    if k <= 0.0 || mass <= 0.0 {
        return 0.0;
    }
    let x = (k as f64) * (dt as f64) / (mass as f64);
    ((mass as f64) / (dt as f64) * -(-x).exp_m1()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A light segment pulled from rest by the drive alone: the speed after 0.5 s is the
    /// continuous law's v·(1 − e^(−k t/m)) at a coarse and a fine step alike.
    #[test]
    fn the_drive_does_not_change_with_the_step() {
        let p = DriveParams::default();
        let (u, mass) = (0.3, 0.2f32);
        let speed_after = |dt: f32| {
            let mut v = Vector::ZERO;
            for _ in 0..(0.5 / dt).round() as usize {
                v += screw_force(&p, 1.0, u, Vector::X, v, mass, dt) * (dt / mass);
            }
            v.x as f64
        };
        let target = p.efficiency * u;
        let exact = target * (1.0 - (-p.axial_gain * 0.5 / mass as f64).exp());
        for dt in [0.02, 0.01, 0.0005] {
            let v = speed_after(dt);
            assert!((v - exact).abs() < 1e-4 * target, "dt {dt}: {v} vs {exact}");
        }
    }

    #[test]
    fn pulls_to_the_thread_ground_speed_and_resists_sideways_motion() {
        let p = DriveParams::default();
        let u = 0.3;
        let axis = Vector::X;
        // At rest: forward pull.
        let f = screw_force(&p, 1.0, u, axis, Vector::ZERO, 100.0, 0.01);
        assert!(f.x > 0.0 && f.y.abs() < 1e-6);
        // Moving at the ground speed: no axial force.
        let v = Vector::new((p.efficiency * u) as f32, 0.0, 0.0);
        assert!(screw_force(&p, 1.0, u, axis, v, 100.0, 0.01).length() < 1e-5);
        // Sliding sideways: pushed back.
        let f = screw_force(&p, 1.0, 0.0, axis, Vector::new(0.0, 0.2, 0.0), 100.0, 0.01);
        // (the exact step gain is within 0.3 % of the gain for this heavy segment)
        assert!(f.y < 0.0 && (f.y / (p.lateral_gain as f32 * 0.2) + 1.0).abs() < 3e-3, "{f:?}");
        // Vertical axis: no drive.
        assert_eq!(
            screw_force(&p, 1.0, u, Vector::Z, Vector::ZERO, 1.0, 0.01),
            Vector::ZERO
        );
    }

    #[test]
    fn a_huge_gain_stops_the_motion_in_one_step_without_overshoot() {
        let p = DriveParams {
            lateral_gain: 1e6,
            ..Default::default()
        };
        let f = screw_force(&p, 1.0, 0.0, Vector::X, Vector::new(0.0, 1.0, 0.0), 1.0, 0.01);
        // m/dt = 100 N per m/s: the step's impulse takes the 1 m/s away, no more.
        assert!((f.y + 100.0).abs() < 1e-3, "{f:?}");
    }
}
