//! From a file on disk to a runnable [`Master`]: a `.ssp`, a bare `.ssd` or a single `.fmu`.
//!
//! [`LoadedSystem::load`] opens the system description and every FMU it names (each extracted once,
//! however many instances use it), and checks every connection and parameter binding against the
//! FMUs' variables. [`LoadedSystem::build`] instantiates the components, applies the bindings and
//! then the user's overrides ([`ParamOverride`], parsed by the variable's declared type), makes
//! the connections and orders them ([`SystemBuilder`]). [`LoadedSystem::run_settings`] settles the
//! experiment: explicit settings first, then the system file's, then the FMUs'
//! `DefaultExperiment`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use fmi2::import::{Fmu, ImportError};

use crate::fmu_slave::FmuSlave;
use crate::master::{Algorithm, Master, MasterError, RunSettings, SystemBuilder, whole_steps};
use crate::slave::{SlaveDescription, Value, base_type_name};
use crate::ssp::{ConnectionDesc, ParameterValue, SspError, SystemDescription};

/// What was loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    /// A single FMU, run alone.
    Fmu,
    /// A bare `.ssd` file.
    Ssd,
    /// A `.ssp` archive.
    Ssp,
}

/// Why a scenario could not be loaded, built or configured.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The system description.
    #[error(transparent)]
    Ssp(#[from] SspError),
    /// An FMU could not be opened, loaded or instantiated.
    #[error("component {component:?} ({}): {source}", path.display())]
    Import {
        /// Component name.
        component: String,
        /// FMU file.
        path: PathBuf,
        /// The importer's error.
        source: Box<ImportError>,
    },
    /// A connection or binding in the system file that does not fit the FMUs.
    #[error("{file}:{line}: {message}")]
    Mismatch {
        /// The system file.
        file: String,
        /// Line of the element.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Building the system failed (algebraic loop, bad connection, bad start value).
    #[error(transparent)]
    Master(#[from] MasterError),
    /// A `--param` that cannot be applied (a usage error).
    #[error("--param {given}: {message}")]
    Param {
        /// The argument as given.
        given: String,
        /// What is wrong.
        message: String,
    },
    /// Experiment settings that do not fit (a usage error when they came from the command line).
    #[error("{0}")]
    Experiment(String),
}

impl LoadError {
    /// Whether this is a mistake in the command-line arguments (exit code 2) rather than in the
    /// files or the simulation (exit code 1).
    pub fn is_usage(&self) -> bool {
        matches!(self, LoadError::Param { .. } | LoadError::Experiment(_))
    }
}

/// One component of a loaded scenario.
#[derive(Debug, Clone)]
pub struct SystemComponent {
    /// Instance name.
    pub name: String,
    /// The opened FMU (shared between instances of the same file).
    pub fmu: Fmu,
    /// Its variables.
    pub info: SlaveDescription,
    /// Parameter values bound by the system file.
    pub bindings: Vec<ParameterValue>,
}

/// A user's override `component.variable=value` (command-line `--param`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamOverride {
    /// The argument as given (for messages).
    pub given: String,
    /// `component.variable` (or just `variable` when the system has one component).
    pub name: String,
    /// The value text, parsed later by the variable's declared type.
    pub value: String,
}

impl ParamOverride {
    /// Split `name=value` at the first `=`.
    pub fn parse(arg: &str) -> Result<ParamOverride, String> {
        match arg.split_once('=') {
            Some((name, value)) if !name.trim().is_empty() => Ok(ParamOverride {
                given: arg.to_owned(),
                name: name.trim().to_owned(),
                value: value.to_owned(),
            }),
            _ => Err(format!(
                "{arg:?} is not of the form component.variable=value"
            )),
        }
    }
}

/// Experiment settings given explicitly (e.g. on the command line); `None` = use the default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExperimentSettings {
    /// Start time.
    pub start: Option<f64>,
    /// Stop time.
    pub stop: Option<f64>,
    /// Communication step size.
    pub step: Option<f64>,
}

