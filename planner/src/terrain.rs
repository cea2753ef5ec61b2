//! Ground that differs from place to place: the `[terrain]` table of a world file.
//!
//! ```toml
//! [[terrain.patches]]
//! name = "snow"                                      # optional, default "#<index>"
//! vertices = [[2.0, 0.0], [6.0, 0.0], [6.0, 4.0], [2.0, 4.0]]   # convex, m
//! friction = 0.3                                     # optional, default: the world's ground_friction
//! traction = 0.6                                     # optional, default 1 (ice)
//! ```
//!
//! A patch is a flat convex region of the ground with its own Coulomb `friction` and a
//! screw `traction` factor: how well threads bite there relative to ice (1). Where patches
//! overlap the first one listed holds. Outside every patch the ground is the world's
//! (`ground_friction`). The planner does not see terrain; the full body drives on it (its
//! screws' grip and efficiency scale with `traction`, the contacts' friction is the
//! patch's), so its drift depends on where it drives.

use serde::{Deserialize, Serialize};

use crate::error::WorldErrorKind;
use crate::geometry::{ConvexPolygon, Vec2};
use crate::heightfield::{Heightfield, HeightfieldSpec};

/// One patch as written in a world file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Convex polygon, either orientation, m.
    pub vertices: Vec<[f64; 2]>,
    /// Coulomb friction robot–ground on the patch. Default: the world's `ground_friction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Screw traction relative to ice, in (0, 2]. Default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traction: Option<f64>,
}

/// The `[terrain]` table as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainSpec {
    /// A uniform incline: the ground rises by `slope[0]` per metre along x and `slope[1]`
    /// along y (x and y are then measured along the ground). Default flat. At most 1 (45°)
    /// each way.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope: Option<[f64; 2]>,
    /// Uneven ground (`heightfield` module). Default flat.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heightfield: Option<HeightfieldSpec>,
    #[serde(default)]
    pub patches: Vec<PatchSpec>,
    /// Ground that varies at random from place to place (`[terrain.random]`). Default:
    /// [`RandomGround::default`], a mild field; `traction_spread = 0` and
    /// `friction_spread = 0` switch it off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomGroundSpec>,
}

/// `[terrain.random]` as written: a spatially correlated random multiplier on the screws'
/// traction and on the ground's Coulomb friction, drawn anew for every episode from its
/// seed (the same seed gives the same ground).
///
/// ```toml
/// [terrain.random]
/// correlation_length = 1.0   # m, of a squared-exponential covariance
/// traction_spread = 0.03     # relative 1σ of the traction factor
/// friction_spread = 0.1      # relative 1σ of the friction
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomGroundSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correlation_length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traction_spread: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_spread: Option<f64>,
}

/// The random ground of a world, validated: the statistics of the field, not a draw of it
/// (the full-body plant draws one per episode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomGround {
    /// Correlation length ℓ of the squared-exponential covariance exp(−d²/2ℓ²), m.
    pub correlation_length: f64,
    /// Relative 1σ of the traction factor (multiplies the patch's or ice's).
    pub traction_spread: f64,
    /// Relative 1σ of the Coulomb friction (multiplies the patch's or the world's).
    pub friction_spread: f64,
}

impl Default for RandomGround {
    /// Mild: 3 % traction and 10 % friction spread over 1 m. **Unsourced** estimates,
    /// chosen mild so that a world file without the table still drives like its terrain
    /// says.
    fn default() -> Self {
        Self {
            correlation_length: 1.0,
            traction_spread: 0.03,
            friction_spread: 0.1,
        }
    }
}

impl RandomGround {
    /// Largest spread accepted (the field is clamped to [0.2, 2] of the nominal).
    pub const MAX_SPREAD: f64 = 0.5;

    fn from_spec(spec: Option<&RandomGroundSpec>) -> Result<RandomGround, WorldErrorKind> {
        let d = RandomGround::default();
        let Some(spec) = spec else {
            return Ok(d);
        };
        let g = RandomGround {
            correlation_length: spec.correlation_length.unwrap_or(d.correlation_length),
            traction_spread: spec.traction_spread.unwrap_or(d.traction_spread),
            friction_spread: spec.friction_spread.unwrap_or(d.friction_spread),
        };
        let bad = |reason: String| Err(WorldErrorKind::RandomGround(reason));
        if !(g.correlation_length.is_finite() && g.correlation_length > 0.0) {
            return bad(format!("correlation_length {} must be > 0 m", g.correlation_length));
        }
        for (name, v) in [
            ("traction_spread", g.traction_spread),
            ("friction_spread", g.friction_spread),
        ] {
            if !(v.is_finite() && (0.0..=Self::MAX_SPREAD).contains(&v)) {
                return bad(format!("{name} {v} must be in [0, {}]", Self::MAX_SPREAD));
            }
        }
        Ok(g)
    }

    /// Whether the field changes anything.
    pub fn is_active(&self) -> bool {
        self.traction_spread > 0.0 || self.friction_spread > 0.0
    }
}

