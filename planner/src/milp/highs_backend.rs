//! HiGHS backend: loads a [`LinearModel`], solves it with the configured limits, classifies
//! the outcome, and writes models to MPS/LP files.

use std::ffi::CString;
use std::num::NonZeroU32;
use std::path::Path;
use std::time::Instant;

use highs::{HighsModelStatus, HighsSolutionStatus, RowProblem, Sense};

use crate::config::SolverSettings;
use crate::error::PlannerError;
use crate::plan::PlanStatus;

use super::model::LinearModel;

/// What a solve returned.
#[derive(Debug, Clone)]
pub struct SolveOutcome {
    pub status: PlanStatus,
    /// Column values when a solution exists.
    pub values: Option<Vec<f64>>,
    pub objective: f64,
    pub gap: f64,
    /// Proven lower bound on the optimum (−∞ when none; +∞ when infeasible).
    pub dual_bound: f64,
    /// Branch-and-bound nodes explored.
    pub nodes: u64,
    pub wall_time: f64,
    /// The wall-clock safety net ended the solve.
    pub time_limited: bool,
}

/// Extra knobs a caller may set on top of [`SolverSettings`].
#[derive(Debug, Clone, Default)]
pub struct SolveOptions {
    /// Absolute gap at which to stop. Sound when every solution's objective lies on a
    /// lattice coarser than it (the planner uses just under one Move step's cost).
    pub absolute_gap: Option<f64>,
    /// A feasible assignment of every column to start from (a MIP start).
    pub start: Option<Vec<f64>>,
    /// Wall-clock safety net for this solve, s (the caller's remaining budget); `None`
    /// uses `SolverSettings::time_limit`.
    pub time_limit: Option<f64>,
    /// Branch-and-bound nodes for this solve (the caller's remaining budget); `None` uses
    /// `SolverSettings::node_limit`.
    pub node_limit: Option<u64>,
}

fn to_highs(model: &LinearModel) -> (RowProblem, Vec<highs::Col>) {
    let mut p = RowProblem::default();
    let cols: Vec<highs::Col> = model
        .columns
        .iter()
        .map(|c| p.add_column_with_integrality(c.cost, c.lower..=c.upper, c.integer))
        .collect();
    for r in &model.rows {
        let terms = r.terms.iter().map(|(v, coef)| (cols[v.0], *coef));
        match (r.lower.is_finite(), r.upper.is_finite()) {
            (true, true) => p.add_row(r.lower..=r.upper, terms),
            (true, false) => p.add_row(r.lower.., terms),
            (false, true) => p.add_row(..=r.upper, terms),
            (false, false) => p.add_row(f64::NEG_INFINITY.., terms),
        }
    }
    (p, cols)
}

fn set_names(highs_model: &mut highs::Model, model: &LinearModel) -> Result<(), PlannerError> {
    let ptr = highs_model.as_mut_ptr();
    for (i, c) in model.columns.iter().enumerate() {
        let name = CString::new(c.name.as_str()).map_err(|e| PlannerError::Solver(e.to_string()))?;
        // SAFETY: `ptr` is a live Highs instance owned by `highs_model`; i < num_cols.
        unsafe { highs_sys::Highs_passColName(ptr, i as highs_sys::HighsInt, name.as_ptr()) };
    }
    for (i, r) in model.rows.iter().enumerate() {
        let name = CString::new(r.name.as_str()).map_err(|e| PlannerError::Solver(e.to_string()))?;
        // SAFETY: as above; i < num_rows.
        unsafe { highs_sys::Highs_passRowName(ptr, i as highs_sys::HighsInt, name.as_ptr()) };
    }
    Ok(())
}

