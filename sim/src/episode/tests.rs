use super::*;
use bliss_planner::{plan_risk, predicted_risk, Plan, PlanReport, PlannerError, RefineStatus, SolveStats, Vec2};

use crate::episode::refinement::RefineMode;
use crate::plants::{Collision, MoveResult, ScanResult};

/// Goes straight to the goal set, scans there (the final scan), then is done.
struct FinalScan;

impl Planner for FinalScan {
    fn name(&self) -> &'static str {
        "final-scan"
    }
    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let cfg = &world.planner;
        let steps = if belief.time_since_scan == 0.0 && (belief.position - world.goal).norm() < 1e-9 {
            Vec::new()
        } else {
            vec![
                Step::Move {
                    to: world.goal,
                    sigma: cfg.uncertainty.sigma(cfg.step_time),
                },
                Step::Scan,
            ]
        };
        Ok(PlanReport {
            status: PlanStatus::Feasible,
            plan: Some(Plan {
                start: *belief,
                steps,
                horizon: 2,
                objective: 0.0,
            }),
            stats: SolveStats::default(),
        })
    }
}

/// Exact, and touches an obstacle while it scans.
struct TouchesWhileScanning {
    at: Vec2,
}

impl Plant for TouchesWhileScanning {
    fn name(&self) -> &'static str {
        "toucher"
    }
    fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
        self.at = world.start;
        Ok(())
    }
    fn set_collision_distance(&mut self, _distance: f64) {}
    fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
        self.at = to;
        Ok(MoveResult::default())
    }
    fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
        Ok(ScanResult {
            measured: self.at,
            collisions: vec![Collision {
                time: 1.0,
                link: "head".into(),
                obstacle: "rock".into(),
                point: self.at,
            }],
            min_clearance: 0.0,
        })
    }
    fn estimate(&self) -> Vec2 {
        self.at
    }
    fn truth(&self) -> Vec2 {
        self.at
    }
}

/// Stands at the goal: each call plans `moves[i]` zero-length moves and a scan with
/// risk horizon `horizons[i]`, records the Δc its world had and the plan, and after
/// the script returns the empty plan.
struct Scripted {
    moves: Vec<usize>,
    horizons: Vec<usize>,
    seen: std::sync::Mutex<Vec<(f64, Plan)>>,
}

impl Planner for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let cfg = &world.planner;
        let mut seen = self.seen.lock().unwrap();
        let call = seen.len();
        let (steps, horizon) = match (self.moves.get(call), self.horizons.get(call)) {
            (Some(&k), Some(&h)) => {
                let mut steps: Vec<Step> = (1..=k)
                    .map(|j| Step::Move {
                        to: belief.position,
                        sigma: cfg.uncertainty.sigma(belief.time_since_scan + j as f64 * cfg.step_time),
                    })
                    .collect();
                steps.push(Step::Scan);
                (steps, h)
            }
            _ => (Vec::new(), 1),
        };
        let plan = Plan {
            start: *belief,
            steps,
            horizon,
            objective: 0.0,
        };
        seen.push((cfg.risk, plan.clone()));
        Ok(PlanReport {
            status: PlanStatus::Feasible,
            plan: Some(plan),
            stats: SolveStats::default(),
        })
    }
}

/// Moves exactly as told, sees exactly where it is.
struct Exact(Vec2);

impl Plant for Exact {
    fn name(&self) -> &'static str {
        "exact"
    }
    fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
        self.0 = world.start;
        Ok(())
    }
    fn set_collision_distance(&mut self, _distance: f64) {}
    fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
        self.0 = to;
        Ok(MoveResult::default())
    }
    fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
        Ok(ScanResult {
            measured: self.0,
            collisions: Vec::new(),
            min_clearance: f64::INFINITY,
        })
    }
    fn estimate(&self) -> Vec2 {
        self.0
    }
    fn truth(&self) -> Vec2 {
        self.0
    }
}

