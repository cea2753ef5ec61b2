use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ContinuousCDF, Normal};

use super::*;
use crate::plan::{Belief, Step};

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

/// The probability counts a touch at the collision inflation, not at the planning one:
/// the same as a world inflated by it alone, and below the planning inflation's.
#[test]
fn the_probability_uses_the_collision_inflation() {
    let wall = vec![vec![[0.4, -50.0], [100.0, -50.0], [100.0, 50.0], [0.4, 50.0]]];
    let plan = plan_of(Vec2::ZERO, vec![mv(0.0, 0.0)]);
    let at = |inflation: f64, collision: Option<f64>| {
        let mut w = world_with(&wall, 0.05, 0.1);
        w.planner.inflation = inflation;
        w.planner.collision_inflation = collision;
        predicted_risk(&w, &plan).total
    };
    let (planning, body) = (at(0.15, None), at(0.1, None));
    assert!(planning > 2.0 * body, "{planning} vs {body}");
    assert_eq!(at(0.15, Some(0.1)), body);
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

/// 1–4 random convex quadrilaterals about the origin, some overlapping.
fn random_quadrilaterals(rng: &mut ChaCha8Rng) -> Vec<Vec<[f64; 2]>> {
    (0..rng.gen_range(1..=4))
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
        .collect()
}

/// 4–10 random Moves of up to 0.6 m per axis from `p`, a Scan before some of them.
fn random_walk(rng: &mut ChaCha8Rng, mut p: Vec2) -> Vec<Step> {
    let mut steps = Vec::new();
    for _ in 0..rng.gen_range(4..=10) {
        if rng.gen_bool(0.2) {
            steps.push(Step::Scan);
        }
        p = p + Vec2::new(rng.gen_range(-0.6..0.6), rng.gen_range(-0.6..0.6));
        steps.push(mv(p.x, p.y));
    }
    steps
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
        let polygons = random_quadrilaterals(&mut rng);
        let world = world_with(&polygons, rng.gen_range(0.02..0.1), rng.gen_range(0.02..0.3));
        let p = Vec2::new(rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0));
        let steps = random_walk(&mut rng, p);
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

/// A path-frame table: along-track σ linear, cross-track slower at first then faster (a
/// heading error), both from `sigma_scan`.
fn path_frame_table(sigma_scan: f64, along_rate: f64, cross_rate: f64) -> crate::path_frame::PathFrameModel {
    let times: Vec<f64> = (0..=10).map(|k| 2.0 * k as f64).collect();
    crate::path_frame::PathFrameModel {
        along: times.iter().map(|t| sigma_scan + along_rate * t).collect(),
        cross: times.iter().map(|t| sigma_scan + cross_rate * t * t / 20.0).collect(),
        times,
        reference_rate: along_rate,
    }
}

/// Monte Carlo of the direction-aware model, built here from its definition (M grows by
/// R diag(Δg_along, Δg_cross) Rᵀ with R the Move's direction, and by σ_start·I along the
/// first Move after a scan) and the true Moves as segments from a + M_a z to b + M_b z.
fn sampled_shaped_risk(world: &World, plan: &Plan, draws: usize, rng: &mut ChaCha8Rng) -> f64 {
    let cfg = &world.planner;
    let frame = cfg.path_frame.as_ref().expect("a path frame");
    let obstacles = world.inflated_polygons();
    let apply = |m: [[f64; 2]; 2], z: Vec2| Vec2::new(m[0][0] * z.x + m[0][1] * z.y, m[1][0] * z.x + m[1][1] * z.y);
    let mut hits = 0usize;
    for _ in 0..draws {
        let draw = |rng: &mut ChaCha8Rng| Vec2::new(StandardNormal.sample(rng), StandardNormal.sample(rng));
        let mut z = draw(rng);
        let s0 = cfg.uncertainty.sigma_scan;
        let mut m = [[s0, 0.0], [0.0, s0]];
        let (mut p, mut t) = (plan.start.position, 0.0);
        let mut hit = false;
        for step in &plan.steps {
            match *step {
                Step::Scan => {
                    z = draw(rng);
                    m = [[s0, 0.0], [0.0, s0]];
                    t = 0.0;
                }
                Step::Move { to, .. } => {
                    let (a0, c0) = frame.growth(t);
                    let (a1, c1) = frame.growth(t + cfg.step_time);
                    let (da, dc) = (a1 - a0, c1 - c0);
                    let phi = (to.y - p.y).atan2(to.x - p.x);
                    let (c, s) = (phi.cos(), phi.sin());
                    // The start-up jump, isotropic, along the first Move after a scan.
                    let j = if t == 0.0 { cfg.uncertainty.sigma_start } else { 0.0 };
                    let grown = [
                        [c * c * da + s * s * dc + j, c * s * (da - dc)],
                        [c * s * (da - dc), s * s * da + c * c * dc + j],
                    ];
                    let next = [[m[0][0] + grown[0][0], m[0][1] + grown[0][1]], [m[1][0] + grown[1][0], m[1][1] + grown[1][1]]];
                    let (a, b) = (p + apply(m, z), to + apply(next, z));
                    hit |= obstacles.iter().any(|o| o.distance_to_segment(a, b) <= 0.0);
                    m = next;
                    p = to;
                    t += cfg.step_time;
                }
            }
        }
        hits += hit as usize;
    }
    hits as f64 / draws as f64
}

/// The direction-aware probability of `plan` and `draws` samples of its model, asserted
/// within 4.5 standard errors plus 2 % of the probability (the hull's approximation):
/// (computed, sampled, standard error).
fn shaped_against_sampling(world: &World, plan: &Plan, draws: usize, rng: &mut ChaCha8Rng, case: usize) -> (f64, f64, f64) {
    let computed = predicted_risk(world, plan).total;
    let sampled = sampled_shaped_risk(world, plan, draws, rng);
    let se = (computed * (1.0 - computed) / draws as f64).sqrt();
    assert!(
        (computed - sampled).abs() <= 4.5 * se + 0.02 * computed + 2e-4,
        "case {case}: computed {computed}, sampled {sampled} (se {se})"
    );
    (computed, sampled, se)
}

/// Direction-aware σ: on seeded random worlds and turning plans the computed probability
/// (the hull of each Move's end sets) matches sampling of the model's true segments within
/// 4.5 standard errors plus 2 % of the probability (the hull's approximation), on at least
/// 25 non-trivial cases.
#[test]
fn the_direction_aware_probability_matches_sampling_of_its_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let draws = 40_000;
    let mut compared = 0;
    let mut largest_gap: f64 = 0.0;
    let mut relative = Vec::new();
    for case in 0..90 {
        let polygons = random_quadrilaterals(&mut rng);
        let sigma_scan = rng.gen_range(0.02..0.1);
        let along_rate = rng.gen_range(0.05..0.3);
        // The table's own ground: σ_rate its reference rate, growth as tabled.
        let mut world = world_with(&polygons, sigma_scan, along_rate);
        world.planner.path_frame = Some(path_frame_table(sigma_scan, along_rate, rng.gen_range(0.02..0.3)));
        world.planner.path_frame.as_ref().unwrap().validate().unwrap();
        let start = Vec2::new(rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0));
        let steps = random_walk(&mut rng, start);
        let plan = plan_of(start, steps);
        let (computed, sampled, se) = shaped_against_sampling(&world, &plan, draws, &mut rng, case);
        if computed > 0.01 && computed < 0.99 {
            compared += 1;
            largest_gap = largest_gap.max((computed - sampled).abs() / se);
            relative.push((computed - sampled) / computed);
        }
    }
    assert!(compared >= 25, "only {compared} non-trivial cases");
    relative.sort_by(f64::total_cmp);
    eprintln!(
        "largest |computed − sampled| / se over {compared} cases: {largest_gap:.2}; (computed − sampled) / computed from {:.4} to {:.4}",
        relative[0],
        relative[relative.len() - 1]
    );
}

