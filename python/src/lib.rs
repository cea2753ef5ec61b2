//! The native half of the `bliss` Python package (pyo3). Worlds are Python objects; plans,
//! episodes and batch results cross as JSON text, which `bliss/__init__.py` turns into
//! dicts and lists (floats lossless, NaN and ∞ included). Long work (planning, episodes,
//! batches) runs with the GIL released.

use std::sync::Arc;

use bliss_planner::{Belief, MilpPlanner, Planner, PomdpPlanner, TwoStagePlanner, Vec2, World};
use bliss_sim::robot::Robot;
use bliss_sim::{
    run_batch, run_episode, EpisodeSettings, FullBodyPlant, Plant, PointMassParams, PointMassPlant, RefineMode, Summary,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

create_exception!(_native, BlissError, PyException, "Base class of bliss's errors.");
create_exception!(
    _native,
    WorldError,
    BlissError,
    "A world file or world setting bliss refuses."
);
create_exception!(_native, RobotError, BlissError, "A robot file or URDF bliss refuses.");
create_exception!(
    _native,
    PlannerError,
    BlissError,
    "A planner that failed (not an infeasible plan)."
);

fn world_error(e: impl std::fmt::Display) -> PyErr {
    WorldError::new_err(e.to_string())
}

fn json(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| BlissError::new_err(e.to_string()))
}

/// A validated world (obstacles convex, start and goal free, settings in range).
#[pyclass(name = "World", module = "bliss", frozen)]
#[derive(Clone)]
struct PyWorld {
    inner: World,
}

#[pymethods]
impl PyWorld {
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }
    /// Start position (x, y), m.
    #[getter]
    fn start(&self) -> (f64, f64) {
        (self.inner.start.x, self.inner.start.y)
    }
    /// Goal position (x, y), m.
    #[getter]
    fn goal(&self) -> (f64, f64) {
        (self.inner.goal.x, self.inner.goal.y)
    }
    /// ((x_min, y_min), (x_max, y_max)), m.
    #[getter]
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let b = &self.inner.bounds;
        ((b.min[0], b.min[1]), (b.max[0], b.max[1]))
    }
    /// [(name, [(x, y), …]), …]: every obstacle's convex polygon.
    #[getter]
    fn obstacles(&self) -> Vec<(String, Vec<(f64, f64)>)> {
        self.inner
            .obstacles
            .iter()
            .map(|o| {
                (
                    o.name.clone(),
                    o.polygon.vertices().iter().map(|v| (v.x, v.y)).collect(),
                )
            })
            .collect()
    }
    /// Δc, the collision-risk tolerance.
    #[getter]
    fn risk(&self) -> f64 {
        self.inner.planner.risk
    }
    /// The planner settings (`[planner]` of the world file, defaults filled in), as JSON.
    fn _planner_json(&self) -> PyResult<String> {
        json(&self.inner.planner)
    }
    /// The same world with Δc = `risk` (in (0, 1)).
    fn with_risk(&self, risk: f64) -> PyResult<PyWorld> {
        Ok(PyWorld {
            inner: self.inner.with_risk(risk).map_err(world_error)?,
        })
    }
    /// The world as a world file (TOML).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }
    fn __repr__(&self) -> String {
        format!(
            "World('{}', {} obstacles, start {:?}, goal {:?}, Δc {})",
            self.inner.name,
            self.inner.obstacles.len(),
            self.start(),
            self.goal(),
            self.inner.planner.risk
        )
    }
}

/// A world file, or (when there is no such file) the built-in copy of the shipped world
/// it names (`standard`, `narrow`, `worlds/random-01.toml`, …).
#[pyfunction]
fn load_world(path: &str) -> PyResult<PyWorld> {
    let (inner, _) = bliss_sim::worlds::load_world(std::path::Path::new(path)).map_err(world_error)?;
    Ok(PyWorld { inner })
}

