//! A plan's collision probability under the planner's error model, computed, not bounded.
//!
//! The planner's model (the point mass's `planner` error, `PointMassError::Planner` in
//! bliss-sim): within one scan interval the position error is s(t)·z with one draw
//! z ~ N(0, I₂) per interval and s(t) = σ_scan + σ_rate·t the planner's σ. A Move from a to
//! b, along which the estimate and s both change linearly, puts the true point at
//! p(λ) + s(λ)·z, λ ∈ [0, 1] (the sign of z does not matter: z and −z are equally likely).
//! So the Move touches a convex obstacle O exactly when z lies in
//!
//!   H = ∪_λ (O − p(λ)) / s(λ) = conv((O − a)/s_a ∪ (O − b)/s_b),
//!
//! the union being the convex hull because (−p(λ), 1)/s(λ) runs along a straight segment
//! for linear p and s > 0 (a projective image of a segment), and the union of the
//! homothets c + r·O over a straight segment of (c, r) with r > 0 is the hull of its ends.
//! The interval's collision probability is the Gaussian measure of the union of these
//! hulls over its Moves and the world's (inflated) obstacles; intervals are independent
//! (a fresh z after every scan), so the plan's is 1 − Π (1 − P_interval).
//!
//! The measure of a union of convex polygons is integrated in polar coordinates: along the
//! ray at angle θ each polygon is one interval of radius [r₀, r₁] (exact, by clipping the
//! ray to its edges), the union of those intervals is exact, and a radius r of z is
//! ≥ r₀ with probability e^(−r₀²/2); the angle is integrated by adaptive Gauss–Kronrod
//! between the polygons' vertex angles, where the integrand is smooth but for the kinks
//! where two polygons' boundaries cross. Polygons farther than [`NEGLIGIBLE_RADIUS`] from
//! the origin carry under 1e-15 and are dropped.
//!
//! With `ground_rates` (σ_rate by ground) s grows within each Move at the rate of the ground
//! at the Move's midpoint, so s is still linear along every Move and the hull above is
//! still exact; the plan's start has the uncertainty model's σ for its time since the scan
//! (its σ_rate is the largest of the grounds', so that is conservative).
//!
//! With `path_frame` (σ along and across the direction of travel) the error is M·z with M
//! a symmetric matrix grown by each Move's direction ([`crate::path_frame`]). The Move's
//! hit set is then {z : [a + M_a z, b + M_b z] meets O}, which is the hull of
//! M_a⁻¹(O − a) and M_b⁻¹(O − b) when M_b is a multiple of M_a and close to it otherwise
//! (M changes by a few per cent over one Move): [`shaped_hit_set`] takes that hull, and the
//! tests measure its error against sampling the segments themselves.
//!
//! This is what the union bound of `plan_risk` over-counts: the same z is behind every step
//! of an interval, so the steps' events overlap, and the bound sums them.

use std::f64::consts::TAU;

use crate::error_shape::{interval_count, move_errors};
use crate::geometry::{ConvexPolygon, Vec2};
use crate::path_frame::Sym2;
use crate::plan::Plan;
use crate::world::World;

/// Radius (in σ units) beyond which a standard 2-D normal has under 1e-15 of its mass
/// (e^(−r²/2) at r = 8.4 is 2.2e-16).
pub const NEGLIGIBLE_RADIUS: f64 = 8.4;

/// Smallest σ used for a Move's end, m: a σ of 0 would put its hit set at infinity.
const SIGMA_FLOOR: f64 = 1e-9;

/// Absolute tolerance of the angular integral per piece (of ∫ f dθ, f ≤ 1).
const PIECE_TOLERANCE: f64 = 1e-12;

/// A plan's collision probability under the planner's model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PredictedRisk {
    /// Probability that the true path touches an obstacle in each scan interval (the first
    /// from the plan's start to its first Scan, then one per Scan; a Scan the plan ends
    /// with leaves an empty last interval).
    pub per_interval: Vec<f64>,
    /// Probability that it touches one anywhere: 1 − Π (1 − per_interval).
    pub total: f64,
}

