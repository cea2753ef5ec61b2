//! Screw-drive model: the force each segment's screw puts into the ground.
//!
//! A segment in ground contact with thread speed `u` (m/s, = screw rate × lead / 2π) pushes
//! along its own axis `a` (projected into the ground's tangent plane, normal `up` from its
//! contacts) and resists sideways motion:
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
//! The gains are capped at half of `m/dt` so the explicit force cannot overshoot in one step.
//!
//! Traction: the threads grip only as hard as the segment presses on the ground. The
//! force's magnitude is capped at `traction · N`, N the segment's ground normal force (from
//! the contact impulses rapier's solver applied in the last step), so a segment that is
//! lifted, light (low gravity) or asked for more than its grip slips instead of pushing.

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

/// What a segment's contacts with the ground say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundContact {
    /// Normal force of the ground on the segment, N.
    pub normal_force: f32,
    /// Unit normal of the ground there (world frame, pointing up out of the ground).
    pub up: Vector,
}

impl GroundContact {
    /// Flat ground (normal +z) pressing with `normal_force` N.
    pub fn flat(normal_force: f32) -> Self {
        Self {
            normal_force,
            up: Vector::Z,
        }
    }
}

/// The drive force on one segment, N (world frame, in the ground's tangent plane), at
/// most `traction · contact.normal_force` in magnitude.
#[allow(clippy::too_many_arguments)]
pub fn screw_force(
    params: &DriveParams,
    terrain: f64,
    thread_speed: f64,
    axis: Vector,
    velocity: Vector,
    mass: f32,
    dt: f32,
    contact: GroundContact,
) -> Vector {
    let up = contact.up;
    let a = axis - up * axis.dot(up);
    let len = a.length();
    if len < 1e-3 {
        // Standing on end: the screw does not bite.
        return Vector::ZERO;
    }
    let a = a / len;
    let n = up.cross(a);
    let cap = 0.5 * mass / dt;
    let k_axial = (params.axial_gain as f32).min(cap);
    let k_lateral = (params.lateral_gain as f32).min(cap);
    let ground_speed = (params.efficiency * terrain * thread_speed) as f32;
    let f = a * (k_axial * (ground_speed - velocity.dot(a))) - n * (k_lateral * velocity.dot(n));
    let grip = params.traction as f32 * contact.normal_force.max(0.0);
    let magnitude = f.length();
    if magnitude > grip {
        f * (grip / magnitude)
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulls_to_the_thread_ground_speed_and_resists_sideways_motion() {
        let p = DriveParams::default();
        let u = 0.3;
        let axis = Vector::X;
        // At rest: forward pull.
        let f = screw_force(&p, 1.0, u, axis, Vector::ZERO, 100.0, 0.01, GroundContact::flat(1e6));
        assert!(f.x > 0.0 && f.y.abs() < 1e-6);
        // Moving at the ground speed: no axial force.
        let v = Vector::new((p.efficiency * u) as f32, 0.0, 0.0);
        assert!(screw_force(&p, 1.0, u, axis, v, 100.0, 0.01, GroundContact::flat(1e6)).length() < 1e-5);
        // Sliding sideways: pushed back.
        let f = screw_force(&p, 1.0, 0.0, axis, Vector::new(0.0, 0.2, 0.0), 100.0, 0.01, GroundContact::flat(1e6));
        assert!(f.y < 0.0 && (f.y + p.lateral_gain as f32 * 0.2).abs() < 1e-4);
        // Vertical axis: no drive.
        assert_eq!(
            screw_force(&p, 1.0, u, Vector::Z, Vector::ZERO, 1.0, 0.01, GroundContact::flat(1e6)),
            Vector::ZERO
        );
    }

    #[test]
    fn gains_are_capped_for_light_segments() {
        let p = DriveParams {
            lateral_gain: 1e6,
            ..Default::default()
        };
        let f = screw_force(&p, 1.0, 0.0, Vector::X, Vector::new(0.0, 1.0, 0.0), 1.0, 0.01, GroundContact::flat(1e6));
        // cap = 0.5 · m/dt = 50 N per m/s.
        assert!((f.y + 50.0).abs() < 1e-3, "{f:?}");
    }

    #[test]
    fn the_force_is_capped_by_traction_times_the_normal_force() {
        let p = DriveParams::default();
        let unloaded = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, GroundContact::flat(1e6));
        // A light load: the pull is cut to traction · N, in the same direction.
        let n = 2.0;
        let light = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, GroundContact::flat(n));
        let grip = p.traction as f32 * n;
        assert!(unloaded.length() > grip, "the test needs a pull above the grip");
        assert!((light.length() - grip).abs() < 1e-5, "{light:?}");
        assert!((light.normalize() - unloaded.normalize()).length() < 1e-6);
        // Lifted off the ground: nothing.
        assert_eq!(screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, GroundContact::flat(0.0)), Vector::ZERO);
        // Below the grip the slip law is unchanged.
        assert_eq!(screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, GroundContact::flat(1e3)), unloaded);
    }

    /// On ground tilted about y (normal leaning towards −x), a level axis is lifted into
    /// the ground's tangent plane: the pull runs along the surface, and sideways
    /// resistance stays level.
    #[test]
    fn the_pull_follows_the_ground_under_the_segment() {
        let p = DriveParams::default();
        let theta = 0.2f32;
        let up = Vector::new(-theta.sin(), 0.0, theta.cos());
        let contact = GroundContact { normal_force: 1e6, up };
        let f = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, contact);
        assert!(f.dot(up).abs() < 1e-4, "in the tangent plane: {f:?}");
        assert!((f.z / f.x - theta.tan()).abs() < 1e-5, "uphill along the surface: {f:?}");
        let flat = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, 100.0, 0.01, GroundContact::flat(1e6));
        assert!((f.length() - flat.length()).abs() < 1e-3);
    }
}