/// Solves `model` (minimisation). Solver time-outs and infeasibility are outcomes.
pub fn solve(
    model: &LinearModel,
    settings: &SolverSettings,
    options: SolveOptions,
) -> Result<SolveOutcome, PlannerError> {
    let t0 = Instant::now();
    let (problem, _) = to_highs(model);
    let mut m = problem
        .try_optimise(Sense::Minimise)
        .map_err(|e| PlannerError::Solver(format!("{e:?}")))?;
    // BLISS_SOLVER_LOG=1 shows HiGHS's own log on stdout (for diagnosing slow solves).
    if std::env::var_os("BLISS_SOLVER_LOG").is_none() {
        m.make_quiet();
    } else {
        m.set_option("output_flag", true);
        m.set_option("log_to_console", true);
    }
    m.set_threads(NonZeroU32::new(settings.threads.max(1)).expect("threads >= 1"));
    m.set_option(
        "time_limit",
        options.time_limit.unwrap_or(settings.time_limit).max(1e-3),
    );
    let nodes = options.node_limit.unwrap_or(settings.node_limit).max(1);
    m.set_option("mip_max_nodes", nodes.min(i32::MAX as u64) as i32);
    m.set_option("mip_rel_gap", settings.mip_gap);
    if let Some(abs) = options.absolute_gap {
        m.set_option("mip_abs_gap", abs);
    }
    // Deterministic regardless of the machine's core count.
    m.set_option("random_seed", 0_i32);
    if let Some(start) = &options.start {
        m.try_set_solution(Some(start), None, None, None)
            .map_err(|e| PlannerError::Solver(format!("MIP start: {e:?}")))?;
    }
    let solved = m
        .try_solve()
        .map_err(|e| PlannerError::Solver(format!("MIP solve: {e:?}")))?;
    let wall_time = t0.elapsed().as_secs_f64();
    let has_solution = solved.primal_solution_status() == HighsSolutionStatus::Feasible;
    let gap = if has_solution { solved.mip_gap() } else { f64::NAN };
    let mut node_count: i64 = 0;
    // SAFETY: live Highs instance owned by `solved`; NUL-terminated name; `node_count` is a
    // valid out-pointer. mip_node_count is a 64-bit info value.
    let rc = unsafe {
        highs_sys::Highs_getInt64InfoValue(solved.as_ptr() as *mut _, c"mip_node_count".as_ptr(), &mut node_count)
    };
    let nodes = if rc == 0 { node_count.max(0) as u64 } else { 0 };
    let status = match solved.status() {
        HighsModelStatus::Optimal if gap <= 1e-9 => PlanStatus::Optimal,
        HighsModelStatus::Optimal => PlanStatus::WithinGap { gap },
        HighsModelStatus::Infeasible => PlanStatus::Infeasible,
        // mip_max_nodes ends with "solution limit" in HiGHS.
        HighsModelStatus::ReachedSolutionLimit | HighsModelStatus::ReachedIterationLimit if has_solution => {
            PlanStatus::NodeLimit { gap }
        }
        HighsModelStatus::ReachedTimeLimit
        | HighsModelStatus::ReachedInterrupt
        | HighsModelStatus::ReachedMemoryLimit
            if has_solution =>
        {
            PlanStatus::TimeLimit { gap }
        }
        _ => PlanStatus::NoSolution,
    };
    let dual_bound = match status {
        PlanStatus::Infeasible => f64::INFINITY,
        _ => solved
            .double_info_value(c"mip_dual_bound")
            .ok()
            .filter(|b| b.is_finite())
            .unwrap_or(f64::NEG_INFINITY),
    };
    let time_limited = matches!(solved.status(), HighsModelStatus::ReachedTimeLimit);
    let (values, objective) = if status.has_plan() {
        (Some(solved.get_solution().columns().to_vec()), solved.objective_value())
    } else {
        (None, f64::NAN)
    };
    Ok(SolveOutcome {
        status,
        values,
        objective,
        gap,
        dual_bound,
        nodes,
        wall_time,
        time_limited,
    })
}

/// Solves the LP that remains when every integer column is fixed to its value in
/// `assignment`; returns the full solution, or `None` if that LP is infeasible. Used to
/// turn a heuristic plan into a start that satisfies every row of the MILP.
pub fn complete_fixed_integers(
    model: &LinearModel,
    assignment: &[f64],
    settings: &SolverSettings,
) -> Result<Option<Vec<f64>>, PlannerError> {
    let mut fixed = model.clone();
    for (c, &v) in fixed.columns.iter_mut().zip(assignment) {
        if c.integer {
            c.lower = v.round();
            c.upper = v.round();
            c.integer = false;
        }
    }
    let (problem, _) = to_highs(&fixed);
    let mut m = problem
        .try_optimise(Sense::Minimise)
        .map_err(|e| PlannerError::Solver(format!("{e:?}")))?;
    m.make_quiet();
    // The same thread count as the MIP solves: HiGHS's scheduler is global and refuses a
    // different count once started.
    m.set_threads(NonZeroU32::new(settings.threads.max(1)).expect("threads >= 1"));
    m.set_option("random_seed", 0_i32);
    let solved = m
        .try_solve()
        .map_err(|e| PlannerError::Solver(format!("LP with fixed integers: {e:?}")))?;
    if solved.status() != HighsModelStatus::Optimal {
        return Ok(None);
    }
    let mut values = solved.get_solution().columns().to_vec();
    for (v, c) in values.iter_mut().zip(&model.columns) {
        if c.integer {
            *v = v.round();
        }
    }
    Ok(Some(values))
}