/// The collision probability of `plan` in `world` (its obstacles grown by the planner's
/// collision inflation, [`World::collision_polygons`], its planner's step time and error model: isotropic, by ground, or by direction, [`move_errors`]).
pub fn predicted_risk(world: &World, plan: &Plan) -> PredictedRisk {
    let obstacles = world.collision_polygons();
    let mut hits: Vec<Vec<Vec<Vec2>>> = vec![Vec::new(); interval_count(&plan.steps)];
    for m in move_errors(world, &plan.start, &plan.steps) {
        for poly in &obstacles {
            let hull = if m.start.is_scalar() && m.end.is_scalar() {
                hit_set(poly, m.from, m.to, m.start.xx, m.end.xx)
            } else {
                shaped_hit_set(poly, m.from, m.to, m.start, m.end)
            };
            if distance_from_origin(&hull) < NEGLIGIBLE_RADIUS {
                hits[m.interval].push(hull);
            }
        }
    }
    let per_interval: Vec<f64> = hits.iter().map(|h| union_probability(h)).collect();
    let clear: f64 = per_interval.iter().map(|q| 1.0 - q).product();
    PredictedRisk {
        per_interval,
        total: (1.0 - clear).clamp(0.0, 1.0),
    }
}

/// The set of standard-normal draws z for which the segment from a + s_a·z to b + s_b·z
/// touches `poly`: the convex hull of (poly − a)/s_a and (poly − b)/s_b, counter-clockwise.
pub fn hit_set(poly: &ConvexPolygon, a: Vec2, b: Vec2, sigma_a: f64, sigma_b: f64) -> Vec<Vec2> {
    let (sa, sb) = (sigma_a.max(SIGMA_FLOOR), sigma_b.max(SIGMA_FLOOR));
    let mut points: Vec<Vec2> = poly
        .vertices()
        .iter()
        .map(|&v| (v - a).scale(1.0 / sa))
        .chain(poly.vertices().iter().map(|&v| (v - b).scale(1.0 / sb)))
        .collect();
    convex_hull(&mut points)
}

/// The hit set of a Move whose error matrix goes from `m_a` to `m_b` (direction-aware):
/// the convex hull of M_a⁻¹(poly − a) and M_b⁻¹(poly − b). Exact when M_b is a multiple of
/// M_a (as [`hit_set`]); otherwise the true set {z : [a + M_a z, b + M_b z] meets poly}
/// is not convex and this hull approximates it to second order in the Move's change of
/// shape (tests measure it against sampling).
pub fn shaped_hit_set(poly: &ConvexPolygon, a: Vec2, b: Vec2, m_a: Sym2, m_b: Sym2) -> Vec<Vec2> {
    let floor = |m: Sym2| {
        if m.smallest_eigenvalue() < SIGMA_FLOOR {
            m + Sym2::scalar(SIGMA_FLOOR)
        } else {
            m
        }
    };
    let (ma, mb) = (floor(m_a), floor(m_b));
    // Only the part of the obstacle within NEGLIGIBLE_RADIUS·σ_max of the Move can be hit
    // by a draw with mass: the rest, mapped by M⁻¹ at the two ends, would shear the hull of
    // a long wall far from the true set (a wall 1,000 σ long sheared by 1 % moves 10 σ).
    let reach = NEGLIGIBLE_RADIUS * ma.largest_eigenvalue().max(mb.largest_eigenvalue());
    let lo = Vec2::new(a.x.min(b.x) - reach, a.y.min(b.y) - reach);
    let hi = Vec2::new(a.x.max(b.x) + reach, a.y.max(b.y) + reach);
    let near = clip_to_box(poly.vertices(), lo, hi);
    if near.len() < 3 {
        return Vec::new();
    }
    let mut points: Vec<Vec2> = near
        .iter()
        .map(|&v| ma.solve(v - a))
        .chain(near.iter().map(|&v| mb.solve(v - b)))
        .collect();
    convex_hull(&mut points)
}

/// A convex polygon clipped to the box [lo, hi] (Sutherland–Hodgman; empty or degenerate
/// when they do not overlap).
fn clip_to_box(vertices: &[Vec2], lo: Vec2, hi: Vec2) -> Vec<Vec2> {
    // Keep where f(v) ≥ 0 for each of the four sides.
    let sides: [&dyn Fn(Vec2) -> f64; 4] = [&|v| v.x - lo.x, &|v| hi.x - v.x, &|v| v.y - lo.y, &|v| hi.y - v.y];
    let mut poly: Vec<Vec2> = vertices.to_vec();
    for f in sides {
        if poly.is_empty() {
            break;
        }
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            let (fp, fq) = (f(p), f(q));
            if fp >= 0.0 {
                out.push(p);
            }
            if (fp >= 0.0) != (fq >= 0.0) {
                out.push(p + (q - p).scale(fp / (fp - fq)));
            }
        }
        poly = out;
    }
    poly
}

