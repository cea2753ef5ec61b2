use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ContinuousCDF, Normal};

use super::*;
use crate::plan::Belief;

/// A world whose obstacles are `polygons` (vertex lists), σ(t) = σ_scan + σ_rate·t.
fn world_with(polygons: &[Vec<[f64; 2]>], sigma_scan: f64, sigma_rate: f64) -> World {
    let mut text = String::from("name='t'\nstart=[-150.0,-150.0]\ngoal=[150.0,150.0]\nbounds={min=[-200.0,-200.0],max=[200.0,200.0]}\n");
    for (i, p) in polygons.iter().enumerate() {
        let vs: Vec<String> = p.iter().map(|v| format!("[{}, {}]", v[0], v[1])).collect();
        text.push_str(&format!("[[obstacles]]\nname='o{i}'\nvertices=[{}]\n", vs.join(", ")));
    }
    let mut world = World::from_toml_str(&text, "t").expect("valid test world");
    world.planner.uncertainty.sigma_scan = sigma_scan;
    world.planner.uncertainty.sigma_rate = sigma_rate;
    world
}

fn plan_of(start: Vec2, steps: Vec<Step>) -> Plan {
    Plan {
        start: Belief::scanned_at(start),
        steps,
        horizon: 0,
        objective: 0.0,
    }
}

fn mv(x: f64, y: f64) -> Step {
    Step::Move {
        to: Vec2::new(x, y),
        sigma: 0.0,
    }
}

/// Standing still beside a long wall at distance d, the probability of touching it is the
/// normal tail Φ(−d/σ) at the step's largest σ (its end): the hit set of a zero-length
/// Move is the larger of its two homothets.
#[test]
fn standing_beside_a_wall_is_the_normal_tail() {
    let d = 0.3;
    let world = world_with(&[vec![[d, -50.0], [d + 100.0, -50.0], [d + 100.0, 50.0], [d, 50.0]]], 0.05, 0.1);
    let wall = &world.inflated_polygons()[0];
    let distance = wall.distance_to_point(Vec2::ZERO);
    let sigma_end = world.planner.uncertainty.sigma(world.planner.step_time);
    let risk = predicted_risk(&world, &plan_of(Vec2::ZERO, vec![mv(0.0, 0.0)]));
    let expected = Normal::standard().sf(distance / sigma_end);
    assert!(expected > 1e-4, "a case worth checking: {expected}");
    assert!(
        (risk.total - expected).abs() < 1e-9 * expected.max(1e-6) + 1e-12,
        "{} vs Φ(−{distance}/{sigma_end}) = {expected}",
        risk.total
    );
    // No obstacle within reach: exactly 0.
    let far = world_with(&[vec![[50.0, -1.0], [51.0, -1.0], [51.0, 1.0], [50.0, 1.0]]], 0.05, 0.1);
    assert_eq!(predicted_risk(&far, &plan_of(Vec2::ZERO, vec![mv(0.0, 0.0)])).total, 0.0);
}

/// A scan starts a fresh draw: two identical intervals give 1 − (1 − p)².
#[test]
fn intervals_are_independent() {
    let world = world_with(&[vec![[0.25, -5.0], [2.0, -5.0], [2.0, 5.0], [0.25, 5.0]]], 0.05, 0.1);
    let one = predicted_risk(&world, &plan_of(Vec2::ZERO, vec![mv(0.0, 0.0)]));
    let two = predicted_risk(&world, &plan_of(Vec2::ZERO, vec![mv(0.0, 0.0), Step::Scan, mv(0.0, 0.0)]));
    assert_eq!(two.per_interval.len(), 2);
    let p = one.total;
    assert!((two.total - (1.0 - (1.0 - p) * (1.0 - p))).abs() < 1e-12, "{} vs {p}", two.total);
}

