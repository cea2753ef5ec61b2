//! MCAP episode logs that Foxglove opens: JSON messages on channels with Foxglove's
//! schemas. Topics (frame `world`, z up, SI units):
//!
//! | topic          | schema                   | content                                        |
//! |----------------|--------------------------|------------------------------------------------|
//! | `/tf`          | foxglove.FrameTransforms | true pose of every link (`world` → link)       |
//! | `/robot`       | foxglove.SceneUpdate     | the links as cylinders at their true poses      |
//! | `/estimate`    | foxglove.PoseInFrame     | odometry's estimate of the head                 |
//! | `/truth`       | foxglove.PoseInFrame     | true pose of the head                           |
//! | `/drift`       | bliss.Drift              | estimate − truth, m, and sensor height         |
//! | `/world`       | foxglove.SceneUpdate     | obstacles (extruded), the ground mesh (uneven ground), terrain patches, bounds, start, goal |
//! | `/plan`        | foxglove.SceneUpdate     | current plan: waypoints and 1σ circles (tube)   |
//! | `/scans`       | foxglove.SceneUpdate     | scan fixes (measured and true position)         |
//! | `/collisions`  | foxglove.SceneUpdate     | a red sphere at every contact point             |
//! | `/log`         | foxglove.Log             | scans, collisions and plans as text             |

pub mod foxglove;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use bliss_planner::{Plan, Step, Vec2, World};
use rapier3d::prelude::Pose;
use serde_json::{json, Value};

use self::foxglove as fx;
use crate::plants::Collision;
use crate::robot::{Robot, ShapeKind};

/// Why a log could not be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("MCAP log {path}: {message}")]
pub struct LogError {
    pub path: String,
    pub message: String,
}

/// Topic names, in channel order.
pub const TOPICS: [(&str, &str); 10] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/robot", "foxglove.SceneUpdate"),
    ("/estimate", "foxglove.PoseInFrame"),
    ("/truth", "foxglove.PoseInFrame"),
    ("/drift", "bliss.Drift"),
    ("/world", "foxglove.SceneUpdate"),
    ("/plan", "foxglove.SceneUpdate"),
    ("/scans", "foxglove.SceneUpdate"),
    ("/collisions", "foxglove.SceneUpdate"),
    ("/log", "foxglove.Log"),
];

/// An open MCAP log.
pub struct McapLog {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    error: Option<String>,
    counts: BTreeMap<&'static str, u64>,
    scans: Vec<Value>,
    collisions: Vec<Value>,
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub path: PathBuf,
    /// Messages per topic.
    pub counts: BTreeMap<&'static str, u64>,
}

fn schema_for(name: &str) -> String {
    match name {
        "foxglove.FrameTransforms" => fx::frame_transforms_schema(),
        "foxglove.SceneUpdate" => fx::scene_update_schema(),
        "foxglove.PoseInFrame" => fx::pose_in_frame_schema(),
        "foxglove.Log" => fx::log_schema(),
        "bliss.Drift" => fx::drift_schema(),
        other => unreachable!("no schema for {other}"),
    }
}

/// Colour of ground with screw traction `traction` (blue: slippery, brown: grippy).
fn traction_colour(traction: f64) -> (f64, f64, f64) {
    let grip = (traction / 2.0).clamp(0.0, 1.0);
    (0.3 + 0.4 * grip, 0.5, 0.9 - 0.6 * grip)
}

/// Vertices along each side of the ground mesh, at most.
const GROUND_MESH_SIDE: usize = 120;

