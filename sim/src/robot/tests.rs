use std::path::Path;

use super::*;

fn robots_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots"))
}

#[test]
fn shipped_eels_loads_as_ten_segments_with_nine_universal_junctions() {
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let m = &robot.model;
    assert_eq!(m.bodies.len(), 10);
    assert_eq!(m.junctions.len(), 9);
    assert!(m.junctions.iter().all(|j| j.yaw.is_some() && j.pitch.is_some()));
    let s = robot.params.scale as f32;
    // 10 × 9.5 kg + 9 × 0.5 kg at full scale, × s³.
    assert!((m.total_mass() - 99.5 * s.powi(3)).abs() < 1e-3, "{}", m.total_mass());
    // 10 × 0.36 m cylinders and 9 × 0.08 m junction gaps at full scale.
    assert!((m.length() - 4.32 * s).abs() < 1e-3, "{}", m.length());
    assert!((m.body_radius() - 0.11 * s).abs() < 1e-5);
    // The junction frames agree: parent and child see the same point at zero angles.
    for j in &m.junctions {
        let a = m.bodies[j.parent].pose * j.frame_in_parent;
        let b = m.bodies[j.child].pose * j.frame_in_child;
        assert!((a.translation - b.translation).length() < 1e-5);
        assert!(a.rotation.angle_between(b.rotation) < 1e-4);
    }
    // The sensor sits on the head's front end, above its axis.
    assert_eq!(m.sensor.0, 0);
    assert!(m.sensor.1.translation.x > 0.0 && m.sensor.1.translation.z > 0.0);
}

/// A slip-law gain too stiff for the lightest segment at the time step is refused with
/// the numbers (the shipped robot's gains pass at dt = 0.01 and 0.02 s).
#[test]
fn a_drive_gain_too_stiff_for_the_time_step_is_refused() {
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let with = |gain: f64, dt: f64| {
        let mut params = robot.params.clone();
        params.drive.lateral_gain = gain;
        params.physics.dt = dt;
        Robot::from_params(params, robots_dir(), Path::new("test.toml"))
    };
    assert!(with(robot.params.drive.lateral_gain, 0.02).is_ok());
    let err = with(200.0, 0.01).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("drive.lateral_gain") && text.contains("too stiff"),
        "{text}"
    );
    assert!(with(200.0, 0.005).is_ok(), "a smaller dt takes the stiffer gain");
}

#[test]
fn planner_config_uses_the_robot() {
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let base = bliss_planner::PlannerConfig::default();
    let cfg = robot.planner_config(&base);
    assert_eq!(cfg.max_speed, robot.params.controller.cruise_speed);
    assert!((cfg.max_speed * cfg.step_time - base.max_speed * base.step_time).abs() < 1e-12);
    assert!(cfg.inflation > robot.body_radius());
    // The collision probability counts the body, not the tracking allowance.
    assert_eq!(cfg.collision_inflation, Some(robot.body_radius()));
    assert!((cfg.inflation - robot.body_radius() - robot.params.controller.tracking_margin).abs() < 1e-12);
    cfg.validate().unwrap();
}

const GOOD: &str = r#"<robot name="two">
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision></link>
  <link name="m"/>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="scan_sensor"/>
  <joint name="y" type="revolute"><parent link="a"/><child link="m"/><origin xyz="-0.15 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="p" type="revolute"><parent link="m"/><child link="b"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="s" type="fixed"><parent link="a"/><child link="scan_sensor"/></joint>
</robot>"#;

fn load(text: &str) -> Result<RobotModel, RobotErrorKind> {
    RobotModel::from_urdf_str(text, 1.0, "scan_sensor")
}

#[test]
fn minimal_two_body_snake_loads() {
    let m = load(GOOD).unwrap();
    assert_eq!(m.bodies.len(), 2);
    assert_eq!(m.junctions.len(), 1);
    assert_eq!(m.junctions[0].yaw.unwrap().name, "y");
    assert_eq!(m.junctions[0].pitch.unwrap().name, "p");
}

