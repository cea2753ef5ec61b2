//! The world: map bounds, start, goal, convex obstacles, and planner settings, loaded from
//! TOML and validated.
//!
//! Frame: x east, y north, z up, metres. Obstacles are convex polygons in the ground plane
//! extruded to `height`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{PlannerConfig, RiskMeasure, RiskSemantics};
use crate::error::{WorldError, WorldErrorKind};
use crate::geometry::{ConvexPolygon, Vec2};
use crate::terrain::{Terrain, TerrainSpec};

/// Default obstacle height, m.
pub const DEFAULT_OBSTACLE_HEIGHT: f64 = 1.0;

/// Default Coulomb friction coefficient of the ground (ice), dimensionless. Used by the
/// full-body plant; the point mass and the planners ignore it.
pub const DEFAULT_GROUND_FRICTION: f64 = 0.1;
/// Gravity when a world file gives none, m/s² (Earth).
pub const DEFAULT_GRAVITY: f64 = 9.81;

/// Axis-aligned map bounds; the robot's mean must stay inside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl Bounds {
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min[0] && p.x <= self.max[0] && p.y >= self.min[1] && p.y <= self.max[1]
    }
    /// The corners (min, max) of the smallest box holding the bounds and `p`.
    pub fn grown_to(&self, p: Vec2) -> (Vec2, Vec2) {
        (
            Vec2::new(self.min[0].min(p.x), self.min[1].min(p.y)),
            Vec2::new(self.max[0].max(p.x), self.max[1].max(p.y)),
        )
    }
    pub fn lo(&self) -> Vec2 {
        self.min.into()
    }
    pub fn hi(&self) -> Vec2 {
        self.max.into()
    }
}

/// One obstacle as written in a world file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Name used in messages and logs. Default: `#<index>`.
    #[serde(default)]
    pub name: Option<String>,
    /// Convex polygon vertices, either orientation, m.
    pub vertices: Vec<[f64; 2]>,
    /// Extrusion height, m. Default 1.0.
    #[serde(default)]
    pub height: Option<f64>,
}

/// A world file as written (before validation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    pub name: String,
    /// Free text, e.g. how the map was built.
    #[serde(default)]
    pub description: Option<String>,
    pub start: [f64; 2],
    pub goal: [f64; 2],
    pub bounds: Bounds,
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Coulomb friction coefficient between robot and ground. Default 0.1 (ice).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_friction: Option<f64>,
    /// Gravitational acceleration, m/s², pointing along −z. Default 9.81 (Earth);
    /// Enceladus, EELS's target, has 0.113. The planner ignores it; the full body feels it
    /// (its weight presses the screws into the ground, so traction scales with it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<f64>,
    /// Ground patches with their own friction and screw traction (`terrain`). Default none.
    #[serde(default, skip_serializing_if = "is_flat")]
    pub terrain: TerrainSpec,
    #[serde(default, skip_serializing_if = "is_default")]
    pub planner: PlannerConfig,
}

fn is_flat(t: &TerrainSpec) -> bool {
    t.patches.is_empty() && t.slope.is_none()
}

fn is_default(c: &PlannerConfig) -> bool {
    *c == PlannerConfig::default()
}

/// A validated obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub name: String,
    pub polygon: ConvexPolygon,
    pub height: f64,
}

/// A validated world: every obstacle convex, start and goal free and inside the bounds,
/// planner settings in range.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    pub name: String,
    pub start: Vec2,
    pub goal: Vec2,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
    /// Coulomb friction coefficient of the ground.
    pub ground_friction: f64,
    /// Gravitational acceleration (along −z), m/s².
    pub gravity: f64,
    /// Ground patches (none: the whole ground is `ground_friction` ice).
    pub terrain: Terrain,
    pub planner: PlannerConfig,
    spec: WorldSpec,
}

