//! 3-axis rigid-body attitude in ZYX Euler angles (n = m = 3): the attitude loop of a small
//! quadrotor (a 450-class airframe with propeller guards and a camera gimbal) about its centre
//! of mass.
//!
//! ```text
//! R = Rz(yaw)·Ry(pitch)·Rx(roll),   η = [roll, pitch, yaw],   η̇ = W(η)·ω
//! W(η) = [[1, sr·tp, cr·tp], [0, cr, −sr], [0, sr/cp, cr/cp]]      (s, c, t of roll r, pitch p)
//! J = [[Jxx, 0, −Jxz], [0, Jyy, 0], [−Jxz, 0, Jzz]],   D = diag(Dx, Dy, Dz)
//! J·ω̇ = τ + τ_ext − ω×(J·ω) − D·ω
//! F(x) = W·(J⁻¹·(−ω×Jω − D·ω) − d(W⁻¹)/dt·η̇),   G(x) = Gd(x) = W·J⁻¹
//! ```
//!
//! Singular at pitch = ±90°; the reference stays within ±15°. Gravity exerts no torque about
//! the centre of mass. The inertias are the textbook quadcopter of Luukkonen (2011) plus guards
//! and gimbal; docs/environments.md gives the reasoning behind the reference, gains and
//! scenario.

use crate::environment::{Environment, Parameter, Quantity};
use dynamics::{Channel, DEG_TO_RAD, SinusoidalReference};
use learning_controller::ControllerConfig;
use nalgebra::DVector;

/// 3-axis attitude: n = 3 (roll, pitch, yaw), m = 3 (tau_x, tau_y, tau_z).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Attitude;

