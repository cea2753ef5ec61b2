//! Uneven ground: the `[terrain.heightfield]` table of a world file.
//!
//! ```toml
//! # Either a grid of heights over the map bounds, m: rows from north (max y) to south,
//! # columns from west (min x) to east, at least 2 × 2, bilinear in between and the edge
//! # values beyond the bounds:
//! [terrain.heightfield]
//! heights = [[0.0, 0.1, 0.0], [0.0, 0.2, 0.1], [0.0, 0.0, 0.0]]
//!
//! # or a seeded smooth generator:
//! [terrain.heightfield]
//! amplitude = 0.08     # m, the largest |height| over the map bounds
//! wavelength = 3.0     # m, of the bumps
//! resolution = 0.1     # m, optional, default wavelength / 10: grid spacing of the ground
//! seed = 7             # optional, default 0
//! ```
//!
//! Heights are measured along the ground's normal from the plane z = 0 (the incline, when
//! `slope` is given). The generator sums `MODES` cosines of the given wavelength with
//! directions spread over the half circle and seeded phases, scaled so that the largest
//! |height| on the map grid is `amplitude`: the same seed gives the same ground on every
//! machine. The planner does not see the heights (its model is planar); the full body
//! drives over them as a rapier heightfield, so bumps tilt its segments, load its screws
//! unevenly and make its planar odometry over-read.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::Vec2;

/// Cosine modes of the generator.
pub const MODES: usize = 12;
/// Largest |height| accepted, m.
pub const MAX_HEIGHT: f64 = 5.0;
/// A grid from the file is sampled for the physics at its spacing or at this, whichever is
/// finer (m), so the triangles follow its bilinear surface within millimetres.
pub const GRID_SAMPLING: f64 = 0.25;

/// The table as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightfieldSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heights: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wavelength: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// Where the heights come from.
#[derive(Debug, Clone, PartialEq)]
enum Source {
    /// Rows north to south, columns west to east, over the map bounds.
    Grid(Vec<Vec<f64>>),
    /// Σ cos(kᵢ·p + φᵢ), times `scale`.
    Modes { modes: Vec<(Vec2, f64)>, scale: f64 },
}

/// A validated heightfield over a map.
#[derive(Debug, Clone, PartialEq)]
pub struct Heightfield {
    source: Source,
    lo: Vec2,
    hi: Vec2,
    /// Grid spacing the physics samples the ground at, m.
    pub resolution: f64,
}

impl Heightfield {
    /// Validates `spec` over the map bounds `lo..hi`; the error says what is wrong.
    pub fn from_spec(spec: &HeightfieldSpec, lo: Vec2, hi: Vec2) -> Result<Heightfield, String> {
        let generator = [
            spec.amplitude.is_some(),
            spec.wavelength.is_some(),
            spec.resolution.is_some(),
            spec.seed.is_some(),
        ];
        match &spec.heights {
            Some(_) if generator.iter().any(|&g| g) => Err(
                "give either `heights` or the generator (`amplitude`, `wavelength`, `resolution`, `seed`), not both"
                    .into(),
            ),
            Some(rows) => Self::from_grid(rows, lo, hi),
            None => {
                let (Some(amplitude), Some(wavelength)) = (spec.amplitude, spec.wavelength) else {
                    return Err("needs `heights`, or `amplitude` and `wavelength` for the generator".into());
                };
                if !(amplitude.is_finite() && (0.0..=MAX_HEIGHT).contains(&amplitude)) {
                    return Err(format!("amplitude {amplitude} must be in [0, {MAX_HEIGHT}] m"));
                }
                if !(wavelength.is_finite() && wavelength > 0.0) {
                    return Err(format!("wavelength {wavelength} must be > 0 m"));
                }
                let resolution = spec.resolution.unwrap_or(wavelength / 10.0);
                if !(resolution.is_finite() && resolution > 0.0 && resolution <= wavelength / 2.0) {
                    return Err(format!(
                        "resolution {resolution} must be in (0, wavelength / 2 = {}] m",
                        wavelength / 2.0
                    ));
                }
                let cells = ((hi.x - lo.x) / resolution) * ((hi.y - lo.y) / resolution);
                if cells > 4.0e6 {
                    return Err(format!(
                        "resolution {resolution} m gives {cells:.0} cells over the map (at most 4e6)"
                    ));
                }
                Ok(Self::generated(
                    amplitude,
                    wavelength,
                    resolution,
                    spec.seed.unwrap_or(0),
                    lo,
                    hi,
                ))
            }
        }
    }

