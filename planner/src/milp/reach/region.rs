//! Convex regions of the plane for the reachable-set search: intersections with
//! half-planes, Minkowski sums, containment and the points a plan is read from.
//!
//! A region is a convex polygon, vertices counter-clockwise. It may be degenerate (a
//! segment or a point): a corridor that closes exactly leaves a sliver, and dropping it
//! would make the search stricter than the MILP.

use crate::geometry::Vec2;

/// Slack on every half-plane test, m. The search keeps what lies this little outside a
/// constraint, so it never proves infeasible what the MILP (feasibility tolerance 1e-7
/// on rows) would accept; a plan read from it is certified against the rows anyway.
pub const REGION_TOL: f64 = 1e-9;

/// A convex polygon (counter-clockwise), possibly a segment or a point; never empty.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    vertices: Vec<Vec2>,
}

impl Region {
    /// The convex hull of `points`, or `None` without points.
    pub fn hull(points: &[Vec2]) -> Option<Region> {
        let vertices = convex_hull(points);
        (!vertices.is_empty()).then_some(Region { vertices })
    }

    /// The regular polygon with `sides` vertices at radius `radius` around the origin,
    /// at angles (j + ½)·2π/`sides`: its sides' normals point at angles j·2π/`sides` (the
    /// MILP's speed rows).
    pub fn regular(sides: usize, radius: f64) -> Region {
        let vertices: Vec<Vec2> = (0..sides)
            .map(|j| {
                let a = std::f64::consts::TAU * (j as f64 + 0.5) / sides as f64;
                Vec2::new(a.cos(), a.sin()) * radius
            })
            .collect();
        Region::hull(&vertices).expect("a regular polygon has vertices")
    }

    /// The single point `p`.
    pub fn point(p: Vec2) -> Region {
        Region { vertices: vec![p] }
    }

