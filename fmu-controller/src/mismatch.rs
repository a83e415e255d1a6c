//! The controller's own model of the plant: its belief of the helicopter parameters
//! (`model.*`) scaled by mismatch factors (`mismatch.*`), docs/design.md §3.

use dynamics::{Helicopter, HelicopterParams};
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// Multiplicative mismatch factors of the controller's helicopter model (FMU `mismatch.M`,
/// `mismatch.Jp`, `mismatch.Jy`, `mismatch.Kpy`, `mismatch.Kyy`); all 1 by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MismatchFactors {
    /// Factor on the mass `M`.
    pub m: f64,
    /// Factor on the pitch inertia `Jp`.
    pub jp: f64,
    /// Factor on the yaw inertia `Jy`.
    pub jy: f64,
    /// Factor on the thrust gain `Kpy` (pitch torque from the yaw rotor).
    pub kpy: f64,
    /// Factor on the thrust gain `Kyy` (yaw torque from the yaw rotor).
    pub kyy: f64,
}

impl Default for MismatchFactors {
    /// No mismatch: every factor 1.
    fn default() -> Self {
        Self {
            m: 1.0,
            jp: 1.0,
            jy: 1.0,
            kpy: 1.0,
            kyy: 1.0,
        }
    }
}

impl MismatchFactors {
    /// The original notebook's scenario: `M × 1.2`, `Jy × 0.2`, `Jp × 0.1`, `Kpy × 1.35`,
    /// `Kyy × 0.4`.
    pub fn original_scenario() -> Self {
        Self {
            m: 1.2,
            jp: 0.1,
            jy: 0.2,
            kpy: 1.35,
            kyy: 0.4,
        }
    }

    /// Checks that every factor is finite and `> 0`; the error names the FMU variable
    /// (`mismatch.Jy`, ...).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value) in [
            ("mismatch.M", self.m),
            ("mismatch.Jp", self.jp),
            ("mismatch.Jy", self.jy),
            ("mismatch.Kpy", self.kpy),
            ("mismatch.Kyy", self.kyy),
        ] {
            if !value.is_finite() {
                return Err(ConfigError::NotFinite {
                    name: name.into(),
                    value,
                });
            }
            if value <= 0.0 {
                return Err(ConfigError::NotPositive {
                    name: name.into(),
                    value,
                });
            }
        }
        Ok(())
    }

    /// The scaled parameters: `M·f_M`, `Jp·f_Jp`, `Jy·f_Jy`, `Kpy·f_Kpy`, `Kyy·f_Kyy` (the
    /// product `param * factor`, as the original's `env.F(mass=env.M*f, ...)`), others unchanged.
    pub fn apply(&self, params: &HelicopterParams) -> HelicopterParams {
        HelicopterParams {
            m: params.m * self.m,
            jp: params.jp * self.jp,
            jy: params.jy * self.jy,
            kpy: params.kpy * self.kpy,
            kyy: params.kyy * self.kyy,
            ..*params
        }
    }
}

/// Checks the controller's belief of the helicopter parameters (FMU `model.*`): every value
/// finite, `model.Jp`, `model.Jy`, `model.M` `> 0`, `model.Dp`, `model.Dy`, `model.Lcm`,
/// `model.g` `>= 0` (the rules of [`HelicopterParams::validate`], with FMU names).
pub fn validate_model_params(p: &HelicopterParams) -> Result<(), ConfigError> {
    for (name, value) in [
        ("model.Jp", p.jp),
        ("model.Jy", p.jy),
        ("model.Dp", p.dp),
        ("model.Dy", p.dy),
        ("model.Kpp", p.kpp),
        ("model.Kpy", p.kpy),
        ("model.Kyp", p.kyp),
        ("model.Kyy", p.kyy),
        ("model.Lcm", p.lcm),
        ("model.M", p.m),
        ("model.g", p.g),
    ] {
        if !value.is_finite() {
            return Err(ConfigError::NotFinite {
                name: name.into(),
                value,
            });
        }
    }
    for (name, value) in [("model.Jp", p.jp), ("model.Jy", p.jy), ("model.M", p.m)] {
        if value <= 0.0 {
            return Err(ConfigError::NotPositive {
                name: name.into(),
                value,
            });
        }
    }
    for (name, value) in [
        ("model.Dp", p.dp),
        ("model.Dy", p.dy),
        ("model.Lcm", p.lcm),
        ("model.g", p.g),
    ] {
        if value < 0.0 {
            return Err(ConfigError::Negative {
                name: name.into(),
                value,
            });
        }
    }
    Ok(())
}

/// The controller's model: the helicopter with `factors` applied to `params`
/// (see [`MismatchFactors::apply`]), after validating both.
pub fn controller_model(
    params: &HelicopterParams,
    factors: &MismatchFactors,
) -> Result<Helicopter, ConfigError> {
    validate_model_params(params)?;
    factors.validate()?;
    Ok(Helicopter {
        params: factors.apply(params),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_multiply_the_parameters() {
        let nominal = HelicopterParams::default();
        let p = MismatchFactors::original_scenario().apply(&nominal);
        assert_eq!(p.m, 1.075 * 1.2);
        assert_eq!(p.jp, 0.0215 * 0.1);
        assert_eq!(p.jy, 0.0237 * 0.2);
        assert_eq!(p.kpy, 0.0021 * 1.35);
        assert_eq!(p.kyy, 0.0014 * 0.4);
        assert_eq!(p.kpp, nominal.kpp);
        assert_eq!(p.kyp, nominal.kyp);
        assert_eq!(p.dp, nominal.dp);
        assert_eq!(p.dy, nominal.dy);
        assert_eq!(p.lcm, nominal.lcm);
        assert_eq!(p.g, nominal.g);
        assert_eq!(MismatchFactors::default().apply(&nominal), nominal);
    }

    #[test]
    fn bad_factors_and_params_are_named() {
        let f = MismatchFactors {
            jy: 0.0,
            ..Default::default()
        };
        assert_eq!(
            f.validate().unwrap_err().to_string(),
            "mismatch.Jy = 0 must be > 0"
        );
        let p = HelicopterParams {
            jp: f64::NAN,
            ..Default::default()
        };
        assert_eq!(
            controller_model(&p, &MismatchFactors::default())
                .unwrap_err()
                .to_string(),
            "model.Jp = NaN must be finite"
        );
    }
}
