//! The 2-DOF laboratory helicopter (docs/design.md §2): pitch θ, yaw ψ, two motor voltages.
//!
//! ```text
//! β1 = Jp + M·Lcm²                    γ1 = Jy + M·Lcm²·cos²θ
//! β2 = −M·g·Lcm·cosθ − Dp·θ̇ − M·Lcm²·ψ̇²·sinθ·cosθ
//! γ2 = −Dy·ψ̇ + 2·M·Lcm²·ψ̇·θ̇·sinθ·cosθ
//! F(X) = [β2/β1, γ2/γ1]
//! G(X) = [[Kpp/β1, Kpy/β1], [Kyp/γ1, Kyy/γ1]]
//! Gd(X) = diag(1/β1, 1/γ1)             (disturbance torques τp, τy)
//! ```
//!
//! The environment of the original notebook: its parameters, reference (θd = 10°·sin t,
//! ψd = 15°·cos t), gains and mismatch scenario are the defaults here, and the FMUs keep their
//! names `HelicopterPlant` and `LearningController`.

use crate::environment::{Environment, Parameter, Quantity};
use dynamics::{Channel, DEG_TO_RAD, SinusoidalReference};
use learning_controller::ControllerConfig;

/// The 2-DOF helicopter: n = 2 (θ, ψ), m = 2 (Vp, Vy).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Helicopter;

impl Environment for Helicopter {
    const NAME: &'static str = "Helicopter";
    const DESCRIPTION: &'static str =
        "2-DOF laboratory helicopter (pitch, yaw) driven by two motor voltages";
    const PLANT_IDENTIFIER: &'static str = "HelicopterPlant";
    const CONTROLLER_IDENTIFIER: &'static str = "LearningController";
    const POSITIONS: &'static [Quantity] = &[
        Quantity::new("theta", "rad", "pitch angle"),
        Quantity::new("psi", "rad", "yaw angle"),
    ];
    const INPUTS: &'static [Quantity] = &[
        Quantity::new("Vp", "V", "pitch motor voltage"),
        Quantity::new("Vy", "V", "yaw motor voltage"),
    ];
    const DISTURBANCES: &'static [Quantity] = &[
        Quantity::new("tau_p", "N.m", "disturbance torque on the pitch axis"),
        Quantity::new("tau_y", "N.m", "disturbance torque on the yaw axis"),
    ];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::new("Jp", "kg.m2", 0.0215, "pitch-axis moment of inertia").positive(),
        Parameter::new("Jy", "kg.m2", 0.0237, "yaw-axis moment of inertia").positive(),
        Parameter::new("Dp", "N.m.s/rad", 0.0171, "pitch viscous friction").non_negative(),
        Parameter::new("Dy", "N.m.s/rad", 0.232, "yaw viscous friction").non_negative(),
        Parameter::new("Kpp", "N.m/V", 0.0015, "pitch torque from the pitch motor"),
        Parameter::new("Kpy", "N.m/V", 0.0021, "pitch torque from the yaw motor"),
        Parameter::new("Kyp", "N.m/V", -0.0027, "yaw torque from the pitch motor"),
        Parameter::new("Kyy", "N.m/V", 0.0014, "yaw torque from the yaw motor"),
        Parameter::new(
            "Lcm",
            "m",
            0.0071,
            "distance of the centre of mass from the pivot",
        )
        .non_negative(),
        Parameter::new("M", "kg", 1.075, "mass of the moving body").positive(),
        Parameter::new("g", "m/s2", 9.81, "gravitational acceleration").non_negative(),
    ];

    type Params = [f64; 11];
    type State = [f64; 4];

    #[inline]
    fn dynamics(p: &[f64; 11], x: &[f64], f: &mut [f64], g: &mut [f64], gd: &mut [f64]) {
        let [jp, jy, dp, dy, kpp, kpy, kyp, kyy, lcm, m, grav] = *p;
        let (theta, dtheta, dpsi) = (x[0], x[2], x[3]);
        let (sin, cos) = theta.sin_cos();
        let m_lcm2 = m * lcm * lcm;
        let beta1 = jp + m_lcm2;
        let beta2 = -(m * grav * lcm * cos) - dp * dtheta - m_lcm2 * dpsi * dpsi * sin * cos;
        let gamma1 = jy + m_lcm2 * cos * cos;
        let gamma2 = -(dy * dpsi) + 2.0 * m_lcm2 * dpsi * dtheta * sin * cos;
        f.copy_from_slice(&[beta2 / beta1, gamma2 / gamma1]);
        g.copy_from_slice(&[kpp / beta1, kpy / beta1, kyp / gamma1, kyy / gamma1]);
        gd.copy_from_slice(&[1.0 / beta1, 0.0, 0.0, 1.0 / gamma1]);
    }

    /// θd = 10°·sin(t), ψd = 15°·cos(t) (docs/design.md §3).
    fn reference() -> SinusoidalReference {
        SinusoidalReference::new(
            vec![
                Channel::sin(10.0 * DEG_TO_RAD),
                Channel::cos(15.0 * DEG_TO_RAD),
            ],
            1.0,
        )
    }

    /// The original's constants (docs/design.md §3): `K1 = diag(15, 5)`, `K2 = diag(2, 1.5)`,
    /// `kb = [0.5, 1.6]`, `u_max = 50 V`, `fhat_max = 20`, `Nc = 32`, `Na = 64`, critic centres
    /// within θ ±0.5, ψ ±1.6, θ̇ ±2, ψ̇ ±2, actor centres within ±0.3, ±0.3, ±1, ±1.
    fn controller() -> ControllerConfig {
        ControllerConfig::helicopter_default()
    }

    /// The original notebook's scenario: the controller believes `M × 1.2`, `Jp × 0.1`,
    /// `Jy × 0.2`, `Kpy × 1.35`, `Kyy × 0.4`.
    fn demo_mismatch() -> &'static [(&'static str, f64)] {
        &[
            ("M", 1.2),
            ("Jp", 0.1),
            ("Jy", 0.2),
            ("Kpy", 1.35),
            ("Kyy", 0.4),
        ]
    }
}