    /// The axis-aligned box `lo..hi`, or `None` when it is empty.
    pub fn aabb(lo: Vec2, hi: Vec2) -> Option<Region> {
        (lo.x <= hi.x && lo.y <= hi.y)
            .then(|| Region::hull(&[lo, Vec2::new(hi.x, lo.y), hi, Vec2::new(lo.x, hi.y)]).expect("four points"))
    }

    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices
    }

    /// Smallest value of `normal·p` over the region.
    pub fn min_along(&self, normal: Vec2) -> f64 {
        self.vertices
            .iter()
            .map(|v| normal.dot(*v))
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest value of `normal·p` over the region.
    pub fn max_along(&self, normal: Vec2) -> f64 {
        self.vertices
            .iter()
            .map(|v| normal.dot(*v))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The part with `normal·p ≥ offset` (up to `REGION_TOL`), or `None` when it is empty.
    pub fn clip(&self, normal: Vec2, offset: f64) -> Option<Region> {
        let inside = |p: Vec2| normal.dot(p) - offset >= -REGION_TOL;
        if self.vertices.iter().all(|&p| inside(p)) {
            return Some(self.clone());
        }
        if self.max_along(normal) - offset < -REGION_TOL {
            return None;
        }
        let n = self.vertices.len();
        let mut out = Vec::with_capacity(n + 1);
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % n];
            let (da, db) = (normal.dot(a) - offset, normal.dot(b) - offset);
            if da >= -REGION_TOL {
                out.push(a);
            }
            // The edge crosses the line (strictly on both sides): add the crossing.
            if (da >= -REGION_TOL) != (db >= -REGION_TOL) && n > 1 {
                let t = da / (da - db);
                out.push(a.lerp(b, t.clamp(0.0, 1.0)));
            }
        }
        dedup(&mut out);
        (!out.is_empty()).then_some(Region { vertices: out })
    }

    /// The part inside every half-plane `normal·p ≥ offset` of `planes`.
    pub fn clip_all(&self, planes: &[(Vec2, f64)]) -> Option<Region> {
        let mut r: Option<Region> = None;
        for &(normal, offset) in planes {
            let current = r.as_ref().unwrap_or(self);
            if current.vertices.iter().all(|&p| normal.dot(p) - offset >= -REGION_TOL) {
                continue;
            }
            r = Some(current.clip(normal, offset)?);
        }
        Some(r.unwrap_or_else(|| self.clone()))
    }

    /// The Minkowski sum with `other`: the two edge sequences merged by angle (linear
    /// time), or the hull of all vertex sums when either is a point or a segment.
    pub fn minkowski(&self, other: &Region) -> Region {
        if self.vertices.len() == 1 {
            return other.translated(self.vertices[0]);
        }
        if other.vertices.len() == 1 {
            return self.translated(other.vertices[0]);
        }
        // The merge needs both edge sequences to turn strictly: a flat polygon (a sliver a
        // clip left along a line) turns by π in rounding noise and would be mangled.
        if !self.is_flat() && !other.is_flat() {
            return merge_edges(&self.vertices, &other.vertices);
        }
        let mut sums = Vec::with_capacity(self.vertices.len() * other.vertices.len());
        for a in &self.vertices {
            for b in &other.vertices {
                sums.push(*a + *b);
            }
        }
        Region::hull(&sums).expect("both regions have vertices")
    }

    /// The region moved by `by`.
    pub fn translated(&self, by: Vec2) -> Region {
        Region {
            vertices: self.vertices.iter().map(|v| *v + by).collect(),
        }
    }

    /// Whether the region is a point, a segment or a polygon thinner than 1e-9 of its
    /// extent (a sliver).
    pub fn is_flat(&self) -> bool {
        if self.vertices.len() < 3 {
            return true;
        }
        let (lo, hi) = self.bounds();
        let d = hi - lo;
        self.area() <= 1e-9 * (d.x * d.x + d.y * d.y)
    }

    /// The region scaled about the origin by `s` (a negative `s` turns it by π as well,
    /// which keeps the vertex order counter-clockwise).
    pub fn scaled(&self, s: f64) -> Region {
        Region {
            vertices: self.vertices.iter().map(|v| *v * s).collect(),
        }
    }

    /// The half-planes `normal·p ≥ offset` whose intersection is the region (its edges'
    /// inward normals); empty for a segment or a point.
    pub fn inward_planes(&self) -> Vec<(Vec2, f64)> {
        let n = self.vertices.len();
        if n < 3 {
            return Vec::new();
        }
        (0..n)
            .map(|i| {
                let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
                let d = b - a;
                let len = d.norm();
                let inward = Vec2::new(-d.y / len, d.x / len);
                (inward, inward.dot(a))
            })
            .collect()
    }

    /// Twice the signed area is not needed: the area (0 for a segment or a point).
    pub fn area(&self) -> f64 {
        let n = self.vertices.len();
        if n < 3 {
            return 0.0;
        }
        0.5 * (0..n)
            .map(|i| self.vertices[i].cross(self.vertices[(i + 1) % n]))
            .sum::<f64>()
    }

    /// A point well inside: the area centroid, or the vertex mean of a segment or point.
    pub fn centre(&self) -> Vec2 {
        let n = self.vertices.len();
        let mean = self.vertices.iter().fold(Vec2::new(0.0, 0.0), |s, v| s + *v) * (1.0 / n as f64);
        let area = self.area();
        if area <= 1e-14 {
            return mean;
        }
        // Centroid relative to the mean, for accuracy far from the origin.
        let mut c = Vec2::new(0.0, 0.0);
        for i in 0..n {
            let (a, b) = (self.vertices[i] - mean, self.vertices[(i + 1) % n] - mean);
            c = c + (a + b) * a.cross(b);
        }
        mean + c * (1.0 / (6.0 * area))
    }

    /// Whether every point of `other` lies in this region (up to `REGION_TOL`).
    pub fn contains(&self, other: &Region) -> bool {
        let n = self.vertices.len();
        match n {
            1 => other
                .vertices
                .iter()
                .all(|v| (*v - self.vertices[0]).norm() <= REGION_TOL),
            2 => {
                let (a, b) = (self.vertices[0], self.vertices[1]);
                other
                    .vertices
                    .iter()
                    .all(|v| crate::geometry::point_segment_distance(*v, a, b) <= REGION_TOL)
            }
            _ => self
                .inward_planes()
                .iter()
                .all(|&(normal, offset)| other.min_along(normal) - offset >= -REGION_TOL),
        }
    }

    /// The convex union with `other` when their union is convex (the hull adds no area
    /// beyond a relative 1e-9), else `None`.
    pub fn union_if_convex(&self, other: &Region) -> Option<Region> {
        let mut points = self.vertices.clone();
        points.extend_from_slice(&other.vertices);
        let hull = Region::hull(&points)?;
        let common = match other.inward_planes() {
            planes if planes.is_empty() => 0.0,
            planes => self.clip_all(&planes).map_or(0.0, |r| r.area()),
        };
        let union = self.area() + other.area() - common;
        (hull.area() <= union + 1e-9 * hull.area().max(1.0)).then_some(hull)
    }

    /// How far `q` lies inside: the least distance to a side for a polygon (negative
    /// outside), minus the distance for a segment or a point.
    pub fn depth(&self, q: Vec2) -> f64 {
        match self.vertices.len() {
            1 => -(q - self.vertices[0]).norm(),
            2 => -crate::geometry::point_segment_distance(q, self.vertices[0], self.vertices[1]),
            _ => self
                .inward_planes()
                .iter()
                .map(|&(n, c)| n.dot(q) - c)
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Axis-aligned bounds (lo, hi).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        crate::geometry::bounding_box(&self.vertices)
    }
}

