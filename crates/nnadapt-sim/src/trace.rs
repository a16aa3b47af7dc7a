//! The recorded time series of a run: one row per recorded control sample.

use nnadapt_core::control::Observable;

/// Row-major table with named columns (see [`Trace::columns_for`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub columns: Vec<String>,
    /// (nrow × ncol) row-major.
    pub data: Vec<f64>,
}

impl Trace {
    /// Column names for `nq` joints: t, q1.., qd1.., q_ref1.., qd_ref1.., u1..,
    /// then the controller's observables (`name1..` or `name` for a scalar), then `extra`.
    pub fn columns_for(nq: usize, observables: &[Observable], extra: &[&str]) -> Vec<String> {
        let mut c = vec!["t".to_string()];
        for group in ["q", "qd", "q_ref", "qd_ref", "u"] {
            for i in 1..=nq {
                c.push(format!("{group}{i}"));
            }
        }
        for o in observables {
            match o.len(nq) {
                1 => c.push(o.name.to_string()),
                n => c.extend((1..=n).map(|i| format!("{}{i}", o.name))),
            }
        }
        c.extend(extra.iter().map(|s| s.to_string()));
        c
    }

    pub fn new(columns: Vec<String>, capacity_rows: usize) -> Self {
        let data = Vec::with_capacity(capacity_rows * columns.len());
        Self { columns, data }
    }

    pub fn ncol(&self) -> usize {
        self.columns.len()
    }

    pub fn nrow(&self) -> usize {
        self.data.len() / self.columns.len()
    }

    /// One column as a vector.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        Some(self.data.iter().skip(j).step_by(self.ncol()).copied().collect())
    }
}