impl Environment for Attitude {
    const NAME: &'static str = "Attitude";
    const DESCRIPTION: &'static str =
        "3-axis rigid-body attitude (a quadrotor's attitude loop) in ZYX Euler angles";
    const PLANT_IDENTIFIER: &'static str = "AttitudePlant";
    const CONTROLLER_IDENTIFIER: &'static str = "AttitudeLearningController";
    const POSITIONS: &'static [Quantity] = &[
        Quantity::new("roll", "rad", "roll angle"),
        Quantity::new("pitch", "rad", "pitch angle"),
        Quantity::new("yaw", "rad", "yaw angle"),
    ];
    const INPUTS: &'static [Quantity] = &[
        Quantity::new("tau_x", "N.m", "control torque about body x"),
        Quantity::new("tau_y", "N.m", "control torque about body y"),
        Quantity::new("tau_z", "N.m", "control torque about body z"),
    ];
    const DISTURBANCES: &'static [Quantity] = &[
        Quantity::new("tau_ext_x", "N.m", "disturbance torque about body x"),
        Quantity::new("tau_ext_y", "N.m", "disturbance torque about body y"),
        Quantity::new("tau_ext_z", "N.m", "disturbance torque about body z"),
    ];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::new("Jxx", "kg.m2", 0.0080, "moment of inertia about body x").positive(),
        Parameter::new("Jyy", "kg.m2", 0.0082, "moment of inertia about body y").positive(),
        Parameter::new("Jzz", "kg.m2", 0.0125, "moment of inertia about body z").positive(),
        Parameter::new(
            "Jxz",
            "kg.m2",
            0.0006,
            "product of inertia (tensor entry -Jxz)",
        ),
        Parameter::new("Dx", "N.m.s/rad", 0.004, "rotational damping about body x").non_negative(),
        Parameter::new("Dy", "N.m.s/rad", 0.004, "rotational damping about body y").non_negative(),
        Parameter::new("Dz", "N.m.s/rad", 0.0025, "rotational damping about body z").non_negative(),
    ];

    type Params = [f64; 7];
    type State = [f64; 6];

    #[inline]
    fn dynamics(p: &[f64; 7], x: &[f64], f: &mut [f64], g: &mut [f64], gd: &mut [f64]) {
        let [jxx, jyy, jzz, jxz, dx, dy, dz] = *p;
        let (sr, cr) = x[0].sin_cos();
        let (sp, cp) = x[1].sin_cos();
        let (droll, dpitch, dyaw) = (x[3], x[4], x[5]);
        // Body rates ω = W⁻¹(η)·η̇.
        let wx = droll - sp * dyaw;
        let wy = cr * dpitch + sr * cp * dyaw;
        let wz = -sr * dpitch + cr * cp * dyaw;
        // Angular momentum J·ω, then the torque without inputs: −ω×Jω − D·ω.
        let (hx, hy, hz) = (jxx * wx - jxz * wz, jyy * wy, jzz * wz - jxz * wx);
        let mx = wz * hy - wy * hz - dx * wx;
        let my = wx * hz - wz * hx - dy * wy;
        let mz = wy * hx - wx * hy - dz * wz;
        // J⁻¹: the x–z block inverted in closed form, y decoupled.
        let inv_det = 1.0 / (jxx * jzz - jxz * jxz);
        let (ixx, ixz, izz, iyy) = (jzz * inv_det, jxz * inv_det, jxx * inv_det, 1.0 / jyy);
        // a = ω̇(τ = 0) − d(W⁻¹)/dt·η̇, so that η̈ = W·(a + J⁻¹·τ).
        let ax = ixx * mx + ixz * mz + cp * dpitch * dyaw;
        let ay = iyy * my + sr * droll * dpitch - cr * cp * droll * dyaw + sr * sp * dpitch * dyaw;
        let az = ixz * mx
            + izz * mz
            + cr * droll * dpitch
            + sr * cp * droll * dyaw
            + cr * sp * dpitch * dyaw;
        let sec = 1.0 / cp;
        let (w01, w02, w21, w22) = (sr * sp * sec, cr * sp * sec, sr * sec, cr * sec);
        f.copy_from_slice(&[
            ax + w01 * ay + w02 * az,
            cr * ay - sr * az,
            w21 * ay + w22 * az,
        ]);
        g.copy_from_slice(&[
            ixx + w02 * ixz,
            w01 * iyy,
            ixz + w02 * izz,
            -sr * ixz,
            cr * iyy,
            -sr * izz,
            w22 * ixz,
            w21 * iyy,
            w22 * izz,
        ]);
        gd.copy_from_slice(g);
    }

    /// A coning manoeuvre: roll 20°·sin 3t, pitch 15°·cos 3t, yaw 30°·sin 3t — ordinary
    /// quadrotor excursions that exercise the gyroscopic and kinematic couplings all the time,
    /// 3–4× below the closed-loop bandwidth.
    fn reference() -> SinusoidalReference {
        SinusoidalReference::new(
            vec![
                Channel::sin(20.0 * DEG_TO_RAD),
                Channel::cos(15.0 * DEG_TO_RAD),
                Channel::sin(30.0 * DEG_TO_RAD),
            ],
            3.0,
        )
    }

    /// On the reference at t = 0 (pitch 15°, roll and yaw rates 60°/s and 90°/s): the barrier
    /// needs |z1(0)| < kb, and pitch's reference starts beyond its 5.7° bound.
    fn initial_state() -> [f64; 6] {
        [
            0.0,
            15.0 * DEG_TO_RAD,
            0.0,
            60.0 * DEG_TO_RAD,
            0.0,
            90.0 * DEG_TO_RAD,
        ]
    }

    /// A typical attitude inner loop: roll/pitch ωn ≈ 12 rad/s, yaw ≈ 8 rad/s (its drag-based
    /// authority is small), damping ≈ 0.8; the torque clip of the weakest axis (yaw).
    fn controller() -> ControllerConfig {
        ControllerConfig {
            k1: DVector::from_vec(vec![3.0, 3.0, 2.0]),
            k2: DVector::from_vec(vec![16.0, 16.0, 10.8]),
            kb: DVector::from_vec(vec![0.1, 0.1, 0.15]),
            qe: DVector::from_vec(vec![1.0, 1.0, 1.0]),
            u_max: 0.15,
            fhat_max: 10.0,
            ba: 2.0,
            critic_bounds: vec![
                [-0.45, 0.45],
                [-0.35, 0.35],
                [-0.65, 0.65],
                [-0.9, 0.9],
                [-0.7, 0.7],
                [-1.3, 1.3],
            ],
            actor_bounds: vec![
                [-0.35, 0.35],
                [-0.26, 0.26],
                [-0.52, 0.52],
                [-0.7, 0.7],
                [-0.52, 0.52],
                [-1.05, 1.05],
            ],
            ..ControllerConfig::helicopter_default()
        }
    }

    /// The controller carries the bare airframe's model: inertias 30–40 % low, no product of
    /// inertia, no aerodynamic damping.
    fn demo_mismatch() -> &'static [(&'static str, f64)] {
        &[
            ("Jxx", 0.6),
            ("Jyy", 0.6),
            ("Jzz", 0.7),
            ("Jxz", 0.0),
            ("Dx", 0.0),
            ("Dy", 0.0),
            ("Dz", 0.0),
        ]
    }

    /// A positive-definite inertia tensor: `Jxx·Jzz − Jxz² > 0`.
    fn check_parameters(p: &[f64; 7], prefix: &str) -> Result<(), String> {
        let [jxx, _, jzz, jxz, ..] = *p;
        if jxx * jzz - jxz * jxz > 0.0 {
            return Ok(());
        }
        Err(format!(
            "{prefix}Jxx·{prefix}Jzz − {prefix}Jxz² = {} must be > 0 (a positive-definite \
             inertia tensor)",
            jxx * jzz - jxz * jxz
        ))
    }
}