/// Counter-clockwise convex hull, collinear points dropped.
fn convex_hull(points: &mut [Vec2]) -> Vec<Vec2> {
    crate::geometry::sort_for_hull(points);
    crate::geometry::monotone_chain(points)
}

/// Distance from the origin to a counter-clockwise convex polygon (0 inside).
fn distance_from_origin(poly: &[Vec2]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return f64::INFINITY;
    }
    let inside = (0..n).all(|i| (poly[(i + 1) % n] - poly[i]).cross(Vec2::ZERO - poly[i]) >= 0.0);
    if inside {
        return 0.0;
    }
    (0..n)
        .map(|i| crate::geometry::point_segment_distance(Vec2::ZERO, poly[i], poly[(i + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// The radii [r₀, r₁] at which the ray from the origin in direction `u` is inside the
/// counter-clockwise convex polygon `poly` (r₁ may be ∞ only for an unbounded polygon,
/// never here), or None.
fn ray_interval(poly: &[Vec2], u: Vec2) -> Option<(f64, f64)> {
    let n = poly.len();
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for i in 0..n {
        let (v, w) = (poly[i], poly[(i + 1) % n]);
        let d = w - v;
        // Inside is left of each edge: cross(d, x − v) ≥ 0, i.e. c + r·k ≥ 0.
        let c = d.cross(Vec2::ZERO - v);
        let k = d.cross(u);
        if k > 0.0 {
            lo = lo.max(-c / k);
        } else if k < 0.0 {
            hi = hi.min(-c / k);
        } else if c < 0.0 {
            return None;
        }
        if lo >= hi {
            return None;
        }
    }
    Some((lo, hi))
}

/// Probability that a ray's radius r (of a standard 2-D normal draw, P(r ≥ x) = e^(−x²/2))
/// falls in the union of `intervals` (sorted in place).
fn radial_mass(intervals: &mut [(f64, f64)]) -> f64 {
    intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tail = |r: f64| if r.is_finite() { (-0.5 * r * r).exp() } else { 0.0 };
    let mut mass = 0.0;
    let mut current: Option<(f64, f64)> = None;
    for &(a, b) in intervals.iter() {
        match current {
            Some((ca, cb)) if a <= cb => current = Some((ca, cb.max(b))),
            Some((ca, cb)) => {
                mass += tail(ca) - tail(cb);
                current = Some((a, b));
            }
            None => current = Some((a, b)),
        }
    }
    if let Some((ca, cb)) = current {
        mass += tail(ca) - tail(cb);
    }
    mass
}

/// The arc of directions from the origin that meet a counter-clockwise convex polygon:
/// (centre angle, half-width), or None when the origin is inside or on it (every
/// direction).
fn angular_span(poly: &[Vec2]) -> Option<(f64, f64)> {
    if distance_from_origin(poly) <= 0.0 {
        return None;
    }
    let centroid = poly.iter().fold(Vec2::ZERO, |acc, &v| acc + v).scale(1.0 / poly.len() as f64);
    let centre = centroid.y.atan2(centroid.x);
    let offsets = poly.iter().map(|v| {
        let d = v.y.atan2(v.x) - centre;
        (d + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI
    });
    let (lo, hi) = offsets.fold((0.0f64, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
    let mid = centre + 0.5 * (lo + hi);
    Some((mid, 0.5 * (hi - lo)))
}

/// Whether direction `theta` lies in the arc `span` (or `span` is every direction).
fn in_span(span: Option<(f64, f64)>, theta: f64) -> bool {
    span.is_none_or(|(mid, half)| {
        let d = (theta - mid + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
        d.abs() <= half
    })
}

/// Gaussian measure of the union of counter-clockwise convex polygons.
///
/// The angle is cut at every vertex's direction, so on each piece a polygon's arc of
/// directions either covers the piece or misses it: each piece integrates only the
/// polygons whose arc holds its middle (the others' rays are empty there), which is exact
/// and keeps the cost near the polygons' overlap rather than their number squared.
pub fn union_probability(polygons: &[Vec<Vec2>]) -> f64 {
    let polygons: Vec<&Vec<Vec2>> = polygons.iter().filter(|p| p.len() >= 3).collect();
    if polygons.is_empty() {
        return 0.0;
    }
    let spans: Vec<Option<(f64, f64)>> = polygons.iter().map(|p| angular_span(p)).collect();
    let breaks = vertex_directions(&polygons);
    let integral: f64 = breaks
        .windows(2)
        .map(|w| {
            let middle = 0.5 * (w[0] + w[1]);
            let here: Vec<&Vec<Vec2>> = polygons
                .iter()
                .zip(&spans)
                .filter(|(_, &span)| in_span(span, middle))
                .map(|(p, _)| *p)
                .collect();
            if here.is_empty() {
                0.0
            } else {
                adaptive_kronrod(&|theta| ray_mass(&here, theta), w[0], w[1], PIECE_TOLERANCE, 30)
            }
        })
        .sum();
    (integral / TAU).clamp(0.0, 1.0)
}

/// The directions of every polygon vertex in [0, 2π], with 0 and 2π, sorted and deduplicated.
fn vertex_directions(polygons: &[&Vec<Vec2>]) -> Vec<f64> {
    let mut breaks: Vec<f64> = polygons
        .iter()
        .flat_map(|p| p.iter())
        .filter(|v| v.norm() > 0.0)
        .map(|v| v.y.atan2(v.x).rem_euclid(TAU))
        .collect();
    breaks.push(0.0);
    breaks.push(TAU);
    breaks.sort_by(f64::total_cmp);
    breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
    breaks
}

/// The probability mass along the ray at angle `theta` inside the union of `polygons`.
fn ray_mass(polygons: &[&Vec<Vec2>], theta: f64) -> f64 {
    let u = Vec2::new(theta.cos(), theta.sin());
    let mut intervals: Vec<(f64, f64)> = polygons.iter().filter_map(|p| ray_interval(p, u)).collect();
    radial_mass(&mut intervals)
}

/// The union's measure integrating every polygon on every piece (no arc filter): the
/// reference the filtered integral is tested against.
#[cfg(test)]
pub(crate) fn union_probability_unfiltered(polygons: &[Vec<Vec2>]) -> f64 {
    let polygons: Vec<&Vec<Vec2>> = polygons.iter().filter(|p| p.len() >= 3).collect();
    if polygons.is_empty() {
        return 0.0;
    }
    let integral: f64 = vertex_directions(&polygons)
        .windows(2)
        .map(|w| adaptive_kronrod(&|theta| ray_mass(&polygons, theta), w[0], w[1], PIECE_TOLERANCE, 30))
        .sum();
    (integral / TAU).clamp(0.0, 1.0)
}

/// ∫ₐᵇ f by Gauss–Kronrod (7, 15), bisecting until the two rules agree within `tolerance`.
fn adaptive_kronrod(f: &impl Fn(f64) -> f64, a: f64, b: f64, tolerance: f64, depth: u32) -> f64 {
    const XK: [f64; 8] = [
        0.991_455_371_120_812_6,
        0.949_107_912_342_758_5,
        0.864_864_423_359_769_1,
        0.741_531_185_599_394_4,
        0.586_087_235_467_691_1,
        0.405_845_151_377_397_2,
        0.207_784_955_007_898_5,
        0.0,
    ];
    const WK: [f64; 8] = [
        0.022_935_322_010_529_22,
        0.063_092_092_629_978_55,
        0.104_790_010_322_250_2,
        0.140_653_259_715_525_9,
        0.169_004_726_639_267_9,
        0.190_350_578_064_785_4,
        0.204_432_940_075_298_9,
        0.209_482_141_084_727_8,
    ];
    const WG: [f64; 4] = [
        0.129_484_966_168_869_7,
        0.279_705_391_489_276_7,
        0.381_830_050_505_118_9,
        0.417_959_183_673_469_4,
    ];
    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
    if half <= 0.0 {
        return 0.0;
    }
    let centre = f(mid);
    let (mut kronrod, mut gauss) = (WK[7] * centre, WG[3] * centre);
    for i in 0..7 {
        let x = half * XK[i];
        let sum = f(mid - x) + f(mid + x);
        kronrod += WK[i] * sum;
        if i % 2 == 1 {
            gauss += WG[i / 2] * sum;
        }
    }
    let (kronrod, gauss) = (kronrod * half, gauss * half);
    if (kronrod - gauss).abs() <= tolerance || depth == 0 {
        kronrod
    } else {
        adaptive_kronrod(f, a, mid, 0.5 * tolerance, depth - 1) + adaptive_kronrod(f, mid, b, 0.5 * tolerance, depth - 1)
    }
}

#[cfg(test)]
mod tests;
