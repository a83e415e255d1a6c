//! The RBF networks' centres and initial weights: loaded from a JSON network file (the form of
//! `tests/data/reference/seed42_network.json`, shipped in the FMU's `resources/`) or drawn from a seeded generator.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a network could not be loaded, or does not fit the controller.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NetworkError {
    /// The network file could not be read.
    #[error("cannot read network_file {path}: {message}")]
    Io {
        /// Path as given.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// Not JSON, or a required key missing or of the wrong type.
    #[error("malformed network JSON: {0}")]
    Json(String),
    /// A row of a matrix has a different length than the first row.
    #[error("network key `{key}`: row {row} has {got} entries, expected {expected} like row 0")]
    Ragged {
        /// JSON key of the matrix.
        key: &'static str,
        /// 0-based row index.
        row: usize,
        /// Length of row 0.
        expected: usize,
        /// Length of this row.
        got: usize,
    },
    /// A matrix or vector has the wrong shape.
    #[error(
        "network key `{key}` has shape {got_rows}x{got_cols}, expected {expected_rows}x{expected_cols}"
    )]
    Shape {
        /// JSON key.
        key: &'static str,
        /// Expected number of rows.
        expected_rows: usize,
        /// Expected number of columns (1 for a vector).
        expected_cols: usize,
        /// Actual number of rows.
        got_rows: usize,
        /// Actual number of columns.
        got_cols: usize,
    },
    /// Not a regular file (a FIFO would block initialization, a device like `/dev/zero` would
    /// be read without end).
    #[error(
        "network_file {path} is {kind}, not a regular file; only regular files of at most \
         {} are read",
        limit_text()
    )]
    NotAFile {
        /// Path as given.
        path: PathBuf,
        /// What it is instead ("a FIFO", "a character device", ...).
        kind: &'static str,
    },
    /// Larger than [`MAX_NETWORK_FILE_BYTES`].
    #[error(
        "network_file {path} has {size} bytes or more, beyond the limit of {} for a network \
         file",
        limit_text()
    )]
    TooLarge {
        /// Path as given.
        path: PathBuf,
        /// Its size (or the bytes read before the limit stopped the read).
        size: u64,
    },
    /// A NaN or infinite entry.
    #[error("network key `{key}`: entry [{row}][{col}] = {value} is not finite")]
    NonFinite {
        /// JSON key.
        key: &'static str,
        /// 0-based row.
        row: usize,
        /// 0-based column (0 for a vector).
        col: usize,
        /// The value.
        value: f64,
    },
    /// The centre matrices' column count is not a state dimension `2n` (even, at least 2).
    #[error(
        "network key `critic_centers` has {got} columns; the state dimension 2n must be even and >= 2"
    )]
    StateDimension {
        /// Column count found.
        got: usize,
    },
    /// Bad arguments to [`Network::random`].
    #[error("random network: {0}")]
    Random(String),
}

/// The largest network file read: 64 MiB, some 2.5 million numbers (the original notebook's
/// network is 18 KB; a network of 100,000 nodes per layer about 20 MB).
pub const MAX_NETWORK_FILE_BYTES: u64 = 64 * 1024 * 1024;

/// [`MAX_NETWORK_FILE_BYTES`] for messages.
fn limit_text() -> String {
    format!("{} MiB", MAX_NETWORK_FILE_BYTES / (1024 * 1024))
}

