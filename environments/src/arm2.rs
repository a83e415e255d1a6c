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

#[cfg(test)]
mod tests {
    //! The arm's equations against its mechanics: the kinetic and potential energy are written
    //! here from the link geometry (positions of the centres of mass and the payload), not from
    //! `M(q)`, so the tests check the definition rather than restate it.

    use super::*;
    use crate::environment::{check_parameters, nominal};
    use crate::model::{Model, believed_model, demo_factors};
    use dynamics::{DormandPrince, IntegratorSettings};
    use nalgebra::Matrix2;

    /// Index of `m_p`, `b1`, `b2`, `j1` in the parameter table.
    const M_P: usize = 10;
    const B1: usize = 8;
    const B2: usize = 9;
    const J1: usize = 6;

    fn eval(p: &[f64; 12], x: &[f64; 4]) -> ([f64; 2], [f64; 4], [f64; 4]) {
        let (mut f, mut g, mut gd) = ([0.0; 2], [0.0; 4], [0.0; 4]);
        Arm2::dynamics(p, x, &mut f, &mut g, &mut gd);
        (f, g, gd)
    }

    /// Kinetic energy from the bodies' motion: link 1 rotating about the shoulder, link 2's
    /// centre of mass and the payload moving with the elbow and the tip, link 2 rotating at
    /// q̇1 + q̇2.
    fn kinetic(p: &[f64; 12], x: &[f64; 4]) -> f64 {
        let [m1, m2, l1, l2, lc1, lc2, j1, j2, _, _, m_p, _] = *p;
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let (dq12, q12) = (dq1 + dq2, q1 + q2);
        // Velocity of a point at distance r along link 2 (from the elbow).
        let speed2 = |r: f64| {
            let vx = -l1 * q1.sin() * dq1 - r * q12.sin() * dq12;
            let vy = l1 * q1.cos() * dq1 + r * q12.cos() * dq12;
            vx * vx + vy * vy
        };
        0.5 * (j1 + m1 * lc1 * lc1) * dq1 * dq1
            + 0.5 * m2 * speed2(lc2)
            + 0.5 * j2 * dq12 * dq12
            + 0.5 * m_p * speed2(l2)
    }

    /// Potential energy from the heights above the shoulder (q1 from the horizontal).
    fn potential(p: &[f64; 12], q: [f64; 2]) -> f64 {
        let [m1, m2, l1, l2, lc1, lc2, _, _, _, _, m_p, gravity] = *p;
        let height = |r1: f64, r2: f64| r1 * q[0].sin() + r2 * (q[0] + q[1]).sin();
        gravity * (m1 * height(lc1, 0.0) + m2 * height(l1, lc2) + m_p * height(l1, l2))
    }

    fn energy(p: &[f64; 12], x: &[f64; 4]) -> f64 {
        kinetic(p, x) + potential(p, [x[0], x[1]])
    }

    /// The mass matrix read off the kinetic energy T = ½·q̇ᵀ·M·q̇ (polarisation).
    fn mass_matrix(p: &[f64; 12], q: [f64; 2]) -> [[f64; 2]; 2] {
        let t = |dq1: f64, dq2: f64| kinetic(p, &[q[0], q[1], dq1, dq2]);
        let (m11, m22) = (2.0 * t(1.0, 0.0), 2.0 * t(0.0, 1.0));
        let m12 = t(1.0, 1.0) - t(1.0, 0.0) - t(0.0, 1.0);
        [[m11, m12], [m12, m22]]
    }

    /// Without friction and input the arm swings freely under gravity and conserves
    /// ½·q̇ᵀ·M·q̇ + V(q): checks the Coriolis/centrifugal terms against the gravity terms and
    /// the mass matrix. 5 s from rest at q = (0.3, 0.8) with rtol 1e-10, atol 1e-12: the drift
    /// stays below 1e-9 of the energy scale, the largest kinetic energy (~17 J; measured drift
    /// 7e-10 J).
    #[test]
    fn free_swing_conserves_energy() {
        let mut p = nominal::<Arm2>();
        p[B1] = 0.0;
        p[B2] = 0.0;
        let model = Model::<Arm2>::new(p);
        let settings = IntegratorSettings {
            rtol: 1e-10,
            atol: 1e-12,
            ..IntegratorSettings::default()
        };
        let mut integrator = DormandPrince::<4>::new(settings).unwrap();
        let mut x = [0.3, 0.8, 0.0, 0.0];
        let e0 = energy(&p, &x);
        let (mut drift, mut most_kinetic) = (0.0f64, 0.0f64);
        let h = 0.001;
        for k in 0..5000 {
            let t = k as f64 * h;
            model
                .integrate(&mut integrator, t, &mut x, &[0.0; 2], &[0.0; 2], h)
                .unwrap();
            drift = drift.max((energy(&p, &x) - e0).abs());
            most_kinetic = most_kinetic.max(kinetic(&p, &x));
        }
        // The swing is real: most of the potential energy turns kinetic at times.
        assert!(
            most_kinetic > 5.0,
            "largest kinetic energy {most_kinetic} J"
        );
        assert!(drift < 1e-9 * most_kinetic, "energy drift {drift} J");
    }

