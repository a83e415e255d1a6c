//! Results: the CSV writer (docs/design.md §5) and the full-resolution in-memory series that metrics and
//! plots are computed from.
//!
//! CSV format: header `time,<component>.<variable>,…`, one row per output interval plus the final
//! row at t_end, numbers in Rust's shortest round-trip form (`{:?}` of `f64`: parsing the text
//! gives back the same bits). [`write_f64`] produces exactly that text, several times faster
//! than the formatting machinery (Ryū), so writing every step costs little next to the FMUs.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::observer::{Column, Grid, Observer, wanted_every};
use crate::output::OutputFile;

/// Rows are collected into a buffer of about this size and written in one `write` of whole
/// lines.
const BUFFER_BYTES: usize = 1 << 16;

/// Where a [`CsvWriter`] puts its rows: any [`Write`] (rows written with `write_all`, flushed at
/// the end), or an [`OutputFile`] (whole rows, cut back on a failed write, renamed to its name
/// when the run completed).
pub trait RowSink {
    /// Write whole rows (`\n`-terminated lines).
    fn write_rows(&mut self, rows: &[u8]) -> io::Result<()>;
    /// The last row has been written; `complete`: the run reached t_end.
    fn end(&mut self, complete: bool) -> io::Result<()>;
}

impl<W: Write> RowSink for W {
    fn write_rows(&mut self, rows: &[u8]) -> io::Result<()> {
        self.write_all(rows)
    }

    fn end(&mut self, _complete: bool) -> io::Result<()> {
        self.flush()
    }
}

impl RowSink for OutputFile {
    fn write_rows(&mut self, rows: &[u8]) -> io::Result<()> {
        self.write_records(rows)
    }

    fn end(&mut self, complete: bool) -> io::Result<()> {
        if complete {
            self.commit()?;
        }
        Ok(())
    }
}

/// Writes results as CSV, every `interval` communication steps and always at t_end.
///
/// Rows are buffered and written whole (one `write` of complete lines at a time), so a file
/// never ends in a torn row; the buffer is written by [`Observer::finish`] (which the master
/// calls on success and on failure, so rows recorded before an error are kept) and on drop.
/// With [`create`](CsvWriter::create), the file is `NAME.partial` until the row at t_end has
/// been written, then renamed to `NAME` (see [`crate::output`]).
pub struct CsvWriter<W: RowSink> {
    out: Option<W>,
    interval: u64,
    steps: u64,
    /// Whole rows not yet written (no allocation per row once it has grown).
    buffer: Vec<u8>,
    /// Whether the row at t_end was recorded.
    complete: bool,
}

impl CsvWriter<OutputFile> {
    /// Create the results file `path` (see [`OutputFile::create`]: written as `path.partial`
    /// and renamed when the run completes; a file already at `path` is removed; a symbolic link
    /// refused; a device or FIFO written as a stream), creating its parent directories.
    pub fn create(path: &Path, interval: u64) -> io::Result<Self> {
        Ok(CsvWriter::new(OutputFile::create(path)?, interval))
    }

    /// Where the rows are now: `NAME.partial` while the run has not completed, then `NAME`.
    pub fn path(&self) -> &Path {
        self.out.as_ref().expect("present until into_inner").path()
    }
}

impl<W: RowSink> CsvWriter<W> {
    /// Write to `out`, one row every `interval` steps (at least 1).
    pub fn new(out: W, interval: u64) -> Self {
        CsvWriter {
            out: Some(out),
            interval: interval.max(1),
            steps: 0,
            buffer: Vec::with_capacity(BUFFER_BYTES + 1024),
            complete: false,
        }
    }

    /// The underlying writer (the buffered rows written first, errors ignored).
    pub fn into_inner(mut self) -> W {
        let _ = self.write_buffer();
        self.out.take().expect("present until into_inner")
    }

    fn write_buffer(&mut self) -> io::Result<()> {
        if self.buffer.is_empty() {
            return Ok(());
        }
        let result = match self.out.as_mut() {
            Some(out) => out.write_rows(&self.buffer),
            None => Ok(()),
        };
        self.buffer.clear();
        result
    }
}

impl<W: RowSink> Drop for CsvWriter<W> {
    fn drop(&mut self) {
        let _ = self.write_buffer();
    }
}

impl<W: RowSink> Observer for CsvWriter<W> {
    fn start(&mut self, columns: &[Column], grid: &Grid) -> io::Result<()> {
        self.steps = grid.steps;
        self.complete = false;
        self.buffer.extend_from_slice(b"time");
        for c in columns {
            self.buffer.push(b',');
            self.buffer.extend_from_slice(c.label().as_bytes());
        }
        self.buffer.push(b'\n');
        Ok(())
    }

    fn wants(&self, k: u64) -> bool {
        wanted_every(k, self.interval, self.steps)
    }

