//! The URDF reader of the robot model: links and joints of a URDF (urdf-rs) into the
//! bodies, junctions and frames of a [`RobotModel`], scaled and checked (a serial chain of
//! revolute yaw/pitch junctions; fixed joints lumped; no meshes, no cycles).

use super::error::RobotErrorKind;
use super::model::*;
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::MassProperties;
use std::collections::HashMap;
use urdf_rs::{Geometry, JointType};

fn leak(s: &str) -> &'static str {
    // Joint names live as long as the process (a handful per robot).
    Box::leak(s.to_string().into_boxed_str())
}

fn to_pose(p: &urdf_rs::Pose, scale: f64) -> Pose {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    let rot = Rotation::from_euler(glam_euler(), yaw as f32, pitch as f32, roll as f32);
    Pose::from_parts(
        Vector::new((x * scale) as f32, (y * scale) as f32, (z * scale) as f32),
        rot,
    )
}

fn glam_euler() -> rapier3d::glamx::EulerRot {
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z = Rz·Ry·Rx.
    rapier3d::glamx::EulerRot::ZYX
}

struct UJoint<'a> {
    j: &'a urdf_rs::Joint,
    parent: usize,
    child: usize,
}

pub(super) fn build_model(urdf: &urdf_rs::Robot, scale: f64, sensor_link: &str) -> Result<RobotModel, RobotErrorKind> {
    let s = scale;
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in urdf.links.iter().enumerate() {
        if index.insert(l.name.as_str(), i).is_some() {
            return Err(RobotErrorKind::DuplicateLink(l.name.clone()));
        }
    }
    let mut joints = Vec::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; urdf.links.len()];
    for j in &urdf.joints {
        let find = |role: &'static str, link: &str| {
            index.get(link).copied().ok_or_else(|| RobotErrorKind::UnknownLink {
                joint: j.name.clone(),
                role,
                link: link.to_string(),
            })
        };
        let parent = find("parent", &j.parent.link)?;
        let child = find("child", &j.child.link)?;
        match j.joint_type {
            JointType::Revolute | JointType::Fixed => {}
            ref other => {
                return Err(RobotErrorKind::UnsupportedJoint {
                    joint: j.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                })
            }
        }
        if let Some(prev) = parent_joint[child] {
            return Err(RobotErrorKind::TwoParents {
                link: j.child.link.clone(),
                first: urdf.joints[prev].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_joint[child] = Some(joints.len());
        joints.push(UJoint { j, parent, child });
    }
    let roots: Vec<usize> = (0..urdf.links.len()).filter(|&i| parent_joint[i].is_none()).collect();
    let root = match roots.as_slice() {
        [] => return Err(RobotErrorKind::Cycle),
        [r] => *r,
        [a, b, ..] => {
            return Err(RobotErrorKind::TwoRoots {
                first: urdf.links[*a].name.clone(),
                second: urdf.links[*b].name.clone(),
            })
        }
    };
    // Every link must be reachable from the root (otherwise a cycle hides behind a root).
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
    for (k, uj) in joints.iter().enumerate() {
        children[uj.parent].push(k);
    }
    // Pose of every link in the root frame, and the depth-first order.
    let mut link_pose: Vec<Option<Pose>> = vec![None; urdf.links.len()];
    link_pose[root] = Some(Pose::IDENTITY);
    let mut order = vec![root];
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        for &k in &children[l] {
            let uj = &joints[k];
            let pose = link_pose[l].unwrap() * to_pose(&uj.j.origin, s);
            link_pose[uj.child] = Some(pose);
            order.push(uj.child);
            stack.push(uj.child);
        }
    }
    if order.len() != urdf.links.len() {
        return Err(RobotErrorKind::Cycle);
    }

    // Rigid groups: a link joined to its parent by a fixed joint belongs to the parent's body.
    let mut body_of: Vec<usize> = vec![usize::MAX; urdf.links.len()];
    let mut body_links: Vec<usize> = Vec::new(); // body index -> the link carrying its frame
    for &l in &order {
        match parent_joint[l] {
            Some(k) if joints[k].j.joint_type == JointType::Fixed => body_of[l] = body_of[joints[k].parent],
            _ => {
                body_of[l] = body_links.len();
                body_links.push(l);
            }
        }
    }
    let mut mass: Vec<MassProperties> = vec![MassProperties::default(); body_links.len()];
    let mut shapes: Vec<Vec<BodyShape>> = vec![Vec::new(); body_links.len()];
    for (l, link) in urdf.links.iter().enumerate() {
        let b = body_of[l];
        let in_body = link_pose[body_links[b]].unwrap().inverse() * link_pose[l].unwrap();
        let m = link.inertial.mass.value;
        if !(m.is_finite() && m >= 0.0) {
            return Err(RobotErrorKind::BadLink {
                link: link.name.clone(),
                reason: format!("mass {m} must be a finite number >= 0"),
            });
        }
        if m > 0.0 {
            let i = &link.inertial.inertia;
            let values = [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz];
            if values.iter().any(|v| !v.is_finite()) || i.ixx <= 0.0 || i.iyy <= 0.0 || i.izz <= 0.0 {
                return Err(RobotErrorKind::BadLink {
                    link: link.name.clone(),
                    reason: "inertia must be finite with ixx, iyy, izz > 0".into(),
                });
            }
            let s5 = (s.powi(5)) as f32;
            let tensor = rapier3d::math::Matrix::from_cols(
                Vector::new(i.ixx as f32, i.ixy as f32, i.ixz as f32) * s5,
                Vector::new(i.ixy as f32, i.iyy as f32, i.iyz as f32) * s5,
                Vector::new(i.ixz as f32, i.iyz as f32, i.izz as f32) * s5,
            );
            let origin = to_pose(&link.inertial.origin, s);
            let r = rapier3d::math::Matrix::from_quat(origin.rotation);
            let local = MassProperties::with_inertia_matrix(
                origin.translation,
                (m * s.powi(3)) as f32,
                r * tensor * r.transpose(),
            );
            mass[b] += local.transform_by(&in_body);
        }
        for c in &link.collision {
            let sf = s as f32;
            let kind = match &c.geometry {
                Geometry::Cylinder { radius, length } => ShapeKind::Cylinder {
                    radius: *radius as f32 * sf,
                    half_length: *length as f32 * sf / 2.0,
                },
                Geometry::Capsule { radius, length } => ShapeKind::Capsule {
                    radius: *radius as f32 * sf,
                    half_length: *length as f32 * sf / 2.0,
                },
                Geometry::Box { size } => ShapeKind::Box {
                    half_extents: Vector::new(size.0[0] as f32, size.0[1] as f32, size.0[2] as f32) * sf / 2.0,
                },
                Geometry::Sphere { radius } => ShapeKind::Sphere {
                    radius: *radius as f32 * sf,
                },
                Geometry::Mesh { filename, .. } => {
                    return Err(RobotErrorKind::BadLink {
                        link: link.name.clone(),
                        reason: format!("mesh collision geometry '{filename}' is not supported (use primitives)"),
                    })
                }
            };
            let ok = match kind {
                ShapeKind::Cylinder { radius, half_length } | ShapeKind::Capsule { radius, half_length } => {
                    radius > 0.0 && half_length > 0.0
                }
                ShapeKind::Box { half_extents } => half_extents.min_element() > 0.0,
                ShapeKind::Sphere { radius } => radius > 0.0,
            };
            if !ok || !(kind_finite(&kind)) {
                return Err(RobotErrorKind::BadLink {
                    link: link.name.clone(),
                    reason: "collision shape dimensions must be finite and > 0".into(),
                });
            }
            shapes[b].push(BodyShape {
                origin: in_body * to_pose(&c.origin, s),
                kind,
            });
        }
    }

    // Junctions: walk the moving joints from the root, merging a revolute whose child is a
    // shapeless link with exactly one revolute child joint into a two-axis junction.
    let mut junctions = Vec::new();
    let mut bodies_in_chain = vec![body_of[root]];
    let mut merged_into: Vec<Option<usize>> = vec![None; body_links.len()]; // intermediate -> child body
    let mut current = body_of[root];
    // The revolute joints whose parent link belongs to `body`.
    let moving_children = |body: usize| -> Vec<usize> {
        joints
            .iter()
            .enumerate()
            .filter(|(_, uj)| body_of[uj.parent] == body && uj.j.joint_type == JointType::Revolute)
            .map(|(k, _)| k)
            .collect()
    };
    loop {
        let moving = moving_children(current);
        if moving.is_empty() {
            break;
        }
        if moving.len() > 1 {
            return Err(RobotErrorKind::NotAChain {
                link: urdf.links[body_links[current]].name.clone(),
                count: moving.len(),
            });
        }
        let first = &joints[moving[0]];
        let mid = body_of[first.child];
        let next = moving_children(mid);
        let mergeable = next.len() == 1 && shapes[mid].is_empty();
        let (axes, child_body, t2) = if mergeable {
            let second = &joints[next[0]];
            let t2 = to_pose(&second.j.origin, s);
            if t2.translation.length() > 1e-4 {
                return Err(RobotErrorKind::BadJoint {
                    joint: second.j.name.clone(),
                    reason: format!(
                        "its axis does not meet '{}''s axis (offset {:.4} m): a universal junction needs intersecting axes",
                        first.j.name,
                        t2.translation.length()
                    ),
                });
            }
            merged_into[mid] = Some(body_of[second.child]);
            (vec![first.j, second.j], body_of[second.child], t2)
        } else {
            (vec![first.j], mid, Pose::IDENTITY)
        };
        // Axes in the first joint's frame.
        let mut yaw = None;
        let mut pitch = None;
        let mut yaw_dir = Vector::Z;
        let mut pitch_dir = Vector::Y;
        let joint_frame_in_root = link_pose[first.child].unwrap();
        for (n, j) in axes.iter().enumerate() {
            let a = Vector::new(j.axis.xyz.0[0] as f32, j.axis.xyz.0[1] as f32, j.axis.xyz.0[2] as f32);
            if !a.is_finite() || a.length() <= 1e-6 {
                return Err(RobotErrorKind::BadJoint {
                    joint: j.name.clone(),
                    reason: "axis must be a non-zero vector".into(),
                });
            }
            let a = a.normalize();
            let in_first = if n == 0 { a } else { t2.rotation * a };
            let in_root = joint_frame_in_root.rotation * in_first;
            let lim = &j.limit;
            if !(lim.lower.is_finite() && lim.upper.is_finite() && lim.lower < lim.upper) {
                return Err(RobotErrorKind::BadJoint {
                    joint: j.name.clone(),
                    reason: format!(
                        "limits [{}, {}] must be finite with lower < upper",
                        lim.lower, lim.upper
                    ),
                });
            }
            if !(lim.velocity.is_finite() && lim.velocity > 0.0) {
                return Err(RobotErrorKind::BadJoint {
                    joint: j.name.clone(),
                    reason: format!("velocity {} must be > 0 rad/s", lim.velocity),
                });
            }
            if !(lim.effort.is_finite() && lim.effort > 0.0) {
                return Err(RobotErrorKind::BadJoint {
                    joint: j.name.clone(),
                    reason: format!("effort {} must be > 0 N m", lim.effort),
                });
            }
            let model = JointAxisModel {
                name: leak(&j.name),
                limits: [lim.lower as f32, lim.upper as f32],
                effort: (lim.effort * s.powi(4)) as f32,
                velocity: lim.velocity as f32,
                sign: 1.0,
            };
            // An axis along −z (−y) is the same joint as one along +z (+y) with the angle
            // negated: the junction frame is built from the sign-corrected axis and the
            // limits are mirrored, so a mirrored URDF drives exactly like the original.
            let mirrored = |sign: f32| JointAxisModel {
                sign,
                limits: if sign < 0.0 {
                    [-model.limits[1], -model.limits[0]]
                } else {
                    model.limits
                },
                ..model
            };
            if in_root.z.abs() > 0.9 && yaw.is_none() {
                let sign = in_root.z.signum();
                yaw_dir = in_first * sign;
                yaw = Some(mirrored(sign));
            } else if in_root.y.abs() > 0.9 && pitch.is_none() {
                let sign = in_root.y.signum();
                pitch_dir = in_first * sign;
                // A child pitched by +θ about +y lifts the parent's front.
                pitch = Some(mirrored(sign));
            } else {
                return Err(RobotErrorKind::BadJoint {
                    joint: j.name.clone(),
                    reason: "a snake junction rotates about the robot's z (yaw) or y (pitch); this axis is neither, or repeats the other joint's".into(),
                });
            }
        }
        // Junction frame in the first joint's frame: z = yaw axis, y = pitch axis.
        let z = yaw_dir;
        let y = if pitch.is_some() {
            pitch_dir
        } else {
            // Only a yaw (or only a pitch) axis: complete the frame.
            let y0 = pitch_dir - z * z.dot(pitch_dir);
            if y0.length() > 1e-3 {
                y0.normalize()
            } else {
                z.any_orthonormal_vector()
            }
        };
        let (z, y) = if yaw.is_none() && pitch.is_some() {
            let z0 = yaw_dir - pitch_dir * pitch_dir.dot(yaw_dir);
            let z = if z0.length() > 1e-3 {
                z0.normalize()
            } else {
                pitch_dir.any_orthonormal_vector()
            };
            (z, pitch_dir)
        } else {
            (z, y)
        };
        let x = y.cross(z);
        let frame_rot = Rotation::from_mat3(&rapier3d::math::Matrix::from_cols(x, y, z)).normalize();
        let parent_body = current;
        let parent_frame = link_pose[body_links[parent_body]].unwrap();
        let f_root = Pose::from_parts(
            joint_frame_in_root.translation,
            joint_frame_in_root.rotation * frame_rot,
        );
        let child_frame = link_pose[body_links[child_body]].unwrap();
        let merged_mass = if mergeable { mass[mid].mass() } else { 0.0 };
        if mergeable {
            let mid_in_child = child_frame.inverse() * link_pose[body_links[mid]].unwrap();
            let m = mass[mid].transform_by(&mid_in_child);
            mass[child_body] += m;
        }
        junctions.push(JunctionModel {
            parent: parent_body,
            child: child_body,
            frame_in_parent: parent_frame.inverse() * f_root,
            frame_in_child: child_frame.inverse() * f_root,
            yaw,
            pitch,
            merged_mass,
        });
        bodies_in_chain.push(child_body);
        current = child_body;
    }
    if junctions.is_empty() {
        return Err(RobotErrorKind::NoJunction);
    }
    // Every non-intermediate body must be on the chain.
    for b in 0..body_links.len() {
        if merged_into[b].is_none() && !bodies_in_chain.contains(&b) {
            let l = body_links[b];
            let pj = parent_joint[l].map(|k| joints[k].j.name.clone()).unwrap_or_default();
            return Err(RobotErrorKind::BadJoint {
                joint: pj,
                reason: format!("link '{}' hangs off the chain", urdf.links[l].name),
            });
        }
    }
    // Re-index bodies in chain order.
    let mut bodies = Vec::new();
    let mut new_index = vec![usize::MAX; body_links.len()];
    for &b in &bodies_in_chain {
        let l = body_links[b];
        if mass[b].mass() <= 0.0 || mass[b].mass().is_nan() {
            return Err(RobotErrorKind::Massless {
                link: urdf.links[l].name.clone(),
            });
        }
        new_index[b] = bodies.len();
        bodies.push(BodyModel {
            name: urdf.links[l].name.clone(),
            pose: link_pose[l].unwrap(),
            mass: mass[b],
            shapes: std::mem::take(&mut shapes[b]),
        });
    }
    for j in &mut junctions {
        j.parent = new_index[j.parent];
        j.child = new_index[j.child];
    }
    let sensor = {
        let l = *index
            .get(sensor_link)
            .ok_or_else(|| RobotErrorKind::UnknownSensor(sensor_link.to_string()))?;
        let b = body_of[l];
        let b = merged_into[b].unwrap_or(b);
        let bi = new_index[b];
        (bi, bodies[bi].pose.inverse() * link_pose[l].unwrap())
    };
    Ok(RobotModel {
        name: urdf.name.clone(),
        bodies,
        junctions,
        sensor,
    })
}

fn kind_finite(k: &ShapeKind) -> bool {
    match *k {
        ShapeKind::Cylinder { radius, half_length } | ShapeKind::Capsule { radius, half_length } => {
            radius.is_finite() && half_length.is_finite()
        }
        ShapeKind::Box { half_extents } => half_extents.is_finite(),
        ShapeKind::Sphere { radius } => radius.is_finite(),
    }
}