/// Start and goal at (0.1, 0); `obstacles` blocks to the east, the nearest 0.4 m away,
/// so a robot standing at the goal takes a risk that grows with its blind time.
fn budget_world(risk: f64, semantics: &str, measure: RiskMeasure, obstacles: usize) -> World {
    let mut text = format!(
        "name='t'\nstart=[0.1,0.0]\ngoal=[0.1,0.0]\nbounds={{min=[-1.0,-1.0],max=[20.0,20.0]}}\n[planner]\nrisk={risk}\nrisk_semantics='{semantics}'\nrisk_measure='{measure}'\n"
    );
    for i in 0..obstacles {
        let x = 0.5 + 0.3 * i as f64;
        text.push_str(&format!(
            "[[obstacles]]\nname='o{i}'\nvertices=[[{x},-1.0],[{},-1.0],[{},1.0],[{x},1.0]]\n",
            x + 0.2,
            x + 0.2
        ));
    }
    World::from_toml_str(&text, "t").unwrap()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Under episode semantics with carried budgets, call i sees what the executed steps
    /// of calls 0..i left of Δc (in the union bound Δc minus each step's risk under its
    /// plan's model, `plan_risk`; in the probability measure the P with
    /// 1 − (1 − spent)(1 − P) = Δc, each plan charged its first interval's
    /// `predicted_risk`), a plan over what is left is rejected, and the episode never
    /// spends more than Δc. With per-plan budgets every call sees the whole Δc; per-step
    /// semantics are not touched.
    #[test]
    fn the_episode_budget_carries_what_executed_steps_spent(
        script in proptest::collection::vec((0usize..12, 0usize..30), 1..6),
        risk in 0.01f64..0.5,
        obstacles in 0usize..4,
        union_bound in proptest::bool::ANY,
    ) {
        let measure = if union_bound { RiskMeasure::UnionBound } else { RiskMeasure::Probability };
        let moves: Vec<usize> = script.iter().map(|s| s.0).collect();
        // A plan's horizon holds its steps (moves + the scan) and maybe more.
        let horizons: Vec<usize> = script.iter().map(|s| s.0 + 1 + s.1).collect();
        for (semantics, budget) in [("episode", RiskBudget::Carried), ("episode", RiskBudget::PerPlan), ("per-step", RiskBudget::Carried)] {
            let w = budget_world(risk, semantics, measure, obstacles);
            let planner = Scripted { moves: moves.clone(), horizons: horizons.clone(), seen: Default::default() };
            // The scripted planner ignores Δc: no search, one call per plan.
            let settings = EpisodeSettings { risk_budget: budget, risk_search_steps: 0, ..Default::default() };
            let r = run_episode(&w, &planner, &mut Exact(Vec2::new(0.1, 0.0)), 1, &settings);
            let carried = semantics == "episode" && budget == RiskBudget::Carried;
            let by_probability = semantics == "episode" && measure == RiskMeasure::Probability;
            let seen = planner.seen.lock().unwrap().clone();
            let mut spent = 0.0;
            let mut ended = None;
            for (i, (call_risk, plan)) in seen.iter().enumerate() {
                let left = if by_probability { 1.0 - (1.0 - risk) / (1.0 - spent) } else { risk - spent };
                let expected = if carried { left.max(risk * MIN_BUDGET_SHARE) } else { risk };
                proptest::prop_assert!((call_risk - expected).abs() <= 1e-12, "call {}: Δc {} expected {}", i, call_risk, expected);
                if i >= moves.len() {
                    break;
                }
                if carried && spent > 0.0 && left <= risk * MIN_BUDGET_SHARE {
                    // Spent, and this call's plan has steps: the episode ends unexecuted.
                    ended = Some(EpisodeEnd::PlannerFailed { status: BUDGET_SPENT.to_string() });
                    break;
                }
                let call_world = w.with_risk(*call_risk).unwrap();
                let check = verify_plan(&call_world, plan);
                if !check.is_valid() {
                    ended = Some(EpisodeEnd::PlanRejected { violations: check.violations.iter().map(|v| v.to_string()).collect() });
                    break;
                }
                if by_probability {
                    spent = 1.0 - (1.0 - spent) * (1.0 - predicted_risk(&w, plan).per_interval[0]);
                } else {
                    spent += plan_risk(&w, plan).total;
                }
            }
            match ended {
                Some(end) => {
                    proptest::prop_assert_eq!(&r.end, &end);
                }
                None => {
                    proptest::prop_assert_eq!(&r.end, &EpisodeEnd::Reached);
                    proptest::prop_assert_eq!(seen.len(), moves.len() + 1);
                }
            }
            proptest::prop_assert!((r.risk_spent - spent).abs() <= 1e-12, "spent {} expected {}", r.risk_spent, spent);
            if carried {
                proptest::prop_assert!(r.risk_spent <= risk * (1.0 + 1e-12), "spent {} of Δc {}", r.risk_spent, risk);
            }
        }
    }
}