    fn record(&mut self, k: u64, time: f64, values: &[f64]) -> io::Result<()> {
        self.write_row(time, values);
        if k == self.steps {
            self.complete = true;
        }
        if self.buffer.len() >= BUFFER_BYTES {
            self.write_buffer()?;
        }
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        self.write_buffer()?;
        let complete = self.complete;
        match self.out.as_mut() {
            Some(out) => out.end(complete),
            None => Ok(()),
        }
    }
}

impl<W: RowSink> CsvWriter<W> {
    /// Append one row to the buffer: `time`, then `values`.
    fn write_row(&mut self, time: f64, values: &[f64]) {
        let line = &mut self.buffer;
        write_f64(line, time);
        for &v in values {
            line.push(b',');
            write_f64(line, v);
        }
        line.push(b'\n');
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

    fn write_rows(path: &Path, rows: u64) -> io::Result<()> {
        let mut w = CsvWriter::create(path, 1)?;
        let grid = Grid {
            start: 0.0,
            step: 0.5,
            steps: rows - 1,
        };
        w.start(&[], &grid)?;
        for k in 0..rows {
            w.record(k, grid.time(k), &[])?;
        }
        w.finish()
    }

    /// An existing results file is replaced (a new file, nothing of the old one left); a
    /// symlink is refused and its target left alone (it used to be written through); a device
    /// is written, not removed.
    #[test]
    fn create_replaces_a_file_refuses_a_link_and_keeps_a_device() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.csv");
        std::fs::write(&file, "old results, longer than the new ones\n".repeat(100)).unwrap();
        write_rows(&file, 1).unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "time\n0.0\n");
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let target = dir.path().join("target.csv");
            std::fs::write(&target, "old\n").unwrap();
            let link = dir.path().join("link.csv");
            std::os::unix::fs::symlink(&target, &link).unwrap();
            let e = write_rows(&link, 1).unwrap_err();
            assert!(e.to_string().contains("symbolic link"), "{e}");
            assert!(
                std::fs::symlink_metadata(&link)
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
            assert_eq!(std::fs::read_to_string(&target).unwrap(), "old\n");
            let null = Path::new("/dev/null");
            if null.exists() {
                write_rows(null, 1).unwrap();
                assert!(
                    std::fs::metadata(null)
                        .unwrap()
                        .file_type()
                        .is_char_device()
                );
            }
        }
    }

    /// A run that did not reach t_end leaves `NAME.partial` with whole rows, no `NAME`.
    #[test]
    fn an_incomplete_run_stays_partial() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.csv");
        let mut w = CsvWriter::create(&file, 1).unwrap();
        let grid = Grid {
            start: 0.0,
            step: 0.5,
            steps: 10,
        };
        w.start(&[], &grid).unwrap();
        for k in 0..4 {
            w.record(k, grid.time(k), &[]).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        assert!(!file.exists());
        let text = std::fs::read_to_string(crate::output::partial_path(&file)).unwrap();
        assert_eq!(text, "time\n0.0\n0.5\n1.0\n1.5\n");
    }

    /// A write that fails part-way (the file size limit) leaves only whole rows: every row that
    /// still fits, none torn. Run in a child process with RLIMIT_FSIZE set and SIGXFSZ ignored.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_file_size_limit_leaves_whole_rows() {
        const LIMIT: u64 = 100_003; // not at a row boundary
        if std::env::var_os("CSV_FSIZE_CHILD").is_some() {
            let path = PathBuf::from(std::env::var_os("CSV_FSIZE_CHILD").unwrap());
            // SAFETY: plain libc calls in a single-purpose child process.
            unsafe {
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
                let lim = libc::rlimit {
                    rlim_cur: LIMIT,
                    rlim_max: LIMIT,
                };
                assert_eq!(libc::setrlimit(libc::RLIMIT_FSIZE, &lim), 0);
            }
            let e = write_rows(&path, 100_000).unwrap_err();
            assert!(e.to_string().contains("too large"), "{e}");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.csv");
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "results::tests::a_file_size_limit_leaves_whole_rows",
                "--nocapture",
            ])
            .env("CSV_FSIZE_CHILD", &file)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        let text = std::fs::read_to_string(crate::output::partial_path(&file)).unwrap();
        assert!(
            text.ends_with('\n'),
            "torn last row: {:?}",
            &text[text.len() - 20..]
        );
        let rows = text.lines().count() as u64 - 1;
        // Rows are "k*0.5\n" (3 to 9 bytes): all that fit below the limit are there.
        assert!(
            text.len() as u64 <= LIMIT && text.len() as u64 > LIMIT - 10,
            "{}",
            text.len()
        );
        for (k, line) in text.lines().skip(1).enumerate() {
            assert_eq!(line.parse::<f64>().unwrap(), k as f64 * 0.5);
        }
        assert!(rows > 10_000, "{rows}");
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