/// Whether two points are closer than `REGION_TOL`.
fn close(a: Vec2, b: Vec2) -> bool {
    let d = a - b;
    d.x * d.x + d.y * d.y <= REGION_TOL * REGION_TOL
}

/// Drops consecutive (and wrap-around) repeats closer than `REGION_TOL`.
fn dedup(points: &mut Vec<Vec2>) {
    points.dedup_by(|a, b| close(*a, *b));
    while points.len() > 1 && close(points[0], points[points.len() - 1]) {
        points.pop();
    }
}

/// Minkowski sum of two convex polygons (counter-clockwise, ≥ 3 vertices each): both
/// start at their lowest vertex and their edges are merged in angle order.
fn merge_edges(a: &[Vec2], b: &[Vec2]) -> Region {
    let lowest = |v: &[Vec2]| {
        (0..v.len())
            .min_by(|&i, &j| v[i].y.total_cmp(&v[j].y).then(v[i].x.total_cmp(&v[j].x)))
            .expect("vertices")
    };
    let (ia, ib) = (lowest(a), lowest(b));
    let (n, m) = (a.len(), b.len());
    let pa = |k: usize| a[(ia + k) % n];
    let pb = |k: usize| b[(ib + k) % m];
    let mut out = Vec::with_capacity(n + m);
    let (mut i, mut j) = (0, 0);
    while i < n || j < m {
        out.push(pa(i) + pb(j));
        if i == n {
            j += 1;
            continue;
        }
        if j == m {
            i += 1;
            continue;
        }
        let cross = (pa(i + 1) - pa(i)).cross(pb(j + 1) - pb(j));
        if cross >= 0.0 {
            i += 1;
        }
        if cross <= 0.0 {
            j += 1;
        }
    }
    dedup(&mut out);
    Region { vertices: out }
}