/// The file at `path` as text, refused unless it is a regular file of at most `limit` bytes.
/// Checked before opening (opening a FIFO for reading blocks until a writer comes), again on
/// the opened file (it may have been replaced in between; on Unix it is opened non-blocking,
/// so a FIFO put there does not block either), and the read stops at `limit + 1` bytes (a file
/// that grows, or reports no size).
fn read_bounded(path: &Path, limit: u64) -> Result<String, NetworkError> {
    use std::io::Read;
    let io = |e: std::io::Error| NetworkError::Io {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let check = |meta: &std::fs::Metadata| -> Result<(), NetworkError> {
        if let Some(kind) = not_regular(&meta.file_type()) {
            return Err(NetworkError::NotAFile {
                path: path.to_owned(),
                kind,
            });
        }
        if meta.len() > limit {
            return Err(NetworkError::TooLarge {
                path: path.to_owned(),
                size: meta.len(),
            });
        }
        Ok(())
    };
    check(&std::fs::metadata(path).map_err(io)?)?;
    let file = open_for_reading(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    check(&meta)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(NetworkError::TooLarge {
            path: path.to_owned(),
            size: bytes.len() as u64,
        });
    }
    String::from_utf8(bytes).map_err(|e| NetworkError::Io {
        path: path.to_owned(),
        message: format!("not UTF-8 text ({e})"),
    })
}

/// What a file that is not regular is, for the message; `None` for a regular file.
fn not_regular(t: &std::fs::FileType) -> Option<&'static str> {
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some("a folder");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some("a FIFO");
        }
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// Open for reading; on Unix non-blocking, so that opening a FIFO returns at once (reads of
/// a regular file are not affected).
fn open_for_reading(path: &Path) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    options.open(path)
}

/// Centres and initial weights of the critic and actor RBF networks of a model with `n`
/// positions (state dimension `2n`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Network {
    /// Critic centres, one per row: `Nc × 2n`.
    pub critic_centers: DMatrix<f64>,
    /// Actor centres, one per row: `Na × 2n`.
    pub actor_centers: DMatrix<f64>,
    /// Initial critic weights `Wc0` (length `Nc`).
    pub wc0: DVector<f64>,
    /// Initial actor weights `Wa0` (`Na × n`).
    pub wa0: DMatrix<f64>,
}

/// The JSON form: row-major nested arrays; other keys (e.g. `description`) are ignored.
#[derive(Deserialize)]
struct NetworkJson {
    critic_centers: Vec<Vec<f64>>,
    actor_centers: Vec<Vec<f64>>,
    #[serde(rename = "Wc0")]
    wc0: Vec<f64>,
    #[serde(rename = "Wa0")]
    wa0: Vec<Vec<f64>>,
}