/// The values of the Quanser 2-DOF helicopter manual (docs/design.md §2), in the order of
/// [`Helicopter::PARAMETERS`]: Jp 0.0384, Jy 0.0432 kg·m², Dp (Bp) 0.800, Dy (By) 0.318
/// N·m·s/rad, Kpp 0.204, Kpy 0.0068, Kyp −0.0219, Kyy 0.072 N·m/V, Lcm 0.186 m, M 1.3872 kg,
/// g 9.81 m/s². The manual gives the magnitude of Kyp; the sign is the nominal convention's
/// (the pitch rotor's reaction torque acts against positive yaw).
#[allow(clippy::approx_constant)] // By = 0.318 is the manual's value, not 1/π
pub const QUANSER: [f64; 11] = [
    0.0384, 0.0432, 0.800, 0.318, 0.204, 0.0068, -0.0219, 0.072, 0.186, 1.3872, 9.81,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{check_parameters, nominal};

    /// Relative closeness for the hand computations (which round differently).
    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    fn eval(x: [f64; 4]) -> ([f64; 2], [f64; 4], [f64; 4]) {
        let (mut f, mut g, mut gd) = ([0.0; 2], [0.0; 4], [0.0; 4]);
        Helicopter::dynamics(&nominal::<Helicopter>(), &x, &mut f, &mut g, &mut gd);
        (f, g, gd)
    }

    #[test]
    fn nominal_values_are_design_section_2() {
        let p = nominal::<Helicopter>();
        assert_eq!(
            p,
            [
                0.0215, 0.0237, 0.0171, 0.232, 0.0015, 0.0021, -0.0027, 0.0014, 0.0071, 1.075, 9.81
            ]
        );
        check_parameters::<Helicopter>(&p, "").unwrap();
        check_parameters::<Helicopter>(&QUANSER, "").unwrap();
    }

    /// Hand computation at θ=0.3, ψ=-0.2, θ̇=0.5, ψ̇=-0.7 (nominal parameters):
    ///   sin 0.3 = 0.2955202067, cos 0.3 = 0.9553364891, cos² 0.3 = 0.9126678075
    ///   M·Lcm² = 1.075 · 0.0071² = 5.419075e-5
    ///   β1 = 0.0215 + 5.419075e-5 = 0.02155419075
    ///   β2 = −0.0715306524 − 0.0171·0.5 − 7.4966078e-6 = −0.0800881490
    ///   γ1 = 0.0237 + 5.419075e-5·0.9126678075 = 0.0237494581530
    ///   γ2 = −0.232·(−0.7) + 2·5.419075e-5·(−0.7)·0.5·0.2955202067·0.9553364891 = 0.1623892906
    ///   F = [β2/β1, γ2/γ1] = [−3.715664855, 6.837599810]
    ///   G = [[0.0695920351, 0.0974288492], [−0.1136868042, 0.0589487133]]
    #[test]
    fn dynamics_match_hand_computation() {
        let (f, g, gd) = eval([0.3, -0.2, 0.5, -0.7]);
        assert!(close(f[0], -3.715664855, 1e-9), "{}", f[0]);
        assert!(close(f[1], 6.837599810, 1e-9), "{}", f[1]);
        let want = [0.0695920351, 0.0974288492, -0.1136868042, 0.0589487133];
        for (k, (got, want)) in g.iter().zip(want).enumerate() {
            assert!(close(*got, want, 1e-9), "G[{k}] = {got}");
        }
        assert!(close(gd[0], 1.0 / 0.02155419075, 1e-12));
        assert!(close(gd[3], 1.0 / 0.0237494581530, 1e-11));
        assert_eq!([gd[1], gd[2]], [0.0, 0.0]);
    }

    #[test]
    fn gravity_torque_vanishes_at_vertical_pitch() {
        // θ = π/2: cos θ ≈ 6e-17, so F_θ ≈ 0 at rest, and γ1 = Jy.
        let (f, g, _) = eval([std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0]);
        assert!(f[0].abs() < 1e-15, "{}", f[0]);
        assert!(close(g[3], 0.0014 / 0.0237, 1e-12));
    }

    #[test]
    fn parameter_errors_name_the_variable() {
        let mut p = nominal::<Helicopter>();
        p[0] = -1.0;
        assert_eq!(
            check_parameters::<Helicopter>(&p, "").unwrap_err(),
            "Jp = -1 must be > 0"
        );
        p[0] = 0.0215;
        p[2] = f64::NAN;
        assert_eq!(
            check_parameters::<Helicopter>(&p, "model.").unwrap_err(),
            "model.Dp = NaN must be finite"
        );
        p[2] = -0.1;
        assert_eq!(
            check_parameters::<Helicopter>(&p, "").unwrap_err(),
            "Dp = -0.1 must be >= 0"
        );
    }
}
