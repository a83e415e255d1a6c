//! {{Name}}: a damped pendulum (n = m = 1), written by `cargo xtask new-environment {{Name}}`
//! as a template to edit into your own plant (docs/new-environment.md walks through it).
//!
//! ```text
//! x = [angle, dangle],   angle'' = F(x) + G(x)·torque + Gd(x)·tau_d
//! F(x)  = −(gravity/length)·sin(angle) − damping/(mass·length²)·dangle
//! G(x)  = Gd(x) = 1/(mass·length²)
//! ```
//!
//! A point mass on a massless rod, angle measured from hanging straight down. The demo
//! scenario: the controller's model believes half the mass and no damping, so its gravity
//! compensation is half what is needed; the networks learn the rest.

// EDIT: the whole file is yours. Keep the shape: names and units in the tables, `Params` with
// one value per parameter (in table order), `State` with 2n components.
use crate::environment::{Environment, Parameter, Quantity};
use dynamics::{Channel, SinusoidalReference};
use learning_controller::ControllerConfig;
use nalgebra::DVector;

/// The {{Name}} plant: n = 1 (angle), m = 1 (torque).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct {{Name}};

impl Environment for {{Name}} {
    const NAME: &'static str = "{{Name}}";
    // EDIT: one line on your plant; it ends up in both FMUs' descriptions.
    const DESCRIPTION: &'static str = "damped pendulum driven by a torque at its pivot";
    // The FMU names: keep them in step with fmus/{{kebab}}-*/Cargo.toml and systems/{{snake}}.ssd.
    const PLANT_IDENTIFIER: &'static str = "{{Name}}Plant";
    const CONTROLLER_IDENTIFIER: &'static str = "{{Name}}LearningController";
    // EDIT: the n position coordinates (velocities are `d<name>` in `<unit>/s`).
    const POSITIONS: &'static [Quantity] =
        &[Quantity::new("angle", "rad", "angle from hanging down")];
    // EDIT: the m inputs the controller drives.
    const INPUTS: &'static [Quantity] =
        &[Quantity::new("torque", "N.m", "motor torque at the pivot")];
    // EDIT: disturbance inputs of the plant FMU (may be empty: `&[]`).
    const DISTURBANCES: &'static [Quantity] = &[Quantity::new(
        "tau_d",
        "N.m",
        "disturbance torque at the pivot",
    )];
    // EDIT: the physical parameters; `dynamics` destructures them in this order.
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::new("mass", "kg", 1.0, "point mass at the tip").positive(),
        Parameter::new("length", "m", 0.5, "pivot to the point mass").positive(),
        Parameter::new("damping", "N.m.s/rad", 0.5, "viscous friction at the pivot").non_negative(),
        Parameter::new("gravity", "m/s2", 9.81, "gravitational acceleration").non_negative(),
    ];

    // EDIT: `[f64; number of parameters]` and `[f64; 2n]`.
    type Params = [f64; 4];
    type State = [f64; 2];

    /// F, G, Gd of the module docs at `x = [angle, dangle]`.
    #[inline]
    fn dynamics(p: &[f64; 4], x: &[f64], f: &mut [f64], g: &mut [f64], gd: &mut [f64]) {
        // EDIT: your equations. f is n long, g is n × m and gd n × nd (row-major).
        let [mass, length, damping, gravity] = *p;
        let (angle, dangle) = (x[0], x[1]);
        let inertia = mass * length * length;
        f[0] = -(gravity / length) * angle.sin() - damping / inertia * dangle;
        g[0] = 1.0 / inertia;
        gd[0] = 1.0 / inertia;
    }

    /// angle_d = 0.5 + 0.5·cos t: swings between 0 and 1 rad (57°), where gravity matters.
    fn reference() -> SinusoidalReference {
        // EDIT: one channel per position: Channel::sin/cos(amplitude).about(offset), and ω.
        SinusoidalReference::new(vec![Channel::cos(0.5).about(0.5)], 1.0)
    }

    /// At rest at the reference's start (angle 1 rad), so z1(0) = 0.
    fn initial_state() -> [f64; 2] {
        [1.0, 0.0]
    }

    /// A stiff servo (K1 = 10, K2 = 20 1/s), a 0.2 rad corridor around the reference, a
    /// 10 N·m motor, and network centres spread over the reference's range ± the corridor.
    fn controller() -> ControllerConfig {
        // EDIT: gains and bounds; docs/new-environment.md says how to choose them. The
        // fields left out keep the helicopter's values (learning rates, network sizes).
        ControllerConfig {
            k1: DVector::from_vec(vec![10.0]),
            k2: DVector::from_vec(vec![20.0]),
            kb: DVector::from_vec(vec![0.2]),
            qe: DVector::from_vec(vec![1.0]),
            u_max: 10.0,
            fhat_max: 40.0,
            ba: 2.0,
            critic_bounds: vec![[-0.2, 1.2], [-1.0, 1.0]],
            actor_bounds: vec![[-0.1, 1.1], [-0.7, 0.7]],
            ..ControllerConfig::helicopter_default()
        }
    }

    /// The model believes half the mass (it ignores a payload) and no damping.
    fn demo_mismatch() -> &'static [(&'static str, f64)] {
        // EDIT: (parameter, factor) pairs; keep systems/{{snake}}.ssd's bindings in step.
        &[("mass", 0.5), ("damping", 0.0)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{check_parameters, nominal};

    fn eval(x: [f64; 2]) -> (f64, f64, f64) {
        let (mut f, mut g, mut gd) = ([0.0], [0.0], [0.0]);
        {{Name}}::dynamics(&nominal::<{{Name}}>(), &x, &mut f, &mut g, &mut gd);
        (f[0], g[0], gd[0])
    }

    #[test]
    fn nominal_parameters_are_valid() {
        check_parameters::<{{Name}}>(&nominal::<{{Name}}>(), "").unwrap();
    }

    /// Hand computation at angle = π/2, dangle = 2 with the nominal values:
    /// inertia = 1·0.5² = 0.25, F = −9.81/0.5 − 0.5/0.25·2 = −23.62, G = Gd = 4.
    #[test]
    fn dynamics_match_hand_computation() {
        let (f, g, gd) = eval([std::f64::consts::FRAC_PI_2, 2.0]);
        assert!((f + 23.62).abs() < 1e-12, "F = {f}");
        assert!(
            (g - 4.0).abs() < 1e-12 && (gd - 4.0).abs() < 1e-12,
            "G = {g}, Gd = {gd}"
        );
    }

    #[test]
    fn hanging_at_rest_is_an_equilibrium() {
        assert_eq!(eval([0.0, 0.0]).0, 0.0);
    }

    #[test]
    fn the_initial_state_starts_on_the_reference() {
        // cos(0) = 1: the reference starts at offset + amplitude.
        let channel = {{Name}}::reference().channels()[0];
        let start = channel.offset + channel.amplitude();
        assert!(({{Name}}::initial_state()[0] - start).abs() < 1e-12);
    }
}
