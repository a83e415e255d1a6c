//! Constants of the learning controller (docs/design.md §3) and their validation.
//!
//! Every field corresponds to an FMU parameter of docs/design.md §4.2; [`ControllerConfig::validate`]
//! reports a bad value with the parameter's FMU name (`kb[2]`, `bc`, `Nc`, ...), 1-based indices.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::network::NetworkError;

/// The most RBF nodes per network an FMU parameter (`Nc`, `Na`) may ask for: 100,000 nodes
/// take some 5 MB and a few milliseconds per sample; `Nc = 2147483647` would ask the allocator
/// for 64 GB and abort the host process.
pub const MAX_NODES: usize = 100_000;

/// A bad controller parameter: the message names the variable as the FMU names it and its value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A value that must be finite is NaN or infinite.
    #[error("{name} = {value} must be finite")]
    NotFinite {
        /// FMU name of the variable, e.g. `K1[2]`.
        name: String,
        /// The offending value.
        value: f64,
    },
    /// A value that must be strictly positive is not.
    #[error("{name} = {value} must be > 0")]
    NotPositive {
        /// FMU name of the variable.
        name: String,
        /// The offending value.
        value: f64,
    },
    /// A value that must be non-negative is negative.
    #[error("{name} = {value} must be >= 0")]
    Negative {
        /// FMU name of the variable.
        name: String,
        /// The offending value.
        value: f64,
    },
    /// A value outside a closed interval.
    #[error("{name} = {value} must be in [{lo}, {hi}]")]
    OutOfRange {
        /// FMU name of the variable.
        name: String,
        /// The offending value.
        value: f64,
        /// Lower end of the allowed interval.
        lo: f64,
        /// Upper end of the allowed interval.
        hi: f64,
    },
    /// A count (`Nc`, `Na`) that is not at least 1.
    #[error("{name} = {value} must be > 0")]
    Count {
        /// FMU name of the count.
        name: String,
        /// The offending value.
        value: i64,
    },
    /// A count (`Nc`, `Na`) beyond [`MAX_NODES`].
    #[error("{name} = {value} is more than the limit of {limit} nodes")]
    TooMany {
        /// FMU name of the count.
        name: String,
        /// The offending value.
        value: i64,
        /// [`MAX_NODES`].
        limit: usize,
    },
    /// A per-dimension vector with the wrong number of entries.
    #[error("{name} has {got} entries, expected {expected}")]
    Length {
        /// Name of the vector, e.g. `kb`.
        name: String,
        /// Expected number of entries.
        expected: usize,
        /// Actual number of entries.
        got: usize,
    },
    /// A centre bound `[lo, hi]` with `lo > hi` or a non-finite end.
    #[error("{name} = [{lo}, {hi}] must be finite with lower <= upper")]
    Bounds {
        /// Name of the bound, e.g. `critic_bounds[3]`.
        name: String,
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// The model has no positions or no inputs.
    #[error("the model has n = {n} positions and m = {m} inputs; both must be >= 1")]
    Dimensions {
        /// Number of positions `n`.
        n: usize,
        /// Number of inputs `m`.
        m: usize,
    },
    /// The network does not fit the configuration (or is malformed).
    #[error(transparent)]
    Network(#[from] NetworkError),
}

/// Constants of the controller of docs/design.md §3.
///
/// Vectors of length `n` hold the diagonals of the diagonal matrices `K1`, `K2`, `Qe` and the
/// barrier bounds `kb`; centre bounds have one `[lo, hi]` pair per state component (`2n`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// Diagonal of the position-error gain `K1` (FMU `K1[i]`), length `n`.
    pub k1: DVector<f64>,
    /// Diagonal of the velocity-error gain `K2` (FMU `K2[i]`), length `n`.
    pub k2: DVector<f64>,
    /// Barrier bounds `kb` on `|z1_i|` (FMU `kb[i]`), length `n`.
    pub kb: DVector<f64>,
    /// Diagonal of the residual cost weighting `Qe` (FMU `Qe[i]`), length `n`.
    pub qe: DVector<f64>,
    /// Regulariser `ω` of the allocation matrix `P = Gc·Gcᵀ + ω·I` (FMU `omega`).
    pub omega: f64,
    /// Critic learning rate `lc` (FMU `lc`).
    pub lc: f64,
    /// Actor learning rate `la` (FMU `la`).
    pub la: f64,
    /// Critic Gaussian width `bc` (FMU `bc`).
    pub bc: f64,
    /// Actor Gaussian width `ba` (FMU `ba`).
    pub ba: f64,
    /// TD discount factor `γ` (FMU `gamma`).
    pub gamma: f64,
    /// Critic modulation gain `κ` of the actor gate `1 + κ·tanh(−φ)` (FMU `kappa`).
    pub kappa: f64,
    /// Actor weight decay `σ` (FMU `sigma`).
    pub sigma: f64,
    /// Critic weight clip `±Wc_max` (FMU `Wc_max`).
    pub wc_max: f64,
    /// Actor weight clip `±Wa_max` (FMU `Wa_max`).
    pub wa_max: f64,
    /// Voltage clip `±u_max` (FMU `u_max`).
    pub u_max: f64,
    /// Compensation clip `±fhat_max` (FMU `fhat_max`).
    pub fhat_max: f64,
    /// Whether the actor's compensation `f̂` is applied (FMU `learning`). With `false` the critic
    /// and actor still learn; only their output is not used.
    pub learning: bool,
    /// Number of critic nodes `Nc` (FMU `Nc`).
    pub nc: usize,
    /// Number of actor nodes `Na` (FMU `Na`).
    pub na: usize,
    /// Critic centre bounds `[lo, hi]` per state component (`2n` pairs), used by
    /// [`Network::random`](crate::network::Network::random).
    pub critic_bounds: Vec<[f64; 2]>,
    /// Actor centre bounds `[lo, hi]` per state component (`2n` pairs).
    pub actor_bounds: Vec<[f64; 2]>,
}