fn matrix_from_rows(key: &'static str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, NetworkError> {
    let ncols = rows.first().map_or(0, Vec::len);
    for (row, r) in rows.iter().enumerate() {
        if r.len() != ncols {
            return Err(NetworkError::Ragged {
                key,
                row,
                expected: ncols,
                got: r.len(),
            });
        }
        for (col, &value) in r.iter().enumerate() {
            if !value.is_finite() {
                return Err(NetworkError::NonFinite {
                    key,
                    row,
                    col,
                    value,
                });
            }
        }
    }
    Ok(DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
}

fn shape_check(
    key: &'static str,
    got: (usize, usize),
    expected: (usize, usize),
) -> Result<(), NetworkError> {
    if got != expected {
        return Err(NetworkError::Shape {
            key,
            expected_rows: expected.0,
            expected_cols: expected.1,
            got_rows: got.0,
            got_cols: got.1,
        });
    }
    Ok(())
}

impl Network {
    /// Parses the JSON network form (keys `critic_centers` `Nc×2n`, `actor_centers` `Na×2n`,
    /// `Wc0` `Nc`, `Wa0` `Na×n`, row-major nested arrays; other keys ignored). Numbers are parsed
    /// exactly (correctly rounded). The shapes must agree with each other (`Nc`, `Na` and `2n`
    /// taken from the centre matrices); use [`Network::check`] to compare with a configuration.
    pub fn from_json_str(json: &str) -> Result<Self, NetworkError> {
        let raw: NetworkJson =
            serde_json::from_str(json).map_err(|e| NetworkError::Json(e.to_string()))?;
        let critic_centers = matrix_from_rows("critic_centers", &raw.critic_centers)?;
        let actor_centers = matrix_from_rows("actor_centers", &raw.actor_centers)?;
        let wa0 = matrix_from_rows("Wa0", &raw.wa0)?;
        for (row, &value) in raw.wc0.iter().enumerate() {
            if !value.is_finite() {
                return Err(NetworkError::NonFinite {
                    key: "Wc0",
                    row,
                    col: 0,
                    value,
                });
            }
        }
        let wc0 = DVector::from_vec(raw.wc0);
        let dim = critic_centers.ncols();
        if dim == 0 || dim % 2 != 0 {
            return Err(NetworkError::StateDimension { got: dim });
        }
        let net = Self {
            critic_centers,
            actor_centers,
            wc0,
            wa0,
        };
        net.check(
            dim / 2,
            net.critic_centers.nrows(),
            net.actor_centers.nrows(),
        )?;
        Ok(net)
    }

    /// Reads and parses a network file, see [`Network::from_json_str`]. Only a regular file
    /// (symbolic links followed) of at most [`MAX_NETWORK_FILE_BYTES`] is read: anything else
    /// is refused before reading ([`NetworkError::NotAFile`], [`NetworkError::TooLarge`]).
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Self, NetworkError> {
        let text = read_bounded(path.as_ref(), MAX_NETWORK_FILE_BYTES)?;
        Self::from_json_str(&text)
    }

    /// The JSON form read by [`Network::from_json_str`] (numbers with round-trip precision).
    pub fn to_json_string(&self) -> String {
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect()
        };
        serde_json::json!({
            "critic_centers": rows(&self.critic_centers),
            "actor_centers": rows(&self.actor_centers),
            "Wc0": self.wc0.iter().copied().collect::<Vec<_>>(),
            "Wa0": rows(&self.wa0),
        })
        .to_string()
    }

    /// Checks the shapes against a model with `n` positions and `nc`, `na` nodes:
    /// `critic_centers` `nc×2n`, `actor_centers` `na×2n`, `Wc0` `nc`, `Wa0` `na×n`, and that
    /// every entry is finite. The error names the key and the expected and actual shapes.
    pub fn check(&self, n: usize, nc: usize, na: usize) -> Result<(), NetworkError> {
        shape_check("critic_centers", self.critic_centers.shape(), (nc, 2 * n))?;
        shape_check("actor_centers", self.actor_centers.shape(), (na, 2 * n))?;
        shape_check("Wc0", (self.wc0.len(), 1), (nc, 1))?;
        shape_check("Wa0", self.wa0.shape(), (na, n))?;
        for (key, m) in [
            ("critic_centers", &self.critic_centers),
            ("actor_centers", &self.actor_centers),
            ("Wa0", &self.wa0),
        ] {
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    let value = m[(i, j)];
                    if !value.is_finite() {
                        return Err(NetworkError::NonFinite {
                            key,
                            row: i,
                            col: j,
                            value,
                        });
                    }
                }
            }
        }
        for (row, &value) in self.wc0.iter().enumerate() {
            if !value.is_finite() {
                return Err(NetworkError::NonFinite {
                    key: "Wc0",
                    row,
                    col: 0,
                    value,
                });
            }
        }
        Ok(())
    }

    /// Draws a network from a `ChaCha8Rng` seeded with `seed` (the FMU's `seed` parameter):
    /// critic centres (`nc × 2n`, row by row) then actor centres (`na × 2n`) from one generator,
    /// each component uniform in `lo + (hi − lo)·U[0, 1)` of its bound; `Wc0` (`nc`) and `Wa0`
    /// (`na × n`, row-major) each from a fresh generator seeded with `seed`, normal(0, 0.01).
    ///
    /// This mirrors the structure of the original notebook's draws but **not** numpy's random
    /// stream: the same seed gives a different network than `numpy.random.default_rng(seed)`.
    /// For parity with the original run, load `seed42_network.json` (FMU `network_file`).
    pub fn random(
        seed: u64,
        nc: usize,
        na: usize,
        critic_bounds: &[[f64; 2]],
        actor_bounds: &[[f64; 2]],
        n: usize,
    ) -> Result<Self, NetworkError> {
        if critic_bounds.len() != 2 * n || actor_bounds.len() != 2 * n {
            return Err(NetworkError::Random(format!(
                "need 2n = {} centre bounds per network, got {} (critic) and {} (actor)",
                2 * n,
                critic_bounds.len(),
                actor_bounds.len()
            )));
        }
        for &[lo, hi] in critic_bounds.iter().chain(actor_bounds) {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(NetworkError::Random(format!(
                    "centre bound [{lo}, {hi}] must be finite with lower <= upper"
                )));
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut centers = |rows: usize, bounds: &[[f64; 2]]| {
            let mut c = DMatrix::zeros(rows, 2 * n);
            for i in 0..rows {
                for (j, &[lo, hi]) in bounds.iter().enumerate() {
                    let u: f64 = rng.random();
                    c[(i, j)] = u * (hi - lo) + lo;
                }
            }
            c
        };
        let critic_centers = centers(nc, critic_bounds);
        let actor_centers = centers(na, actor_bounds);
        let normal = Normal::new(0.0, 0.01).expect("valid normal distribution");
        let mut rng_c = ChaCha8Rng::seed_from_u64(seed);
        let wc0 = DVector::from_fn(nc, |_, _| normal.sample(&mut rng_c));
        let mut rng_a = ChaCha8Rng::seed_from_u64(seed);
        let mut wa0 = DMatrix::zeros(na, n);
        for i in 0..na {
            for j in 0..n {
                wa0[(i, j)] = normal.sample(&mut rng_a);
            }
        }
        Ok(Self {
            critic_centers,
            actor_centers,
            wc0,
            wa0,
        })
    }

    /// Number of critic nodes `Nc`.
    pub fn nc(&self) -> usize {
        self.critic_centers.nrows()
    }

    /// Number of actor nodes `Na`.
    pub fn na(&self) -> usize {
        self.actor_centers.nrows()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"{
        "description": "two critic, one actor node, n = 1",
        "critic_centers": [[0.1, 0.2], [0.3, 0.4]],
        "actor_centers": [[0.5, 0.6]],
        "Wc0": [0.01, -0.02],
        "Wa0": [[0.03]]
    }"#;

    #[test]
    fn parses_the_json_form() {
        let net = Network::from_json_str(SMALL).unwrap();
        assert_eq!(net.critic_centers.shape(), (2, 2));
        assert_eq!(net.critic_centers[(1, 0)], 0.3);
        assert_eq!(net.actor_centers[(0, 1)], 0.6);
        assert_eq!(net.wc0[1], -0.02);
        assert_eq!(net.wa0[(0, 0)], 0.03);
        net.check(1, 2, 1).unwrap();
        let again = Network::from_json_str(&net.to_json_string()).unwrap();
        assert_eq!(again, net);
    }

    #[test]
    fn malformed_json_is_an_error() {
        assert!(matches!(
            Network::from_json_str("{ not json"),
            Err(NetworkError::Json(_))
        ));
        let missing =
            r#"{"critic_centers": [[0.0, 0.0]], "actor_centers": [[0.0, 0.0]], "Wc0": [0.0]}"#;
        let e = Network::from_json_str(missing).unwrap_err().to_string();
        assert!(e.contains("Wa0"), "{e}");
    }

    #[test]
    fn ragged_rows_are_an_error() {
        let s = SMALL.replace("[0.3, 0.4]", "[0.3]");
        assert_eq!(
            Network::from_json_str(&s).unwrap_err().to_string(),
            "network key `critic_centers`: row 1 has 1 entries, expected 2 like row 0"
        );
    }

    #[test]
    fn wrong_dimensions_name_key_and_shapes() {
        let s = SMALL.replace(r#""Wa0": [[0.03]]"#, r#""Wa0": [[0.03, 0.04]]"#);
        assert_eq!(
            Network::from_json_str(&s).unwrap_err().to_string(),
            "network key `Wa0` has shape 1x2, expected 1x1"
        );
        let s = SMALL.replace(r#""Wc0": [0.01, -0.02]"#, r#""Wc0": [0.01]"#);
        assert_eq!(
            Network::from_json_str(&s).unwrap_err().to_string(),
            "network key `Wc0` has shape 1x1, expected 2x1"
        );
        let net = Network::from_json_str(SMALL).unwrap();
        assert_eq!(
            net.check(1, 3, 1).unwrap_err().to_string(),
            "network key `critic_centers` has shape 2x2, expected 3x2"
        );
    }

    #[test]
    fn out_of_range_numbers_are_rejected() {
        let s = SMALL.replace("0.01", "1e999");
        assert!(Network::from_json_str(&s).is_err());
        let mut net = Network::from_json_str(SMALL).unwrap();
        net.actor_centers[(0, 1)] = f64::NAN;
        assert_eq!(
            net.check(1, 2, 1).unwrap_err().to_string(),
            "network key `actor_centers`: entry [0][1] = NaN is not finite"
        );
    }

    /// Issue 15 item 10: a file beyond the limit is refused before it is read (a sparse file:
    /// no disk space used), naming the path and the limit.
    #[test]
    fn a_file_beyond_the_limit_is_refused_naming_path_and_limit() {
        let path = std::env::temp_dir().join(format!("big-net-{}.json", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(MAX_NETWORK_FILE_BYTES + 1).unwrap();
        let e = Network::from_json_file(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(e, NetworkError::TooLarge { .. }), "{e:?}");
        let text = e.to_string();
        assert!(
            text.contains(&path.display().to_string()) && text.contains("64 MiB"),
            "{text}"
        );
        // At the limit it is read (and then is not JSON).
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(16).unwrap();
        let e = Network::from_json_file(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(e, NetworkError::Json(_)), "{e:?}");
    }

    /// Devices, FIFOs and folders are refused without reading or blocking.
    #[cfg(unix)]
    #[test]
    fn devices_fifos_and_folders_are_refused_without_reading() {
        let fifo = std::env::temp_dir().join(format!("net-fifo-{}", std::process::id()));
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path; mkfifo only creates a file.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let cases = [
            (PathBuf::from("/dev/zero"), "a character device"),
            (fifo.clone(), "a FIFO"),
            (std::env::temp_dir(), "a folder"),
        ];
        for (path, kind) in cases {
            let e = Network::from_json_file(&path).unwrap_err();
            let text = e.to_string();
            assert!(
                matches!(e, NetworkError::NotAFile { .. })
                    && text.contains(kind)
                    && text.contains(&path.display().to_string())
                    && text.contains("64 MiB"),
                "{text}"
            );
        }
        std::fs::remove_file(&fifo).unwrap();
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = Network::from_json_file("/nonexistent/net.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/net.json"), "{e}");
    }

    #[test]
    fn random_network_is_seeded_and_within_bounds() {
        let cb = [[-0.5, 0.5], [-1.6, 1.6], [-2.0, 2.0], [-2.0, 2.0]];
        let ab = [[-0.3, 0.3], [-0.3, 0.3], [-1.0, 1.0], [-1.0, 1.0]];
        let a = Network::random(7, 32, 64, &cb, &ab, 2).unwrap();
        let b = Network::random(7, 32, 64, &cb, &ab, 2).unwrap();
        let c = Network::random(8, 32, 64, &cb, &ab, 2).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        a.check(2, 32, 64).unwrap();
        for i in 0..32 {
            for (j, &[lo, hi]) in cb.iter().enumerate() {
                let v = a.critic_centers[(i, j)];
                assert!(lo <= v && v < hi);
            }
        }
        for i in 0..64 {
            for (j, &[lo, hi]) in ab.iter().enumerate() {
                let v = a.actor_centers[(i, j)];
                assert!(lo <= v && v < hi);
            }
        }
        let w_rms = (a.wa0.iter().map(|w| w * w).sum::<f64>() / 128.0).sqrt();
        assert!(w_rms > 0.005 && w_rms < 0.02, "{w_rms}");
        assert!(Network::random(7, 2, 2, &cb[..3], &ab, 2).is_err());
    }
}
