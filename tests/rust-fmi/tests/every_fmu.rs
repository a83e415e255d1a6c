//! Every FMU of every `systems/*.ssd` under the rust-fmi importer: it parses, loads, takes the
//! SSD's parameter-free defaults, initializes and steps; the plant starts at its `<state>_0`
//! parameters and the outputs stay finite.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariable, ScalarVariableElement};
use fmi::traits::FmiImport;
use rust_fmi_crosscheck::{SystemFmu, system_fmus};

const H: f64 = 0.001;
const STEPS: usize = 20;

/// The Real variables of one causality, in model-description order: (name, vr, start).
fn reals(import: &Fmi2Import, causality: Causality) -> Vec<(String, u32, Option<f64>)> {
    import
        .model_description()
        .get_model_variables()
        .filter(|v: &&ScalarVariable| v.causality == causality)
        .filter_map(|v| match &v.elem {
            ScalarVariableElement::Real(r) => Some((v.name.clone(), v.value_reference, r.start)),
            _ => None,
        })
        .collect()
}

fn get(inst: &mut InstanceCS, vrs: &[u32]) -> Vec<f64> {
    let mut v = vec![f64::NAN; vrs.len()];
    inst.get_real(vrs, &mut v).expect("fmi2GetReal");
    v
}

/// Import, instantiate, initialize and step one FMU; returns a line for the log.
fn load_and_step(fmu: &SystemFmu) -> String {
    let id = fmu.model_identifier();
    let import: Fmi2Import = fmi::import::from_path(&fmu.path)
        .unwrap_or_else(|e| panic!("rust-fmi cannot import {}: {e}", fmu.path.display()));
    let md = import.model_description();
    assert_eq!(md.fmi_version, "2.0", "{id}");
    assert_eq!(
        md.co_simulation
            .as_ref()
            .map(|cs| cs.model_identifier.as_str()),
        Some(id.as_str())
    );
    let inputs = reals(&import, Causality::Input);
    let outputs = reals(&import, Causality::Output);
    let parameters = reals(&import, Causality::Parameter);
    assert!(
        !inputs.is_empty() && !outputs.is_empty(),
        "{id}: no Real inputs or outputs"
    );

    // The plant's initial state is its `<output>_0` parameters: move the last one (a rate: the
    // state is positions then rates) off its default, so the test sees it arrive and the
    // positions move even where nothing else would drive them (the attitude has no gravity).
    let initial: Vec<(u32, f64)> = outputs
        .iter()
        .filter_map(|(name, _, _)| {
            parameters
                .iter()
                .find(|(p, _, _)| *p == format!("{name}_0"))
                .map(|(_, vr, start)| (*vr, start.expect("parameters have a start")))
        })
        .collect();
    let is_plant = !initial.is_empty();
    let mut x0: Vec<f64> = initial.iter().map(|(_, s)| *s).collect();
    if is_plant {
        let last = x0.len() - 1;
        x0[last] += 0.01;
    }

    let mut inst = import
        .instantiate_cs(&fmu.component, false, false)
        .unwrap_or_else(|e| panic!("{id}: fmi2Instantiate: {e}"));
    if is_plant {
        let vrs: Vec<u32> = initial.iter().map(|(vr, _)| *vr).collect();
        inst.set_real(&vrs, &x0).expect("fmi2SetReal(<state>_0)");
    }
    Common::setup_experiment(&mut inst, None, 0.0, None).expect("fmi2SetupExperiment");
    Common::enter_initialization_mode(&mut inst).expect("fmi2EnterInitializationMode");
    let in_vrs: Vec<u32> = inputs.iter().map(|(_, vr, _)| *vr).collect();
    let in_start: Vec<f64> = inputs.iter().map(|(_, _, s)| s.unwrap_or(0.0)).collect();
    inst.set_real(&in_vrs, &in_start)
        .expect("fmi2SetReal(inputs)");
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");

    let out_vrs: Vec<u32> = outputs.iter().map(|(_, vr, _)| *vr).collect();
    let first = get(&mut inst, &out_vrs);
    if is_plant {
        // The states are the outputs, in the same order as their `_0` parameters.
        assert_eq!(
            &first[..x0.len()],
            &x0[..],
            "{id}: outputs after init = <state>_0"
        );
    }
    let mut last = first.clone();
    for k in 0..STEPS {
        inst.do_step(k as f64 * H, H, true)
            .unwrap_or_else(|e| panic!("{id}: fmi2DoStep at step {k}: {e}"));
        last = get(&mut inst, &out_vrs);
        assert!(
            last.iter().all(|v| v.is_finite()),
            "{id}: non-finite output after step {k}: {last:?}"
        );
    }
    if is_plant {
        // Left alone (zero inputs) from a state off its equilibrium, the plant moves.
        assert_ne!(
            last, first,
            "{id}: the state did not change in {STEPS} steps"
        );
    }
    Common::terminate(&mut inst).ok();
    format!(
        "{}.{} ({id}): {} inputs, {} outputs; after {STEPS} steps of {H} s: {:?}",
        fmu.system,
        fmu.component,
        inputs.len(),
        outputs.len(),
        &last[..last.len().min(4)]
    )
}

#[test]
fn every_system_fmu_loads_initializes_and_steps() {
    let fmus = system_fmus();
    println!("systems/*.ssd name {} FMUs", fmus.len());
    assert!(fmus.len() >= 6, "{fmus:?}");
    for fmu in &fmus {
        assert!(
            fmu.path.is_file(),
            "{} does not exist: run `cargo xtask fmu` first",
            fmu.path.display()
        );
        println!("{}", load_and_step(fmu));
    }
}