#[cfg(test)]
mod tests {
    //! The attitude equations against rigid-body mechanics: the rotation matrix comes from
    //! nalgebra's elementary rotations, the body rates from W⁻¹(η) (itself checked against the
    //! rotation matrix), and the dynamics from Euler's equations written here.

    use super::*;
    use crate::environment::{check_parameters, nominal};
    use crate::model::{Model, believed_model, demo_factors};
    use dynamics::{DormandPrince, IntegratorSettings};
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// Index of `Jxx`, `Jxz`, `Dx`, `Dz` in the parameter table.
    const JXX: usize = 0;
    const JXZ: usize = 3;
    const DX: usize = 4;
    const DZ: usize = 6;

    /// Body to inertial: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    fn rotation(eta: [f64; 3]) -> Matrix3<f64> {
        let about = |axis, angle| Rotation3::from_axis_angle(&axis, angle).into_inner();
        about(Vector3::z_axis(), eta[2])
            * about(Vector3::y_axis(), eta[1])
            * about(Vector3::x_axis(), eta[0])
    }

    /// ω = W⁻¹(η)·η̇ for ZYX Euler angles.
    fn body_rates(eta: [f64; 3], deta: [f64; 3]) -> Vector3<f64> {
        let (sr, cr) = eta[0].sin_cos();
        let (sp, cp) = eta[1].sin_cos();
        Vector3::new(
            deta[0] - sp * deta[2],
            cr * deta[1] + sr * cp * deta[2],
            -sr * deta[1] + cr * cp * deta[2],
        )
    }

    fn inertia(p: &[f64; 7]) -> Matrix3<f64> {
        let [jxx, jyy, jzz, jxz, ..] = *p;
        Matrix3::new(jxx, 0.0, -jxz, 0.0, jyy, 0.0, -jxz, 0.0, jzz)
    }

    fn split(y: &[f64; 6]) -> ([f64; 3], [f64; 3]) {
        ([y[0], y[1], y[2]], [y[3], y[4], y[5]])
    }

    /// The helpers agree with each other: Rᵀ·Ṙ = [ω]× (Ṙ by central differences, step 1e-6;
    /// tolerance 1e-9), so the tests below measure ω and R consistently.
    #[test]
    fn body_rates_are_those_of_the_rotation_matrix() {
        for y in [
            [0.3, -0.4, 1.0, 0.8, -0.5, 1.2],
            [-2.0, 1.2, -3.0, -1.0, 2.0, 0.5],
        ] {
            let (eta, deta) = split(&y);
            let s = 1e-6;
            let at = |s: f64| rotation(std::array::from_fn(|i| eta[i] + s * deta[i]));
            let skew = rotation(eta).transpose() * (at(s) - at(-s)) / (2.0 * s);
            let w = body_rates(eta, deta);
            let want = w.cross_matrix();
            assert!((skew - want).amax() < 1e-9, "at {y:?}: {skew} vs {want}");
        }
    }

    /// Torque-free (no input, no damping, Jxz present) the body tumbles while its inertial
    /// angular momentum R·J·ω and kinetic energy ½·ωᵀ·J·ω stay constant: checks F's
    /// gyroscopic and kinematic terms. 2 s with rtol 1e-10, atol 1e-12: both to 1e-11
    /// relative (measured: below 1e-14).
    #[test]
    fn torque_free_motion_conserves_momentum_and_energy() {
        let mut p = nominal::<Attitude>();
        p[DX..=DZ].fill(0.0);
        let model = Model::<Attitude>::new(p);
        let j = inertia(&p);
        let invariants = |y: &[f64; 6]| {
            let (eta, deta) = split(y);
            let w = body_rates(eta, deta);
            (rotation(eta) * j * w, 0.5 * w.dot(&(j * w)), w)
        };
        let settings = IntegratorSettings {
            rtol: 1e-10,
            atol: 1e-12,
            ..IntegratorSettings::default()
        };
        let mut integrator = DormandPrince::<6>::new(settings).unwrap();
        let mut y = [0.3, -0.4, 1.0, 0.8, -0.5, 1.2];
        let (l0, e0, w0) = invariants(&y);
        let (mut l_drift, mut e_drift, mut w_change) = (0.0f64, 0.0f64, 0.0f64);
        let h = 0.001;
        for k in 0..2000 {
            let t = k as f64 * h;
            model
                .integrate(&mut integrator, t, &mut y, &[0.0; 3], &[0.0; 3], h)
                .unwrap();
            let (l, e, w) = invariants(&y);
            l_drift = l_drift.max((l - l0).norm());
            e_drift = e_drift.max((e - e0).abs());
            w_change = w_change.max((w - w0).norm());
            assert!(y[1].abs() < 1.4, "pitch {} near the singularity", y[1]);
        }
        // The gyroscopic terms act: the body rates move by a good fraction of |ω|.
        assert!(w_change > 0.1 * w0.norm(), "ω changed by {w_change}");
        assert!(
            l_drift < 1e-11 * l0.norm(),
            "momentum drift {l_drift} of {}",
            l0.norm()
        );
        assert!(e_drift < 1e-11 * e0, "energy drift {e_drift} of {e0}");
    }

    /// η̈ from the model with torques, disturbance torques, damping and Jxz agrees with
    /// Euler's equations J·ω̇ = τ + τ_ext − ω×J·ω − D·ω, ω̇ being the central difference of
    /// ω = W⁻¹(η)·η̇ along (η, η̇, η̈) (five-point stencil, step 1e-4): checks F, G and Gd
    /// together. Tolerance 1e-12 N·m against torques of ~0.05 N·m (measured: ≤ 9e-14).
    #[test]
    fn euler_angle_accelerations_match_eulers_equations() {
        let p = nominal::<Attitude>();
        let model = Model::<Attitude>::new(p);
        let j = inertia(&p);
        let damping = Matrix3::from_diagonal(&Vector3::new(p[DX], p[DX + 1], p[DZ]));
        let (tau, tau_ext) = ([0.03, -0.05, 0.02], [-0.01, 0.004, 0.015]);
        let torque = Vector3::from(tau) + Vector3::from(tau_ext);
        for y in [
            [0.3, -0.2, 0.5, 0.7, -0.4, 1.1],
            [-0.5, 0.6, -2.0, -1.2, 0.9, 0.3],
            [2.8, 1.0, 1.0, 3.0, -2.0, 2.5],
            [0.0; 6],
        ] {
            let dy = model.derivative(&y, &tau, &tau_ext);
            let (eta, deta) = split(&y);
            let dd = [dy[3], dy[4], dy[5]];
            let rates_at = |s: f64| {
                body_rates(
                    std::array::from_fn(|i| eta[i] + s * deta[i] + 0.5 * s * s * dd[i]),
                    std::array::from_fn(|i| deta[i] + s * dd[i]),
                )
            };
            // Five-point central difference: error O(δ⁴).
            let delta = 1e-4;
            let w_dot = (8.0 * (rates_at(delta) - rates_at(-delta))
                - (rates_at(2.0 * delta) - rates_at(-2.0 * delta)))
                / (12.0 * delta);
            let w = body_rates(eta, deta);
            let want = torque - w.cross(&(j * w)) - damping * w;
            let got = j * w_dot;
            assert!((got - want).amax() < 1e-12, "at {y:?}: J·ω̇ {got} vs {want}");
        }
    }

    /// Hand computation at η = 0, η̇ = (1, 0, 2) (W = I, ω = (1, 0, 2)), nominal parameters:
    ///   J·ω = (0.008 − 2·0.0006, 0, 2·0.0125 − 0.0006) = (0.0068, 0, 0.0244)
    ///   −ω×Jω − D·ω = (−0.004, 0.0108, −0.005);  Ẇ⁻¹·η̇ = (0, 2, 0)
    ///   det = 0.008·0.0125 − 0.0006² = 9.964e-5
    ///   F = (J⁻¹·(−0.004, 0.0108, −0.005)) − (0, 2, 0) = (−25/47, −28/41, −20/47)
    ///   G = J⁻¹ = [[0.0125, 0, 0.0006], [0, 9.964e-5/0.0082, 0], [0.0006, 0, 0.008]] / det
    #[test]
    fn dynamics_match_hand_computation() {
        let (mut f, mut g, mut gd) = ([0.0; 3], [0.0; 9], [0.0; 9]);
        let x = [0.0, 0.0, 0.0, 1.0, 0.0, 2.0];
        Attitude::dynamics(&nominal::<Attitude>(), &x, &mut f, &mut g, &mut gd);
        let close = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.abs().max(1e-300);
        for (got, want) in f.iter().zip([-25.0 / 47.0, -28.0 / 41.0, -20.0 / 47.0]) {
            assert!(close(*got, want), "F {f:?}");
        }
        let det = 9.964e-5;
        let want = [
            0.0125 / det,
            0.0,
            0.0006 / det,
            0.0,
            1.0 / 0.0082,
            0.0,
            0.0006 / det,
            0.0,
            0.008 / det,
        ];
        for (k, (got, want)) in g.iter().zip(want).enumerate() {
            assert!(close(*got, want), "G[{k}] = {got} vs {want}");
        }
        assert_eq!(g, gd);
    }

    /// The inertia tensor must be positive definite: Jxz² ≥ Jxx·Jzz is refused (either sign
    /// of Jxz), with a message naming the variables and their prefix; a negative Jxz inside
    /// the bound is fine.
    #[test]
    fn check_parameters_refuses_an_indefinite_inertia() {
        let mut p = nominal::<Attitude>();
        check_parameters::<Attitude>(&p, "").unwrap();
        p[JXZ] = -0.0006;
        check_parameters::<Attitude>(&p, "").unwrap();
        for jxz in [0.011, -0.011] {
            p[JXZ] = jxz;
            let err = check_parameters::<Attitude>(&p, "").unwrap_err();
            assert!(err.starts_with("Jxx·Jzz − Jxz² = -"), "{err}");
            assert!(
                err.ends_with("must be > 0 (a positive-definite inertia tensor)"),
                "{err}"
            );
            let err = check_parameters::<Attitude>(&p, "model.").unwrap_err();
            assert!(
                err.starts_with("model.Jxx·model.Jzz − model.Jxz² = -"),
                "{err}"
            );
        }
        p[JXZ] = 0.0006;
        p[JXX] = 0.0;
        assert_eq!(
            check_parameters::<Attitude>(&p, "").unwrap_err(),
            "Jxx = 0 must be > 0"
        );
    }

    /// The demo belief (bare airframe: inertias low, no Jxz, no damping) is accepted; a
    /// negative factor is refused by name, and so is a factor that leaves the believed tensor
    /// indefinite.
    #[test]
    fn believed_model_checks_factors_and_the_product() {
        let p = nominal::<Attitude>();
        let model = believed_model::<Attitude>(&p, &demo_factors::<Attitude>()).unwrap();
        let belief = *model.params();
        assert_eq!(belief[JXZ], 0.0);
        assert_eq!(&belief[DX..=DZ], &[0.0; 3]);
        assert!((belief[JXX] - 0.6 * 0.008).abs() < 1e-18);

        let mut factors = demo_factors::<Attitude>();
        factors[DZ] = -1.0;
        assert_eq!(
            believed_model::<Attitude>(&p, &factors).unwrap_err(),
            "mismatch.Dz = -1 must be finite and >= 0"
        );
        // Jxx·0.001 = 8e-6: Jxx·Jzz = 1e-7 < Jxz² = 3.6e-7 with the plant's Jxz kept.
        let mut factors = [1.0; 7];
        factors[JXX] = 0.001;
        let err = believed_model::<Attitude>(&p, &factors).unwrap_err();
        assert!(
            err.starts_with("model.Jxx·model.Jzz − model.Jxz² = -"),
            "{err}"
        );
    }
}