/// A world from world-file text; `name` labels its messages.
#[pyfunction]
#[pyo3(signature = (text, name = "<string>"))]
fn world_from_toml(text: &str, name: &str) -> PyResult<PyWorld> {
    Ok(PyWorld {
        inner: World::from_toml_str(text, name).map_err(world_error)?,
    })
}

/// Names of the shipped worlds built into the package.
#[pyfunction]
fn bundled_worlds() -> Vec<&'static str> {
    bliss_sim::worlds::BUNDLED_WORLDS.iter().map(|(n, _)| *n).collect()
}

fn planner_of(name: &str) -> PyResult<Box<dyn Planner>> {
    Ok(match name {
        "milp" => Box::new(MilpPlanner),
        "two-stage" => Box::new(TwoStagePlanner),
        "pomdp" => Box::new(PomdpPlanner),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown planner '{other}': milp, two-stage or pomdp"
            )))
        }
    })
}

fn robot_of(robot: Option<&str>) -> PyResult<Arc<Robot>> {
    Robot::load_or_bundled(robot.map(std::path::Path::new))
        .map(Arc::new)
        .map_err(|e| RobotError::new_err(e.to_string()))
}

/// The plant kind and the world it plans in: the full body (and a point mass given
/// `robot_planner`) plans with the robot's settings, as `sim` does.
struct Setup {
    world: World,
    robot: Option<Arc<Robot>>,
    full_body: bool,
}

fn setup(world: &World, plant: &str, robot: Option<&str>, robot_planner: bool, risk: Option<f64>) -> PyResult<Setup> {
    let full_body = match plant {
        "full-body" => true,
        "point-mass" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown plant '{other}': point-mass or full-body"
            )))
        }
    };
    let mut world = match risk {
        Some(r) => world.with_risk(r).map_err(world_error)?,
        None => world.clone(),
    };
    let robot = (full_body || robot_planner || robot.is_some())
        .then(|| robot_of(robot))
        .transpose()?;
    if let Some(r) = robot.as_ref().filter(|_| full_body || robot_planner) {
        world = world
            .with_planner(r.planner_config_for(&world))
            .map_err(world_error)?;
    }
    Ok(Setup {
        world,
        robot,
        full_body,
    })
}

fn make_plant(s: &Setup) -> Box<dyn Plant> {
    match (&s.robot, s.full_body) {
        (Some(r), true) => Box::new(FullBodyPlant::new(r.clone())),
        _ => Box::new(PointMassPlant::new(PointMassParams::default())),
    }
}

fn refine_of(refine: &str) -> PyResult<RefineMode> {
    Ok(match refine {
        "auto" => RefineMode::Auto,
        "on" => RefineMode::On,
        "off" => RefineMode::Off,
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown refine mode '{other}': auto, on or off"
            )))
        }
    })
}

/// One planning call from `start` (default: the world's start, just scanned), as JSON:
/// the PlanReport (status, plan with its steps, solver statistics) and the plan's
/// execution time.
#[pyfunction]
#[pyo3(signature = (world, planner = "milp", start = None, robot = None, robot_planner = false, risk = None))]
fn plan(
    py: Python<'_>,
    world: &PyWorld,
    planner: &str,
    start: Option<(f64, f64)>,
    robot: Option<&str>,
    robot_planner: bool,
    risk: Option<f64>,
) -> PyResult<String> {
    let planner = planner_of(planner)?;
    let s = setup(&world.inner, "point-mass", robot, robot_planner, risk)?;
    let from = start.map_or(s.world.start, |(x, y)| Vec2::new(x, y));
    let report = py
        .detach(|| planner.plan(&s.world, &Belief::scanned_at(from)))
        .map_err(|e| PlannerError::new_err(e.to_string()))?;
    let execution_time = report.plan.as_ref().map(|p| p.execution_time(&s.world.planner));
    json(&serde_json::json!({
        "report": report,
        "execution_time": execution_time,
    }))
}

