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