/// Between two walls (a corridor along x), a cross-track σ below the along-track one
/// lowers the probability against the isotropic table (the larger axis at every time);
/// a table equal to the plain model's line gives its probability; and driving at a wall
/// head-on the along-track σ decides, so the cross-track one barely matters.
#[test]
fn direction_aware_sigma_follows_the_plans_direction() {
    let walls = vec![
        vec![[-1.0, 0.32], [6.0, 0.32], [6.0, 1.0], [-1.0, 1.0]],
        vec![[-1.0, -1.0], [6.0, -1.0], [6.0, -0.32], [-1.0, -0.32]],
    ];
    let mut world = world_with(&walls, 0.02, 0.01);
    let table = path_frame_table(0.02, 0.01, 0.004);
    let plan = plan_of(Vec2::ZERO, (1..=40).map(|i| mv(0.125 * i as f64, 0.0)).collect());
    world.planner.path_frame = Some(table.isotropic());
    let isotropic = predicted_risk(&world, &plan).total;
    world.planner.path_frame = Some(table.clone());
    let shaped = predicted_risk(&world, &plan).total;
    assert!(isotropic > 0.01 && shaped < 0.5 * isotropic, "corridor: {shaped} vs isotropic {isotropic}");

    // The plain model's line as a table.
    let mut line = world.clone();
    line.planner.path_frame = Some(crate::path_frame::PathFrameModel {
        times: vec![0.0, 100.0],
        along: vec![0.02, 0.02 + 100.0 * 0.01],
        cross: vec![0.02, 0.02 + 100.0 * 0.01],
        reference_rate: 0.01,
    });
    let plain = {
        let mut w = world.clone();
        w.planner.path_frame = None;
        predicted_risk(&w, &plan).total
    };
    assert!((predicted_risk(&line, &plan).total - plain).abs() < 1e-10 * plain, "{plain}");

    // Head-on at a wall 0.45 m past the plan's end.
    let wall = vec![vec![[5.45, -3.0], [7.0, -3.0], [7.0, 3.0], [5.45, 3.0]]];
    let mut head_on = world_with(&wall, 0.02, 0.01);
    head_on.planner.path_frame = Some(table.clone());
    let shaped_head_on = predicted_risk(&head_on, &plan).total;
    head_on.planner.path_frame = Some(table.isotropic());
    let isotropic_head_on = predicted_risk(&head_on, &plan).total;
    assert!(
        shaped_head_on > 1e-4 && (shaped_head_on - isotropic_head_on).abs() < 0.05 * isotropic_head_on,
        "head-on: {shaped_head_on} vs isotropic {isotropic_head_on}"
    );
}

