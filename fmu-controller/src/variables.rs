//! The controller FMU's variable table (docs/design.md §4.2, §11), built from an
//! environment's declaration: value references follow the order here.

use super::ControllerFmu;
use environments::environment::{Environment, state_names, state_units};
use fmi2::slave::Variable;
use learning_controller::ControllerConfig;
use nalgebra::DVector;
use std::borrow::Cow;

type V<E> = Variable<ControllerFmu<E>>;
/// Reads one vector of the configuration.
type Field = fn(&ControllerConfig) -> &DVector<f64>;
/// Writes one vector of the configuration.
type FieldMut = fn(&mut ControllerConfig) -> &mut DVector<f64>;
/// Reads one list of centre bounds of the configuration.
type Boxes = fn(&ControllerConfig) -> &Vec<[f64; 2]>;
/// Writes one list of centre bounds of the configuration.
type BoxesMut = fn(&mut ControllerConfig) -> &mut Vec<[f64; 2]>;

/// A Real parameter whose change rebuilds the controller.
fn param<E: Environment>(
    name: impl Into<Cow<'static, str>>,
    get: impl Fn(&ControllerFmu<E>) -> f64 + Send + Sync + 'static,
    set: impl Fn(&mut ControllerFmu<E>, f64) + Send + Sync + 'static,
) -> V<E> {
    Variable::real_parameter(name, get, move |m, v| {
        set(m, v);
        m.parameter_changed();
    })
}

/// The unit shared by every entry of `units`, if they agree (`u_max` is in volts when every
/// input is a voltage, and unitless across mixed inputs).
fn common_unit(mut units: impl Iterator<Item = String>) -> Option<String> {
    let first = units.next()?;
    units.all(|u| u == first).then_some(first)
}