fn episode_settings(refine: &str, record_trace: bool) -> PyResult<EpisodeSettings> {
    Ok(EpisodeSettings {
        refine: refine_of(refine)?,
        record_trace,
        ..EpisodeSettings::default()
    })
}

/// One closed-loop episode, as JSON (the RunOutcome `sim --json` writes).
#[pyfunction]
#[pyo3(signature = (world, planner = "milp", plant = "point-mass", seed = 0, robot = None, robot_planner = false, risk = None, refine = "auto", trace = false))]
#[allow(clippy::too_many_arguments)]
fn run_single_episode(
    py: Python<'_>,
    world: &PyWorld,
    planner: &str,
    plant: &str,
    seed: u64,
    robot: Option<&str>,
    robot_planner: bool,
    risk: Option<f64>,
    refine: &str,
    trace: bool,
) -> PyResult<String> {
    let planner = planner_of(planner)?;
    let s = setup(&world.inner, plant, robot, robot_planner, risk)?;
    let settings = episode_settings(refine, trace)?;
    let outcome = py.detach(|| {
        let mut p = make_plant(&s);
        run_episode(&s.world, planner.as_ref(), p.as_mut(), seed, &settings)
    });
    json(&outcome)
}

/// Monte Carlo evaluation: `runs` episodes of every planner on every world (in parallel,
/// `threads` workers, default all cores), run r with the seed `sim` gives it for batch
/// seed `seed`. JSON: {"summaries": [Table II rows], "runs": [every outcome, with its
/// world, planner and plant]}.
#[pyfunction]
#[pyo3(signature = (worlds, planners, plant = "point-mass", runs = 25, seed = 0, robot = None, robot_planner = false, risk = None, refine = "auto", threads = None))]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    worlds: Vec<PyRef<'_, PyWorld>>,
    planners: Vec<String>,
    plant: &str,
    runs: usize,
    seed: u64,
    robot: Option<&str>,
    robot_planner: bool,
    risk: Option<f64>,
    refine: &str,
    threads: Option<usize>,
) -> PyResult<String> {
    if runs == 0 {
        return Err(PyValueError::new_err("runs must be at least 1"));
    }
    let planners: Vec<(String, Box<dyn Planner>)> = planners
        .iter()
        .map(|n| planner_of(n).map(|p| (n.clone(), p)))
        .collect::<PyResult<_>>()?;
    let setups: Vec<Setup> = worlds
        .iter()
        .map(|w| setup(&w.inner, plant, robot, robot_planner, risk))
        .collect::<PyResult<_>>()?;
    let settings = episode_settings(refine, false)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| BlissError::new_err(e.to_string()))?;
    let plant_name = plant.to_string();
    let results = py.detach(|| {
        pool.install(|| {
            let mut summaries = Vec::new();
            let mut rows = Vec::new();
            for s in &setups {
                let make = || make_plant(s);
                for (name, planner) in &planners {
                    let outcomes = run_batch(&s.world, planner.as_ref(), &make, runs, seed, &settings, None);
                    summaries.push(Summary::new(
                        &s.world.name,
                        planner.name(),
                        &plant_name,
                        &s.world.planner,
                        &outcomes,
                    ));
                    for o in outcomes {
                        rows.push(serde_json::json!({
                            "world": s.world.name, "planner": name, "plant": plant_name, "outcome": o,
                        }));
                    }
                }
            }
            (summaries, rows)
        })
    });
    json(&serde_json::json!({"summaries": results.0, "runs": results.1}))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyWorld>()?;
    m.add_function(wrap_pyfunction!(load_world, m)?)?;
    m.add_function(wrap_pyfunction!(world_from_toml, m)?)?;
    m.add_function(wrap_pyfunction!(bundled_worlds, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(run_single_episode, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add("BlissError", py.get_type::<BlissError>())?;
    m.add("WorldError", py.get_type::<WorldError>())?;
    m.add("RobotError", py.get_type::<RobotError>())?;
    m.add("PlannerError", py.get_type::<PlannerError>())?;
    Ok(())
}
