//! Results: the CSV writer (docs/design.md §5) and the full-resolution in-memory series that metrics and
//! plots are computed from.
//!
//! CSV format: header `time,<component>.<variable>,…`, one row per output interval plus the final
//! row at t_end, numbers in Rust's shortest round-trip form (`{:?}` of `f64`: parsing the text
//! gives back the same bits). [`write_f64`] produces exactly that text, several times faster
//! than the formatting machinery (Ryū), so writing every step costs little next to the FMUs.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::observer::{Column, Grid, Observer, wanted_every};

/// Writes results as CSV, every `interval` communication steps and always at t_end.
///
/// Buffered; flushed by [`Observer::finish`] (which the master calls on success and on failure,
/// so rows written before an error are kept) and on drop.
pub struct CsvWriter<W: Write> {
    out: W,
    interval: u64,
    steps: u64,
    /// One row of text, reused (no allocation per row once it has grown).
    line: Vec<u8>,
}

impl CsvWriter<BufWriter<File>> {
    /// Create `path` (replacing a regular file there, truncating anything else), creating its
    /// parent directories.
    pub fn create(path: &Path, interval: u64) -> io::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        // A regular file is replaced by a new one rather than truncated. Truncating waits for
        // the writeback the last run's close started, and ext4 flushes a truncated and
        // rewritten file when it is closed (auto_da_alloc): overwriting the 25 s CSV took
        // 12 ms of a 43 ms `run` on the 2-vCPU VM (1 ms of it after the loop, 2 ms in it).
        // A symlink is written through and a device or FIFO opened as it is; if the removal
        // fails, `File::create` truncates as before.
        if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_file()) {
            let _ = std::fs::remove_file(path);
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
            line: Vec::with_capacity(512),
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
        wanted_every(k, self.interval, self.steps)
    }

    fn record(&mut self, _k: u64, time: f64, values: &[f64]) -> io::Result<()> {
        self.write_row(time, values)
    }

    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

impl<W: Write> CsvWriter<W> {
    /// Write one row: `time`, then `values`.
    fn write_row(&mut self, time: f64, values: &[f64]) -> io::Result<()> {
        let line = &mut self.line;
        line.clear();
        write_f64(line, time);
        for &v in values {
            line.push(b',');
            write_f64(line, v);
        }
        line.push(b'\n');
        self.out.write_all(line)
    }
}

/// Append `x` to `out` exactly as `format!("{x:?}")` writes it: the shortest text that parses
/// back to the same bits, in decimal notation for 1e-4 ≤ |x| < 1e16 (and 0) with at least one
/// digit after the point (`1.0`), in exponential notation otherwise (`1e-7`, `1.5e16`), `NaN`,
/// `inf`, `-inf`.
///
/// The digits come from zmij (Schubfach), the CSV's hot spot: it formats twice as fast as Ryū
/// (measured here, 2 M values: 31 vs 55 ms) and prints the same text as Ryū wherever it is used
/// below (checked on 20 M values). Both find the same shortest digits as the standard library
/// except possibly at an exact tie between two shortest candidates, and switch to exponential
/// notation at 1e-5 instead of 1e-4. Ties need a value whose exact decimal expansion has at
/// most 18 significant digits; those, the band 1e-5 ≤ |x| < 1e-4, |x| ≥ 1e16 (where zmij writes
/// `e+`) and non-finite values go through the standard formatting. The test below checks the
/// whole function against `{:?}`.
#[inline]
pub fn write_f64(out: &mut Vec<u8>, x: f64) {
    let a = x.abs();
    if a == 0.0 || (a < 1e16 && !(1e-5..1e-4).contains(&a) && !short_exact(x)) {
        let mut buf = zmij::Buffer::new();
        out.extend_from_slice(buf.format_finite(x).as_bytes());
    } else {
        // Rare: NaN, ±inf, 1e-5 ≤ |x| < 1e-4, |x| ≥ 1e16 and short exact values.
        let _ = write!(out, "{x:?}");
    }
}

