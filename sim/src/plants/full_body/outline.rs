//! The body's footprint for top-view plots: every shape of every link projected onto the
//! ground plane, as the convex hull of its bounding box's corners.

use bliss_planner::Vec2;
use rapier3d::prelude::*;

use super::build::Scene;
use crate::robot::{Robot, ShapeKind};

/// Half extents of a shape's box in its own frame (cylinders and capsules along z).
fn half_extents(kind: &ShapeKind) -> Vector {
    match *kind {
        ShapeKind::Cylinder { radius, half_length } => Vector::new(radius, radius, half_length),
        ShapeKind::Capsule { radius, half_length } => Vector::new(radius, radius, half_length + radius),
        ShapeKind::Box { half_extents } => half_extents,
        ShapeKind::Sphere { radius } => Vector::new(radius, radius, radius),
    }
}

/// One convex polygon per link: the hull of its shapes' box corners, in the ground plane.
pub fn footprint(robot: &Robot, scene: &Scene) -> Vec<Vec<Vec2>> {
    robot
        .model
        .bodies
        .iter()
        .zip(&scene.bodies)
        .map(|(model, handles)| {
            let body = *scene.physics.bodies[handles.body].position();
            let corners: Vec<Vec2> = model
                .shapes
                .iter()
                .flat_map(|s| {
                    let pose = body * s.origin;
                    let h = half_extents(&s.kind);
                    (0..8).map(move |k| {
                        let sign = |bit: i32| if k & bit == 0 { -1.0 } else { 1.0 };
                        let local = Vector::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z);
                        let w = pose.translation + pose.rotation * local;
                        Vec2::new(w.x as f64, w.y as f64)
                    })
                })
                .collect();
            convex_hull(corners)
        })
        .collect()
}

/// Convex hull, counter-clockwise (Andrew's monotone chain).
pub fn convex_hull(mut points: Vec<Vec2>) -> Vec<Vec2> {
    bliss_planner::geometry::sort_for_hull(&mut points);
    points.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
    bliss_planner::geometry::monotone_chain(&points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hull_of_a_square_and_its_inner_points_is_the_square() {
        let pts = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.5, 0.5),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(0.2, 0.7),
        ];
        let h = convex_hull(pts);
        assert_eq!(
            h,
            vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0)
            ]
        );
    }
}
