//! The shape of a learning control loop, discovered from a loaded system's model descriptions:
//! which component is the learning controller and which the plant, the position coordinates
//! it tracks, the plant's states and the actuator inputs, with their declared units
//! (docs/design.md §11). `compare`, the metrics, the plots and the sweeps work from this, so no
//! environment's names are written into the orchestrator.
//!
//! The rules, in order:
//! 1. controller: the component with Real outputs `J_hat`, `phi` and `residual_norm` (or the one
//!    named on the command line, which must have them);
//! 2. position candidates: the controller's Real outputs `<pos>_d` for which it also has an
//!    input `<pos>` (the measured coordinate), in the controller's declaration order;
//! 3. plant: the one component whose outputs are connected to those `<pos>` inputs; without
//!    such connections, the other component of a two-component system (or the one named);
//! 4. positions: the candidates with a plant Real output `<pos>`; states: the positions, then
//!    the velocities `d<pos>` that the plant outputs;
//! 5. actuator inputs: the controller's Real outputs connected to the plant (what actually drives
//!    it), in declaration order; if none is connected to the plant (another component between
//!    them), the controller's Real outputs other than `fhat_*`, `J_hat`, `phi`,
//!    `residual_norm` and `*_d`.
//!
//! Units: a quantity in `rad` (or `rad/…`) is reported in degrees, any other in its declared
//! unit.

use std::collections::BTreeSet;

use fmi2::model_description::{BaseType, Causality};

use crate::slave::SlaveDescription;
use crate::ssp::ConnectionDesc;
use crate::system::LoadedSystem;

/// The learning controller's diagnostic outputs that identify it.
pub const LEARNING_OUTPUTS: [&str; 3] = ["J_hat", "phi", "residual_norm"];

/// A named signal and its declared unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    /// Variable name (in the plant for states, in the controller for inputs).
    pub name: String,
    /// Declared unit, if any.
    pub unit: Option<String>,
}

impl Signal {
    /// A signal `name` with `unit`.
    pub fn new(name: &str, unit: Option<&str>) -> Signal {
        Signal {
            name: name.to_owned(),
            unit: unit.map(str::to_owned),
        }
    }

    /// Whether it is an angle or an angular rate (`rad`, `rad/s`, …): reported in degrees.
    pub fn in_radians(&self) -> bool {
        self.unit
            .as_deref()
            .is_some_and(|u| u == "rad" || u.starts_with("rad/"))
    }

    /// The factor from the declared unit to the reported one (180/π for radians, else 1).
    pub fn scale(&self) -> f64 {
        if self.in_radians() {
            180.0 / std::f64::consts::PI
        } else {
            1.0
        }
    }

    /// The reported unit: `deg` for `rad` (`deg/s` for `rad/s`), else the declared one.
    pub fn reported_unit(&self) -> Option<String> {
        let u = self.unit.as_deref()?;
        Some(match u.strip_prefix("rad") {
            Some(rest) if self.in_radians() => format!("deg{rest}"),
            _ => u.to_owned(),
        })
    }

    /// The unit part of a metric name: `_deg`, `_m`, …, empty without a unit (characters
    /// other than letters and digits become `_`, so `N.m` gives `_N_m`).
    pub fn metric_suffix(&self) -> String {
        match self.reported_unit() {
            Some(u) if !u.is_empty() => {
                let clean: String = u
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                    .collect();
                format!("_{clean}")
            }
            _ => String::new(),
        }
    }

    /// An axis label: `name [unit]` in the reported unit.
    pub fn axis_label(&self) -> String {
        match self.reported_unit() {
            Some(u) => format!("{} [{u}]", self.name),
            None => self.name.clone(),
        }
    }
}

/// The discovered shape of a plant under a learning controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// The plant component.
    pub plant: String,
    /// The learning controller component.
    pub controller: String,
    /// The n position coordinates (plant outputs `<pos>`, controller outputs `<pos>_d`), in the
    /// controller's declaration order, with the plant's units.
    pub positions: Vec<Signal>,
    /// The plant states recorded at the end: the positions, then the velocities `d<pos>` the
    /// plant outputs.
    pub states: Vec<Signal>,
    /// The actuator inputs (controller outputs), in the controller's declaration order.
    pub inputs: Vec<Signal>,
    /// The positions whose compensation estimate `fhat_<pos>` the controller outputs.
    pub estimates: Vec<String>,
}

/// The system does not have the shape of a plant under a learning controller.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("compare needs a plant and a learning controller: {0}")]
pub struct ShapeError(pub String);

