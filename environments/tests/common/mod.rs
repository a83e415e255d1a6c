//! Helpers shared by the integration tests: locating test data and reading simple CSV files.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;

/// The workspace root (parent of this crate).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("crate has a parent directory")
        .to_path_buf()
}

/// `tests/data/reference/<rel>` under the workspace root (the copied reference runs).
pub fn reference_path(rel: &str) -> PathBuf {
    workspace_root().join("tests/data/reference").join(rel)
}

/// `environments/tests/data/<rel>` (the scipy/numpy vectors of this crate).
pub fn vectors_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

/// A CSV file without quoting: its header and its rows as strings.
pub struct Csv {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each with as many fields as the header.
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Reads the file; panics with the path on any problem.
    pub fn read(path: &std::path::Path) -> Self {
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let mut lines = text.lines().filter(|l| !l.is_empty());
        let header: Vec<String> = lines
            .next()
            .unwrap_or_else(|| panic!("{} is empty", path.display()))
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows: Vec<Vec<String>> = lines
            .map(|l| l.split(',').map(str::to_owned).collect::<Vec<_>>())
            .collect();
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(r.len(), header.len(), "{} row {i}", path.display());
        }
        Csv { header, rows }
    }

    /// Index of a column; panics if missing.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// Field `name` of row `row` parsed as f64 (Rust's parser is correctly rounded, so
    /// round-trip printed numbers come back bit-exact).
    pub fn f64(&self, row: usize, name: &str) -> f64 {
        let s = &self.rows[row][self.col(name)];
        s.parse()
            .unwrap_or_else(|e| panic!("row {row} column {name}: {s:?}: {e}"))
    }

    /// Several columns of a row.
    pub fn f64s<const N: usize>(&self, row: usize, names: [&str; N]) -> [f64; N] {
        names.map(|n| self.f64(row, n))
    }
}