impl World {
    /// Reads and validates a world file.
    pub fn load(path: impl AsRef<Path>) -> Result<World, WorldError> {
        let path = path.as_ref();
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| WorldError {
            source_name: source_name.clone(),
            kind: WorldErrorKind::Io(e.to_string()),
        })?;
        Self::from_toml_str(&text, &source_name)
    }

    /// Parses and validates world TOML; `source_name` labels error messages.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<World, WorldError> {
        let spec: WorldSpec = toml::from_str(text).map_err(|e| WorldError {
            source_name: source_name.to_string(),
            kind: WorldErrorKind::Parse(e.to_string().trim_end().to_string()),
        })?;
        Self::from_spec(spec, source_name)
    }

    /// Validates a spec.
    pub fn from_spec(spec: WorldSpec, source_name: &str) -> Result<World, WorldError> {
        let err = |kind| WorldError {
            source_name: source_name.to_string(),
            kind,
        };
        let finite = |field: String, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(err(WorldErrorKind::NonFinite { field }))
            }
        };
        finite("start".into(), &spec.start)?;
        finite("goal".into(), &spec.goal)?;
        finite("bounds.min".into(), &spec.bounds.min)?;
        finite("bounds.max".into(), &spec.bounds.max)?;
        let b = spec.bounds;
        if !(b.min[0] < b.max[0] && b.min[1] < b.max[1]) {
            return Err(err(WorldErrorKind::EmptyBounds { min: b.min, max: b.max }));
        }
        spec.planner.validate().map_err(|e| err(e.into()))?;
        let ground_friction = spec.ground_friction.unwrap_or(DEFAULT_GROUND_FRICTION);
        if !(ground_friction.is_finite() && (0.0..=2.0).contains(&ground_friction)) {
            return Err(err(WorldErrorKind::GroundFriction(ground_friction)));
        }
        let gravity = spec.gravity.unwrap_or(DEFAULT_GRAVITY);
        if !(gravity.is_finite() && gravity > 0.0 && gravity <= 100.0) {
            return Err(err(WorldErrorKind::Gravity(gravity)));
        }
        let terrain = Terrain::from_spec(&spec.terrain, ground_friction, b.min.into(), b.max.into()).map_err(err)?;
        if let Some(g) = &spec.planner.ground_rates {
            if g.patches.len() != terrain.patches.len() {
                return Err(err(WorldErrorKind::Config(crate::error::ConfigError::Inconsistent(format!(
                    "planner.ground_rates has {} patch rates for {} terrain patches",
                    g.patches.len(),
                    terrain.patches.len()
                )))));
            }
        }

        let mut obstacles = Vec::with_capacity(spec.obstacles.len());
        for (i, o) in spec.obstacles.iter().enumerate() {
            let name = o.name.clone().unwrap_or_else(|| format!("#{i}"));
            let label = format!("'{name}' (index {i})");
            let vertices: Vec<Vec2> = o.vertices.iter().map(|&v| v.into()).collect();
            let polygon = ConvexPolygon::new(&vertices).map_err(|reason| {
                err(WorldErrorKind::Obstacle {
                    obstacle: label.clone(),
                    reason,
                })
            })?;
            let height = o.height.unwrap_or(DEFAULT_OBSTACLE_HEIGHT);
            if !(height.is_finite() && height > 0.0) {
                return Err(err(WorldErrorKind::ObstacleHeight {
                    obstacle: label,
                    height,
                }));
            }
            obstacles.push(Obstacle { name, polygon, height });
        }

        let inflation = spec.planner.inflation;
        for (which, p) in [("start", spec.start), ("goal", spec.goal)] {
            let point = Vec2::from(p);
            if !b.contains(point) {
                return Err(err(WorldErrorKind::OutsideBounds {
                    which,
                    point: p,
                    min: b.min,
                    max: b.max,
                }));
            }
            for o in &obstacles {
                if o.polygon.max_outside_distance(point) < inflation {
                    return Err(err(WorldErrorKind::InsideObstacle {
                        which,
                        point: p,
                        obstacle: format!("'{}'", o.name),
                        inflation,
                    }));
                }
            }
        }

        Ok(World {
            name: spec.name.clone(),
            start: spec.start.into(),
            goal: spec.goal.into(),
            bounds: b,
            obstacles,
            ground_friction,
            gravity,
            terrain,
            planner: spec.planner.clone(),
            spec,
        })
    }

    /// σ_rate of the ground at `p`, m/s: the planner's `ground_rates` there, or its
    /// uncertainty model's rate without them.
    pub fn sigma_rate_at(&self, p: Vec2) -> f64 {
        match &self.planner.ground_rates {
            Some(g) => self.terrain.patch_index_at(p).map_or(g.base, |i| g.patches[i]),
            None => self.planner.uncertainty.sigma_rate,
        }
    }

    /// The same world with other planner settings (re-validated).
    pub fn with_planner(&self, planner: PlannerConfig) -> Result<World, WorldError> {
        let mut spec = self.spec.clone();
        spec.planner = planner;
        World::from_spec(spec, &self.name)
    }

    /// The same world with the risk tolerance Δc set to `risk` (e.g. what is left of an
    /// episode's budget after the steps already executed). Only the range of `risk` is
    /// checked: the rest was validated when the world was built.
    pub fn with_risk(&self, risk: f64) -> Result<World, WorldError> {
        let mut planner = self.planner.clone();
        planner.risk = risk;
        planner.validate().map_err(|e| WorldError {
            source_name: self.name.clone(),
            kind: WorldErrorKind::Config(e),
        })?;
        let mut w = self.clone();
        w.spec.planner.risk = risk;
        w.planner = planner;
        Ok(w)
    }

    /// The same world with Δc `risk` under `semantics` (range checked as `with_risk`).
    pub fn with_risk_semantics(&self, risk: f64, semantics: RiskSemantics) -> Result<World, WorldError> {
        let mut w = self.with_risk(risk)?;
        w.spec.planner.risk_semantics = semantics;
        w.planner.risk_semantics = semantics;
        Ok(w)
    }

    /// The same world with its episode risk held to `measure`.
    pub fn with_risk_measure(&self, measure: RiskMeasure) -> World {
        let mut w = self.clone();
        w.spec.planner.risk_measure = measure;
        w.planner.risk_measure = measure;
        w
    }

    /// The spec this world was built from (for writing it back out).
    pub fn spec(&self) -> &WorldSpec {
        &self.spec
    }

    /// Obstacles grown by the planner's inflation.
    pub fn inflated_polygons(&self) -> Vec<ConvexPolygon> {
        self.obstacles
            .iter()
            .map(|o| o.polygon.offset(self.planner.inflation))
            .collect()
    }

    /// The obstacles as the plan's collision probability sees them: grown by the planner's
    /// `collision_inflation` (the body's own half-width), or by `inflation` without one.
    pub fn collision_polygons(&self) -> Vec<ConvexPolygon> {
        match self.planner.collision_inflation {
            None => self.inflated_polygons(),
            Some(c) => self.obstacles.iter().map(|o| o.polygon.offset(c)).collect(),
        }
    }

    /// TOML text of this world.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.spec).expect("world specs always serialise")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