#[test]
fn unknown_parent_or_child_link() {
    let e = load(&GOOD.replace(r#"<parent link="m"/>"#, r#"<parent link="ghost"/>"#)).unwrap_err();
    assert!(
        matches!(&e, RobotErrorKind::UnknownLink { role: "parent", link, .. } if link == "ghost"),
        "{e}"
    );
    let e = load(&GOOD.replace(r#"<child link="b"/>"#, r#"<child link="nowhere"/>"#)).unwrap_err();
    assert!(matches!(&e, RobotErrorKind::UnknownLink { role: "child", .. }), "{e}");
}

#[test]
fn cycle_is_rejected() {
    // a -> m -> b, plus b -> a: every link is a child.
    let text = GOOD.replace(
        "</robot>",
        r#"<joint name="back" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
    );
    assert_eq!(load(&text).unwrap_err(), RobotErrorKind::Cycle);
}

#[test]
fn unsupported_joint_type() {
    let e = load(&GOOD.replace(r#"name="p" type="revolute""#, r#"name="p" type="prismatic""#)).unwrap_err();
    assert!(
        matches!(&e, RobotErrorKind::UnsupportedJoint { joint, kind } if joint == "p" && kind == "prismatic"),
        "{e}"
    );
    assert!(e.to_string().contains("supported: revolute, fixed"));
}

#[test]
fn link_without_mass() {
    let text = GOOD.replace(
        r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#,
        r#"<link name="b"/>"#,
    );
    assert_eq!(load(&text).unwrap_err(), RobotErrorKind::Massless { link: "b".into() });
}

#[test]
fn malformed_xml_and_missing_file() {
    assert!(matches!(
        load("<robot name='x'><link"),
        Err(RobotErrorKind::UrdfParse(_))
    ));
    let e = RobotModel::load(Path::new("/nonexistent/eels.urdf"), 1.0, "s").unwrap_err();
    assert!(matches!(e.kind, RobotErrorKind::Io(_)));
    assert!(
        e.to_string().starts_with("/nonexistent/eels.urdf: cannot read file"),
        "{e}"
    );
}

#[test]
fn other_structural_errors() {
    let e = load(&GOOD.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="1 0 0"/>"#)).unwrap_err();
    assert!(matches!(e, RobotErrorKind::BadJoint { .. }), "{e}");
    let e = load(&GOOD.replace(
        r#"effort="10" velocity="1"/></joint>
  <joint name="p""#,
        r#"effort="10" velocity="0"/></joint>
  <joint name="p""#,
    ))
    .unwrap_err();
    assert!(e.to_string().contains("velocity 0 must be > 0 rad/s"), "{e}");
    let e = load(&GOOD.replace(
        r#"lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="p""#,
        r#"lower="0.5" upper="-0.5" effort="10" velocity="1"/></joint>
  <joint name="p""#,
    ))
    .unwrap_err();
    assert!(e.to_string().contains("lower < upper"), "{e}");
    let e = RobotModel::from_urdf_str(GOOD, 1.0, "camera").unwrap_err();
    assert_eq!(e, RobotErrorKind::UnknownSensor("camera".into()));
    let e = load(&GOOD.replace(
        r#"<cylinder radius="0.05" length="0.2"/>"#,
        r#"<mesh filename="a.stl"/>"#,
    ))
    .unwrap_err();
    assert!(e.to_string().contains("mesh"), "{e}");
}

#[test]
fn bad_parameter_file() {
    let dir = std::env::temp_dir().join(format!("bliss-robot-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("r.toml");
    std::fs::write(&p, "scale = 0.5\nwheels = 4\n").unwrap();
    let e = Robot::load(&p).unwrap_err();
    assert!(
        matches!(e.kind, RobotErrorKind::Toml(_)) && e.to_string().contains("wheels"),
        "{e}"
    );
    std::fs::write(&p, "scale = -1\n").unwrap();
    let e = Robot::load(&p).unwrap_err();
    assert!(e.to_string().contains("scale"), "{e}");
    std::fs::write(&p, "urdf = \"missing.urdf\"\n").unwrap();
    let e = Robot::load(&p).unwrap_err();
    assert!(
        e.path.ends_with("missing.urdf") && matches!(e.kind, RobotErrorKind::Io(_)),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The robot built into the binary is robots/eels.toml with its URDF: same parameters,
/// same model (so results of either merge), and it needs no file.
#[test]
fn the_bundled_robot_is_the_default_robot_file() {
    let file = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let bundled = Robot::bundled().unwrap();
    assert_eq!(bundled.params, file.params);
    assert_eq!(format!("{:?}", bundled.model), format!("{:?}", file.model));
    assert_eq!(bundled.name, file.name);
    assert_eq!(bundled.source, std::path::Path::new(BUNDLED_ROBOT_SOURCE));
    assert_eq!(Robot::load_or_bundled(None).unwrap().params, file.params);
    let e = Robot::load_or_bundled(Some(std::path::Path::new("no/such/robot.toml"))).unwrap_err();
    assert!(e.to_string().contains("no/such/robot.toml"), "{e}");
}

/// Variants of the built-in robot (as `sim calibrate --ablation` and `sim
/// physics-convergence` make them) need no folder to read the URDF from.
#[test]
fn a_variant_of_the_built_in_robot_keeps_its_model() {
    let robot = Robot::bundled().unwrap();
    let mut params = robot.params.clone();
    params.odometry.gyro_bias = 0.0;
    params.physics.dt = 0.01;
    let variant = robot.with_params(params).unwrap();
    assert_eq!(variant.params.odometry.gyro_bias, 0.0);
    assert_eq!(variant.model.bodies.len(), robot.model.bodies.len());
    assert_eq!(variant.source, robot.source);
    // Still validated.
    let mut bad = robot.params.clone();
    bad.drive.efficiency = 2.0;
    let e = robot.with_params(bad).unwrap_err().to_string();
    assert!(e.contains("drive.efficiency"), "{e}");
    // Another URDF is read from beside the parameter file, which the built-in robot has not.
    let mut other = robot.params.clone();
    other.urdf = "elsewhere.urdf".into();
    assert!(robot.with_params(other).is_err());
}

/// robots/README.md states the efficiency spread and the random ground the code uses (it
/// once said ±5 % where the code drew 1 %).
#[test]
fn the_robot_readme_states_the_spreads_the_code_draws() {
    let readme = std::fs::read_to_string(robots_dir().join("README.md")).unwrap();
    let p = RobotParams::default();
    let spread = format!("±{} % efficiency spread", p.drive.efficiency_spread * 100.0);
    assert!(readme.contains(&spread), "robots/README.md should say `{spread}`");
    let ground = bliss_planner::terrain::RandomGround::default();
    for row in [
        format!(
            "| ground traction field | {} % (1σ), correlation length {} m",
            ground.traction_spread * 100.0,
            ground.correlation_length
        ),
        format!(
            "| ground friction field | {} % (1σ), correlation length {} m",
            ground.friction_spread * 100.0,
            ground.correlation_length
        ),
        format!(
            "| efficiency factor | {} % (1σ, per episode)",
            p.drive.efficiency_spread * 100.0
        ),
    ] {
        assert!(readme.contains(&row), "robots/README.md should have `{row}`");
    }
}

/// A robot with a `[ground_drift]` table plans the snowfield with σ by ground (each
/// patch's interpolated rate, the MILP at the largest) and drives each patch with its slip
/// model; on ground of its own calibration it plans and drives as without the table.
#[test]
fn a_ground_table_reaches_the_planner_and_the_odometry() {
    use crate::robot::ground_drift::{GroundCalibration, GroundDrift};
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let own = &robot.params.odometry;
    let entry = |speed_factor: f64, sigma_rate: f64, sigma_start: f64| GroundCalibration {
        speed_factor,
        load_slip: own.load_slip,
        curvature_slip: own.curvature_slip,
        crab: own.crab,
        sigma_rate,
        sigma_start,
        lag: 0.0,
    };
    // Friction 0.1 / 0.5 × traction 0.8 / 1.0 at Earth's gravity; the (0.1, 1.0) entry is
    // the robot's own.
    let mut params = robot.params.clone();
    params.ground_drift = Some(GroundDrift {
        frictions: vec![0.1, 0.5],
        tractions: vec![0.8, 1.0],
        gravities: vec![9.81],
        grounds: vec![
            entry(0.7, 0.012, 0.2),
            entry(own.speed_factor, robot.params.planner.sigma_rate, 0.0),
            entry(0.75, 0.010, 0.0),
            entry(0.85, 0.004, 0.1),
        ],
    });
    let with_table = robot.with_params(params).unwrap();
    let world = |name: &str| {
        let (_, text) = crate::worlds::bundled_world_text(name).unwrap();
        bliss_planner::World::from_toml_str(text, name).unwrap()
    };
    let snowfield = world("snowfield");
    let cfg = with_table.planner_config_for(&snowfield);
    let rates = cfg.ground_rates.clone().expect("patches of other rates");
    // Base: ice (0.1, traction 1) = the robot's own; soft snow (0.15, 0.8): an eighth of the
    // way from (0.1, 0.8) to (0.5, 0.8); regolith (0.5, 1.2): clamped to (0.5, 1.0).
    assert_eq!(rates.base, robot.params.planner.sigma_rate);
    assert!((rates.patches[0] - (0.012 + 0.125 * (0.010 - 0.012))).abs() < 1e-12, "{rates:?}");
    assert!((rates.patches[1] - 0.004).abs() < 1e-12, "{rates:?}");
    assert_eq!(cfg.uncertainty.sigma_rate, rates.largest());
    // σ_start: the largest of the grounds' (soft snow's 0.2 + 0.125·(0 − 0.2), regolith's 0.1).
    assert!((cfg.uncertainty.sigma_start - 0.175).abs() < 1e-12, "{}", cfg.uncertainty.sigma_start);
    snowfield.with_planner(cfg).unwrap();
    let odometry = with_table.odometry_by_ground(&snowfield);
    assert_eq!(odometry.len(), 3);
    assert_eq!(odometry[0], *own);
    assert!((odometry[1].speed_factor - (0.7 + 0.125 * 0.05)).abs() < 1e-12);
    // The robot's own ground: the same planner settings as without the table.
    let standard = world("standard");
    assert_eq!(with_table.planner_config_for(&standard), robot.planner_config_for(&standard));
    assert_eq!(with_table.odometry_by_ground(&standard), vec![own.clone()]);
}

/// Where the table's slip leaves the drive short of the cruise speed, plans go at 90 % of
/// the top speed the odometry believes there, a step still covering the same distance.
#[test]
fn a_ground_too_slippery_for_the_cruise_speed_slows_the_plans() {
    use crate::robot::ground_drift::{GroundCalibration, GroundDrift};
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let mut params = robot.params.clone();
    // One ground, not the robot's own (whose entry is always its own [odometry]): the
    // standard map's ice clamps to it.
    params.ground_drift = Some(GroundDrift {
        frictions: vec![0.2],
        tractions: vec![1.0],
        gravities: vec![9.81],
        grounds: vec![GroundCalibration {
            speed_factor: 0.5,
            load_slip: 0.0,
            curvature_slip: 0.0,
            crab: 0.0,
            sigma_rate: 0.006,
            sigma_start: 0.0,
            lag: 0.0,
        }],
    });
    let slippery = robot.with_params(params).unwrap();
    let (_, text) = crate::worlds::bundled_world_text("standard").unwrap();
    let world = bliss_planner::World::from_toml_str(text, "standard").unwrap();
    let (fast, slow) = (robot.planner_config_for(&world), slippery.planner_config_for(&world));
    let d = &robot.params.drive;
    let top = 0.5 * d.max_screw_rate * d.lead / std::f64::consts::TAU * d.efficiency;
    assert!((slow.max_speed - 0.9 * top).abs() < 1e-12, "{} vs {}", slow.max_speed, 0.9 * top);
    assert!(slow.max_speed < fast.max_speed);
    assert!((slow.max_speed * slow.step_time - fast.max_speed * fast.step_time).abs() < 1e-12);
    assert_eq!(slow.uncertainty.sigma_rate, 0.006);
    assert!(slow.ground_rates.is_none(), "one ground, one rate: the plain model");
}

/// The table's entry for the robot's own ground is the robot's own `[odometry]` and
/// `[planner]`: a robot file whose own slip model is changed (recalibrated, or mis-set)
/// drives its own ground with it, table or not.
#[test]
fn the_own_ground_entry_follows_the_robot_files_own_model() {
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    assert!(robot.params.ground_drift.is_some());
    let mut params = robot.params.clone();
    params.odometry.speed_factor = 0.7;
    params.planner.sigma_rate = 0.009;
    let changed = robot.with_params(params).unwrap();
    let (_, text) = crate::worlds::bundled_world_text("standard").unwrap();
    let world = bliss_planner::World::from_toml_str(text, "standard").unwrap();
    assert_eq!(changed.odometry_by_ground(&world)[0].speed_factor, 0.7);
    assert_eq!(changed.planner_config_for(&world).uncertainty.sigma_rate, 0.009);
}

/// A `[planner.path_frame]` table reaches the planner with the robot's σ_rate as its
/// reference (and replaces a world's own); a bad table is the robot file's error.
#[test]
fn the_path_frame_table_reaches_the_planner_and_bad_ones_are_refused() {
    let robot = Robot::load(robots_dir().join("eels.toml")).unwrap();
    let mut params = robot.params.clone();
    params.planner.path_frame = Some(params::PathFrameTable {
        times: vec![0.0, 10.0, 20.0],
        along: vec![0.02, 0.06, 0.1],
        cross: vec![0.02, 0.03, 0.06],
    });
    let shaped = robot.with_params(params.clone()).unwrap();
    let cfg = shaped.planner_config(&bliss_planner::PlannerConfig::default());
    let frame = cfg.path_frame.expect("the robot's table");
    assert_eq!(frame.cross, vec![0.02, 0.03, 0.06]);
    assert_eq!(frame.reference_rate, params.planner.sigma_rate);
    let mut plain = params.clone();
    plain.planner.path_frame = None;
    let mut world_cfg = bliss_planner::PlannerConfig::default();
    world_cfg.path_frame = Some(frame.clone());
    assert!(robot.with_params(plain).unwrap().planner_config(&world_cfg).path_frame.is_none());
    params.planner.path_frame.as_mut().unwrap().cross[2] = 0.01;
    let e = robot.with_params(params).unwrap_err().to_string();
    assert!(e.contains("planner.path_frame") && e.contains("non-decreasing"), "{e}");
}
