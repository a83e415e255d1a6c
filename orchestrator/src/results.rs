//! Results: the CSV writer (DESIGN §5) and the full-resolution in-memory series that metrics and
//! plots are computed from.
//!
//! CSV format: header `time,<component>.<variable>,…`, one row per output interval plus the final
//! row at t_end, numbers in Rust's shortest round-trip form (`{:?}` of `f64`: parsing the text
//! gives back the same bits).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::observer::{Column, Grid, Observer};

/// Writes results as CSV, every `interval` communication steps and always at t_end.
///
/// Buffered; flushed by [`Observer::finish`] (which the master calls on success and on failure,
/// so rows written before an error are kept) and on drop.
pub struct CsvWriter<W: Write> {
    out: W,
    interval: u64,
    steps: u64,
}

impl CsvWriter<BufWriter<File>> {
    /// Create (truncate) `path`, creating its parent directories.
    pub fn create(path: &Path, interval: u64) -> io::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let file = File::create(path).map_err(|e| {
            io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display()))
        })?;
        Ok(CsvWriter::new(
            BufWriter::with_capacity(1 << 16, file),
            interval,
        ))
    }
}

impl<W: Write> CsvWriter<W> {
    /// Write to `out`, one row every `interval` steps (at least 1).
    pub fn new(out: W, interval: u64) -> Self {
        CsvWriter {
            out,
            interval: interval.max(1),
            steps: 0,
        }
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> Observer for CsvWriter<W> {
    fn start(&mut self, columns: &[Column], grid: &Grid) -> io::Result<()> {
        self.steps = grid.steps;
        self.out.write_all(b"time")?;
        for c in columns {
            write!(self.out, ",{}", c.label())?;
        }
        self.out.write_all(b"\n")
    }

    fn wants(&self, k: u64) -> bool {
        k.is_multiple_of(self.interval) || k == self.steps
    }

    fn record(&mut self, _k: u64, time: f64, values: &[f64]) -> io::Result<()> {
        write!(self.out, "{time:?}")?;
        for v in values {
            write!(self.out, ",{v:?}")?;
        }
        self.out.write_all(b"\n")
    }

    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// Results kept in memory at every communication step (or every `interval` steps), row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimeSeries {
    /// Column labels `<component>.<variable>` (without `time`).
    pub labels: Vec<String>,
    /// t of each row.
    pub times: Vec<f64>,
    /// Step index k of each row.
    pub steps: Vec<u64>,
    /// Row-major values, `times.len() × labels.len()`.
    pub data: Vec<f64>,
    /// The grid of the run (set by [`Observer::start`]).
    pub grid: Option<Grid>,
    interval: u64,
}

impl TimeSeries {
    /// An empty series recording every communication step.
    pub fn new() -> Self {
        Self::every(1)
    }

    /// An empty series recording every `interval` steps (and always t_end).
    pub fn every(interval: u64) -> Self {
        TimeSeries {
            interval: interval.max(1),
            ..Default::default()
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Index of the column labelled `label`.
    pub fn column_index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// The values of column `label`, one per row.
    pub fn column(&self, label: &str) -> Option<Vec<f64>> {
        let c = self.column_index(label)?;
        let w = self.labels.len();
        Some((0..self.len()).map(|r| self.data[r * w + c]).collect())
    }

    /// Row `r` as a slice.
    pub fn row(&self, r: usize) -> &[f64] {
        let w = self.labels.len();
        &self.data[r * w..(r + 1) * w]
    }

    /// Append a row (used when building series by hand or from a CSV).
    pub fn push_row(&mut self, k: u64, time: f64, values: &[f64]) {
        assert_eq!(values.len(), self.labels.len(), "row width");
        self.steps.push(k);
        self.times.push(time);
        self.data.extend_from_slice(values);
    }

    /// Read a CSV written by [`CsvWriter`] (or any CSV whose first column is time). Rows get
    /// step indices 0, 1, 2, …
    pub fn read_csv(path: &Path) -> Result<TimeSeries, CsvReadError> {
        let text = std::fs::read_to_string(path).map_err(|e| CsvReadError {
            path: path.to_owned(),
            line: 0,
            message: e.to_string(),
        })?;
        let err = |line: usize, message: String| CsvReadError {
            path: path.to_owned(),
            line,
            message,
        };
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
        let mut cols = header.split(',');
        cols.next();
        let mut ts = TimeSeries::new();
        ts.labels = cols.map(|s| s.trim().to_owned()).collect();
        let mut row = Vec::with_capacity(ts.labels.len());
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            row.clear();
            let mut fields = line.split(',');
            let t: f64 = parse_field(fields.next().unwrap_or(""))
                .map_err(|m| err(i + 2, format!("time: {m}")))?;
            for f in fields {
                row.push(parse_field(f).map_err(|m| err(i + 2, m))?);
            }
            if row.len() != ts.labels.len() {
                return Err(err(
                    i + 2,
                    format!("{} values, header has {}", row.len(), ts.labels.len()),
                ));
            }
            let k = ts.len() as u64;
            ts.push_row(k, t, &row);
        }
        Ok(ts)
    }
}

fn parse_field(s: &str) -> Result<f64, String> {
    let s = s.trim();
    match s {
        "True" | "true" => Ok(1.0),
        "False" | "false" => Ok(0.0),
        _ => s.parse().map_err(|_| format!("{s:?} is not a number")),
    }
}

/// A CSV file that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: {message}", path.display())]
pub struct CsvReadError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line (0: the file itself).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl Observer for TimeSeries {
    fn start(&mut self, columns: &[Column], grid: &Grid) -> io::Result<()> {
        self.labels = columns.iter().map(Column::label).collect();
        self.grid = Some(*grid);
        let rows = (grid.steps / self.interval + 2) as usize;
        self.times = Vec::with_capacity(rows);
        self.steps = Vec::with_capacity(rows);
        self.data = Vec::with_capacity(rows * columns.len());
        Ok(())
    }

    fn wants(&self, k: u64) -> bool {
        k.is_multiple_of(self.interval) || self.grid.is_some_and(|g| k == g.steps)
    }

    fn record(&mut self, k: u64, time: f64, values: &[f64]) -> io::Result<()> {
        self.push_row(k, time, values);
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}
