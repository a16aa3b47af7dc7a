//! `kind = "csv"`: q_r from a file of samples (docs/scenarios.md): a header
//! row with `t`, one column per joint (its name or q1…qn) and optionally
//! `qd…` and `qdd…` columns (qd1… or qd_<joint>), then one row per sample.

use std::path::Path;

use serde::{Deserialize, Serialize};

use nnadapt_core::reference::{Reference, Spline};
use nnadapt_core::ConfigError;

use super::RefContext;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvRef {
    /// The file (relative to the scenario file when loaded from one).
    pub file: String,
    #[serde(default)]
    pub interpolation: Interpolation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// The C² cubic spline through the positions (not-a-knot ends).
    #[default]
    Cubic,
    /// The quintic Hermite interpolant of positions, velocities and accelerations (needs qd… and qdd…).
    Quintic,
}

/// Largest reference file read (256 MiB: an hour of a 7-joint arm at 1 kHz with derivatives is ~1 GB of text, too much to mean).
const MAX_CSV_BYTES: u64 = 256 << 20;

impl CsvRef {
    pub fn build(&self, nq: usize, cx: &RefContext<'_>) -> Result<Reference, ConfigError> {
        let text = crate::input::read_input(Path::new(&self.file), MAX_CSV_BYTES).map_err(|why| self.err(why))?;
        let names = cx.model.joint_names();
        let table = self.parse(&text, nq, &names)?;
        let spline = match (self.interpolation, table.qd, table.qdd) {
            (Interpolation::Cubic, _, _) => Spline::cubic(&table.t, &table.q),
            (Interpolation::Quintic, Some(qd), Some(qdd)) => Spline::quintic(&table.t, &table.q, &qd, &qdd),
            (Interpolation::Quintic, _, _) => return Err(self.err("interpolation = \"quintic\" needs velocity and acceleration columns (qd1… and qdd1…, or qd_<joint> and qdd_<joint>)".into())),
        };
        Ok(Reference::Spline(spline.map_err(|e| self.err(e.message))?))
    }

    fn err(&self, why: String) -> ConfigError {
        ConfigError::new("file", format!("{}: {why}", self.file))
    }

    fn parse(&self, text: &str, nq: usize, names: &[String]) -> Result<Table, ConfigError> {
        let mut rd = ::csv::ReaderBuilder::new().has_headers(true).trim(::csv::Trim::All).comment(Some(b'#')).from_reader(text.as_bytes());
        // Rows are the file's lines (comments and blank lines counted), as an editor shows them:
        // the line of each record (0: the header), as the reader skips them.
        let lines: Vec<usize> = text.lines().enumerate().filter(|(_, l)| !(l.trim().is_empty() || l.starts_with('#'))).map(|(i, _)| i + 1).collect();
        let line = |record: usize| lines.get(record).copied().unwrap_or(record + 1);
        let head = rd.headers().map_err(|e| self.err(format!("row {}: {e}", line(0))))?.clone();
        let hrow = line(0);
        let header: Vec<String> = head.iter().map(str::to_string).collect();
        let find = |want: &[String]| want.iter().find_map(|w| header.iter().position(|h| h == w));
        let col = |prefix: &str, i: usize| find(&[format!("{prefix}{}", i + 1), format!("{prefix}_{}", names[i])]);
        let tcol = find(&["t".to_string()]).ok_or_else(|| self.err(format!("row {hrow}: no column 't' (columns: {})", header.join(", "))))?;
        let mut q = Vec::with_capacity(nq);
        for i in 0..nq {
            let c = find(&[names[i].clone(), format!("q{}", i + 1)]).ok_or_else(|| self.err(format!("row {hrow}: no column for joint {} (expected '{}' or 'q{}'; columns: {})", i + 1, names[i], i + 1, header.join(", "))))?;
            q.push(c);
        }
        let qd: Vec<Option<usize>> = (0..nq).map(|i| col("qd", i)).collect();
        let qdd: Vec<Option<usize>> = (0..nq).map(|i| col("qdd", i)).collect();
        for (what, cols) in [("qd", &qd), ("qdd", &qdd)] {
            if cols.iter().any(Option::is_some) && cols.iter().any(Option::is_none) {
                let i = cols.iter().position(Option::is_none).unwrap_or(0);
                return Err(self.err(format!("row {hrow}: {what} columns for some joints but not joint {} (expected '{what}{}' or '{what}_{}')", i + 1, i + 1, names[i])));
            }
        }
        let known: Vec<usize> = std::iter::once(tcol).chain(q.iter().copied()).chain(qd.iter().flatten().copied()).chain(qdd.iter().flatten().copied()).collect();
        if let Some(extra) = (0..header.len()).find(|c| !known.contains(c)) {
            return Err(self.err(format!("row {hrow}: column '{}' is not t, a joint (names or q1…q{nq}), qd… or qdd…", header[extra])));
        }
        let (has_qd, has_qdd) = (qd[0].is_some(), qdd[0].is_some());
        let mut out = Table { t: Vec::new(), q: Vec::new(), qd: has_qd.then(Vec::new), qdd: has_qdd.then(Vec::new) };
        for (k, rec) in rd.records().enumerate() {
            let row = line(k + 1);
            let rec = rec.map_err(|e| self.err(format!("row {row}: {e}")))?;
            let num = |c: usize| -> Result<f64, ConfigError> {
                let s = rec.get(c).unwrap_or("");
                match s.parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ => Err(self.err(format!("row {row}, column '{}': expected a finite number, got '{s}'", header[c]))),
                }
            };
            let t = num(tcol)?;
            if let Some(&prev) = out.t.last() {
                if !(t > prev) {
                    return Err(self.err(format!("row {row}, column 't': the times must increase, got {t} after {prev}")));
                }
            }
            out.t.push(t);
            out.q.push(q.iter().map(|&c| num(c)).collect::<Result<_, _>>()?);
            if let Some(v) = out.qd.as_mut() {
                v.push(qd.iter().map(|c| num(c.unwrap_or(0))).collect::<Result<_, _>>()?);
            }
            if let Some(v) = out.qdd.as_mut() {
                v.push(qdd.iter().map(|c| num(c.unwrap_or(0))).collect::<Result<_, _>>()?);
            }
        }
        if out.t.is_empty() {
            return Err(self.err("no samples after the header row".into()));
        }
        Ok(out)
    }
}

struct Table {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Option<Vec<Vec<f64>>>,
    qdd: Option<Vec<Vec<f64>>>,
}