/// Long walls (a tunnel 1.2 m wide and 30 m long, hundreds of σ) and plans that start near
/// one wall and turn to the middle: M's shear at the two ends of a Move would tilt such a
/// wall's far parts across the origin if the hull took the whole wall (the probability
/// went to 1 where sampling gives under 1e-4); clipped to the Move's reach it matches
/// sampling of the model's segments, on at least 8 non-trivial cases.
#[test]
fn direction_aware_probability_along_long_walls_matches_sampling() {
    let walls = vec![
        vec![[2.0, 0.6], [32.0, 0.6], [32.0, 4.0], [2.0, 4.0]],
        vec![[2.0, -4.0], [32.0, -4.0], [32.0, -0.6], [2.0, -0.6]],
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let draws = 40_000;
    let mut compared = 0;
    for case in 0..16 {
        let rate = rng.gen_range(0.004..0.02);
        let mut world = world_with(&walls, 0.02, rate);
        world.planner.step_time = 2.0;
        world.planner.path_frame = Some(path_frame_table(0.02, rate, rng.gen_range(0.3..1.0) * rate));
        let y0: f64 = rng.gen_range(-0.5..0.5);
        let start = Vec2::new(rng.gen_range(5.0..15.0), y0);
        let mut p = start;
        let mut steps = Vec::new();
        for k in 0..rng.gen_range(10..=25) {
            let y = p.y * if k < 6 { 0.7 } else { 1.0 };
            p = Vec2::new(p.x + 0.49, y);
            steps.push(mv(p.x, p.y));
        }
        let plan = plan_of(start, steps);
        let (computed, _, _) = shaped_against_sampling(&world, &plan, draws, &mut rng, case);
        if computed > 0.01 && computed < 0.99 {
            compared += 1;
        }
    }
    assert!(compared >= 8, "only {compared} non-trivial cases");
}

/// A start-up jump (σ_start): the probability matches sampling of the model (σ(t) with the
/// jump, one z per interval) on a plan that scans beside a wall and drives off along it; the
/// ground-rate and the direction-aware paths give the same probability when their model is
/// the plain one (each adds the jump itself); and the jump raises it.
#[test]
fn a_start_up_jump_matches_sampling_in_every_error_model() {
    let wall = vec![[-1.0, 0.35], [6.0, 0.35], [6.0, 0.6], [-1.0, 0.6]];
    let (scan, rate, jump) = (0.03, 0.05, 0.08);
    let mut world = world_with(&[wall], scan, rate);
    world.planner.uncertainty.sigma_start = jump;
    let mut steps: Vec<Step> = (1..=5).map(|i| mv(0.4 * i as f64, 0.0)).collect();
    steps.push(Step::Scan);
    steps.extend((6..=12).map(|i| mv(0.4 * i as f64, 0.0)));
    let plan = plan_of(Vec2::ZERO, steps);
    let computed = predicted_risk(&world, &plan).total;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let draws = 40_000;
    let sampled = sampled_risk(&world, &plan, draws, &mut rng);
    let se = (computed * (1.0 - computed) / draws as f64).sqrt();
    assert!(computed > 0.01, "a case worth checking: {computed}");
    assert!((computed - sampled).abs() <= 4.5 * se, "computed {computed}, sampled {sampled} (se {se})");

    let mut by_ground = world.clone();
    by_ground.planner.ground_rates = Some(crate::config::GroundRates { base: rate, patches: vec![] });
    assert!((predicted_risk(&by_ground, &plan).total - computed).abs() < 1e-12);
    let mut framed = world.clone();
    let times: Vec<f64> = (0..=10).map(|k| 2.0 * k as f64).collect();
    let line: Vec<f64> = times.iter().map(|t| scan + rate * t).collect();
    framed.planner.path_frame = Some(crate::path_frame::PathFrameModel {
        along: line.clone(),
        cross: line,
        times,
        reference_rate: rate,
    });
    let framed_risk = predicted_risk(&framed, &plan).total;
    assert!((framed_risk - computed).abs() < 1e-9 * computed, "{framed_risk} vs {computed}");

    let mut without = world.clone();
    without.planner.uncertainty.sigma_start = 0.0;
    let smaller = predicted_risk(&without, &plan).total;
    assert!(computed > 1.5 * smaller, "the jump changed little: {computed} vs {smaller}");
}