/// Stop time when neither the user, the system nor the FMUs give one (as fmpy).
pub const DEFAULT_STOP_TIME: f64 = 1.0;
/// Number of steps when no step size is given anywhere.
pub const DEFAULT_STEPS: f64 = 500.0;

/// A loaded system, ready to be instantiated (any number of times).
#[derive(Debug)]
pub struct LoadedSystem {
    /// What kind of file it came from.
    pub kind: SourceKind,
    /// The file given.
    pub path: PathBuf,
    /// The components, in order.
    pub components: Vec<SystemComponent>,
    /// The connections (none for a single FMU).
    pub connections: Vec<ConnectionDesc>,
    /// The system's own experiment settings (`DefaultExperiment`, step size annotation).
    pub system_experiment: ExperimentSettings,
    /// Keeps an extracted `.ssp` alive.
    pub description: Option<SystemDescription>,
}

fn is_fmu_file(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
        || path.is_dir()
}

impl LoadedSystem {
    /// Load `path`: `.fmu` (or an extracted FMU directory) runs alone as component named after
    /// its model identifier; anything else is read as a system description (`.ssp`/`.ssd`).
    pub fn load(path: &Path) -> Result<LoadedSystem, LoadError> {
        if is_fmu_file(path) {
            let fmu = Fmu::open(path).map_err(|source| LoadError::Import {
                component: path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                path: path.to_owned(),
                source: Box::new(source),
            })?;
            let name = fmu.model_identifier().to_owned();
            let info = SlaveDescription::from_description(fmu.model_description());
            return Ok(LoadedSystem {
                kind: SourceKind::Fmu,
                path: path.to_owned(),
                components: vec![SystemComponent {
                    name,
                    fmu,
                    info,
                    bindings: Vec::new(),
                }],
                connections: Vec::new(),
                system_experiment: ExperimentSettings::default(),
                description: None,
            });
        }
        let desc = SystemDescription::read(path)?;
        let kind = if desc.ssd_path == desc.file {
            SourceKind::Ssd
        } else {
            SourceKind::Ssp
        };
        // Each FMU file once (however many instances use it); the archives are extracted in
        // parallel, one thread per file.
        let keys: Vec<PathBuf> = desc
            .components
            .iter()
            .map(|c| std::fs::canonicalize(&c.path).unwrap_or_else(|_| c.path.clone()))
            .collect();
        // Component index of each distinct file (a set: linear in the components).
        let mut seen = std::collections::HashSet::new();
        let first_use: Vec<usize> = (0..keys.len()).filter(|&i| seen.insert(&keys[i])).collect();
        let results: Vec<Result<Fmu, ImportError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = first_use
                .iter()
                .map(|&i| {
                    let path = &desc.components[i].path;
                    scope.spawn(move || Fmu::open(path))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        });
        let mut opened: HashMap<&PathBuf, Fmu> = HashMap::new();
        for (&i, r) in first_use.iter().zip(results) {
            let c = &desc.components[i];
            let fmu = r.map_err(|source| LoadError::Import {
                component: c.name.clone(),
                path: c.path.clone(),
                source: Box::new(source),
            })?;
            opened.insert(&keys[i], fmu);
        }
        let mut components = Vec::new();
        for (c, key) in desc.components.iter().zip(&keys) {
            let fmu = opened[key].clone();
            let info = SlaveDescription::from_description(fmu.model_description());
            components.push(SystemComponent {
                name: c.name.clone(),
                fmu,
                info,
                bindings: c.parameters.clone(),
            });
        }
        let scenario = LoadedSystem {
            kind,
            path: path.to_owned(),
            components,
            connections: desc.connections.clone(),
            system_experiment: ExperimentSettings {
                start: desc.start_time,
                stop: desc.stop_time,
                step: desc.step_size,
            },
            description: Some(desc),
        };
        if let Some(p) = scenario.problems().into_iter().next() {
            return Err(p);
        }
        Ok(scenario)
    }