name = "t"
start = [0.0, 0.0]
goal = [10.0, 10.0]
bounds = { min = [-1.0, -1.0], max = [11.0, 11.0] }
"#;

    fn load(extra: &str) -> Result<World, WorldError> {
        World::from_toml_str(&format!("{BASE}{extra}"), "test.toml")
    }

    #[test]
    fn minimal_world_loads_with_defaults() {
        let w = load("").unwrap();
        assert_eq!(w.planner, PlannerConfig::default());
        assert!(w.obstacles.is_empty());
    }

    #[test]
    fn obstacle_default_name_and_height() {
        let w = load("[[obstacles]]\nvertices = [[3.0,3.0],[4.0,3.0],[4.0,4.0]]\n").unwrap();
        assert_eq!(w.obstacles[0].name, "#0");
        assert_eq!(w.obstacles[0].height, DEFAULT_OBSTACLE_HEIGHT);
    }

    #[test]
    fn round_trips_through_toml() {
        let w = load("[[obstacles]]\nname = \"a\"\nvertices = [[3.0,3.0],[4.0,3.0],[4.0,4.0]]\n").unwrap();
        let again = World::from_toml_str(&w.to_toml(), "again").unwrap();
        assert_eq!(again.obstacles, w.obstacles);
    }

    #[test]
    fn gravity_defaults_to_earth_and_must_be_positive() {
        assert_eq!(load("").unwrap().gravity, DEFAULT_GRAVITY);
        let enceladus = load("gravity = 0.113\n").unwrap();
        assert_eq!(enceladus.gravity, 0.113);
        assert_eq!(
            World::from_toml_str(&enceladus.to_toml(), "again").unwrap().gravity,
            0.113
        );
        for bad in ["0.0", "-9.81", "nan", "inf", "1000.0"] {
            let e = load(&format!("gravity = {bad}\n")).unwrap_err();
            assert!(matches!(e.kind, WorldErrorKind::Gravity(_)), "{bad}: {e}");
            assert!(
                e.to_string().contains("test.toml") && e.to_string().contains("gravity"),
                "{e}"
            );
        }
    }
}
