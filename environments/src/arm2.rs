//! A 2-link planar arm in a vertical plane (n = m = 2): shoulder q1, elbow q2, joint torques,
//! gravity, Coriolis/centrifugal terms and viscous joint friction, with a point payload at the
//! tip.
//!
//! ```text
//! moment2 = m2·lc2 + m_p·l2              a1 = j1 + m1·lc1² + (m2 + m_p)·l1²
//! a2 = j2 + m2·lc2² + m_p·l2²            a3 = l1·moment2
//! M(q)  = [[a1 + a2 + 2·a3·cos q2, a2 + a3·cos q2], [a2 + a3·cos q2, a2]]
//! C·q̇   = [−a3·sin q2·(2·q̇1·q̇2 + q̇2²), a3·sin q2·q̇1²]
//! g(q)  = gravity·[(m1·lc1 + (m2 + m_p)·l1)·cos q1 + moment2·cos(q1 + q2), moment2·cos(q1 + q2)]
//! M(q)·q̈ + C·q̇ + D·q̇ + g(q) = τ + τ_d
//! F(x) = −M⁻¹·(C·q̇ + D·q̇ + g),   G(x) = Gd(x) = M⁻¹
//! ```
//!
//! q1 is measured from the horizontal, q2 relative to link 1. `det M = a1·a2 − a3²·cos²q2 > 0`
//! whenever `j1, j2 > 0` (Cauchy–Schwarz on the link-2 moments), so the masses may be zero in
//! the controller's belief (`mismatch.m_p = 0`: the model ignores the payload).
//!
//! The numbers are a light laboratory arm (40 cm and 30 cm aluminium links on geared DC
//! servos, uniform-bar inertias, 0.5 kg rated payload); docs/environments.md gives the reasoning
//! behind the reference, gains and scenario.

use crate::environment::{Environment, Parameter, Quantity};
use dynamics::{Channel, SinusoidalReference};
use learning_controller::ControllerConfig;
use nalgebra::DVector;

/// The 2-link planar arm: n = 2 (q1, q2), m = 2 (tau1, tau2).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Arm2;