    /// The component named `name`.
    pub fn component(&self, name: &str) -> Option<&SystemComponent> {
        self.components.iter().find(|c| c.name == name)
    }

    fn file_label(&self) -> String {
        match &self.description {
            Some(d) if d.ssd_path != d.file => {
                format!("{}!{}", d.file.display(), crate::ssp::SSD_NAME)
            }
            _ => self.path.display().to_string(),
        }
    }

    /// Every connection or binding of the system file that does not fit the FMUs' variables
    /// (unknown variable, wrong causality or type), in document order.
    pub fn problems(&self) -> Vec<LoadError> {
        let file = self.file_label();
        let mut out = Vec::new();
        let desc_line = |name: &str| {
            self.description
                .as_ref()
                .and_then(|d| d.component(name))
                .map_or(0, |c| c.line)
        };
        // Hash look-ups: linear in connections and bindings, however many components.
        let by_name: HashMap<&str, &SystemComponent> = self
            .components
            .iter()
            .map(|c| (c.name.as_str(), c))
            .collect();
        for conn in &self.connections {
            let mut bad = |message: String| {
                out.push(LoadError::Mismatch {
                    file: file.clone(),
                    line: conn.line,
                    message: format!("connection {}: {message}", conn.label()),
                })
            };
            let ends = [
                (&conn.start_element, &conn.start_connector, "startConnector"),
                (&conn.end_element, &conn.end_connector, "endConnector"),
            ];
            let mut found = Vec::new();
            for (element, connector, role) in ends {
                let Some(c) = by_name.get(element.as_str()) else {
                    bad(format!("{element:?} is not a component"));
                    continue;
                };
                match c.info.variable(connector) {
                    Some(v) => found.push(v.clone()),
                    None => bad(format!(
                        "{role} {connector:?} is not a variable of component {element:?} \
                         (model {}){}",
                        c.info.model_name,
                        suggestion(&c.info, connector)
                    )),
                }
            }
            if let [from, to] = found.as_slice() {
                use fmi2::model_description::Causality;
                if from.causality != Causality::Output {
                    bad(format!(
                        "{}.{} is not an output",
                        conn.start_element, conn.start_connector
                    ));
                } else if to.causality != Causality::Input {
                    bad(format!(
                        "{}.{} is not an input",
                        conn.end_element, conn.end_connector
                    ));
                } else if from.base_type != to.base_type {
                    bad(format!(
                        "type mismatch: {} → {}",
                        base_type_name(from.base_type),
                        base_type_name(to.base_type)
                    ));
                }
            }
        }
        for c in &self.components {
            for p in &c.bindings {
                let line = desc_line(&c.name);
                match c.info.variable(&p.name) {
                    None => out.push(LoadError::Mismatch {
                        file: file.clone(),
                        line,
                        message: format!(
                            "parameter binding {} = {} ({}): component {:?} (model {}) has no \
                             variable {:?}{}",
                            p.name,
                            p.value,
                            p.origin,
                            c.name,
                            c.info.model_name,
                            p.name,
                            suggestion(&c.info, &p.name)
                        ),
                    }),
                    Some(v) if v.base_type != p.value.base_type() => {
                        out.push(LoadError::Mismatch {
                            file: file.clone(),
                            line,
                            message: format!(
                                "parameter binding {}.{} ({}): the variable is {}, the value is {}",
                                c.name,
                                p.name,
                                p.origin,
                                base_type_name(v.base_type),
                                base_type_name(p.value.base_type())
                            ),
                        })
                    }
                    Some(v) if !v.settable_before_init() => out.push(LoadError::Mismatch {
                        file: file.clone(),
                        line,
                        message: format!(
                            "parameter binding {}.{} ({}): the variable cannot be set (it is \
                             computed by the FMU)",
                            c.name, p.name, p.origin
                        ),
                    }),
                    Some(_) => {}
                }
            }
        }
        out
    }

