//! A small solver-independent MILP: named columns with bounds, cost and integrality, and
//! named ranged rows. The formulation writes into it; the HiGHS backend reads from it.

/// Index of a column (variable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Var(pub usize);

#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    pub cost: f64,
    pub integer: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    pub terms: Vec<(Var, f64)>,
}

/// Minimisation MILP.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinearModel {
    pub columns: Vec<Column>,
    pub rows: Vec<Row>,
}

impl LinearModel {
    pub fn continuous(&mut self, name: impl Into<String>, lower: f64, upper: f64) -> Var {
        self.push(name.into(), lower, upper, false)
    }

    pub fn binary(&mut self, name: impl Into<String>) -> Var {
        self.push(name.into(), 0.0, 1.0, true)
    }

    fn push(&mut self, name: String, lower: f64, upper: f64, integer: bool) -> Var {
        self.columns.push(Column {
            name,
            lower,
            upper,
            cost: 0.0,
            integer,
        });
        Var(self.columns.len() - 1)
    }

    pub fn set_cost(&mut self, v: Var, cost: f64) {
        self.columns[v.0].cost = cost;
    }

    /// Fixes a column to a value.
    pub fn fix(&mut self, v: Var, value: f64) {
        let c = &mut self.columns[v.0];
        c.lower = value;
        c.upper = value;
    }

    /// Adds `lower ≤ Σ coef·var ≤ upper`.
    pub fn row(&mut self, name: impl Into<String>, lower: f64, upper: f64, terms: Vec<(Var, f64)>) {
        self.rows.push(Row {
            name: name.into(),
            lower,
            upper,
            terms,
        });
    }

    pub fn ge(&mut self, name: impl Into<String>, terms: Vec<(Var, f64)>, rhs: f64) {
        self.row(name, rhs, f64::INFINITY, terms);
    }

    pub fn le(&mut self, name: impl Into<String>, terms: Vec<(Var, f64)>, rhs: f64) {
        self.row(name, f64::NEG_INFINITY, rhs, terms);
    }

    pub fn equal(&mut self, name: impl Into<String>, terms: Vec<(Var, f64)>, rhs: f64) {
        self.row(name, rhs, rhs, terms);
    }

    pub fn binaries(&self) -> usize {
        self.columns.iter().filter(|c| c.integer).count()
    }

    /// Objective value of an assignment.
    pub fn objective(&self, values: &[f64]) -> f64 {
        self.columns.iter().zip(values).map(|(c, v)| c.cost * v).sum()
    }

    /// Largest violation of any bound, row or integrality by an assignment.
    pub fn max_violation(&self, values: &[f64]) -> f64 {
        let mut worst: f64 = 0.0;
        for (c, &v) in self.columns.iter().zip(values) {
            worst = worst.max(c.lower - v).max(v - c.upper);
            if c.integer {
                worst = worst.max((v - v.round()).abs());
            }
        }
        for r in &self.rows {
            let a: f64 = r.terms.iter().map(|(var, coef)| coef * values[var.0]).sum();
            worst = worst.max(r.lower - a).max(a - r.upper);
        }
        worst
    }
}