/// A validated patch.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    pub name: String,
    pub polygon: ConvexPolygon,
    pub friction: f64,
    pub traction: f64,
}

/// Validated terrain: the incline, the heightfield, the patches in file order and the
/// statistics of the random ground.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Terrain {
    /// Rise per metre along x and y (0, 0: flat).
    pub slope: [f64; 2],
    /// Heights above the (inclined) plane, if the ground is uneven.
    pub heightfield: Option<Heightfield>,
    pub patches: Vec<Patch>,
    /// The statistics of the episode-random ground.
    pub random: RandomGround,
}

impl Terrain {
    /// Validates `spec` for a map with bounds `lo..hi`; patches without a friction get
    /// `ground_friction`.
    pub fn from_spec(spec: &TerrainSpec, ground_friction: f64, lo: Vec2, hi: Vec2) -> Result<Terrain, WorldErrorKind> {
        let mut patches = Vec::with_capacity(spec.patches.len());
        for (i, p) in spec.patches.iter().enumerate() {
            let name = p.name.clone().unwrap_or_else(|| format!("#{i}"));
            let label = format!("'{name}' (index {i})");
            let vertices: Vec<Vec2> = p.vertices.iter().map(|&v| v.into()).collect();
            let polygon = ConvexPolygon::new(&vertices).map_err(|reason| WorldErrorKind::Patch {
                patch: label.clone(),
                reason: reason.to_string(),
            })?;
            let friction = p.friction.unwrap_or(ground_friction);
            if !(friction.is_finite() && (0.0..=2.0).contains(&friction)) {
                return Err(WorldErrorKind::Patch {
                    patch: label,
                    reason: format!("friction {friction} must be in [0, 2]"),
                });
            }
            let traction = p.traction.unwrap_or(1.0);
            if !(traction.is_finite() && traction > 0.0 && traction <= 2.0) {
                return Err(WorldErrorKind::Patch {
                    patch: label,
                    reason: format!("traction {traction} must be in (0, 2]"),
                });
            }
            patches.push(Patch {
                name,
                polygon,
                friction,
                traction,
            });
        }
        let slope = spec.slope.unwrap_or([0.0, 0.0]);
        if !slope.iter().all(|s| s.is_finite() && s.abs() <= 1.0) {
            return Err(WorldErrorKind::Slope(slope));
        }
        let heightfield = spec
            .heightfield
            .as_ref()
            .map(|h| Heightfield::from_spec(h, lo, hi))
            .transpose()
            .map_err(WorldErrorKind::Heightfield)?;
        let random = RandomGround::from_spec(spec.random.as_ref())?;
        Ok(Terrain {
            slope,
            heightfield,
            patches,
            random,
        })
    }

    /// Gravity in the frame of the ground (z along its normal, x and y along it) for a
    /// gravitational acceleration `g` (m/s²): −g/√(1 + sx² + sy²)·(sx, sy, 1). A rigid
    /// incline is exactly flat ground under this tilted gravity, so the physics keeps
    /// the ground at z = 0 (obstacles then stand normal to the slope).
    pub fn gravity_along_ground(&self, g: f64) -> [f64; 3] {
        let [sx, sy] = self.slope;
        let k = -g / (1.0 + sx * sx + sy * sy).sqrt();
        [k * sx, k * sy, k]
    }

    /// Height of the ground above the (inclined) plane at `p`, m (0 without a heightfield).
    pub fn height_at(&self, p: Vec2) -> f64 {
        self.heightfield.as_ref().map_or(0.0, |h| h.height_at(p))
    }