fn real_outputs(d: &SlaveDescription) -> impl Iterator<Item = &crate::slave::VariableInfo> {
    d.variables
        .iter()
        .filter(|v| v.causality == Causality::Output && v.base_type == BaseType::Real)
}

fn has_real_output(d: &SlaveDescription, name: &str) -> bool {
    real_outputs(d).any(|v| v.name == name)
}

fn is_learning_controller(d: &SlaveDescription) -> bool {
    LEARNING_OUTPUTS.iter().all(|n| has_real_output(d, n))
}

fn names(components: &[(&str, &SlaveDescription)]) -> String {
    components
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

impl Environment {
    /// Discover the shape of `system` (see the module documentation); `plant` and `controller`
    /// name the components instead of discovering them.
    pub fn of_system(
        system: &LoadedSystem,
        plant: Option<&str>,
        controller: Option<&str>,
    ) -> Result<Environment, ShapeError> {
        let components: Vec<(&str, &SlaveDescription)> = system
            .components
            .iter()
            .map(|c| (c.name.as_str(), &c.info))
            .collect();
        Environment::discover(&components, &system.connections, plant, controller)
    }

    /// Discover the shape from the components' descriptions `(name, description)` and the
    /// connections between them (see the module documentation).
    pub fn discover(
        components: &[(&str, &SlaveDescription)],
        connections: &[ConnectionDesc],
        plant: Option<&str>,
        controller: Option<&str>,
    ) -> Result<Environment, ShapeError> {
        let find = |name: &str, role: &str| {
            components
                .iter()
                .find(|(n, _)| *n == name)
                .copied()
                .ok_or_else(|| {
                    ShapeError(format!(
                        "no {role} component {name:?} (components: {})",
                        names(components)
                    ))
                })
        };
        let (c_name, c_desc) = match controller {
            Some(name) => {
                let c = find(name, "controller")?;
                if !is_learning_controller(c.1) {
                    return Err(ShapeError(format!(
                        "component {name:?} does not have the outputs {}",
                        LEARNING_OUTPUTS.join(", ")
                    )));
                }
                c
            }
            None => {
                let found: Vec<_> = components
                    .iter()
                    .filter(|(_, d)| is_learning_controller(d))
                    .copied()
                    .collect();
                match found.as_slice() {
                    [one] => *one,
                    [] => {
                        return Err(ShapeError(format!(
                            "no component has outputs {}",
                            LEARNING_OUTPUTS.join(", ")
                        )));
                    }
                    several => {
                        return Err(ShapeError(format!(
                            "several components have outputs {} ({}); name one with --controller",
                            LEARNING_OUTPUTS.join(", "),
                            names(several)
                        )));
                    }
                }
            }
        };
        let candidates: Vec<(&str, Option<&str>)> = real_outputs(c_desc)
            .filter_map(|v| {
                let pos = v.name.strip_suffix("_d").filter(|p| !p.is_empty())?;
                let measured = c_desc
                    .variable(pos)
                    .is_some_and(|i| i.causality == Causality::Input);
                measured.then_some((pos, v.unit.as_deref()))
            })
            .collect();
        if candidates.is_empty() {
            return Err(ShapeError(format!(
                "controller {c_name:?} has no output <pos>_d with an input <pos>"
            )));
        }
        let (p_name, p_desc) = match plant {
            Some(name) => find(name, "plant")?,
            None => {
                let feeding: BTreeSet<&str> = connections
                    .iter()
                    .filter(|c| {
                        c.end_element == c_name
                            && c.start_element != c_name
                            && candidates.iter().any(|(p, _)| *p == c.end_connector)
                    })
                    .map(|c| c.start_element.as_str())
                    .collect();
                let others: Vec<_> = components.iter().filter(|(n, _)| *n != c_name).collect();
                match (feeding.len(), others.as_slice()) {
                    (1, _) => find(feeding.iter().next().expect("one"), "plant")?,
                    (0, [one]) => **one,
                    (0, _) => {
                        return Err(ShapeError(format!(
                            "no component's outputs are connected to the position inputs of \
                             {c_name:?}; name the plant with --plant"
                        )));
                    }
                    _ => {
                        return Err(ShapeError(format!(
                            "the position inputs of {c_name:?} come from several components ({}); \
                             name the plant with --plant",
                            feeding.into_iter().collect::<Vec<_>>().join(", ")
                        )));
                    }
                }
            }
        };
        if p_name == c_name {
            return Err(ShapeError(format!(
                "the plant and the controller are the same component {c_name:?}"
            )));
        }
        let plant_output = |name: &str| real_outputs(p_desc).find(|v| v.name == name);
        let positions: Vec<Signal> = candidates
            .iter()
            .filter_map(|(pos, ref_unit)| {
                let v = plant_output(pos)?;
                Some(Signal::new(pos, v.unit.as_deref().or(*ref_unit)))
            })
            .collect();
        if positions.is_empty() {
            return Err(ShapeError(format!(
                "plant {p_name:?} has none of the outputs {} that controller {c_name:?} tracks",
                candidates
                    .iter()
                    .map(|(p, _)| *p)
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let mut states = positions.clone();
        states.extend(positions.iter().filter_map(|p| {
            let v = plant_output(&format!("d{}", p.name))?;
            Some(Signal::new(&v.name, v.unit.as_deref()))
        }));
        let drives_plant = |name: &str| {
            connections.iter().any(|c| {
                c.start_element == c_name && c.start_connector == name && c.end_element == p_name
            })
        };
        let mut inputs: Vec<Signal> = real_outputs(c_desc)
            .filter(|v| drives_plant(&v.name))
            .map(|v| Signal::new(&v.name, v.unit.as_deref()))
            .collect();
        if inputs.is_empty() {
            inputs = real_outputs(c_desc)
                .filter(|v| {
                    !(v.name.starts_with("fhat_")
                        || v.name.ends_with("_d")
                        || LEARNING_OUTPUTS.contains(&v.name.as_str()))
                })
                .map(|v| Signal::new(&v.name, v.unit.as_deref()))
                .collect();
        }
        if inputs.is_empty() {
            return Err(ShapeError(format!(
                "controller {c_name:?} has no actuator output"
            )));
        }
        let estimates = positions
            .iter()
            .filter(|p| has_real_output(c_desc, &format!("fhat_{}", p.name)))
            .map(|p| p.name.clone())
            .collect();
        Ok(Environment {
            plant: p_name.to_owned(),
            controller: c_name.to_owned(),
            positions,
            states,
            inputs,
            estimates,
        })
    }

    /// `plant.<variable>`, a results column.
    pub fn plant_column(&self, variable: &str) -> String {
        format!("{}.{variable}", self.plant)
    }

    /// `controller.<variable>`, a results column.
    pub fn controller_column(&self, variable: &str) -> String {
        format!("{}.{variable}", self.controller)
    }
}

#[cfg(test)]
pub(crate) mod fixtures {
    //! Hand-written descriptions of environments for tests.
    use fmi2::model_description::{BaseType, Causality, Variability};

    use crate::slave::{SlaveDescription, VariableInfo};
    use crate::ssp::ConnectionDesc;

    fn var(name: &str, causality: Causality, unit: Option<&str>) -> VariableInfo {
        VariableInfo {
            name: name.to_owned(),
            value_reference: 0,
            base_type: BaseType::Real,
            causality,
            variability: if causality == Causality::Parameter {
                Variability::Fixed
            } else {
                Variability::Continuous
            },
            initial: None,
            start: None,
            dependencies: None,
            unit: unit.map(str::to_owned),
            description: None,
        }
    }

    /// A plant with positions `(name, unit)` (outputs `<pos>`, `d<pos>`) and inputs.
    pub fn plant(positions: &[(&str, &str)], inputs: &[&str]) -> SlaveDescription {
        let mut v: Vec<VariableInfo> = inputs
            .iter()
            .map(|i| var(i, Causality::Input, None))
            .collect();
        for (p, u) in positions {
            v.push(var(p, Causality::Output, Some(u)));
        }
        for (p, u) in positions {
            v.push(var(
                &format!("d{p}"),
                Causality::Output,
                Some(&format!("{u}/s")),
            ));
        }
        SlaveDescription {
            model_name: "Plant".into(),
            variables: v,
            default_experiment: None,
        }
    }

    /// A learning controller for positions `(name, unit)` with actuator outputs `inputs`.
    pub fn controller(positions: &[(&str, &str)], inputs: &[(&str, &str)]) -> SlaveDescription {
        let mut v = Vec::new();
        for (p, u) in positions {
            v.push(var(p, Causality::Input, Some(u)));
            v.push(var(&format!("d{p}"), Causality::Input, None));
        }
        for (i, u) in inputs {
            v.push(var(i, Causality::Output, Some(u)));
        }
        for (p, _) in positions {
            v.push(var(&format!("fhat_{p}"), Causality::Output, None));
        }
        for n in super::LEARNING_OUTPUTS {
            v.push(var(n, Causality::Output, None));
        }
        for (p, u) in positions {
            v.push(var(&format!("{p}_d"), Causality::Output, Some(u)));
        }
        v.push(var("u_max", Causality::Parameter, None));
        SlaveDescription {
            model_name: "Controller".into(),
            variables: v,
            default_experiment: None,
        }
    }

    /// A connection `a.x → b.y`.
    pub fn connect(a: &str, x: &str, b: &str, y: &str) -> ConnectionDesc {
        ConnectionDesc {
            start_element: a.into(),
            start_connector: x.into(),
            end_element: b.into(),
            end_connector: y.into(),
            line: 0,
        }
    }

    /// The closed loop of `plant` and `controller` components: states to the controller,
    /// actuator outputs to the plant.
    pub fn wiring(positions: &[(&str, &str)], inputs: &[&str]) -> Vec<ConnectionDesc> {
        let mut c = Vec::new();
        for (p, _) in positions {
            c.push(connect("plant", p, "controller", p));
            let d = format!("d{p}");
            c.push(connect("plant", &d, "controller", &d));
        }
        for i in inputs {
            c.push(connect("controller", i, "plant", i));
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::*;
    use super::*;

    #[test]
    fn one_length_coordinate_is_found_with_its_unit() {
        // For example a cart on a rail: position x in metres, force F.
        let pos = [("x", "m")];
        let p = plant(&pos, &["F"]);
        let c = controller(&pos, &[("F", "N")]);
        let env = Environment::discover(
            &[("ctl", &c), ("cart", &p)],
            &[
                connect("cart", "x", "ctl", "x"),
                connect("ctl", "F", "cart", "F"),
            ],
            None,
            None,
        )
        .unwrap();
        assert_eq!(
            (env.plant.as_str(), env.controller.as_str()),
            ("cart", "ctl")
        );
        assert_eq!(env.positions, [Signal::new("x", Some("m"))]);
        assert_eq!(env.positions[0].metric_suffix(), "_m");
        assert_eq!(env.positions[0].scale(), 1.0);
        assert_eq!(
            env.states,
            [Signal::new("x", Some("m")), Signal::new("dx", Some("m/s"))]
        );
        assert_eq!(env.inputs, [Signal::new("F", Some("N"))]);
        assert_eq!(env.estimates, ["x"]);
    }

    #[test]
    fn three_angles_in_declaration_order() {
        let pos = [("roll", "rad"), ("pitch", "rad"), ("yaw", "rad")];
        let ins = ["tau_x", "tau_y", "tau_z"];
        let p = plant(&pos, &ins);
        let c = controller(&pos, &ins.map(|i| (i, "N.m")));
        let env = Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(&pos, &ins),
            None,
            None,
        )
        .unwrap();
        let names = |s: &[Signal]| s.iter().map(|x| x.name.clone()).collect::<Vec<_>>();
        assert_eq!(names(&env.positions), ["roll", "pitch", "yaw"]);
        assert_eq!(
            names(&env.states),
            ["roll", "pitch", "yaw", "droll", "dpitch", "dyaw"]
        );
        assert_eq!(names(&env.inputs), ins);
        assert_eq!(env.positions[1].metric_suffix(), "_deg");
        assert_eq!(env.states[4].reported_unit().as_deref(), Some("deg/s"));
        assert_eq!(env.inputs[0].metric_suffix(), "_N_m");
    }

    #[test]
    fn a_system_without_a_learning_controller_is_refused() {
        let pos = [("q1", "rad")];
        let p = plant(&pos, &["tau1"]);
        let e = Environment::discover(&[("plant", &p)], &[], None, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "compare needs a plant and a learning controller: no component has outputs J_hat, \
             phi, residual_norm"
        );
        let e = Environment::discover(&[("plant", &p)], &[], None, Some("plant")).unwrap_err();
        assert!(e.to_string().contains("does not have the outputs"), "{e}");
    }

    #[test]
    fn without_connections_the_other_component_is_the_plant_and_inputs_are_by_name() {
        let pos = [("q1", "rad")];
        let p = plant(&pos, &["tau1"]);
        let c = controller(&pos, &[("tau1", "N.m")]);
        let env = Environment::discover(&[("c", &c), ("p", &p)], &[], None, None).unwrap();
        assert_eq!(env.plant, "p");
        assert_eq!(env.inputs, [Signal::new("tau1", Some("N.m"))]);
        // A third component and no wiring: the plant cannot be told.
        let e =
            Environment::discover(&[("c", &c), ("p", &p), ("q", &p)], &[], None, None).unwrap_err();
        assert!(e.to_string().contains("--plant"), "{e}");
        let env = Environment::discover(&[("c", &c), ("p", &p), ("q", &p)], &[], Some("q"), None)
            .unwrap();
        assert_eq!(env.plant, "q");
    }
}
