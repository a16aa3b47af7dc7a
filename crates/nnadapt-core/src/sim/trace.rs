//! The recorded time series of a run: one row per recorded control sample.

/// Row-major table with named columns (see [`Trace::columns_for`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub columns: Vec<String>,
    /// (nrow × ncol) row-major.
    pub data: Vec<f64>,
}

impl Trace {
    /// Column names for `nq` joints: t, q1.., qd1.., q_ref1.., qd_ref1.., u1..,
    /// f_hat1.., g_hat1.., theta_f_norm1.., theta_g_norm1.., theta_g_min1..
    pub fn columns_for(nq: usize) -> Vec<String> {
        let mut c = vec!["t".to_string()];
        for group in ["q", "qd", "q_ref", "qd_ref", "u", "f_hat", "g_hat", "theta_f_norm", "theta_g_norm", "theta_g_min"] {
            for i in 1..=nq {
                c.push(format!("{group}{i}"));
            }
        }
        c
    }

    pub fn new(nq: usize, capacity_rows: usize) -> Self {
        let columns = Self::columns_for(nq);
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