    /// Lowest and highest ground height over the bounding box of `vertices` (on the
    /// heightfield's sample grid), m; (0, 0) on flat ground.
    pub fn height_range_under(&self, vertices: &[Vec2]) -> (f64, f64) {
        let Some(field) = &self.heightfield else {
            return (0.0, 0.0);
        };
        let lo = vertices.iter().fold(Vec2::new(f64::INFINITY, f64::INFINITY), |a, v| {
            Vec2::new(a.x.min(v.x), a.y.min(v.y))
        });
        let hi = vertices
            .iter()
            .fold(Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY), |a, v| {
                Vec2::new(a.x.max(v.x), a.y.max(v.y))
            });
        field.range(lo, hi)
    }

    /// The index of the patch under `p` (the first listed that holds it), if any.
    pub fn patch_index_at(&self, p: Vec2) -> Option<usize> {
        self.patches.iter().position(|patch| patch.polygon.contains(p, 0.0))
    }

    /// The patch under `p` (the first listed that holds it), if any.
    pub fn patch_at(&self, p: Vec2) -> Option<&Patch> {
        self.patch_index_at(p).map(|i| &self.patches[i])
    }

    /// (friction, traction factor) of the ground at `p`.
    pub fn ground_at(&self, p: Vec2, ground_friction: f64) -> (f64, f64) {
        self.patch_at(p)
            .map_or((ground_friction, 1.0), |patch| (patch.friction, patch.traction))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> TerrainSpec {
        toml::from_str(text).unwrap()
    }
    const LO: Vec2 = Vec2::new(-1.0, -1.0);
    const HI: Vec2 = Vec2::new(11.0, 11.0);

    #[test]
    fn a_heightfield_is_validated_with_the_terrain() {
        let t = Terrain::from_spec(
            &spec("[heightfield]\namplitude = 0.05\nwavelength = 2.0\n"),
            0.1,
            LO,
            HI,
        )
        .unwrap();
        assert!(t.heightfield.is_some());
        assert!(t.height_at(Vec2::new(3.0, 4.0)).abs() <= 0.05 + 1e-12);
        assert_eq!(Terrain::default().height_at(Vec2::new(3.0, 4.0)), 0.0);
        let e = Terrain::from_spec(&spec("[heightfield]\namplitude = 0.05\n"), 0.1, LO, HI).unwrap_err();
        assert!(
            e.to_string().contains("heightfield") && e.to_string().contains("wavelength"),
            "{e}"
        );
    }

    #[test]
    fn patches_hold_their_ground_and_the_first_listed_wins() {
        let t = Terrain::from_spec(
            &spec(
                "[[patches]]\nname = \"snow\"\nvertices = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]\ntraction = 0.5\n\
                 [[patches]]\nvertices = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0]]\nfriction = 0.4\n",
            ),
            0.1,
            LO,
            HI,
        )
        .unwrap();
        assert_eq!(
            t.ground_at(Vec2::new(0.5, 0.5), 0.1),
            (0.1, 0.5),
            "snow keeps the world's friction"
        );
        assert_eq!(
            t.ground_at(Vec2::new(1.5, 1.2), 0.1),
            (0.1, 0.5),
            "the first patch wins where they overlap"
        );
        assert_eq!(t.ground_at(Vec2::new(2.8, 2.5), 0.1), (0.4, 1.0));
        assert_eq!(
            t.ground_at(Vec2::new(-1.0, 0.0), 0.1),
            (0.1, 1.0),
            "outside every patch: the world's ground"
        );
        assert_eq!(t.patches[1].name, "#1");
    }

    #[test]
    fn an_incline_tilts_gravity_downhill_and_keeps_its_magnitude() {
        let flat = Terrain::default();
        assert_eq!(flat.gravity_along_ground(9.81), [0.0, 0.0, -9.81]);
        let hill = Terrain::from_spec(&spec("slope = [0.2, 0.0]\n"), 0.1, LO, HI).unwrap();
        let [gx, gy, gz] = hill.gravity_along_ground(9.81);
        // Rising along +x: pulled towards −x by g·sin θ, pressed on by g·cos θ.
        let theta = 0.2f64.atan();
        assert!((gx + 9.81 * theta.sin()).abs() < 1e-12 && gy == 0.0);
        assert!((gz + 9.81 * theta.cos()).abs() < 1e-12);
        assert!(Terrain::from_spec(&spec("slope = [1.5, 0.0]\n"), 0.1, LO, HI)
            .unwrap_err()
            .to_string()
            .contains("slope"));
    }

    #[test]
    fn the_random_ground_is_mild_by_default_and_validated() {
        let t = Terrain::from_spec(&TerrainSpec::default(), 0.1, LO, HI).unwrap();
        assert_eq!(t.random, RandomGround::default());
        assert!(t.random.is_active());
        let off = Terrain::from_spec(
            &spec("[random]\ntraction_spread = 0.0\nfriction_spread = 0.0\n"),
            0.1,
            LO,
            HI,
        )
        .unwrap();
        assert!(!off.random.is_active());
        assert_eq!(off.random.correlation_length, 1.0);
        for bad in [
            "correlation_length = 0.0",
            "traction_spread = -0.1",
            "friction_spread = 0.9",
            "traction_spread = nan",
        ] {
            let e = Terrain::from_spec(&spec(&format!("[random]\n{bad}\n")), 0.1, LO, HI).unwrap_err();
            let key = bad.split(' ').next().unwrap();
            assert!(e.to_string().contains(key), "{bad}: {e}");
        }
        assert!(toml::from_str::<TerrainSpec>("[random]\nspread = 0.1\n").is_err());
    }

    #[test]
    fn bad_patches_are_named_in_the_error() {
        let bad = [
            (
                "vertices = [[2.0, 2.0], [5.0, 2.0], [3.0, 3.0], [5.0, 5.0], [2.0, 5.0]]",
                "not convex",
            ),
            (
                "vertices = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]\nfriction = 3.0",
                "friction",
            ),
            (
                "vertices = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]\ntraction = 0.0",
                "traction",
            ),
            (
                "vertices = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]\ntraction = nan",
                "traction",
            ),
        ];
        for (body, what) in bad {
            let e =
                Terrain::from_spec(&spec(&format!("[[patches]]\nname = \"p\"\n{body}\n")), 0.1, LO, HI).unwrap_err();
            let text = e.to_string();
            assert!(text.contains("'p'"), "{text}");
            assert!(text.contains(what), "{what}: {text}");
        }
    }
}