/// Whether finite, non-integer `x` has an exact decimal expansion of at most 18 significant
/// digits (so that two shortest round-trip candidates can be equally close to it). Integers
/// below 2^64 and NaN/inf count as not short (integers below 1e16 print exactly either way).
#[inline]
fn short_exact(x: f64) -> bool {
    const POW5: [u64; 26] = {
        let mut p = [1u64; 26];
        let mut i = 1;
        while i < 26 {
            p[i] = p[i - 1] * 5;
            i += 1;
        }
        p
    };
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    if biased == 0x7ff {
        return false;
    }
    let (m, e) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), biased - 1075)
    };
    if m == 0 {
        return false;
    }
    let tz = m.trailing_zeros();
    let (m, e) = (m >> tz, e + tz as i32);
    if e >= 0 {
        return false;
    }
    // x = m / 2^j = m·5^j / 10^j: its significant digits are those of m·5^j.
    let j = (-e) as usize;
    j < POW5.len() && u128::from(m) * u128::from(POW5[j]) < 1_000_000_000_000_000_000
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
        wanted_every(k, self.interval, self.grid.map_or(u64::MAX, |g| g.steps))
    }

    fn record(&mut self, k: u64, time: f64, values: &[f64]) -> io::Result<()> {
        self.push_row(k, time, values);
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_one_row(path: &Path) {
        let mut w = CsvWriter::create(path, 1).unwrap();
        let grid = Grid {
            start: 0.0,
            step: 1.0,
            steps: 0,
        };
        w.start(&[], &grid).unwrap();
        w.record(0, 0.5, &[]).unwrap();
        w.finish().unwrap();
    }

    /// An existing results file is replaced (a new file, nothing of the old one left); a
    /// symlink is written through and stays a link; a device is written, not removed.
    #[test]
    fn create_replaces_a_file_writes_through_a_link_and_keeps_a_device() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.csv");
        std::fs::write(&file, "old results, longer than the new ones\n".repeat(100)).unwrap();
        write_one_row(&file);
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "time\n0.5\n");
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let target = dir.path().join("target.csv");
            std::fs::write(&target, "old\n").unwrap();
            let link = dir.path().join("link.csv");
            std::os::unix::fs::symlink(&target, &link).unwrap();
            write_one_row(&link);
            assert!(
                std::fs::symlink_metadata(&link)
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
            assert_eq!(std::fs::read_to_string(&target).unwrap(), "time\n0.5\n");
            let null = Path::new("/dev/null");
            if null.exists() {
                write_one_row(null);
                assert!(
                    std::fs::metadata(null)
                        .unwrap()
                        .file_type()
                        .is_char_device()
                );
            }
        }
    }

    fn same_as_debug(x: f64) {
        let mut out = Vec::new();
        write_f64(&mut out, x);
        assert_eq!(
            String::from_utf8(out).unwrap(),
            format!("{x:?}"),
            "bits {:#018x}",
            x.to_bits()
        );
    }

    #[test]
    fn write_f64_is_debug_formatting() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-4,
            -1e-4,
            1e-5,
            9.999999999999999e-5,
            1e-5f64.next_up(),
            9.99999e-6,
            1e-7,
            1.5e-7,
            5e-324,
            f64::MIN_POSITIVE,
            1e15,
            9_999_999_999_999_998.0,
            1e16,
            1.5e16,
            1e21,
            123_456_789.0,
            f64::from_bits(0x42d5_ea58_d816_0528), // 96385028347924.625: a tie
            0.000_112_5,
            1.125,
            0.5,
            0.375,
            1_152_921_504_606_846_976.0,
            f64::MAX,
            f64::MIN,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.001,
            25.0,
            24.999,
            std::f64::consts::PI,
        ];
        for x in special {
            same_as_debug(x);
            same_as_debug(-x);
        }
        // Random bit patterns (every exponent) and random values of the magnitudes a run has.
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for _ in 0..300_000 {
            same_as_debug(f64::from_bits(next()));
            let m = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let e = (next() % 40) as i32 - 20;
            same_as_debug(m * 10f64.powi(e));
            // Few fraction bits: where ties between two shortest candidates happen.
            let k = next() >> (11 + next() % 50);
            let n = (next() % 40) as i32;
            same_as_debug(k as f64 / 2f64.powi(n));
        }
        // Around every power of ten.
        for e in -30..30 {
            let p = 10f64.powi(e);
            for x in [p, p.next_up(), p.next_down()] {
                same_as_debug(x);
            }
        }
    }
}
