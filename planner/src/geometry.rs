//! Planar geometry: points, convex polygons as half-plane sets, segment tests.
//!
//! Frame: the world's ground plane, x east, y north, metres (Z is up; heights live in
//! [`crate::world::Obstacle`]).

use serde::{Deserialize, Serialize};

/// A point or vector in the ground plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the 3-D cross product.
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    pub fn l1(self) -> f64 {
        self.x.abs() + self.y.abs()
    }
    pub fn scale(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
    pub fn lerp(self, o: Vec2, s: f64) -> Vec2 {
        self + (o - self).scale(s)
    }
}

impl std::ops::Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}
impl std::ops::Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}
impl std::ops::Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, s: f64) -> Vec2 {
        self.scale(s)
    }
}

impl std::ops::Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}
impl From<[f64; 2]> for Vec2 {
    fn from(a: [f64; 2]) -> Self {
        Vec2::new(a[0], a[1])
    }
}
impl From<Vec2> for [f64; 2] {
    fn from(v: Vec2) -> Self {
        [v.x, v.y]
    }
}

/// Half-plane `{p : normal·p ≤ offset}` with a unit `normal` pointing out of the obstacle.
/// A point is *outside* the edge when `normal·p − offset > 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    pub normal: Vec2,
    pub offset: f64,
}

impl HalfPlane {
    /// Signed distance of `p` beyond the edge line (positive outside the obstacle).
    pub fn outside_distance(&self, p: Vec2) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// Why a vertex list is not a usable convex polygon.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("vertex {0} is not a finite number")]
    NonFinite(usize),
    #[error("polygon has zero area (collinear or repeated vertices)")]
    ZeroArea,
    #[error("polygon is not convex (turn direction changes at vertex {0})")]
    NonConvex(usize),
}

/// Convex polygon, vertices stored counter-clockwise, with its edge half-planes.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolygon {
    vertices: Vec<Vec2>,
    edges: Vec<HalfPlane>,
}

/// Relative tolerance for degenerate-geometry checks.
const GEOMETRY_EPS: f64 = 1e-9;