    /// Resolve and type-check a `--param`: returns (component index, variable name, value).
    pub fn resolve_param(&self, p: &ParamOverride) -> Result<(usize, String, Value), LoadError> {
        let err = |message: String| LoadError::Param {
            given: p.given.clone(),
            message,
        };
        let (i, var) = self.resolve_settable(&p.name).map_err(err)?;
        let v = self.components[i].info.variable(&var).expect("resolved");
        let value = Value::parse(v.base_type, &p.value).map_err(|m| {
            err(format!(
                "{}.{} is {}: {m}",
                self.components[i].name,
                var,
                base_type_name(v.base_type)
            ))
        })?;
        Ok((i, var, value))
    }

    /// Resolve `component.variable` (or just `variable` when the system has one component) to a
    /// variable the master may set before initialization: returns (component index, variable
    /// name), or a message that names the problem (unknown component or variable, with the
    /// closest name; a variable computed by the FMU).
    pub fn resolve_settable(&self, name: &str) -> Result<(usize, String), String> {
        let mut target = None;
        for (i, c) in self.components.iter().enumerate() {
            if let Some(var) = name.strip_prefix(&format!("{}.", c.name))
                && c.info.variable(var).is_some()
            {
                target = Some((i, var.to_owned()));
                break;
            }
        }
        if target.is_none()
            && self.components.len() == 1
            && self.components[0].info.variable(name).is_some()
        {
            target = Some((0, name.to_owned()));
        }
        let Some((i, var)) = target else {
            let names: Vec<&str> = self.components.iter().map(|c| c.name.as_str()).collect();
            return Err(match name.split_once('.') {
                Some((comp, var)) => match self.component(comp) {
                    Some(c) => format!(
                        "component {comp:?} (model {}) has no variable {var:?}{}",
                        c.info.model_name,
                        suggestion(&c.info, var)
                    ),
                    None => format!(
                        "no component {comp:?} (components: {}) and no such variable",
                        names.join(", ")
                    ),
                },
                None => format!(
                    "unknown variable {name:?}: write component.variable (components: {})",
                    names.join(", ")
                ),
            });
        };
        let v = self.components[i].info.variable(&var).expect("found above");
        if !v.settable_before_init() {
            return Err(format!(
                "{}.{} is a {} computed by the FMU and cannot be set",
                self.components[i].name,
                var,
                crate::slave::causality_name(v.causality)
            ));
        }
        Ok((i, var))
    }

    /// The value `component.variable` will have at initialization with `overrides`: the last
    /// override that names it (and parses), else the system file's last binding, else the
    /// FMU's declared start value.
    pub fn effective_value(
        &self,
        overrides: &[ParamOverride],
        component: &str,
        variable: &str,
    ) -> Option<Value> {
        let label = format!("{component}.{variable}");
        for p in overrides.iter().rev() {
            if p.name == label
                && let Ok((_, _, v)) = self.resolve_param(p)
            {
                return Some(v);
            }
        }
        let c = self.component(component)?;
        if let Some(b) = c.bindings.iter().rev().find(|b| b.name == variable) {
            return Some(b.value.clone());
        }
        c.info.variable(variable)?.start.clone()
    }

    /// The experiment: `settings` where given, else the system file's, else the first FMU
    /// `DefaultExperiment` that has the value; stop time defaults to 1 s, the step to 1/500 of
    /// the run.
    pub fn run_settings(&self, settings: &ExperimentSettings) -> Result<RunSettings, LoadError> {
        let defaults = self
            .components
            .iter()
            .filter_map(|c| c.info.default_experiment.as_ref());
        let first = |f: fn(&fmi2::model_description::DefaultExperiment) -> Option<f64>| {
            defaults.clone().find_map(f)
        };
        let start = settings
            .start
            .or(self.system_experiment.start)
            .or_else(|| first(|d| d.start_time))
            .unwrap_or(0.0);
        let stop = settings
            .stop
            .or(self.system_experiment.stop)
            .or_else(|| first(|d| d.stop_time))
            .unwrap_or(DEFAULT_STOP_TIME.max(start + DEFAULT_STOP_TIME));
        let step = settings
            .step
            .or(self.system_experiment.step)
            .or_else(|| first(|d| d.step_size))
            .unwrap_or((stop - start) / DEFAULT_STEPS);
        let tolerance = first(|d| d.tolerance);
        let e = RunSettings {
            start,
            stop,
            step,
            tolerance,
        };
        e.grid().map_err(|m| LoadError::Experiment(m.to_string()))?;
        Ok(e)
    }