/// Monte Carlo of the planner's error model itself: one z per scan interval, the true
/// Move from a + s_a·z to b + s_b·z, a collision when it comes within 0 of an inflated
/// obstacle (`ConvexPolygon::distance_to_segment`, a code path the estimator does not use).
fn sampled_risk(world: &World, plan: &Plan, draws: usize, rng: &mut ChaCha8Rng) -> f64 {
    let cfg = &world.planner;
    let obstacles = world.inflated_polygons();
    let mut hits = 0usize;
    for _ in 0..draws {
        let mut z = Vec2::new(StandardNormal.sample(rng), StandardNormal.sample(rng));
        let (mut p, mut t) = (plan.start.position, plan.start.time_since_scan);
        let mut hit = false;
        for step in &plan.steps {
            match *step {
                Step::Scan => {
                    z = Vec2::new(StandardNormal.sample(rng), StandardNormal.sample(rng));
                    t = 0.0;
                }
                Step::Move { to, .. } => {
                    let t_next = t + cfg.step_time;
                    let a = p + z.scale(cfg.uncertainty.sigma(t));
                    let b = to + z.scale(cfg.uncertainty.sigma(t_next));
                    hit |= obstacles.iter().any(|o| o.distance_to_segment(a, b) <= 0.0);
                    p = to;
                    t = t_next;
                }
            }
        }
        hits += hit as usize;
    }
    hits as f64 / draws as f64
}

/// On seeded random worlds (1–4 convex quadrilaterals, some overlapping) and random plans
/// (4–10 Moves of up to 0.6 m, scans between), the computed probability matches sampling
/// of the planner's model within 4.5 standard errors, and at least 25 of the cases are not
/// trivial (0.01 < p < 0.99).
#[test]
fn the_probability_matches_sampling_of_the_planner_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let draws = 40_000;
    let mut compared = 0;
    for case in 0..60 {
        let polygons: Vec<Vec<[f64; 2]>> = (0..rng.gen_range(1..=4))
            .map(|_| {
                let (cx, cy) = (rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5));
                let r = rng.gen_range(0.2..0.6);
                let phase: f64 = rng.gen_range(0.0..1.5);
                (0..4)
                    .map(|k| {
                        let a = phase + k as f64 * std::f64::consts::FRAC_PI_2 + rng.gen_range(-0.3..0.3);
                        [cx + r * a.cos(), cy + r * a.sin()]
                    })
                    .collect()
            })
            .collect();
        let world = world_with(&polygons, rng.gen_range(0.02..0.1), rng.gen_range(0.02..0.3));
        let mut p = Vec2::new(rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0));
        let mut steps = Vec::new();
        for _ in 0..rng.gen_range(4..=10) {
            if rng.gen_bool(0.2) {
                steps.push(Step::Scan);
            }
            p = p + Vec2::new(rng.gen_range(-0.6..0.6), rng.gen_range(-0.6..0.6));
            steps.push(mv(p.x, p.y));
        }
        let plan = plan_of(Vec2::new(rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0)), steps);
        let computed = predicted_risk(&world, &plan).total;
        let sampled = sampled_risk(&world, &plan, draws, &mut rng);
        let se = (computed * (1.0 - computed) / draws as f64).sqrt();
        assert!(
            (computed - sampled).abs() <= 4.5 * se + 2e-4,
            "case {case}: computed {computed}, sampled {sampled} (se {se})"
        );
        if computed > 0.01 && computed < 0.99 {
            compared += 1;
        }
    }
    assert!(compared >= 25, "only {compared} non-trivial cases");
}

/// The arc filter is exact: on seeded random sets of 1–40 convex polygons (hit sets of
/// random Moves past random quadrilaterals, so they overlap as a plan's do, some holding
/// the origin), integrating only the polygons whose arc holds each piece gives the measure
/// of integrating every polygon everywhere, within 1e-10, on at least 150 cases with a
/// probability above 1e-6.
#[test]
fn the_arc_filter_changes_no_probability() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut compared = 0;
    for case in 0..200 {
        let obstacles: Vec<ConvexPolygon> = (0..rng.gen_range(1..=4))
            .map(|_| {
                let (cx, cy) = (rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5));
                let r = rng.gen_range(0.2..0.6);
                let phase: f64 = rng.gen_range(0.0..1.5);
                let vs: Vec<Vec2> = (0..4)
                    .map(|k| {
                        let a = phase + k as f64 * std::f64::consts::FRAC_PI_2 + rng.gen_range(-0.3..0.3);
                        Vec2::new(cx + r * a.cos(), cy + r * a.sin())
                    })
                    .collect();
                ConvexPolygon::new(&vs).expect("a convex quadrilateral")
            })
            .collect();
        let (sigma_scan, sigma_rate) = (rng.gen_range(0.02..0.1), rng.gen_range(0.05..0.5));
        let mut hits = Vec::new();
        let mut p = Vec2::new(rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0));
        let mut t = 0.0;
        for _ in 0..rng.gen_range(1..=10) {
            let q = p + Vec2::new(rng.gen_range(-0.6..0.6), rng.gen_range(-0.6..0.6));
            for o in &obstacles {
                hits.push(hit_set(o, p, q, sigma_scan + sigma_rate * t, sigma_scan + sigma_rate * (t + 0.5)));
            }
            p = q;
            t += 0.5;
        }
        let (filtered, every) = (union_probability(&hits), union_probability_unfiltered(&hits));
        assert!((filtered - every).abs() <= 1e-10, "case {case}: filtered {filtered}, unfiltered {every}");
        if every > 1e-6 {
            compared += 1;
        }
    }
    assert!(compared >= 150, "only {compared} cases with a probability above 1e-6");
}