/// A budget spent by the first plan (one move beside a wall that takes all of Δc but
/// 1e-7 of it): the second call's Infeasible ends the episode as risk-budget-spent, with
/// no uncharged recovery move; with per-plan budgets the same call gets the whole Δc and
/// recovers.
#[test]
fn a_spent_budget_ends_the_episode_without_recovery_moves() {
    struct SpendsAllThenInfeasible(std::sync::Mutex<usize>);
    impl Planner for SpendsAllThenInfeasible {
        fn name(&self) -> &'static str {
            "spends-all"
        }
        fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
            let mut calls = self.0.lock().unwrap();
            *calls += 1;
            let cfg = &world.planner;
            if *calls == 1 {
                let steps = vec![
                    Step::Move {
                        to: belief.position,
                        sigma: cfg.uncertainty.sigma(cfg.step_time),
                    },
                    Step::Scan,
                ];
                return Ok(PlanReport {
                    status: PlanStatus::Feasible,
                    plan: Some(Plan {
                        start: *belief,
                        steps,
                        horizon: 2,
                        objective: 0.0,
                    }),
                    stats: SolveStats::default(),
                });
            }
            Ok(PlanReport {
                status: PlanStatus::Infeasible,
                plan: None,
                stats: SolveStats::default(),
            })
        }
    }
    let sigma = bliss_planner::UncertaintyModel::default().sigma(0.5);
    let taken = 0.1 * (1.0 - 1e-7);
    let wall = sigma * bliss_planner::risk::normal_quantile(1.0 - taken) - bliss_planner::verify::VERIFY_TOL;
    let w = World::from_toml_str(
        &format!(
            "name='t'\nstart=[0.0,0.0]\ngoal=[0.0,0.0]\nbounds={{min=[-1.0,-1.0],max=[2.0,1.0]}}\n\
             [planner]\nrisk=0.1\nrisk_semantics='episode'\nrisk_measure='union-bound'\n\
             [[obstacles]]\nname='wall'\nvertices=[[{wall},-1.0],[1.5,-1.0],[1.5,1.0],[{wall},1.0]]\n"
        ),
        "t",
    )
    .unwrap();
    let planner = SpendsAllThenInfeasible(Default::default());
    let r = run_episode(&w, &planner, &mut Exact(Vec2::ZERO), 1, &EpisodeSettings::default());
    assert_eq!(
        r.end,
        EpisodeEnd::PlannerFailed {
            status: BUDGET_SPENT.to_string()
        }
    );
    assert_eq!((r.recoveries, r.plans), (0, 2));
    assert!((r.risk_spent - taken).abs() < 1e-9, "{}", r.risk_spent);
    let per_plan = EpisodeSettings {
        risk_budget: RiskBudget::PerPlan,
        max_plans: 3,
        ..Default::default()
    };
    let planner = SpendsAllThenInfeasible(Default::default());
    let r = run_episode(&w, &planner, &mut Exact(Vec2::ZERO), 1, &per_plan);
    assert!(r.recoveries > 0, "per-plan budgets recover: {r:?}");
}

/// A 0.7 m gap between two walls across the way, Δc 0.05 under episode semantics held to
/// `measure`.
fn gap_world(measure: RiskMeasure) -> World {
    let w = World::from_toml_str(
        "name='gap'\nstart=[0.0,0.0]\ngoal=[6.0,0.0]\nbounds={min=[-1.0,-3.0],max=[7.0,3.0]}\n\
         [planner]\nrisk=0.05\nrisk_semantics='episode'\nuncertainty={sigma_scan=0.02,sigma_rate=0.03}\n\
         [[obstacles]]\nname='south'\nvertices=[[3.0,-3.0],[3.4,-3.0],[3.4,-0.35],[3.0,-0.35]]\n\
         [[obstacles]]\nname='north'\nvertices=[[3.0,0.35],[3.4,0.35],[3.4,3.0],[3.0,3.0]]\n",
        "gap",
    )
    .unwrap();
    w.with_risk_measure(measure)
}