/// The heightfield over the map bounds as an indexed triangle list: grey by height (dark
/// low, light high), tinted by the patch under each vertex.
fn ground_mesh(world: &World, field: &bliss_planner::heightfield::Heightfield) -> Value {
    let (lo, hi) = (world.bounds.lo(), world.bounds.hi());
    let spacing = field
        .resolution
        .max((hi.x - lo.x).max(hi.y - lo.y) / (GROUND_MESH_SIDE - 1) as f64);
    let columns = (((hi.x - lo.x) / spacing).ceil() as usize).max(1) + 1;
    let rows = (((hi.y - lo.y) / spacing).ceil() as usize).max(1) + 1;
    let (dx, dy) = ((hi.x - lo.x) / (columns - 1) as f64, (hi.y - lo.y) / (rows - 1) as f64);
    let at = |r: usize, c: usize| Vec2::new(lo.x + c as f64 * dx, lo.y + r as f64 * dy);
    let (low, high) = field.range(lo, hi);
    let span = (high - low).max(1e-9);
    let mut points = Vec::with_capacity(rows * columns);
    let mut colors = Vec::with_capacity(rows * columns);
    for r in 0..rows {
        for c in 0..columns {
            let p = at(r, c);
            let h = field.height_at(p);
            points.push(fx::vec3(p.x, p.y, h));
            let shade = 0.35 + 0.45 * (h - low) / span;
            let (red, green, blue) = match world.terrain.patch_at(p) {
                Some(patch) => {
                    let (r, g, b) = traction_colour(patch.traction);
                    (0.5 * (shade + r), 0.5 * (shade + g), 0.5 * (shade + b))
                }
                None => (shade, shade, shade + 0.05),
            };
            colors.push(fx::color(red, green, blue, 1.0));
        }
    }
    let mut indices = Vec::with_capacity((rows - 1) * (columns - 1) * 6);
    for r in 0..rows - 1 {
        for c in 0..columns - 1 {
            let (a, b) = (r * columns + c, r * columns + c + 1);
            let (d, e) = (a + columns, b + columns);
            indices.extend([a, b, e, a, e, d]);
        }
    }
    let triangles = json!({
        "pose": fx::pose(fx::vec3(0.0, 0.0, 0.0), fx::quat(0.0, 0.0, 0.0, 1.0)),
        "points": points, "color": fx::color(0.6, 0.6, 0.65, 1.0), "colors": colors, "indices": indices
    });
    fx::entity(0.0, "terrain/ground", &[("triangles", vec![triangles])])
}

fn p3(v: rapier3d::prelude::Vector) -> Value {
    fx::vec3(v.x as f64, v.y as f64, v.z as f64)
}

fn pose_json(p: &Pose) -> Value {
    let q = p.rotation;
    fx::pose(
        p3(p.translation),
        fx::quat(q.x as f64, q.y as f64, q.z as f64, q.w as f64),
    )
}