/// Andrew's monotone chain: the hull counter-clockwise, collinear points dropped; one or
/// two points for a point or a segment.
fn convex_hull(points: &[Vec2]) -> Vec<Vec2> {
    let mut p: Vec<Vec2> = points.to_vec();
    crate::geometry::sort_for_hull(&mut p);
    p.dedup_by(|a, b| close(*a, *b));
    let mut hull = crate::geometry::monotone_chain(&p);
    if p.len() > 2 {
        dedup(&mut hull);
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(lo: f64, hi: f64) -> Region {
        Region::aabb(Vec2::new(lo, lo), Vec2::new(hi, hi)).unwrap()
    }

    #[test]
    fn clipping_a_square_through_its_middle_halves_it() {
        let s = square(0.0, 2.0);
        let half = s.clip(Vec2::new(1.0, 0.0), 1.0).unwrap();
        assert!((half.area() - 2.0).abs() < 1e-12);
        assert!(s.clip(Vec2::new(1.0, 0.0), 2.5).is_none(), "beyond the square: empty");
        let edge = s.clip(Vec2::new(1.0, 0.0), 2.0).unwrap();
        assert_eq!(edge.area(), 0.0, "a plane through a side leaves the side");
        assert!(edge.vertices().iter().all(|v| (v.x - 2.0).abs() < 1e-12));
    }

    #[test]
    fn minkowski_sum_of_two_squares_adds_sides_and_areas_as_expected() {
        let sum = square(0.0, 1.0).minkowski(&square(-0.5, 0.5));
        assert!((sum.area() - 4.0).abs() < 1e-12);
        assert_eq!(sum.bounds(), (Vec2::new(-0.5, -0.5), Vec2::new(1.5, 1.5)));
        let around_point = Region::point(Vec2::new(3.0, 1.0)).minkowski(&square(-0.5, 0.5));
        assert!((around_point.area() - 1.0).abs() < 1e-12);
        assert!((around_point.centre() - Vec2::new(3.0, 1.0)).norm() < 1e-12);
    }

    /// The merge of edge sequences gives the hull of all vertex sums.
    #[test]
    fn merged_minkowski_sums_equal_the_hull_of_vertex_sums() {
        let d = Region::regular(8, 0.5);
        let shapes = [
            square(0.0, 1.0),
            Region::hull(&[Vec2::new(0.0, 0.0), Vec2::new(3.0, 0.2), Vec2::new(1.0, 2.0)]).unwrap(),
            Region::hull(&[
                Vec2::new(-1.0, 0.0),
                Vec2::new(0.0, -1.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 1.0),
            ])
            .unwrap(),
            d.translated(Vec2::new(5.0, -2.0)),
        ];
        for shape in &shapes {
            let merged = shape.minkowski(&d);
            let sums: Vec<Vec2> = shape
                .vertices()
                .iter()
                .flat_map(|a| d.vertices().iter().map(move |b| *a + *b))
                .collect();
            let hull = Region::hull(&sums).unwrap();
            assert!(
                (merged.area() - hull.area()).abs() < 1e-12,
                "{} vs {}",
                merged.area(),
                hull.area()
            );
            assert!(merged.contains(&hull) && hull.contains(&merged));
        }
    }

    /// A first point a rounding error off the side through the corner below it must not
    /// cost the hull that corner (it once cut the corner off and merged two pieces into a
    /// hull larger than their union).
    #[test]
    fn the_hull_keeps_a_corner_below_a_nearly_collinear_first_point() {
        let points = [
            Vec2::new(-1.0000000000000002, 5.88),
            Vec2::new(-1.0, -1.0),
            Vec2::new(-1.0, 3.0),
            Vec2::new(2.9, -1.0),
            Vec2::new(5.88, -1.0),
            Vec2::new(5.88, 1.17),
        ];
        let hull = Region::hull(&points).unwrap();
        assert!(
            hull.vertices()
                .iter()
                .any(|v| (*v - Vec2::new(-1.0, -1.0)).norm() < 1e-12),
            "{:?}",
            hull.vertices()
        );
        assert!(hull.depth(Vec2::new(-0.9, -0.9)) > 0.0);
    }

    #[test]
    fn two_halves_of_a_square_merge_and_an_l_shape_does_not() {
        let left = Region::aabb(Vec2::new(0.0, 0.0), Vec2::new(1.2, 2.0)).unwrap();
        let right = Region::aabb(Vec2::new(0.8, 0.0), Vec2::new(2.0, 2.0)).unwrap();
        let whole = left.union_if_convex(&right).expect("overlapping halves of a box");
        assert!((whole.area() - 4.0).abs() < 1e-12);
        let top = Region::aabb(Vec2::new(0.0, 1.0), Vec2::new(2.0, 2.0)).unwrap();
        let post = Region::aabb(Vec2::new(0.0, 0.0), Vec2::new(1.0, 2.0)).unwrap();
        assert!(top.union_if_convex(&post).is_none(), "an L is not convex");
        assert!(whole.depth(Vec2::new(1.0, 1.0)) > 0.99 && whole.depth(Vec2::new(3.0, 1.0)) < 0.0);
    }

    /// A sliver that a clip left along a side (three vertices on one line) plus a polygon
    /// with a side parallel to it: the sum is the polygon swept along the sliver, not the
    /// self-intersecting outline the edge merge made of it (area 0.765 against 2.727).
    #[test]
    fn a_flat_sliver_sums_to_the_swept_polygon() {
        let d = Region::regular(16, 0.5);
        let sliver = Region {
            vertices: vec![Vec2::new(1.0, 0.3), Vec2::new(0.0, 0.3 - 2e-16), Vec2::new(-1.0, 0.3)],
        };
        assert!(sliver.is_flat());
        let sum = sliver.minkowski(&d);
        let swept = Region::hull(&[Vec2::new(1.0, 0.3), Vec2::new(-1.0, 0.3)])
            .unwrap()
            .minkowski(&d);
        assert!(
            (sum.area() - swept.area()).abs() < 1e-9,
            "{} vs {}",
            sum.area(),
            swept.area()
        );
        assert!(sum.area() > 2.7);
    }

    #[test]
    fn containment_is_checked_on_every_side() {
        let big = square(0.0, 2.0);
        assert!(big.contains(&square(0.5, 1.5)));
        assert!(big.contains(&big));
        assert!(!big.contains(&square(0.5, 2.1)));
        assert!(!square(0.5, 1.5).contains(&big));
        let segment = Region::hull(&[Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)]).unwrap();
        assert!(segment.contains(&Region::point(Vec2::new(1.0, 0.0))));
        assert!(!segment.contains(&Region::point(Vec2::new(1.0, 0.1))));
    }

    #[test]
    fn the_centre_of_a_triangle_is_its_centroid() {
        let t = Region::hull(&[Vec2::new(10.0, 10.0), Vec2::new(13.0, 10.0), Vec2::new(10.0, 13.0)]).unwrap();
        assert!((t.centre() - Vec2::new(11.0, 11.0)).norm() < 1e-12);
        assert!((t.area() - 4.5).abs() < 1e-12);
    }
}