/// Each episode records its computed collision probability beside the union bound it
/// spent: every sent plan runs to its first scan, so the episode's is 1 − Π (1 − P(first
/// interval)) over the sent plans, and each plan-log entry carries its plan's whole
/// probability. Through the gap the union bound over-counts the steps' shared draw.
#[test]
fn episodes_record_the_predicted_collision_probability() {
    let w = gap_world(RiskMeasure::UnionBound);
    let settings = EpisodeSettings {
        risk_search_steps: 3,
        record_trace: true,
        ..Default::default()
    };
    let r = run_episode(&w, &bliss_planner::MilpPlanner, &mut Exact(w.start), 1, &settings);
    assert_eq!(r.end, EpisodeEnd::Reached);
    assert!(!r.sent_plans.is_empty());
    let clear: f64 = r
        .sent_plans
        .iter()
        .map(|p| 1.0 - bliss_planner::predicted_risk(&w, p).per_interval[0])
        .product();
    assert!((r.predicted_risk - (1.0 - clear)).abs() < 1e-12, "{} vs {}", r.predicted_risk, 1.0 - clear);
    assert!(r.predicted_risk > 1e-4 && r.predicted_risk < r.risk_spent, "predicted {} vs spent {}", r.predicted_risk, r.risk_spent);
    let first = &r.plan_log[0];
    assert!(first.predicted_risk > 0.0 && first.predicted_risk <= first.risk, "{} vs {}", first.predicted_risk, first.risk);
    // Held to the probability, the budget is charged exactly that, and stays within Δc.
    let w = gap_world(RiskMeasure::Probability);
    let r = run_episode(&w, &bliss_planner::MilpPlanner, &mut Exact(w.start), 1, &settings);
    assert_eq!(r.end, EpisodeEnd::Reached);
    assert!(r.predicted_risk > 1e-4 && r.predicted_risk <= 0.05, "{}", r.predicted_risk);
    assert_eq!(r.risk_spent, r.predicted_risk);
}

/// Episodes use the risk search: on a wall gap that the uniform split can only pass
/// after a scan, the searched episode is faster, spends at most Δc and logs its calls.
#[test]
fn episodes_spend_their_budget_where_the_plan_is_tight() {
    let w = gap_world(RiskMeasure::UnionBound);
    let run = |steps: usize| {
        let settings = EpisodeSettings {
            risk_search_steps: steps,
            ..Default::default()
        };
        run_episode(&w, &bliss_planner::MilpPlanner, &mut Exact(w.start), 1, &settings)
    };
    let (uniform, searched) = (run(0), run(3));
    assert_eq!(
        (&uniform.end, &searched.end),
        (&EpisodeEnd::Reached, &EpisodeEnd::Reached)
    );
    assert!(
        searched.execution_time < uniform.execution_time,
        "{} vs {}",
        searched.execution_time,
        uniform.execution_time
    );
    assert!(
        searched.risk_spent <= 0.05 * (1.0 + 1e-12) && searched.risk_spent > uniform.risk_spent,
        "{} vs {}",
        searched.risk_spent,
        uniform.risk_spent
    );
    assert_eq!(searched.plan_log[0].search_calls, 4);
    assert!(searched.plan_log[0].risk_scale > 1.0 && uniform.plan_log[0].risk_scale == 1.0);
}

#[test]
fn contacts_during_the_final_scan_are_counted() {
    let w = World::from_toml_str(
        "name='t'\nstart=[0.0,0.0]\ngoal=[0.3,0.0]\nbounds={min=[-1.0,-1.0],max=[1.0,1.0]}\n",
        "t",
    )
    .unwrap();
    let mut plant = TouchesWhileScanning { at: Vec2::ZERO };
    let settings = EpisodeSettings {
        stop_on_collision: false,
        ..Default::default()
    };
    let r = run_episode(&w, &FinalScan, &mut plant, 1, &settings);
    assert_eq!(r.scans, 1);
    assert_eq!(r.collisions.len(), 1, "the final scan's contact was lost: {r:?}");
    assert!(!r.success && r.min_clearance == 0.0);
    let stop = run_episode(&w, &FinalScan, &mut plant, 1, &EpisodeSettings::default());
    assert_eq!(stop.end, EpisodeEnd::Collided);
}