/// Writes `model` to `path`; the format follows the extension (`.mps` or `.lp`).
pub fn export(model: &LinearModel, path: &Path) -> Result<(), PlannerError> {
    let err = |message: String| PlannerError::Export {
        path: path.display().to_string(),
        message,
    };
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !matches!(ext, "mps" | "lp") {
        return Err(err(format!("unknown model format '.{ext}': use .mps or .lp")));
    }
    let (problem, _) = to_highs(model);
    let mut m = problem
        .try_optimise(Sense::Minimise)
        .map_err(|e| err(format!("{e:?}")))?;
    m.make_quiet();
    set_names(&mut m, model)?;
    let c_path = CString::new(path.to_string_lossy().as_bytes()).map_err(|e| err(e.to_string()))?;
    // SAFETY: live Highs instance; NUL-terminated path.
    let rc = unsafe { highs_sys::Highs_writeModel(m.as_mut_ptr(), c_path.as_ptr()) };
    if rc != 0 || !path.exists() {
        return Err(err(format!("HiGHS writeModel returned status {rc}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::model::LinearModel;

    fn knapsack() -> LinearModel {
        // min −(5a + 4b + 3c) s.t. 2a + 3b + c ≤ 5, 4a + b + 2c ≤ 11, 3a + 4b + 2c ≤ 8, binary.
        // Optimum a = b = 1, c = 0 → −9 (a+b+c breaks r1; a+c gives −8, b+c −7).
        let mut m = LinearModel::default();
        let a = m.binary("a");
        let b = m.binary("b");
        let c = m.binary("c");
        for (v, cost) in [(a, -5.0), (b, -4.0), (c, -3.0)] {
            m.set_cost(v, cost);
        }
        m.le("r1", vec![(a, 2.0), (b, 3.0), (c, 1.0)], 5.0);
        m.le("r2", vec![(a, 4.0), (b, 1.0), (c, 2.0)], 11.0);
        m.le("r3", vec![(a, 3.0), (b, 4.0), (c, 2.0)], 8.0);
        m
    }

    #[test]
    fn solves_a_hand_checked_knapsack() {
        let out = solve(&knapsack(), &SolverSettings::default(), SolveOptions::default()).unwrap();
        assert_eq!(out.status, PlanStatus::Optimal);
        assert!((out.objective + 9.0).abs() < 1e-9);
        let v = out.values.unwrap();
        assert_eq!([v[0].round(), v[1].round(), v[2].round()], [1.0, 1.0, 0.0]);
    }

    #[test]
    fn infeasible_is_an_outcome() {
        let mut m = knapsack();
        m.ge("impossible", vec![(Var(0), 1.0), (Var(1), 1.0), (Var(2), 1.0)], 4.0);
        let out = solve(&m, &SolverSettings::default(), SolveOptions::default()).unwrap();
        assert_eq!(out.status, PlanStatus::Infeasible);
        assert!(out.values.is_none());
    }

    use crate::milp::model::Var;

    #[test]
    fn export_writes_lp_and_mps_that_highs_reads_back() {
        let dir = std::env::temp_dir().join(format!("bliss-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for ext in ["lp", "mps"] {
            let path = dir.join(format!("k.{ext}"));
            export(&knapsack(), &path).unwrap();
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(text.contains("r1"), "{ext}: row names written");
            let mut h = highs::Model::new(RowProblem::default());
            h.make_quiet();
            let c_path = CString::new(path.to_string_lossy().as_bytes()).unwrap();
            let rc = unsafe { highs_sys::Highs_readModel(h.as_mut_ptr(), c_path.as_ptr()) };
            assert_eq!(rc, 0);
            let solved = h.solve();
            assert!((solved.objective_value() + 9.0).abs() < 1e-9, "{ext}");
        }
        assert!(export(&knapsack(), &dir.join("k.txt")).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