    /// With friction, torques and disturbance torques the power balance holds at any state:
    /// dE/dt = q̇·(τ + τ_d) − b1·q̇1² − b2·q̇2² (checks F, G, Gd and the friction's sign).
    /// dE/dt is a central difference of E along ẋ (step 1e-6; tolerance 1e-8 W against
    /// powers of a few W, measured errors ≤ 1.5e-9 W).
    #[test]
    fn power_balance_holds_with_friction_and_torques() {
        let p = nominal::<Arm2>();
        let model = Model::<Arm2>::new(p);
        let (u, d) = ([1.5, -0.7], [0.4, 0.3]);
        for x in [
            [0.3, 0.8, 1.2, -0.9],
            [-1.0, -2.0, -0.5, 2.0],
            [2.5, 3.0, 3.0, 1.0],
        ] {
            let dx = model.derivative(&x, &u, &d);
            let s = 1e-6;
            let along = |s: f64| std::array::from_fn(|i| x[i] + s * dx[i]);
            let de_dt = (energy(&p, &along(s)) - energy(&p, &along(-s))) / (2.0 * s);
            let (dq1, dq2) = (x[2], x[3]);
            let want =
                dq1 * (u[0] + d[0]) + dq2 * (u[1] + d[1]) - p[B1] * dq1 * dq1 - p[B2] * dq2 * dq2;
            assert!(
                (de_dt - want).abs() < 1e-8,
                "at {x:?}: dE/dt {de_dt} W vs {want} W"
            );
        }
    }

    /// G = Gd = M⁻¹ for the mass matrix of the kinetic energy: M·G = I to 1e-12 at elbow
    /// angles from folded to stretched, with and without the payload.
    #[test]
    fn input_matrix_is_the_inverse_mass_matrix() {
        let mut p = nominal::<Arm2>();
        for m_p in [0.5, 0.0] {
            p[M_P] = m_p;
            for q2 in [-2.0, 0.0, 0.7, 3.1] {
                let x = [0.4, q2, 0.3, -0.2];
                let (_, g, gd) = eval(&p, &x);
                let [[m11, m12], [m21, m22]] = mass_matrix(&p, [x[0], x[1]]);
                let mg = Matrix2::new(m11, m12, m21, m22) * Matrix2::new(g[0], g[1], g[2], g[3]);
                let error = (mg - Matrix2::identity()).amax();
                assert!(error < 1e-12, "m_p {m_p}, q2 {q2}: M·G = {mg}");
                assert_eq!(g, gd);
            }
        }
    }

    /// Hand computation at q = (0, π/2), q̇ = (1, −1), nominal parameters (cos q2 ≈ 6e-17):
    ///   moment2 = 1·0.15 + 0.5·0.3 = 0.3,  a1 = 0.02 + 1.5·0.2² + 1.5·0.4² = 0.32,
    ///   a2 = 0.0075 + 0.15² + 0.5·0.3² = 0.075,  a3 = 0.4·0.3 = 0.12
    ///   M = [[0.395, 0.075], [0.075, 0.075]],  det M = 0.024
    ///   n1 = −0.12·(2 − 1)·(−1) + 0.2·1 + 9.81·(0.3 + 1.5·0.4) = 9.149
    ///   n2 = 0.12·1 + 0.1·(−1) + 0 = 0.02
    ///   M⁻¹ = [[3.125, −3.125], [−3.125, 16.4583…]],  F = −M⁻¹·n = [−28.528125, 28.2614583…]
    #[test]
    fn dynamics_match_hand_computation() {
        let x = [0.0, std::f64::consts::FRAC_PI_2, 1.0, -1.0];
        let (f, g, _) = eval(&nominal::<Arm2>(), &x);
        let close = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.abs();
        assert!(close(f[0], -28.528125), "{}", f[0]);
        assert!(close(f[1], 28.261458333333333), "{}", f[1]);
        let want = [3.125, -3.125, -3.125, 16.458333333333333];
        for (k, (got, want)) in g.iter().zip(want).enumerate() {
            assert!(close(*got, want), "G[{k}] = {got}");
        }
    }

    /// The table's ranges: nominal values pass, a zero length or a negative mass is refused by
    /// name.
    #[test]
    fn parameter_ranges_name_the_variable() {
        let mut p = nominal::<Arm2>();
        check_parameters::<Arm2>(&p, "").unwrap();
        p[2] = 0.0;
        assert_eq!(
            check_parameters::<Arm2>(&p, "").unwrap_err(),
            "l1 = 0 must be > 0"
        );
        p[2] = 0.4;
        p[M_P] = -0.1;
        assert_eq!(
            check_parameters::<Arm2>(&p, "model.").unwrap_err(),
            "model.m_p = -0.1 must be >= 0"
        );
    }

    /// The demo belief (links 20 % light, no payload) is accepted, has m_p = 0 and a mass
    /// matrix that stays positive definite (G symmetric with positive pivots) at every elbow
    /// angle; a negative factor and a zero inertia are refused by name.
    #[test]
    fn believed_model_may_ignore_the_payload() {
        let p = nominal::<Arm2>();
        let model = believed_model::<Arm2>(&p, &demo_factors::<Arm2>()).unwrap();
        let belief = *model.params();
        assert_eq!(belief[M_P], 0.0);
        assert_eq!([belief[0], belief[1]], [1.5 * 0.8, 0.8]);
        for k in 0..=64 {
            let q2 = -std::f64::consts::PI + k as f64 * std::f64::consts::PI / 32.0;
            let (_, g, _) = eval(&belief, &[0.0, q2, 0.0, 0.0]);
            assert_eq!(g[1], g[2]);
            assert!(
                g[0] > 0.0 && g[0] * g[3] - g[1] * g[2] > 0.0,
                "q2 {q2}: G {g:?}"
            );
        }

        let mut factors = demo_factors::<Arm2>();
        factors[M_P] = -0.5;
        assert_eq!(
            believed_model::<Arm2>(&p, &factors).unwrap_err(),
            "mismatch.m_p = -0.5 must be finite and >= 0"
        );
        factors[M_P] = 0.0;
        factors[J1] = 0.0;
        assert_eq!(
            believed_model::<Arm2>(&p, &factors).unwrap_err(),
            "model.j1·mismatch.j1 = 0 must be > 0"
        );
    }
}