/// Moves exactly as told like [`Exact`], with a body that turns no tighter than
/// `radius` and lies along `heading` at the start; records where it was sent.
struct Bendy {
    at: Vec2,
    radius: f64,
    heading: f64,
    sent: Vec<Vec2>,
}

impl Plant for Bendy {
    fn name(&self) -> &'static str {
        "bendy"
    }
    fn reset(&mut self, world: &World, _seed: u64) -> Result<(), PlantError> {
        self.at = world.start;
        self.sent.clear();
        Ok(())
    }
    fn set_collision_distance(&mut self, _distance: f64) {}
    fn execute_move(&mut self, to: Vec2, _duration: f64) -> Result<MoveResult, PlantError> {
        self.at = to;
        self.sent.push(to);
        Ok(MoveResult::default())
    }
    fn execute_scan(&mut self, _duration: f64) -> Result<ScanResult, PlantError> {
        Ok(ScanResult {
            measured: self.at,
            collisions: Vec::new(),
            min_clearance: f64::INFINITY,
        })
    }
    fn estimate(&self) -> Vec2 {
        self.at
    }
    fn truth(&self) -> Vec2 {
        self.at
    }
    fn heading(&self) -> Option<f64> {
        Some(self.heading)
    }
    fn turning_radius(&self) -> Option<f64> {
        Some(self.radius)
    }
}

#[test]
fn plans_are_refined_to_the_turning_radius_of_a_plant_that_has_one() {
    let w = World::from_toml_str(
        "name='t'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n\
         [[obstacles]]\nname='block'\nvertices=[[3.5,3.5],[6.5,3.5],[6.5,6.5],[3.5,6.5]]\n",
        "t",
    )
    .unwrap();
    let step = w.planner.step_length();
    let (radius, heading) = (1.2 * step, -2.0);
    let mut bendy = Bendy {
        at: Vec2::ZERO,
        radius,
        heading,
        sent: Vec::new(),
    };
    let milp = bliss_planner::MilpPlanner;
    let refined = run_episode(&w, &milp, &mut bendy, 1, &EpisodeSettings::default());
    assert_eq!(refined.end, EpisodeEnd::Reached, "{refined:?}");
    let log = refined.plan_log[0].refine.as_ref().expect("the first plan was refined");
    assert_eq!((log.status, log.turning_radius), (RefineStatus::Refined, Some(radius)));
    assert!(log.added_moves > 0, "turning round from the heading takes extra moves");
    // What the body was sent bends within the limit, from its heading on.
    let mut path = vec![w.start - Vec2::new(heading.cos(), heading.sin()) * step, w.start];
    path.extend(bendy.sent.iter().copied());
    path.dedup();
    let limit = step * step / radius;
    let bend = path
        .windows(3)
        .map(|p| (p[2] - p[1] * 2.0 + p[0]).norm())
        .fold(0.0, f64::max);
    assert!(bend <= limit * (1.0 + 1e-6), "a bend of {bend} m against {limit} m");
    let sent_refined = bendy.sent.clone();
    // Off, or a plant without a turning radius under auto: the planner's plans as they are.
    let off = EpisodeSettings {
        refine: RefineMode::Off,
        ..Default::default()
    };
    let planned = run_episode(&w, &milp, &mut bendy, 1, &off);
    assert!(planned.plan_log.iter().all(|e| e.refine.is_none()));
    assert_ne!(bendy.sent, sent_refined);
    let mut exact = Exact(Vec2::ZERO);
    let point = run_episode(&w, &milp, &mut exact, 1, &EpisodeSettings::default());
    assert!(point.plan_log.iter().all(|e| e.refine.is_none()));
    assert_eq!(point.execution_time, planned.execution_time);
    assert_eq!(
        refined.execution_time,
        planned.execution_time + log.added_moves as f64 * w.planner.step_time,
        "only the added moves cost time"
    );
}