/// σ by ground: the planner's model sampled with σ growing at each Move's midpoint ground
/// rate (a slow base ground, a fast patch over x > 0), against the computed probability;
/// with every rate equal to the model's it is the model's probability exactly; and the
/// patch changes it.
#[test]
fn sigma_grown_by_the_ground_matches_sampling_and_reduces_to_the_plain_model() {
    let wall = vec![[0.6, -0.3], [2.0, -0.3], [2.0, -0.1], [0.6, -0.1]];
    let mut world = world_with(&[wall], 0.03, 0.2);
    let text = world.to_toml() + "\n[[terrain.patches]]\nname = 'fast'\nvertices = [[0.0, -5.0], [5.0, -5.0], [5.0, 5.0], [0.0, 5.0]]\nfriction = 0.1\n";
    world = World::from_toml_str(&text, "t").expect("world with a patch");
    world.planner.uncertainty.sigma_scan = 0.03;
    world.planner.uncertainty.sigma_rate = 0.2;
    let plan = plan_of(
        Vec2::new(-1.0, 0.0),
        (1..=8).map(|i| mv(-1.0 + 0.35 * i as f64, 0.0)).collect(),
    );
    let plain = predicted_risk(&world, &plan).total;
    let mut same = world.clone();
    same.planner.ground_rates = Some(crate::config::GroundRates { base: 0.2, patches: vec![0.2] });
    assert!((predicted_risk(&same, &plan).total - plain).abs() < 1e-12);

    let (slow, fast) = (0.02, 0.2);
    let mut by_ground = world.clone();
    by_ground.planner.ground_rates = Some(crate::config::GroundRates { base: slow, patches: vec![fast] });
    let computed = predicted_risk(&by_ground, &plan).total;
    let mut all_slow = world.clone();
    all_slow.planner.ground_rates = Some(crate::config::GroundRates { base: slow, patches: vec![slow] });
    let slower = predicted_risk(&all_slow, &plan).total;
    // The ground matters (either way: a thin wall is hit less often under a larger σ).
    assert!((computed - slower).abs() > 0.05 && (computed - plain).abs() > 0.05, "{slower}, {computed}, {plain}");

    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let draws = 40_000;
    let obstacles = by_ground.inflated_polygons();
    let rate_at = |p: Vec2| if p.x >= 0.0 { fast } else { slow };
    let mut hits = 0usize;
    for _ in 0..draws {
        let z = Vec2::new(StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
        let (mut p, mut s) = (plan.start.position, 0.03);
        let mut hit = false;
        for step in &plan.steps {
            if let Step::Move { to, .. } = *step {
                let s_next = s + rate_at((p + to).scale(0.5)) * by_ground.planner.step_time;
                hit |= obstacles.iter().any(|o| o.distance_to_segment(p + z.scale(s), to + z.scale(s_next)) <= 0.0);
                p = to;
                s = s_next;
            }
        }
        hits += hit as usize;
    }
    let sampled = hits as f64 / draws as f64;
    let se = (computed * (1.0 - computed) / draws as f64).sqrt();
    assert!(computed > 0.01, "a case worth checking: {computed}");
    assert!((computed - sampled).abs() <= 4.5 * se, "computed {computed}, sampled {sampled} (se {se})");
}
