//! Every class of bad world file gives a clear error naming the file and the item.

mod common;

use bliss_planner::World;

const HEAD: &str = r#"name = "bad"
start = [0.0, 0.0]
goal = [10.0, 10.0]
bounds = { min = [-1.0, -1.0], max = [11.0, 11.0] }
"#;

fn error_of(body: &str) -> String {
    World::from_toml_str(&format!("{HEAD}{body}"), "bad.toml")
        .expect_err("must be rejected")
        .to_string()
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} should mention {p:?}");
    }
    assert!(msg.starts_with("bad.toml: "), "message names the file: {msg}");
}

#[test]
fn too_few_vertices() {
    let m = error_of("[[obstacles]]\nname = \"sliver\"\nvertices = [[1.0, 1.0], [2.0, 1.0]]\n");
    assert_mentions(&m, &["'sliver'", "at least 3 vertices", "got 2"]);
}

#[test]
fn non_convex_polygon() {
    let m = error_of(
        "[[obstacles]]\nname = \"arrow\"\nvertices = [[2.0, 2.0], [5.0, 2.0], [3.0, 3.0], [5.0, 5.0], [2.0, 5.0]]\n",
    );
    assert_mentions(&m, &["'arrow'", "not convex", "vertex 2"]);
}

#[test]
fn zero_area_polygon() {
    let m = error_of("[[obstacles]]\nvertices = [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]\n");
    assert_mentions(&m, &["'#0' (index 0)", "zero area"]);
}