impl ControllerConfig {
    /// The defaults of docs/design.md §3 for the 2-DOF helicopter (`n = m = 2`):
    /// `K1 = diag(15, 5)`, `K2 = diag(2, 1.5)`, `kb = [0.5, 1.6]`, `Qe = I`, `ω = 0.01`,
    /// `lc = la = 5`, `bc = 0.8`, `ba = 20`, `γ = 0.999`, `κ = 1`, `σ = 0.01`,
    /// `Wc_max = Wa_max = 100`, `u_max = 50`, `fhat_max = 20`, learning on, `Nc = 32`, `Na = 64`,
    /// critic centres within θ ±0.5, ψ ±1.6, θ̇ ±2, ψ̇ ±2, actor centres within θ ±0.3, ψ ±0.3,
    /// θ̇ ±1, ψ̇ ±1.
    pub fn helicopter_default() -> Self {
        Self {
            k1: DVector::from_vec(vec![15.0, 5.0]),
            k2: DVector::from_vec(vec![2.0, 1.5]),
            kb: DVector::from_vec(vec![0.5, 1.6]),
            qe: DVector::from_vec(vec![1.0, 1.0]),
            omega: 0.01,
            lc: 5.0,
            la: 5.0,
            bc: 0.8,
            ba: 20.0,
            gamma: 0.999,
            kappa: 1.0,
            sigma: 0.01,
            wc_max: 100.0,
            wa_max: 100.0,
            u_max: 50.0,
            fhat_max: 20.0,
            learning: true,
            nc: 32,
            na: 64,
            critic_bounds: vec![[-0.5, 0.5], [-1.6, 1.6], [-2.0, 2.0], [-2.0, 2.0]],
            actor_bounds: vec![[-0.3, 0.3], [-0.3, 0.3], [-1.0, 1.0], [-1.0, 1.0]],
        }
    }

    /// Converts an FMU Integer count (`Nc`, `Na`) to a `usize`, rejecting values `<= 0` and
    /// beyond [`MAX_NODES`] with an error that names the variable.
    pub fn count_from_int(name: &str, value: i64) -> Result<usize, ConfigError> {
        if value <= 0 {
            return Err(ConfigError::Count {
                name: name.to_owned(),
                value,
            });
        }
        if value > MAX_NODES as i64 {
            return Err(ConfigError::TooMany {
                name: name.to_owned(),
                value,
                limit: MAX_NODES,
            });
        }
        usize::try_from(value).map_err(|_| ConfigError::Count {
            name: name.to_owned(),
            value,
        })
    }

    /// Checks every constant for a model with `n` positions and `m` inputs: vector lengths,
    /// finiteness, `K1, K2, kb > 0`, `Qe >= 0`, `ω, bc, ba, Wc_max, Wa_max, u_max > 0`,
    /// `lc, la, κ, σ, fhat_max >= 0`, `γ ∈ [0, 1]`, `Nc, Na >= 1`, `2n` ordered finite centre
    /// bounds per network. The first problem found is returned.
    pub fn validate(&self, n: usize, m: usize) -> Result<(), ConfigError> {
        if n == 0 || m == 0 {
            return Err(ConfigError::Dimensions { n, m });
        }
        check_vector("K1", &self.k1, n, Sign::Positive)?;
        check_vector("K2", &self.k2, n, Sign::Positive)?;
        check_vector("kb", &self.kb, n, Sign::Positive)?;
        check_vector("Qe", &self.qe, n, Sign::NonNegative)?;
        check_scalar("omega", self.omega, Sign::Positive)?;
        check_scalar("lc", self.lc, Sign::NonNegative)?;
        check_scalar("la", self.la, Sign::NonNegative)?;
        check_scalar("bc", self.bc, Sign::Positive)?;
        check_scalar("ba", self.ba, Sign::Positive)?;
        check_scalar("gamma", self.gamma, Sign::Any)?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(ConfigError::OutOfRange {
                name: "gamma".into(),
                value: self.gamma,
                lo: 0.0,
                hi: 1.0,
            });
        }
        check_scalar("kappa", self.kappa, Sign::NonNegative)?;
        check_scalar("sigma", self.sigma, Sign::NonNegative)?;
        check_scalar("Wc_max", self.wc_max, Sign::Positive)?;
        check_scalar("Wa_max", self.wa_max, Sign::Positive)?;
        check_scalar("u_max", self.u_max, Sign::Positive)?;
        check_scalar("fhat_max", self.fhat_max, Sign::NonNegative)?;
        for (name, count) in [("Nc", self.nc), ("Na", self.na)] {
            if count == 0 {
                return Err(ConfigError::Count {
                    name: name.into(),
                    value: 0,
                });
            }
        }
        check_bounds("critic_bounds", &self.critic_bounds, 2 * n)?;
        check_bounds("actor_bounds", &self.actor_bounds, 2 * n)?;
        Ok(())
    }
}