    fn from_grid(rows: &[Vec<f64>], lo: Vec2, hi: Vec2) -> Result<Heightfield, String> {
        let columns = rows.first().map_or(0, Vec::len);
        if rows.len() < 2 || columns < 2 {
            return Err(format!(
                "heights must be at least 2 × 2, got {} × {columns}",
                rows.len()
            ));
        }
        if let Some(i) = rows.iter().position(|r| r.len() != columns) {
            return Err(format!(
                "row {i} of heights has {} values, row 0 has {columns}",
                rows[i].len()
            ));
        }
        for (i, r) in rows.iter().enumerate() {
            if let Some(j) = r.iter().position(|h| !(h.is_finite() && h.abs() <= MAX_HEIGHT)) {
                return Err(format!(
                    "heights[{i}][{j}] = {} must be finite and within ±{MAX_HEIGHT} m",
                    r[j]
                ));
            }
        }
        let spacing_x = (hi.x - lo.x) / (columns - 1) as f64;
        let spacing_y = (hi.y - lo.y) / (rows.len() - 1) as f64;
        Ok(Heightfield {
            source: Source::Grid(rows.to_vec()),
            lo,
            hi,
            resolution: spacing_x.min(spacing_y).min(GRID_SAMPLING),
        })
    }

    fn generated(amplitude: f64, wavelength: f64, resolution: f64, seed: u64, lo: Vec2, hi: Vec2) -> Heightfield {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = 2.0 * std::f64::consts::PI / wavelength;
        let modes: Vec<(Vec2, f64)> = (0..MODES)
            .map(|i| {
                let angle = std::f64::consts::PI * (i as f64 + rng.gen::<f64>()) / MODES as f64;
                let magnitude = k * (0.75 + 0.5 * rng.gen::<f64>());
                let phase = 2.0 * std::f64::consts::PI * rng.gen::<f64>();
                (Vec2::new(angle.cos(), angle.sin()).scale(magnitude), phase)
            })
            .collect();
        let mut field = Heightfield {
            source: Source::Modes { modes, scale: 1.0 },
            lo,
            hi,
            resolution,
        };
        let peak = field.samples(lo, hi).2.iter().fold(0.0f64, |m, h| m.max(h.abs()));
        if let Source::Modes { scale, .. } = &mut field.source {
            *scale = if peak > 0.0 { amplitude / peak } else { 0.0 };
        }
        field
    }

    /// Height of the ground at `p`, m.
    pub fn height_at(&self, p: Vec2) -> f64 {
        match &self.source {
            Source::Modes { modes, scale } => {
                scale * modes.iter().map(|(k, phase)| (k.dot(p) + phase).cos()).sum::<f64>()
            }
            Source::Grid(rows) => {
                let (nr, nc) = (rows.len(), rows[0].len());
                let u = ((p.x - self.lo.x) / (self.hi.x - self.lo.x) * (nc - 1) as f64).clamp(0.0, (nc - 1) as f64);
                // Row 0 is the north edge.
                let v = ((self.hi.y - p.y) / (self.hi.y - self.lo.y) * (nr - 1) as f64).clamp(0.0, (nr - 1) as f64);
                let (j, i) = ((u.floor() as usize).min(nc - 2), (v.floor() as usize).min(nr - 2));
                let (a, b) = (u - j as f64, v - i as f64);
                let top = rows[i][j] * (1.0 - a) + rows[i][j + 1] * a;
                let bottom = rows[i + 1][j] * (1.0 - a) + rows[i + 1][j + 1] * a;
                top * (1.0 - b) + bottom * b
            }
        }
    }

    /// The heights on the grid of spacing `resolution` (or a little less, to fit) that
    /// spans `lo..hi`: (columns along x, rows along y, heights row-major from the south-west
    /// corner: index row·columns + column).
    pub fn samples(&self, lo: Vec2, hi: Vec2) -> (usize, usize, Vec<f64>) {
        let columns = (((hi.x - lo.x) / self.resolution).ceil() as usize).max(1) + 1;
        let rows = (((hi.y - lo.y) / self.resolution).ceil() as usize).max(1) + 1;
        let (dx, dy) = ((hi.x - lo.x) / (columns - 1) as f64, (hi.y - lo.y) / (rows - 1) as f64);
        let heights = (0..rows)
            .flat_map(|r| (0..columns).map(move |c| Vec2::new(lo.x + c as f64 * dx, lo.y + r as f64 * dy)))
            .map(|p| self.height_at(p))
            .collect();
        (columns, rows, heights)
    }