/// Every variable of the controller FMU of `E`.
pub(crate) fn table<E: Environment>() -> Vec<V<E>> {
    let n = E::POSITIONS.len();
    let (names, units) = (state_names::<E>(), state_units::<E>());
    let pos = E::POSITIONS;
    let accel_unit = |k: usize| format!("{}/s2", pos[k].unit);

    // Inputs: the measured state, then the external reference (positions, rates, accelerations).
    let mut v: Vec<V<E>> = Vec::new();
    for (k, (name, unit)) in names.iter().zip(&units).enumerate() {
        let what = if k < n {
            pos[k].description.to_string()
        } else {
            format!("rate of the {}", pos[k - n].description)
        };
        v.push(
            Variable::real_input(
                name.clone(),
                move |m: &ControllerFmu<E>| m.x[k],
                move |m, x| {
                    m.x[k] = x;
                    m.input_changed()
                },
            )
            .unit(unit.clone())
            .describe(format!("Measured {what}")),
        );
    }
    let mut reference_inputs = Vec::new();
    for (order, prefix) in ["", "d", "dd"].iter().enumerate() {
        for (i, q) in pos.iter().enumerate() {
            let k = order * n + i;
            let name = format!("{prefix}{}_ref", q.name);
            let (unit, what) = match order {
                0 => (q.unit.to_string(), ""),
                1 => (format!("{}/s", q.unit), " rate"),
                _ => (accel_unit(i), " acceleration"),
            };
            reference_inputs.push(name.clone());
            v.push(
                Variable::real_input(
                    name,
                    move |m: &ControllerFmu<E>| m.ext_ref[k],
                    move |m, x| {
                        m.ext_ref[k] = x;
                        m.input_changed()
                    },
                )
                .unit(unit)
                .describe(format!(
                    "External reference{what} of the {} (reference = 2)",
                    q.description
                )),
            );
        }
    }
    let all_inputs: Vec<String> = names
        .iter()
        .cloned()
        .chain(reference_inputs.clone())
        .collect();

    // Outputs: the inputs the controller drives, then what it learned, then the reference used.
    for (j, q) in E::INPUTS.iter().enumerate() {
        v.push(
            Variable::real_output(q.name, move |m: &ControllerFmu<E>| m.visible.u[j])
                .unit(q.unit)
                .describe(format!("{} u_k, held until the next sample", q.description))
                .depends_on(all_inputs.clone()),
        );
    }
    for (i, q) in pos.iter().enumerate() {
        v.push(
            Variable::real_output(format!("fhat_{}", q.name), move |m: &ControllerFmu<E>| {
                m.visible.fhat[i]
            })
            .unit(accel_unit(i))
            .describe(format!(
                "Learned compensation f_hat ({}) used in u_k",
                q.description
            ))
            .depends_on(names.clone()),
        );
    }
    v.extend([
        Variable::real_output("J_hat", |m: &ControllerFmu<E>| m.visible.j_hat)
            .describe("Critic estimate J_hat = max(0, Wc.Hp) of the last learning update")
            .depends_on(names.clone()),
        Variable::real_output("phi", |m: &ControllerFmu<E>| m.visible.phi)
            .describe("TD residual phi of the last learning update")
            .depends_on(names.clone()),
    ]);
    let mut residual = Variable::real_output("residual_norm", |m: &ControllerFmu<E>| {
        m.visible.residual_norm
    })
    .describe("Norm of the model residual e of the last learning update")
    .depends_on(names.clone());
    if let Some(u) = common_unit((0..n).map(accel_unit)) {
        residual = residual.unit(u);
    }
    v.push(residual);
    for (i, q) in pos.iter().enumerate() {
        v.push(
            Variable::real_output(format!("{}_d", q.name), move |m: &ControllerFmu<E>| {
                m.reference_used[i]
            })
            .unit(q.unit)
            .describe(format!(
                "Reference of the {} used at this sample",
                q.description
            ))
            .depends_on(reference_inputs.clone()),
        );
    }

    // Parameters of the algorithm.
    v.push(
        Variable::boolean_parameter(
            "learning",
            |m: &ControllerFmu<E>| m.config.learning,
            |m, x| {
                m.config.learning = x;
                m.parameter_changed();
            },
        )
        .describe("Apply the learned compensation f_hat (the networks learn either way)"),
    );
    // The per-position vectors of the configuration, one parameter per entry (`K1[1]`, …).
    let vectors: [(&str, Field, FieldMut, &str); 4] = [
        (
            "K1",
            |c| &c.k1,
            |c| &mut c.k1,
            "Backstepping gain on the {} position error z1",
        ),
        (
            "K2",
            |c| &c.k2,
            |c| &mut c.k2,
            "Backstepping gain on the {} velocity error z2",
        ),
        (
            "kb",
            |c| &c.kb,
            |c| &mut c.kb,
            "Barrier bound on the {} error",
        ),
        ("Qe", |c| &c.qe, |c| &mut c.qe, "Residual cost weight ({})"),
    ];
    for (name, get, get_mut, what) in vectors {
        for (i, q) in pos.iter().enumerate() {
            let var = param(
                format!("{name}[{}]", i + 1),
                move |m: &ControllerFmu<E>| get(&m.config)[i],
                move |m, x| get_mut(&mut m.config)[i] = x,
            )
            .describe(what.replace("{}", q.description));
            v.push(match name {
                "K1" => var.unit("1/s"),
                "kb" => var.unit(q.unit),
                _ => var,
            });
        }
    }
    macro_rules! scalar {
        ($name:literal, $field:ident, $desc:literal) => {
            param(
                $name,
                |m: &ControllerFmu<E>| m.config.$field,
                |m, x| m.config.$field = x,
            )
            .describe($desc)
        };
    }
    v.extend([
        scalar!("omega", omega, "Regularisation of P = Gc.Gc' + omega.I"),
        scalar!("lc", lc, "Critic learning rate"),
        scalar!("la", la, "Actor learning rate"),
        scalar!("bc", bc, "Critic RBF width"),
        scalar!("ba", ba, "Actor RBF width"),
        scalar!("gamma", gamma, "TD discount factor"),
        scalar!("kappa", kappa, "Critic modulation gain on the actor"),
        scalar!("sigma", sigma, "Actor weight decay"),
        scalar!("Wc_max", wc_max, "Critic weight clip"),
        scalar!("Wa_max", wa_max, "Actor weight clip"),
    ]);
    let mut u_max = scalar!("u_max", u_max, "Input clip");
    if let Some(u) = common_unit(E::INPUTS.iter().map(|q| q.unit.to_string())) {
        u_max = u_max.unit(u);
    }
    let mut fhat_max = scalar!("fhat_max", fhat_max, "Compensation clip");
    if let Some(u) = common_unit((0..n).map(accel_unit)) {
        fhat_max = fhat_max.unit(u);
    }
    v.extend([u_max, fhat_max]);
    v.extend([
        Variable::integer_parameter(
            "Nc",
            |m: &ControllerFmu<E>| m.nc,
            |m, x| {
                m.nc = x;
                m.parameter_changed()
            },
        )
        .describe("Number of critic RBF nodes"),
        Variable::integer_parameter(
            "Na",
            |m: &ControllerFmu<E>| m.na,
            |m, x| {
                m.na = x;
                m.parameter_changed()
            },
        )
        .describe("Number of actor RBF nodes"),
        Variable::integer_parameter(
            "seed",
            |m: &ControllerFmu<E>| m.seed,
            |m, x| {
                m.seed = x;
                m.parameter_changed()
            },
        )
        .describe("Seed of the default random network (ChaCha8; not numpy's stream)"),
        Variable::string_parameter(
            "network_file",
            |m: &ControllerFmu<E>| m.network_file.clone(),
            |m, x| {
                m.network_file = x.to_string();
                m.parameter_changed()
            },
        )
        .describe(
            "JSON network (centres, initial weights); relative paths resolve against \
             resources/",
        ),
    ]);
    // A centre box is set by its half-width about the environment's centre (0 for most
    // states; an arm's elbow box is centred on its operating point): both ends move.
    let defaults = E::controller();
    let boxes: [(&str, Boxes, BoxesMut); 2] = [
        ("critic", |c| &c.critic_bounds, |c| &mut c.critic_bounds),
        ("actor", |c| &c.actor_bounds, |c| &mut c.actor_bounds),
    ];
    for (k, (name, unit)) in names.iter().zip(&units).enumerate() {
        for (network, get, get_mut) in boxes {
            let [lo, hi] = get(&defaults)[k];
            let centre = 0.5 * (lo + hi);
            v.push(
                param(
                    format!("{network}_bound[{}]", k + 1),
                    move |m: &ControllerFmu<E>| get(&m.config)[k][1] - centre,
                    move |m, x| get_mut(&mut m.config)[k] = [centre - x, centre + x],
                )
                .unit(unit.clone())
                .describe(format!(
                    "Half-width of the {network} centre box along {name} (centred on {centre})"
                )),
            );
        }
    }

    // The controller's model of the plant: beliefs, then mismatch factors.
    for (k, p) in E::PARAMETERS.iter().enumerate() {
        v.push(
            param(
                format!("model.{}", p.name),
                move |m: &ControllerFmu<E>| m.beliefs.as_ref()[k],
                move |m, x| m.beliefs.as_mut()[k] = x,
            )
            .unit(p.unit)
            .describe(format!("Controller's belief: {}", p.description)),
        );
    }
    for (k, p) in E::PARAMETERS.iter().enumerate() {
        v.push(
            param(
                format!("mismatch.{}", p.name),
                move |m: &ControllerFmu<E>| m.mismatch.as_ref()[k],
                move |m, x| m.mismatch.as_mut()[k] = x,
            )
            .describe(format!(
                "Factor on model.{} (0: the model ignores the term)",
                p.name
            )),
        );
    }

    // The internal reference.
    v.push(
        Variable::integer_parameter(
            "reference",
            |m: &ControllerFmu<E>| m.reference,
            |m, x| {
                m.reference = x;
                m.parameter_changed()
            },
        )
        .describe("1: internal sinusoidal reference; 2: the *_ref inputs"),
    );
    let waves = E::reference();
    for (i, (q, ch)) in pos.iter().zip(waves.channels()).enumerate() {
        let wave = match ch.wave {
            dynamics::Wave::Sin => "sin",
            dynamics::Wave::Cos => "cos",
        };
        v.push(
            param(
                format!("ref.{}_amp", q.name),
                move |m: &ControllerFmu<E>| m.ref_amp[i],
                move |m, x| m.ref_amp[i] = x,
            )
            .unit(q.unit)
            .describe(format!(
                "Internal reference: {0} amplitude ({0}_d = offset + A {wave}(Omega t))",
                q.name
            )),
        );
    }
    v.push(
        param(
            "ref.omega",
            |m: &ControllerFmu<E>| m.ref_omega,
            |m, x| m.ref_omega = x,
        )
        .unit("rad/s")
        .describe("Internal reference: angular frequency Omega"),
    );
    for (i, q) in pos.iter().enumerate() {
        v.push(
            param(
                format!("ref.{}_offset", q.name),
                move |m: &ControllerFmu<E>| m.ref_offset[i],
                move |m, x| m.ref_offset[i] = x,
            )
            .unit(q.unit)
            .describe(format!(
                "Internal reference: operating point of the {}",
                q.description
            )),
        );
    }
    v
}