impl Environment for Arm2 {
    const NAME: &'static str = "Arm2";
    const DESCRIPTION: &'static str = "2-link planar arm in a vertical plane with gravity, Coriolis terms, joint friction and a payload";
    const PLANT_IDENTIFIER: &'static str = "Arm2Plant";
    const CONTROLLER_IDENTIFIER: &'static str = "Arm2LearningController";
    const POSITIONS: &'static [Quantity] = &[
        Quantity::new("q1", "rad", "shoulder angle"),
        Quantity::new("q2", "rad", "elbow angle"),
    ];
    const INPUTS: &'static [Quantity] = &[
        Quantity::new("tau1", "N.m", "shoulder motor torque"),
        Quantity::new("tau2", "N.m", "elbow motor torque"),
    ];
    const DISTURBANCES: &'static [Quantity] = &[
        Quantity::new("tau_d1", "N.m", "disturbance torque at the shoulder"),
        Quantity::new("tau_d2", "N.m", "disturbance torque at the elbow"),
    ];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::new("m1", "kg", 1.5, "mass of link 1").non_negative(),
        Parameter::new("m2", "kg", 1.0, "mass of link 2 without payload").non_negative(),
        Parameter::new("l1", "m", 0.4, "length of link 1").positive(),
        Parameter::new("l2", "m", 0.3, "length of link 2 (elbow to tip)").positive(),
        Parameter::new("lc1", "m", 0.2, "shoulder to centre of mass of link 1").non_negative(),
        Parameter::new("lc2", "m", 0.15, "elbow to centre of mass of link 2").non_negative(),
        Parameter::new(
            "j1",
            "kg.m2",
            0.02,
            "inertia of link 1 about its centre of mass",
        )
        .positive(),
        Parameter::new(
            "j2",
            "kg.m2",
            0.0075,
            "inertia of link 2 about its centre of mass",
        )
        .positive(),
        Parameter::new("b1", "N.m.s/rad", 0.2, "viscous friction of the shoulder").non_negative(),
        Parameter::new("b2", "N.m.s/rad", 0.1, "viscous friction of the elbow").non_negative(),
        Parameter::new("m_p", "kg", 0.5, "point payload at the tip of link 2").non_negative(),
        Parameter::new("gravity", "m/s2", 9.81, "gravitational acceleration").non_negative(),
    ];

    type Params = [f64; 12];
    type State = [f64; 4];

    #[inline]
    fn dynamics(p: &[f64; 12], x: &[f64], f: &mut [f64], g: &mut [f64], gd: &mut [f64]) {
        let [m1, m2, l1, l2, lc1, lc2, j1, j2, b1, b2, m_p, gravity] = *p;
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let moment2 = m2 * lc2 + m_p * l2;
        let a1 = j1 + m1 * lc1 * lc1 + (m2 + m_p) * l1 * l1;
        let a2 = j2 + m2 * lc2 * lc2 + m_p * l2 * l2;
        let a3 = l1 * moment2;
        let (s1, c1) = q1.sin_cos();
        let (s2, c2) = q2.sin_cos();
        let c12 = c1 * c2 - s1 * s2;
        let (m11, m12, m22) = (a1 + a2 + 2.0 * a3 * c2, a2 + a3 * c2, a2);
        // n(q, q̇) = C·q̇ + D·q̇ + g(q)
        let h = a3 * s2;
        let grav2 = gravity * moment2 * c12;
        let grav1 = gravity * (m1 * lc1 + (m2 + m_p) * l1) * c1 + grav2;
        let n1 = -h * (2.0 * dq1 + dq2) * dq2 + b1 * dq1 + grav1;
        let n2 = h * dq1 * dq1 + b2 * dq2 + grav2;
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        let (i11, i12, i22) = (m22 * inv_det, -m12 * inv_det, m11 * inv_det);
        f.copy_from_slice(&[-(i11 * n1 + i12 * n2), -(i12 * n1 + i22 * n2)]);
        g.copy_from_slice(&[i11, i12, i12, i22]);
        gd.copy_from_slice(&[i11, i12, i12, i22]);
    }

    /// q1d = 0.5·sin t (±29° about the horizontal), q2d = 1 + 0.5·cos t (elbow bent 29°–86°,
    /// away from the stretched arm where M⁻¹ is largest): a slow pick-and-place-like motion.
    fn reference() -> SinusoidalReference {
        SinusoidalReference::new(vec![Channel::sin(0.5), Channel::cos(0.5).about(1.0)], 1.0)
    }

    /// At rest at the reference's start: q = (0, 1.5), so z1(0) = 0.
    fn initial_state() -> [f64; 4] {
        [0.0, 1.5, 0.0, 0.0]
    }

    /// Joint-servo bandwidth of about 15 rad/s (the elbow's gains 1.5× the shoulder's: the
    /// unknown payload is most of its inertia), a 0.2 rad corridor, a 20 N·m servo limit, and a
    /// compensation clip sized for twice the rated payload.
    fn controller() -> ControllerConfig {
        ControllerConfig {
            k1: DVector::from_vec(vec![10.0, 15.0]),
            k2: DVector::from_vec(vec![20.0, 30.0]),
            kb: DVector::from_vec(vec![0.2, 0.2]),
            u_max: 20.0,
            fhat_max: 150.0,
            ba: 2.0,
            critic_bounds: vec![[-0.7, 0.7], [0.3, 1.7], [-1.5, 1.5], [-1.5, 1.5]],
            actor_bounds: vec![[-0.6, 0.6], [0.4, 1.6], [-1.0, 1.0], [-1.0, 1.0]],
            ..ControllerConfig::helicopter_default()
        }
    }

    /// The model's link masses are 20 % light (CAD masses without motors and cables) and it
    /// ignores the payload.
    fn demo_mismatch() -> &'static [(&'static str, f64)] {
        &[("m1", 0.8), ("m2", 0.8), ("m_p", 0.0)]
    }
}