    /// Instantiate every component and build the master: bindings first, then `overrides`
    /// (later ones win), then the connections. With `debug_logging` the FMUs log everything.
    pub fn build(
        &self,
        algorithm: Algorithm,
        overrides: &[ParamOverride],
        debug_logging: bool,
    ) -> Result<Master, LoadError> {
        let resolved = overrides
            .iter()
            .map(|p| self.resolve_param(p))
            .collect::<Result<Vec<_>, _>>()?;
        let mut b = SystemBuilder::new();
        for c in &self.components {
            let slave = FmuSlave::new(&c.fmu, &c.name, debug_logging).map_err(|source| {
                LoadError::Import {
                    component: c.name.clone(),
                    path: c.fmu.source().to_owned(),
                    source: Box::new(source),
                }
            })?;
            b.add_component(c.name.clone(), Box::new(slave))?;
        }
        for c in &self.components {
            for p in &c.bindings {
                b.set_start(&c.name, &p.name, p.value.clone())?;
            }
        }
        for (i, var, value) in resolved {
            b.set_start(&self.components[i].name, &var, value)?;
        }
        for conn in &self.connections {
            b.connect(
                &conn.start_element,
                &conn.start_connector,
                &conn.end_element,
                &conn.end_connector,
            )?;
        }
        Ok(b.build(algorithm)?)
    }
}

/// `" (did you mean \"x\"?)"` for the closest variable name, or empty.
fn suggestion(info: &SlaveDescription, name: &str) -> String {
    let lower = name.to_ascii_lowercase();
    let best = info
        .variables
        .iter()
        .map(|v| (edit_distance(&v.name.to_ascii_lowercase(), &lower), &v.name))
        .min_by_key(|(d, _)| *d);
    match best {
        Some((d, n)) if d <= 2.max(name.len() / 4) => format!(" (did you mean {n:?}?)"),
        _ => String::new(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The output interval as a whole number of steps (≥ 1), or an error if `interval` is not a
/// positive multiple of `step`.
pub fn output_every(interval: Option<f64>, step: f64) -> Result<u64, LoadError> {
    match interval {
        None => Ok(1),
        Some(d) => match whole_steps(d, step) {
            Some(n) if n >= 1 => Ok(n),
            _ => Err(LoadError::Experiment(format!(
                "output interval {d} s must be a positive multiple of the step size {step} s"
            ))),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn param_overrides_split_at_the_first_equals_sign() {
        let p = ParamOverride::parse("controller.network_file=a=b.json").unwrap();
        assert_eq!(p.name, "controller.network_file");
        assert_eq!(p.value, "a=b.json");
        assert!(ParamOverride::parse("no_equals").is_err());
        assert!(ParamOverride::parse("=1").is_err());
    }

    #[test]
    fn output_interval_must_be_a_multiple_of_the_step() {
        assert_eq!(output_every(None, 0.001).unwrap(), 1);
        assert_eq!(output_every(Some(0.01), 0.001).unwrap(), 10);
        assert!(output_every(Some(0.0015), 0.001).is_err());
        assert!(output_every(Some(0.0), 0.001).is_err());
    }

    #[test]
    fn suggestions_find_close_names() {
        assert_eq!(edit_distance("theta", "theta"), 0);
        assert_eq!(edit_distance("thetaa", "theta"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
    }
}