    /// Lowest and highest height over `lo..hi` (on the sample grid), m.
    pub fn range(&self, lo: Vec2, hi: Vec2) -> (f64, f64) {
        self.samples(lo, hi)
            .2
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &h| (a.min(h), b.max(h)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> HeightfieldSpec {
        toml::from_str(text).unwrap()
    }
    const LO: Vec2 = Vec2::new(-1.0, -1.0);
    const HI: Vec2 = Vec2::new(11.0, 11.0);

    #[test]
    fn a_grid_is_read_north_to_south_and_interpolated() {
        let h = Heightfield::from_spec(
            &spec("heights = [[0.0, 1.0], [2.0, 3.0]]"),
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 4.0),
        )
        .unwrap();
        // North-west, north-east, south-west, south-east corners.
        assert_eq!(h.height_at(Vec2::new(0.0, 4.0)), 0.0);
        assert_eq!(h.height_at(Vec2::new(2.0, 4.0)), 1.0);
        assert_eq!(h.height_at(Vec2::new(0.0, 0.0)), 2.0);
        assert_eq!(h.height_at(Vec2::new(2.0, 0.0)), 3.0);
        assert!(
            (h.height_at(Vec2::new(1.0, 2.0)) - 1.5).abs() < 1e-12,
            "bilinear in the middle"
        );
        assert_eq!(
            h.height_at(Vec2::new(-5.0, 9.0)),
            0.0,
            "the edge value beyond the bounds"
        );
        assert_eq!(h.resolution, GRID_SAMPLING, "a coarse grid is sampled finer");
    }

    #[test]
    fn the_generator_is_seeded_smooth_and_reaches_its_amplitude() {
        let a = Heightfield::from_spec(&spec("amplitude = 0.1\nwavelength = 3.0\nseed = 4"), LO, HI).unwrap();
        let b = Heightfield::from_spec(&spec("amplitude = 0.1\nwavelength = 3.0\nseed = 4"), LO, HI).unwrap();
        let c = Heightfield::from_spec(&spec("amplitude = 0.1\nwavelength = 3.0\nseed = 5"), LO, HI).unwrap();
        assert_eq!(a, b, "same seed, same ground");
        assert_ne!(a, c);
        assert_eq!(a.resolution, 0.3);
        let (lo, hi) = a.range(LO, HI);
        assert!((hi.max(-lo) - 0.1).abs() < 1e-12, "peak {lo} .. {hi}");
        assert!(lo < -0.03 && hi > 0.03, "bumps both ways: {lo} .. {hi}");
        // Smooth: the slope is at most amplitude × 2π/wavelength × the modes' spread.
        let bound = 0.1 * MODES as f64 * 1.25 * 2.0 * std::f64::consts::PI / 3.0;
        let (p, q) = (Vec2::new(2.0, 3.0), Vec2::new(2.01, 3.0));
        assert!(((a.height_at(q) - a.height_at(p)) / 0.01).abs() < bound);
        // Bumps of about the wavelength: the heights along a line change sign every
        // wavelength or so, not every cell.
        let signs = (0..400)
            .map(|i| a.height_at(Vec2::new(-1.0 + 0.03 * i as f64, 5.0)) > 0.0)
            .collect::<Vec<_>>();
        let changes = signs.windows(2).filter(|w| w[0] != w[1]).count();
        assert!((2..=16).contains(&changes), "{changes} sign changes over 12 m");
    }

    #[test]
    fn bad_tables_say_what_is_wrong() {
        let bad = [
            ("heights = [[0.0, 1.0]]", "at least 2 × 2"),
            ("heights = [[0.0, 1.0], [0.0]]", "row 1"),
            ("heights = [[0.0, 1.0], [0.0, nan]]", "heights[1][1]"),
            ("heights = [[0.0, 1.0], [0.0, 9.0]]", "within"),
            ("heights = [[0.0, 1.0], [0.0, 1.0]]\nseed = 3", "not both"),
            ("amplitude = 0.1", "wavelength"),
            ("amplitude = -0.1\nwavelength = 2.0", "amplitude"),
            ("amplitude = 0.1\nwavelength = 0.0", "wavelength"),
            ("amplitude = 0.1\nwavelength = 2.0\nresolution = 1.5", "resolution"),
            ("amplitude = 0.1\nwavelength = 2.0\nresolution = 0.0001", "cells"),
        ];
        for (text, what) in bad {
            let e = Heightfield::from_spec(&spec(text), LO, HI).unwrap_err();
            assert!(e.contains(what), "{text}: {e}");
        }
    }
}