#[test]
fn nan_and_infinite_numbers() {
    let m = error_of("[[obstacles]]\nname = \"n\"\nvertices = [[1.0, nan], [2.0, 1.0], [2.0, 2.0]]\n");
    assert_mentions(&m, &["'n'", "vertex 0", "finite"]);
    let m = World::from_toml_str(&HEAD.replace("goal = [10.0, 10.0]", "goal = [inf, 10.0]"), "bad.toml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["`goal`", "finite"]);
}

#[test]
fn start_inside_an_obstacle_and_inside_the_inflation() {
    let m =
        error_of("[[obstacles]]\nname = \"rock\"\nvertices = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]\n");
    assert_mentions(&m, &["start", "inside obstacle 'rock'"]);
    let m = error_of("[[obstacles]]\nname = \"near\"\nvertices = [[0.2, -1.0], [1.0, -1.0], [1.0, 1.0], [0.2, 1.0]]\n[planner]\ninflation = 0.3\n");
    assert_mentions(&m, &["start", "'near'", "inflation 0.3"]);
}

#[test]
fn goal_outside_the_bounds() {
    let m = World::from_toml_str(&HEAD.replace("goal = [10.0, 10.0]", "goal = [12.0, 10.0]"), "bad.toml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["goal", "outside the bounds"]);
}

#[test]
fn risk_outside_the_open_unit_interval() {
    for r in ["0.0", "1.0", "1.5", "-0.2"] {
        let m = error_of(&format!("[planner]\nrisk = {r}\n"));
        assert_mentions(&m, &["`risk`", "(0, 1)"]);
    }
}

#[test]
fn unknown_keys_anywhere() {
    let m = error_of("colour = \"red\"\n");
    assert_mentions(&m, &["unknown field `colour`"]);
    let m = error_of("[[obstacles]]\nvertices = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]\nheigth = 2.0\n");
    assert_mentions(&m, &["unknown field `heigth`"]);
    let m = error_of("[planner]\nrisk_tolerance = 0.1\n");
    assert_mentions(&m, &["unknown field `risk_tolerance`"]);
}

#[test]
fn malformed_toml_and_missing_fields() {
    let m = World::from_toml_str("name = \"x\"\nstart = [0.0, 0.0\n", "bad.toml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["malformed TOML"]);
    let m = World::from_toml_str("name = \"x\"\nstart = [0.0, 0.0]\n", "bad.toml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["missing field `goal`"]);
}

#[test]
fn empty_bounds_and_bad_height() {
    let m = World::from_toml_str(&HEAD.replace("max = [11.0, 11.0]", "max = [-2.0, 11.0]"), "bad.toml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["bounds are empty"]);
    let m = error_of("[[obstacles]]\nname = \"flat\"\nvertices = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]\nheight = 0.0\n");
    assert_mentions(&m, &["'flat'", "height"]);
}

#[test]
fn bad_terrain_and_gravity() {
    let m = error_of("[[terrain.patches]]\nname = \"bog\"\nvertices = [[2.0, 2.0], [5.0, 2.0], [3.0, 3.0], [5.0, 5.0], [2.0, 5.0]]\n");
    assert_mentions(&m, &["terrain patch", "'bog'", "not convex"]);
    let m = error_of(
        "[[terrain.patches]]\nname = \"bog\"\nvertices = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]\ntraction = -1.0\n",
    );
    assert_mentions(&m, &["'bog'", "traction -1", "(0, 2]"]);
    let m = error_of("[[terrain.patches]]\nvertices = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]\nfriction = 5.0\n");
    assert_mentions(&m, &["'#0'", "friction 5"]);
    let m = error_of("[terrain.heightfield]\nheights = [[0.0, 0.1], [0.2]]\n");
    assert_mentions(&m, &["terrain heightfield", "row 1 of heights has 1 values"]);
    let m = error_of("[terrain.heightfield]\namplitude = 0.1\nwavelength = 2.0\nresolution = 3.0\n");
    assert_mentions(&m, &["terrain heightfield", "resolution 3"]);
    let m = error_of("[terrain.heightfield]\namplitude = 0.1\nwavelength = 2.0\nroughness = 3.0\n");
    assert_mentions(&m, &["unknown field `roughness`"]);
    let m = error_of("gravity = -9.81\n");
    assert_mentions(&m, &["gravity -9.81"]);
}

#[test]
fn missing_file() {
    let m = World::load("no/such/world.toml").unwrap_err().to_string();
    assert!(m.starts_with("no/such/world.toml: cannot read file"), "{m}");
}

#[test]
fn shipped_worlds_all_load() {
    let mut n = 0;
    for entry in std::fs::read_dir(common::root().join("worlds")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            World::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(
        n >= 16,
        "standard, entrapped, narrow, ten random maps and three terrain worlds; found {n}"
    );
    let snow = World::load(common::root().join("worlds/snowfield.toml")).unwrap();
    assert_eq!(snow.terrain.patches.len(), 2);
    assert_eq!(
        snow.terrain
            .ground_at(bliss_planner::Vec2::new(6.5, 3.0), snow.ground_friction),
        (0.15, 0.8)
    );
    let enceladus = World::load(common::root().join("worlds/enceladus.toml")).unwrap();
    assert_eq!(enceladus.gravity, 0.113);
    let dunes = World::load(common::root().join("worlds/dunes.toml")).unwrap();
    let (low, high) = dunes
        .terrain
        .heightfield
        .as_ref()
        .unwrap()
        .range(dunes.bounds.lo(), dunes.bounds.hi());
    assert!((high.max(-low) - 0.06).abs() < 1e-9, "{low} .. {high}");
}

/// `robots/eels-snowfield.toml` is `robots/eels.toml` with another drift model (σ and the
/// odometry's slip model): every other parameter is the same, and its σ grows faster
/// (snow slips more than ice).
#[test]
fn the_snowfield_robot_differs_from_the_shipped_one_only_in_its_drift_model() {
    use bliss_sim::robot::Robot;
    let ice = Robot::load(common::root().join("robots/eels.toml")).unwrap();
    let snow = Robot::load(common::root().join("robots/eels-snowfield.toml")).unwrap();
    let (a, mut b) = (ice.params.clone(), snow.params.clone());
    assert!(
        b.planner.sigma_rate > 2.0 * a.planner.sigma_rate,
        "{:?} vs {:?}",
        b.planner,
        a.planner
    );
    b.planner = a.planner.clone();
    b.name = a.name.clone();
    // The slip model is calibrated on the ground too.
    b.odometry.speed_factor = a.odometry.speed_factor;
    b.odometry.load_slip = a.odometry.load_slip;
    b.odometry.curvature_slip = a.odometry.curvature_slip;
    b.odometry.crab = a.odometry.crab;
    // It has one drift model for every ground; eels.toml has a table by ground.
    assert!(b.ground_drift.is_none() && a.ground_drift.is_some());
    b.ground_drift = a.ground_drift.clone();
    assert_eq!(
        a, b,
        "eels-snowfield.toml must differ from eels.toml only in [planner], the slip model of [odometry], [ground_drift] and name"
    );
}