impl ConvexPolygon {
    /// Builds a convex polygon from vertices in either orientation.
    /// Rejects fewer than 3 vertices, non-finite numbers, zero area and non-convex input.
    /// Collinear consecutive vertices are dropped.
    pub fn new(vertices: &[Vec2]) -> Result<Self, PolygonError> {
        if vertices.len() < 3 {
            return Err(PolygonError::TooFewVertices(vertices.len()));
        }
        if let Some(i) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(PolygonError::NonFinite(i));
        }
        let area2: f64 = (0..vertices.len())
            .map(|i| vertices[i].cross(vertices[(i + 1) % vertices.len()]))
            .sum();
        let scale = vertices.iter().map(|v| v.l1()).fold(1.0, f64::max);
        if area2.abs() <= GEOMETRY_EPS * scale * scale {
            return Err(PolygonError::ZeroArea);
        }
        let mut ccw: Vec<Vec2> = vertices.to_vec();
        if area2 < 0.0 {
            ccw.reverse();
        }
        let n = ccw.len();
        let mut kept = Vec::with_capacity(n);
        for i in 0..n {
            let prev = ccw[(i + n - 1) % n];
            let cur = ccw[i];
            let next = ccw[(i + 1) % n];
            let turn = (cur - prev).cross(next - cur);
            let tol = GEOMETRY_EPS * (cur - prev).norm().max(1.0) * (next - cur).norm().max(1.0);
            if turn < -tol {
                let original = if area2 < 0.0 { n - 1 - i } else { i };
                return Err(PolygonError::NonConvex(original));
            }
            if turn > tol {
                kept.push(cur);
            }
        }
        if kept.len() < 3 {
            return Err(PolygonError::ZeroArea);
        }
        // A star-shaped vertex order (self-intersecting, all left turns) has total turning 4π.
        let total_turn: f64 = (0..kept.len())
            .map(|i| {
                let a = kept[(i + 1) % kept.len()] - kept[i];
                let b = kept[(i + 2) % kept.len()] - kept[(i + 1) % kept.len()];
                a.cross(b).atan2(a.dot(b))
            })
            .sum();
        if total_turn > 3.0 * std::f64::consts::PI {
            return Err(PolygonError::NonConvex(0));
        }
        Ok(Self::from_ccw(kept))
    }

    fn from_ccw(vertices: Vec<Vec2>) -> Self {
        let n = vertices.len();
        let edges = (0..n)
            .map(|i| {
                let a = vertices[i];
                let b = vertices[(i + 1) % n];
                let d = b - a;
                let normal = Vec2::new(d.y, -d.x).scale(1.0 / d.norm());
                HalfPlane {
                    normal,
                    offset: normal.dot(a),
                }
            })
            .collect();
        Self { vertices, edges }
    }

    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices
    }

    /// Edge half-planes; edge `i` runs from vertex `i` to vertex `i+1`.
    pub fn edges(&self) -> &[HalfPlane] {
        &self.edges
    }

    /// Largest outside distance over the edges: positive outside, ≤ 0 inside (then its
    /// magnitude is the depth to the nearest edge).
    pub fn max_outside_distance(&self, p: Vec2) -> f64 {
        self.edges
            .iter()
            .map(|e| e.outside_distance(p))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Strictly inside (by more than `tol`).
    pub fn contains(&self, p: Vec2, tol: f64) -> bool {
        self.max_outside_distance(p) < -tol
    }

    /// The polygon grown by `margin` along every edge normal (`{p : nᵢ·p ≤ bᵢ + margin}`).
    /// This is the Minkowski sum with a disc plus the corner wedges, i.e. exactly the set a
    /// point must avoid to clear every edge by `margin`. Vertices are recomputed by
    /// intersecting neighbouring offset lines.
    pub fn offset(&self, margin: f64) -> ConvexPolygon {
        if margin == 0.0 {
            return self.clone();
        }
        let n = self.edges.len();
        let vertices = (0..n)
            .map(|i| {
                let e0 = self.edges[(i + n - 1) % n];
                let e1 = self.edges[i];
                let (b0, b1) = (e0.offset + margin, e1.offset + margin);
                let det = e0.normal.cross(e1.normal);
                Vec2::new(
                    (b0 * e1.normal.y - b1 * e0.normal.y) / det,
                    (e0.normal.x * b1 - e1.normal.x * b0) / det,
                )
            })
            .collect();
        Self::from_ccw(vertices)
    }

    /// Euclidean distance from `p` to the polygon (0 inside).
    pub fn distance_to_point(&self, p: Vec2) -> f64 {
        if self.max_outside_distance(p) <= 0.0 {
            return 0.0;
        }
        let n = self.vertices.len();
        (0..n)
            .map(|i| point_segment_distance(p, self.vertices[i], self.vertices[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance between the closed segment `a`–`b` and the polygon (0 when it touches or
    /// enters it), m.
    pub fn distance_to_segment(&self, a: Vec2, b: Vec2) -> f64 {
        if self.segment_enters(a, b, 0.0) {
            return 0.0;
        }
        // Not through the inside: the closest pair has a segment end or a polygon vertex in
        // it (a segment that grazes an edge or a vertex has a vertex on it: distance 0).
        let to_ends = self.distance_to_point(a).min(self.distance_to_point(b));
        self.vertices
            .iter()
            .map(|&v| point_segment_distance(v, a, b))
            .fold(to_ends, f64::min)
    }

    /// Does the closed segment `a`–`b` pass strictly inside the polygon (deeper than `tol`)?
    pub fn segment_enters(&self, a: Vec2, b: Vec2, tol: f64) -> bool {
        // Clip the parameter interval [0, 1] against every edge shrunk by tol (Cyrus–Beck).
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let d = b - a;
        for e in &self.edges {
            let num = e.offset - tol - e.normal.dot(a);
            let den = e.normal.dot(d);
            if den.abs() < 1e-15 {
                if num <= 0.0 {
                    return false;
                }
            } else {
                let t = num / den;
                if den > 0.0 {
                    hi = hi.min(t);
                } else {
                    lo = lo.max(t);
                }
            }
            if lo >= hi {
                return false;
            }
        }
        true
    }

    /// Axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> (Vec2, Vec2) {
        bounding_box(&self.vertices)
    }

    pub fn area(&self) -> f64 {
        let n = self.vertices.len();
        0.5 * (0..n)
            .map(|i| self.vertices[i].cross(self.vertices[(i + 1) % n]))
            .sum::<f64>()
    }
}

/// Distance from `p` to the closed segment `a`–`b`.
/// Clearance of `p` from the nearest of `obstacles`: minₒ maxᵢ (nᵢ·p − bᵢ), positive
/// outside all of them (the margin by which the closest one is cleared edge-wise).
/// Axis-aligned bounding box (min, max) of `points` (±∞ inverted for none).
pub fn bounding_box(points: &[Vec2]) -> (Vec2, Vec2) {
    let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for v in points {
        lo = Vec2::new(lo.x.min(v.x), lo.y.min(v.y));
        hi = Vec2::new(hi.x.max(v.x), hi.y.max(v.y));
    }
    (lo, hi)
}

pub fn clearance(obstacles: &[ConvexPolygon], p: Vec2) -> f64 {
    obstacles
        .iter()
        .map(|o| o.max_outside_distance(p))
        .fold(f64::INFINITY, f64::min)
}

pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let d = b - a;
    let len2 = d.dot(d);
    let s = if len2 == 0.0 {
        0.0
    } else {
        ((p - a).dot(d) / len2).clamp(0.0, 1.0)
    };
    (p - a.lerp(b, s)).norm()
}


/// Andrew's monotone chain over points sorted by (x, y) with duplicates removed: the
/// hull counter-clockwise, collinear points dropped (an exact turn test: a tolerance here
/// drops real corners when a point sits a rounding error off a side). One or two points
/// come back as they are.
pub fn monotone_chain(sorted: &[Vec2]) -> Vec<Vec2> {
    if sorted.len() < 3 {
        return sorted.to_vec();
    }
    let turn = |o: Vec2, a: Vec2, b: Vec2| (a - o).cross(b - o);
    let mut hull: Vec<Vec2> = Vec::with_capacity(2 * sorted.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(sorted.iter())
        } else {
            Box::new(sorted.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2 && turn(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Sorts `points` by (x, y), the order [`monotone_chain`] needs.
pub fn sort_for_hull(points: &mut [Vec2]) {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
}

#[cfg(test)]
mod tests {

    #[test]
    fn segment_distance_is_zero_touching_and_exact_apart() {
        let sq = ConvexPolygon::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ])
        .unwrap();
        let d = |a: (f64, f64), b: (f64, f64)| sq.distance_to_segment(Vec2::new(a.0, a.1), Vec2::new(b.0, b.1));
        assert_eq!(d((-1.0, 0.5), (2.0, 0.5)), 0.0, "through");
        assert_eq!(d((-1.0, 1.0), (2.0, 1.0)), 0.0, "along the top edge");
        assert_eq!(d((0.5, 2.0), (2.0, 0.5)), (2.0f64).sqrt() / 4.0, "past the corner");
        assert!((d((-1.0, 1.01), (2.0, 1.01)) - 0.01).abs() < 1e-12, "1 cm above");
        assert!(
            (d((2.0, 3.0), (3.0, 3.0)) - (5.0f64).sqrt()).abs() < 1e-12,
            "apart: end to vertex"
        );
        assert_eq!(d((0.5, 0.5), (0.6, 0.6)), 0.0, "inside");
        // Against sampling the segment finely: never above it, and within the step.
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let (a, b) = (
                Vec2::new(2.0 * t.cos() + 0.5, 2.0 * t.sin() + 0.5),
                Vec2::new(-1.5 * (2.0 * t).sin() + 0.5, 1.7 * (3.0 * t).cos() + 0.5),
            );
            let sampled = (0..=2000)
                .map(|i| sq.distance_to_point(a.lerp(b, i as f64 / 2000.0)))
                .fold(f64::INFINITY, f64::min);
            let exact = sq.distance_to_segment(a, b);
            assert!(
                exact <= sampled + 1e-12 && sampled - exact <= (b - a).norm() / 2000.0 + 1e-12,
                "{a:?}–{b:?}: {exact} vs {sampled}"
            );
        }
    }

    use super::*;

    fn square() -> ConvexPolygon {
        ConvexPolygon::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ])
        .unwrap()
    }

    #[test]
    fn clockwise_input_is_normalised_with_outward_normals() {
        let cw = ConvexPolygon::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
        ])
        .unwrap();
        assert!((cw.area() - 1.0).abs() < 1e-12);
        for e in cw.edges() {
            assert!(e.outside_distance(Vec2::new(0.5, 0.5)) < 0.0);
            assert!((e.normal.norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn rejects_bad_polygons() {
        let p = |v: &[[f64; 2]]| ConvexPolygon::new(&v.iter().map(|&a| a.into()).collect::<Vec<_>>());
        assert_eq!(p(&[[0.0, 0.0], [1.0, 0.0]]), Err(PolygonError::TooFewVertices(2)));
        assert_eq!(p(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), Err(PolygonError::ZeroArea));
        assert!(matches!(
            p(&[[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [2.0, 2.0], [0.0, 2.0]]),
            Err(PolygonError::NonConvex(_))
        ));
        assert_eq!(
            p(&[[0.0, f64::NAN], [1.0, 0.0], [0.0, 1.0]]),
            Err(PolygonError::NonFinite(0))
        );
        // Pentagram order: every turn is a left turn but the boundary crosses itself.
        let star: Vec<[f64; 2]> = (0..5)
            .map(|i| {
                let a = std::f64::consts::TAU * (2 * i) as f64 / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        assert!(matches!(p(&star), Err(PolygonError::NonConvex(_))));
    }

    #[test]
    fn collinear_vertices_are_dropped() {
        let sq = ConvexPolygon::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(0.5, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ])
        .unwrap();
        assert_eq!(sq.vertices().len(), 4);
    }

    #[test]
    fn offset_moves_every_edge_out() {
        let big = square().offset(0.5);
        let (lo, hi) = big.aabb();
        assert!((lo.x + 0.5).abs() < 1e-12 && (hi.y - 1.5).abs() < 1e-12);
        assert!((big.area() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn segment_and_point_queries() {
        let sq = square();
        assert!(sq.segment_enters(Vec2::new(-1.0, 0.5), Vec2::new(2.0, 0.5), 0.0));
        assert!(!sq.segment_enters(Vec2::new(-1.0, 1.5), Vec2::new(2.0, 1.5), 0.0));
        // Touching a corner is not entering.
        assert!(!sq.segment_enters(Vec2::new(-1.0, 0.0), Vec2::ZERO, 1e-9));
        assert!(!sq.segment_enters(Vec2::new(1.0, 2.0), Vec2::new(2.0, 1.0), 0.0));
        assert!(sq.contains(Vec2::new(0.5, 0.5), 0.0));
        assert!((sq.distance_to_point(Vec2::new(2.0, 2.0)) - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(sq.distance_to_point(Vec2::new(0.5, 0.5)), 0.0);
    }
}