impl Default for ControllerConfig {
    /// Same as [`ControllerConfig::helicopter_default`].
    fn default() -> Self {
        Self::helicopter_default()
    }
}

#[derive(Clone, Copy)]
enum Sign {
    Any,
    NonNegative,
    Positive,
}

fn check_scalar(name: &str, value: f64, sign: Sign) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::NotFinite {
            name: name.to_owned(),
            value,
        });
    }
    match sign {
        Sign::Positive if value <= 0.0 => Err(ConfigError::NotPositive {
            name: name.to_owned(),
            value,
        }),
        Sign::NonNegative if value < 0.0 => Err(ConfigError::Negative {
            name: name.to_owned(),
            value,
        }),
        _ => Ok(()),
    }
}

fn check_vector(name: &str, v: &DVector<f64>, n: usize, sign: Sign) -> Result<(), ConfigError> {
    if v.len() != n {
        return Err(ConfigError::Length {
            name: name.to_owned(),
            expected: n,
            got: v.len(),
        });
    }
    for (i, &value) in v.iter().enumerate() {
        check_scalar(&format!("{name}[{}]", i + 1), value, sign)?;
    }
    Ok(())
}

fn check_bounds(name: &str, bounds: &[[f64; 2]], len: usize) -> Result<(), ConfigError> {
    if bounds.len() != len {
        return Err(ConfigError::Length {
            name: name.to_owned(),
            expected: len,
            got: bounds.len(),
        });
    }
    for (i, &[lo, hi]) in bounds.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(ConfigError::Bounds {
                name: format!("{name}[{}]", i + 1),
                lo,
                hi,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_for_the_helicopter() {
        ControllerConfig::default().validate(2, 2).unwrap();
    }

    #[test]
    fn errors_name_the_fmu_variable_and_value() {
        let mut c = ControllerConfig::default();
        c.kb[1] = -1.0;
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "kb[2] = -1 must be > 0"
        );

        let c = ControllerConfig {
            bc: 0.0,
            ..Default::default()
        };
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "bc = 0 must be > 0"
        );

        let c = ControllerConfig {
            nc: 0,
            ..Default::default()
        };
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "Nc = 0 must be > 0"
        );

        let mut c = ControllerConfig::default();
        c.k1[0] = f64::NAN;
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "K1[1] = NaN must be finite"
        );

        let c = ControllerConfig {
            gamma: 1.5,
            ..Default::default()
        };
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "gamma = 1.5 must be in [0, 1]"
        );

        let c = ControllerConfig {
            sigma: -0.5,
            ..Default::default()
        };
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "sigma = -0.5 must be >= 0"
        );

        let mut c = ControllerConfig::default();
        c.actor_bounds[2] = [1.0, -1.0];
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "actor_bounds[3] = [1, -1] must be finite with lower <= upper"
        );

        let c = ControllerConfig {
            u_max: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(
            c.validate(2, 2).unwrap_err().to_string(),
            "u_max = inf must be finite"
        );
    }

    #[test]
    fn lengths_are_checked_against_the_model() {
        let c = ControllerConfig::default();
        assert_eq!(
            c.validate(3, 2).unwrap_err().to_string(),
            "K1 has 2 entries, expected 3"
        );
        assert!(matches!(
            c.validate(0, 2),
            Err(ConfigError::Dimensions { n: 0, m: 2 })
        ));
    }

    #[test]
    fn count_from_int_rejects_non_positive() {
        assert_eq!(ControllerConfig::count_from_int("Na", 64).unwrap(), 64);
        assert_eq!(
            ControllerConfig::count_from_int("Na", -3)
                .unwrap_err()
                .to_string(),
            "Na = -3 must be > 0"
        );
        assert_eq!(
            ControllerConfig::count_from_int("Nc", i32::MAX.into())
                .unwrap_err()
                .to_string(),
            "Nc = 2147483647 is more than the limit of 100000 nodes"
        );
        assert_eq!(
            ControllerConfig::count_from_int("Nc", MAX_NODES as i64).unwrap(),
            MAX_NODES
        );
    }
}