impl McapLog {
    /// Creates the file (and its directory) and registers every channel.
    pub fn create(path: impl AsRef<Path>) -> Result<McapLog, LogError> {
        let path = path.as_ref().to_path_buf();
        let err = |m: String| LogError {
            path: path.display().to_string(),
            message: m,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let file = File::create(&path).map_err(|e| err(e.to_string()))?;
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("bliss ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| err(e.to_string()))?;
        let mut schemas = BTreeMap::new();
        let mut channels = BTreeMap::new();
        for (topic, schema) in TOPICS {
            let sid = match schemas.get(schema) {
                Some(&id) => id,
                None => {
                    let id = writer
                        .add_schema(schema, "jsonschema", schema_for(schema).as_bytes())
                        .map_err(|e| err(e.to_string()))?;
                    schemas.insert(schema, id);
                    id
                }
            };
            let cid = writer
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(|e| err(e.to_string()))?;
            channels.insert(topic, cid);
        }
        Ok(McapLog {
            path,
            writer: Some(writer),
            channels,
            sequence: 0,
            error: None,
            counts: BTreeMap::new(),
            scans: Vec::new(),
            collisions: Vec::new(),
        })
    }

    fn write(&mut self, topic: &'static str, t: f64, msg: &Value) {
        let Some(w) = self.writer.as_mut() else { return };
        if self.error.is_some() {
            return;
        }
        let ns = (t.max(0.0) * 1e9).round() as u64;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        match w.write_to_known_channel(&header, msg.to_string().as_bytes()) {
            Ok(()) => *self.counts.entry(topic).or_default() += 1,
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// The world: obstacles as extruded prisms, the bounds, start and goal.
    pub fn world(&mut self, world: &World, seed: u64) {
        let mut entities = Vec::new();
        for o in &world.obstacles {
            let v = o.polygon.vertices();
            // On uneven ground from the lowest ground under it to its height above the highest.
            let (z0, high) = world.terrain.height_range_under(v);
            let h = high + o.height;
            let n = v.len();
            let mut tris = Vec::new();
            let mut push = |a: Value, b: Value, c: Value| tris.extend([a, b, c]);
            for i in 1..n - 1 {
                push(
                    fx::vec3(v[0].x, v[0].y, h),
                    fx::vec3(v[i].x, v[i].y, h),
                    fx::vec3(v[i + 1].x, v[i + 1].y, h),
                );
            }
            for i in 0..n {
                let (a, b) = (v[i], v[(i + 1) % n]);
                push(fx::vec3(a.x, a.y, z0), fx::vec3(b.x, b.y, z0), fx::vec3(b.x, b.y, h));
                push(fx::vec3(a.x, a.y, z0), fx::vec3(b.x, b.y, h), fx::vec3(a.x, a.y, h));
            }
            let triangles = json!({
                "pose": fx::pose(fx::vec3(0.0, 0.0, 0.0), fx::quat(0.0, 0.0, 0.0, 1.0)),
                "points": tris, "color": fx::color(0.45, 0.45, 0.5, 0.9), "colors": [], "indices": []
            });
            let centre = v.iter().fold(Vec2::ZERO, |a, &b| a + b) * (1.0 / n as f64);
            let text = json!({
                "pose": fx::pose(fx::vec3(centre.x, centre.y, h + 0.2), fx::quat(0.0, 0.0, 0.0, 1.0)),
                "billboard": true, "font_size": 14.0, "scale_invariant": true, "color": fx::color(1.0, 1.0, 1.0, 1.0), "text": o.name
            });
            entities.push(fx::entity(
                0.0,
                &format!("obstacle/{}", o.name),
                &[("triangles", vec![triangles]), ("texts", vec![text])],
            ));
        }
        // Uneven ground: a mesh over the map bounds, shaded by height and tinted by the
        // patch under each vertex.
        if let Some(field) = &world.terrain.heightfield {
            entities.push(ground_mesh(world, field));
        }
        // Terrain patches: flat polygons 1 mm above the ground (on uneven ground, the mesh
        // shows them), coloured by traction (blue: slippery, brown: grippy), with their
        // name and numbers.
        let flat = world.terrain.heightfield.is_none();
        for p in &world.terrain.patches {
            let v = p.polygon.vertices();
            let mut tris = Vec::new();
            for i in 1..v.len() - 1 {
                tris.extend([v[0], v[i], v[i + 1]].map(|q| fx::vec3(q.x, q.y, 0.001)));
            }
            let (r, g, b) = traction_colour(p.traction);
            let triangles = json!({
                "pose": fx::pose(fx::vec3(0.0, 0.0, 0.0), fx::quat(0.0, 0.0, 0.0, 1.0)),
                "points": if flat { tris } else { Vec::new() }, "color": fx::color(r, g, b, 0.35), "colors": [], "indices": []
            });
            let centre = v.iter().fold(Vec2::ZERO, |a, &b| a + b) * (1.0 / v.len() as f64);
            let text = json!({
                "pose": fx::pose(fx::vec3(centre.x, centre.y, world.terrain.height_at(centre) + 0.1), fx::quat(0.0, 0.0, 0.0, 1.0)),
                "billboard": true, "font_size": 12.0, "scale_invariant": true, "color": fx::color(1.0, 1.0, 1.0, 1.0),
                "text": format!("{} (friction {}, traction {})", p.name, p.friction, p.traction)
            });
            entities.push(fx::entity(
                0.0,
                &format!("terrain/{}", p.name),
                &[("triangles", vec![triangles]), ("texts", vec![text])],
            ));
        }
        let (lo, hi) = (world.bounds.lo(), world.bounds.hi());
        let corners = vec![
            fx::vec3(lo.x, lo.y, 0.0),
            fx::vec3(hi.x, lo.y, 0.0),
            fx::vec3(hi.x, hi.y, 0.0),
            fx::vec3(lo.x, hi.y, 0.0),
        ];
        entities.push(fx::entity(
            0.0,
            "bounds",
            &[(
                "lines",
                vec![fx::line(fx::LINE_LOOP, corners, 0.03, fx::color(0.8, 0.8, 0.8, 1.0))],
            )],
        ));
        let marker = |p: Vec2, c: Value| json!({"pose": fx::pose(fx::vec3(p.x, p.y, 0.05), fx::quat(0.0, 0.0, 0.0, 1.0)), "size": fx::vec3(0.3, 0.3, 0.1), "color": c});
        entities.push(fx::entity(
            0.0,
            "start",
            &[("spheres", vec![marker(world.start, fx::color(0.2, 0.6, 1.0, 1.0))])],
        ));
        entities.push(fx::entity(
            0.0,
            "goal",
            &[("spheres", vec![marker(world.goal, fx::color(0.2, 1.0, 0.3, 1.0))])],
        ));
        self.write("/world", 0.0, &json!({"deletions": [], "entities": entities}));
        self.write(
            "/log",
            0.0,
            &fx::log(0.0, fx::INFO, "episode", format!("world '{}', seed {seed}", world.name)),
        );
    }

    /// True poses of the links: transforms and cylinders.
    pub fn robot(&mut self, t: f64, robot: &Robot, names: &[String], poses: &[Pose]) {
        let transforms: Vec<Value> = names
            .iter()
            .zip(poses)
            .map(|(n, p)| {
                let q = p.rotation;
                json!({
                    "timestamp": fx::time(t), "parent_frame_id": "world", "child_frame_id": n,
                    "translation": p3(p.translation),
                    "rotation": fx::quat(q.x as f64, q.y as f64, q.z as f64, q.w as f64)
                })
            })
            .collect();
        self.write("/tf", t, &json!({"transforms": transforms}));
        let mut cylinders = Vec::new();
        let mut spheres = Vec::new();
        let mut cubes = Vec::new();
        for (b, p) in robot.model.bodies.iter().zip(poses) {
            for s in &b.shapes {
                let at = *p * s.origin;
                let c = fx::color(0.95, 0.6, 0.1, 1.0);
                match s.kind {
                    ShapeKind::Cylinder { radius, half_length } | ShapeKind::Capsule { radius, half_length } => {
                        let d = 2.0 * radius as f64;
                        cylinders.push(json!({"pose": pose_json(&at), "size": fx::vec3(d, d, 2.0 * half_length as f64), "bottom_scale": 1.0, "top_scale": 1.0, "color": c}));
                    }
                    ShapeKind::Box { half_extents } => {
                        cubes.push(json!({"pose": pose_json(&at), "size": p3(half_extents * 2.0), "color": c}));
                    }
                    ShapeKind::Sphere { radius } => {
                        let d = 2.0 * radius as f64;
                        spheres.push(json!({"pose": pose_json(&at), "size": fx::vec3(d, d, d), "color": c}));
                    }
                }
            }
        }
        let e = fx::entity(
            t,
            "robot",
            &[("cylinders", cylinders), ("spheres", spheres), ("cubes", cubes)],
        );
        self.write("/robot", t, &json!({"deletions": [], "entities": [e]}));
    }

    /// The estimate and the truth of the head, and their difference.
    pub fn estimate(&mut self, t: f64, estimate: Vec2, heading: f64, truth: Vec2, sensor_height: f64) {
        let msg = |p: Vec2, h: f64| json!({"timestamp": fx::time(t), "frame_id": "world", "pose": fx::pose(fx::vec3(p.x, p.y, 0.0), fx::yaw_quat(h))});
        self.write("/estimate", t, &msg(estimate, heading));
        self.write("/truth", t, &msg(truth, 0.0));
        let e = estimate - truth;
        self.write(
            "/drift",
            t,
            &json!({"timestamp": fx::time(t), "error": e.norm(), "error_x": e.x, "error_y": e.y, "sensor_height": sensor_height}),
        );
    }

    /// A new plan: its waypoints and the 1σ tube around them.
    pub fn plan(&mut self, t: f64, plan: &Plan, world: &World) {
        let mut points = vec![fx::vec3(plan.start.position.x, plan.start.position.y, 0.02)];
        let mut circles = Vec::new();
        let sigma0 = world.planner.uncertainty.sigma(plan.start.time_since_scan);
        let mut push_circle = |p: Vec2, s: f64| {
            let ring: Vec<Value> = (0..24)
                .map(|k| {
                    let a = k as f64 / 24.0 * std::f64::consts::TAU;
                    fx::vec3(p.x + s * a.cos(), p.y + s * a.sin(), 0.02)
                })
                .collect();
            circles.push(fx::line(fx::LINE_LOOP, ring, 0.01, fx::color(0.3, 0.7, 1.0, 0.6)));
        };
        push_circle(plan.start.position, sigma0);
        let mut scans = 0;
        for s in &plan.steps {
            match *s {
                Step::Move { to, sigma } => {
                    points.push(fx::vec3(to.x, to.y, 0.02));
                    push_circle(to, sigma);
                }
                Step::Scan => scans += 1,
            }
        }
        let mut lines = vec![fx::line(fx::LINE_STRIP, points, 0.04, fx::color(0.2, 0.5, 1.0, 1.0))];
        lines.extend(circles);
        let e = fx::entity(t, "plan", &[("lines", lines)]);
        self.write("/plan", t, &json!({"deletions": [], "entities": [e]}));
        self.write(
            "/log",
            t,
            &fx::log(
                t,
                fx::INFO,
                "planner",
                format!(
                    "new plan: {} moves, {} scans, objective {:.1} s",
                    plan.moves(),
                    scans,
                    plan.objective
                ),
            ),
        );
    }

    /// A scan fix.
    pub fn scan(&mut self, t: f64, measured: Vec2, truth: Vec2) {
        let sphere = |p: Vec2, c: Value| json!({"pose": fx::pose(fx::vec3(p.x, p.y, 0.1), fx::quat(0.0, 0.0, 0.0, 1.0)), "size": fx::vec3(0.12, 0.12, 0.12), "color": c});
        self.scans.push(sphere(measured, fx::color(0.2, 1.0, 1.0, 1.0)));
        self.scans.push(sphere(truth, fx::color(1.0, 1.0, 1.0, 0.8)));
        let e = fx::entity(t, "scans", &[("spheres", self.scans.clone())]);
        self.write("/scans", t, &json!({"deletions": [], "entities": [e]}));
        self.write(
            "/log",
            t,
            &fx::log(
                t,
                fx::INFO,
                "scan",
                format!(
                    "scan fix ({:.3}, {:.3}); truth ({:.3}, {:.3}); error {:.3} m",
                    measured.x,
                    measured.y,
                    truth.x,
                    truth.y,
                    (measured - truth).norm()
                ),
            ),
        );
    }

    /// A body–obstacle contact.
    pub fn collision(&mut self, c: &Collision) {
        self.collisions.push(json!({
            "pose": fx::pose(fx::vec3(c.point.x, c.point.y, 0.1), fx::quat(0.0, 0.0, 0.0, 1.0)),
            "size": fx::vec3(0.15, 0.15, 0.15), "color": fx::color(1.0, 0.1, 0.1, 1.0)
        }));
        let e = fx::entity(c.time, "collisions", &[("spheres", self.collisions.clone())]);
        self.write("/collisions", c.time, &json!({"deletions": [], "entities": [e]}));
        self.write(
            "/log",
            c.time,
            &fx::log(
                c.time,
                fx::WARNING,
                "collision",
                format!(
                    "{} touched '{}' at ({:.3}, {:.3})",
                    c.link, c.obstacle, c.point.x, c.point.y
                ),
            ),
        );
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        let err = |m: String, p: &Path| LogError {
            path: p.display().to_string(),
            message: m,
        };
        if let Some(e) = self.error.take() {
            return Err(err(e, &self.path));
        }
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| err(e.to_string(), &self.path))?;
        }
        Ok(LogSummary {
            path: self.path.clone(),
            counts: self.counts.clone(),
        })
    }
}
