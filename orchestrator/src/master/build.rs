//! Assembling a system: [`SystemBuilder`] takes components, connections, start values and the
//! list of recorded variables by name, checks them, and [`build`](SystemBuilder::build)s a
//! [`Master`] with every name resolved to a value reference, the connections ordered into stages
//! ([`schedule`](super::schedule)) and every buffer of the loop allocated.

use fmi2::model_description::{BaseType, Causality};

use super::exchange::{Batches, Buffers, Exchange, Recorder, Source, Stage};
use super::run::Master;
use super::schedule::topological_stages;
use super::{Algorithm, Connection, MasterError, VarRef};
use crate::observer::Column;
use crate::slave::{Slave, SlaveDescription, Value, VariableInfo, base_type_name, causality_name};

/// A slave and its name in the system.
pub(super) struct Component {
    pub(super) name: String,
    pub(super) slave: Box<dyn Slave>,
}

/// Whether `value` may be set on `v` (labelled `label`) before initialization: same base type,
/// and a variable the master may set (an input, a parameter, or one with a start value).
pub(super) fn check_start(label: &str, v: &VariableInfo, value: &Value) -> Result<(), MasterError> {
    let bad = |reason: String| MasterError::BadStartValue {
        target: label.to_owned(),
        value: value.to_string(),
        reason,
    };
    if v.base_type != value.base_type() {
        return Err(bad(format!(
            "{label} is {}, the value is {}",
            base_type_name(v.base_type),
            base_type_name(value.base_type())
        )));
    }
    if !v.settable_before_init() {
        return Err(bad(format!(
            "{label} is a {} computed by the FMU; only inputs, parameters and variables with a \
             start value (initial exact or approx) can be set",
            causality_name(v.causality)
        )));
    }
    Ok(())
}

/// Assembles a system: components, connections, start values and recorded variables.
#[derive(Default)]
pub struct SystemBuilder {
    components: Vec<Component>,
    pub(super) connections: Vec<Connection>,
    start_values: Vec<(VarRef, Value)>,
    recorded: Option<Vec<VarRef>>,
}

impl SystemBuilder {
    /// An empty system.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a component named `name`; returns its index.
    pub fn add_component(
        &mut self,
        name: impl Into<String>,
        slave: Box<dyn Slave>,
    ) -> Result<usize, MasterError> {
        let name = name.into();
        if self.components.iter().any(|c| c.name == name) {
            return Err(MasterError::DuplicateComponent(name));
        }
        self.components.push(Component { name, slave });
        Ok(self.components.len() - 1)
    }

    /// The index of the component named `name`.
    pub fn component_index(&self, name: &str) -> Result<usize, MasterError> {
        self.components
            .iter()
            .position(|c| c.name == name)
            .ok_or_else(|| MasterError::UnknownComponent {
                name: name.to_owned(),
                known: self
                    .components
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The model of component `index`.
    pub fn description(&self, index: usize) -> &SlaveDescription {
        self.components[index].slave.description()
    }

    /// Names of the components, in order.
    pub fn component_names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// Resolve `component`.`variable`.
    pub fn resolve(&self, component: &str, variable: &str) -> Result<VarRef, MasterError> {
        let c = self.component_index(component)?;
        let info = self.description(c);
        let v = info
            .index_of(variable)
            .ok_or_else(|| MasterError::UnknownVariable {
                component: component.to_owned(),
                model: info.model_name.clone(),
                variable: variable.to_owned(),
            })?;
        Ok(VarRef {
            component: c,
            variable: v,
        })
    }

    fn var(&self, r: VarRef) -> &VariableInfo {
        &self.description(r.component).variables[r.variable]
    }

    pub(super) fn label(&self, r: VarRef) -> String {
        format!("{}.{}", self.components[r.component].name, self.var(r).name)
    }

    /// Connect output `from_component.from_variable` to input `to_component.to_variable`.
    /// Both must have the same base type (Real, Integer or Boolean); an input takes at most one
    /// connection.
    pub fn connect(
        &mut self,
        from_component: &str,
        from_variable: &str,
        to_component: &str,
        to_variable: &str,
    ) -> Result<(), MasterError> {
        let from = self.resolve(from_component, from_variable)?;
        let to = self.resolve(to_component, to_variable)?;
        let bad = |reason: String| MasterError::BadConnection {
            from: self.label(from),
            to: self.label(to),
            reason,
        };
        let (fv, tv) = (self.var(from), self.var(to));
        if fv.causality != Causality::Output {
            return Err(bad(format!(
                "the source {} is a {}, not an output",
                self.label(from),
                causality_name(fv.causality)
            )));
        }
        if tv.causality != Causality::Input {
            return Err(bad(format!(
                "the target {} is a {}, not an input",
                self.label(to),
                causality_name(tv.causality)
            )));
        }
        if fv.base_type != tv.base_type {
            return Err(bad(format!(
                "type mismatch: {} is {}, {} is {}",
                self.label(from),
                base_type_name(fv.base_type),
                self.label(to),
                base_type_name(tv.base_type)
            )));
        }
        if fv.base_type == BaseType::String {
            return Err(bad("String connections are not supported".into()));
        }
        if from.component == to.component {
            return Err(bad(
                "a component cannot be connected to itself (it would be an algebraic loop \
                 or a hidden delay)"
                    .into(),
            ));
        }
        if let Some(c) = self.connections.iter().find(|c| c.to == to) {
            return Err(bad(format!(
                "the input is already connected to {}",
                self.label(c.from)
            )));
        }
        self.connections.push(Connection { from, to });
        Ok(())
    }

    /// Set `component.variable` to `value` before initialization (a start value or parameter
    /// override; a later call for the same variable replaces an earlier one). The value must have
    /// the variable's base type, and the variable must be settable before initialization (an
    /// input, a parameter, or a variable with `initial` exact/approx).
    pub fn set_start(
        &mut self,
        component: &str,
        variable: &str,
        value: Value,
    ) -> Result<(), MasterError> {
        let r = self.resolve(component, variable)?;
        check_start(&self.label(r), self.var(r), &value)?;
        self.start_values.retain(|(t, _)| *t != r);
        self.start_values.push((r, value));
        Ok(())
    }

    /// Record exactly these variables (`component.variable` pairs), in this order.
    pub fn record(&mut self, variables: &[(&str, &str)]) -> Result<(), MasterError> {
        let mut refs = Vec::with_capacity(variables.len());
        for (c, v) in variables {
            let r = self.resolve(c, v)?;
            if self.var(r).base_type == BaseType::String {
                return Err(MasterError::BadStartValue {
                    target: self.label(r),
                    value: String::new(),
                    reason: "String variables cannot be recorded".into(),
                });
            }
            refs.push(r);
        }
        self.recorded = Some(refs);
        Ok(())
    }

    /// Resolve every name, order the connections and preallocate the buffers.
    ///
    /// Without a [`record`](Self::record) call, every output (Real, Integer, Boolean) of every
    /// component is recorded, components in order, variables in declaration order.
    pub fn build(self, algorithm: Algorithm) -> Result<Master, MasterError> {
        let recorded = match &self.recorded {
            Some(r) => r.clone(),
            None => self.every_output(),
        };
        let all: Vec<usize> = (0..self.connections.len()).collect();
        let order = match topological_stages(&self) {
            Ok(stages) => stages,
            Err(cycle) if algorithm == Algorithm::Jacobi => {
                log::warn!(
                    "algebraic loop {} is broken by the Jacobi algorithm's one-step delay; \
                     initialization propagates it only once",
                    cycle.join(" → ")
                );
                vec![all.clone()]
            }
            Err(cycle) => return Err(MasterError::AlgebraicLoop { cycle }),
        };
        let mut buffers = Buffers::default();
        let mut read = Vec::new();
        let stages: Vec<Stage> = order
            .iter()
            .map(|s| self.stage(s, &mut buffers, &mut read))
            .collect();
        let jacobi = (algorithm == Algorithm::Jacobi).then(|| {
            read.clear();
            self.stage(&all, &mut buffers, &mut read)
        });
        let recorder = self.recorder(&recorded, &read);
        let columns = recorded
            .iter()
            .map(|&r| Column {
                component: self.components[r.component].name.clone(),
                variable: self.var(r).name.clone(),
                base_type: self.var(r).base_type,
            })
            .collect();
        let start_values = self
            .start_values
            .iter()
            .map(|(r, v)| (r.component, self.var(*r).value_reference, v.clone()))
            .collect();
        let connection_labels = self
            .connections
            .iter()
            .map(|c| (self.label(c.from), self.label(c.to)))
            .collect();
        Ok(Master {
            algorithm,
            components: self.components,
            start_values,
            exchange: Exchange {
                stages,
                jacobi,
                buffers,
                recorder,
            },
            columns,
            connection_labels,
            run_start_values: Vec::new(),
            ran: false,
            last_time: 0.0,
            stop: Default::default(),
        })
    }

    /// Every output (Real, Integer, Boolean) of every component: components in order,
    /// variables in declaration order.
    fn every_output(&self) -> Vec<VarRef> {
        let mut refs = Vec::new();
        for (c, comp) in self.components.iter().enumerate() {
            for (v, var) in comp.slave.description().variables.iter().enumerate() {
                if var.causality == Causality::Output && var.base_type != BaseType::String {
                    refs.push(VarRef {
                        component: c,
                        variable: v,
                    });
                }
            }
        }
        refs
    }

    /// The stage of connections `conns`: one get per component and type of the outputs read
    /// (each read once), one set per component and type of the inputs, the copies between.
    /// Appends each output read, with its slot in `buffers`, to `exchanged`.
    fn stage(
        &self,
        conns: &[usize],
        buffers: &mut Buffers,
        exchanged: &mut Vec<(VarRef, usize)>,
    ) -> Stage {
        let (mut gets, mut sets) = (Batches::default(), Batches::default());
        let mut read: Vec<(VarRef, (usize, usize))> = Vec::new();
        let mut pairs = Vec::new();
        for &i in conns {
            let Connection { from, to } = self.connections[i];
            let ty = self.var(from).base_type;
            let got = match read.iter().find(|(r, _)| *r == from) {
                Some(&(_, g)) => g,
                None => {
                    let g = gets.add(from.component, ty, self.var(from).value_reference);
                    read.push((from, g));
                    g
                }
            };
            pairs.push((
                got,
                sets.add(to.component, ty, self.var(to).value_reference),
            ));
        }
        gets.finish(buffers);
        sets.finish(buffers);
        exchanged.extend(read.iter().map(|&(r, g)| (r, gets.slot(g).1)));
        let copies = pairs
            .into_iter()
            .map(|(g, s)| {
                let ((ty, from), (_, to)) = (gets.slot(g), sets.slot(s));
                (ty, from, to)
            })
            .collect();
        Stage { gets, copies, sets }
    }

    /// The recorder of `recorded`: an output the exchange reads (`exchanged`: variable and slot in
    /// the exchange's buffers) is taken from there, the others are read by one get per
    /// component and type; a row in their order.
    ///
    /// An exchanged output is final for the communication point: the stages set every input it
    /// depends on before they read it, and none after (Jacobi records before any set). Reading
    /// it again costs a call into the FMU per component and row: for example for the plant of
    /// the repository's helicopter system 6947 → 6562 instructions a step with every row kept in
    /// memory (callgrind), 6% of the run.
    fn recorder(&self, recorded: &[VarRef], exchanged: &[(VarRef, usize)]) -> Recorder {
        let mut gets = Batches::default();
        let at: Vec<_> = recorded
            .iter()
            .map(|&r| match exchanged.iter().find(|(x, _)| *x == r) {
                Some(&(_, slot)) => Err(slot),
                None => Ok(gets.add(
                    r.component,
                    self.var(r).base_type,
                    self.var(r).value_reference,
                )),
            })
            .collect();
        let mut buffers = Buffers::default();
        gets.finish(&mut buffers);
        let columns = at
            .into_iter()
            .zip(recorded)
            .map(|(a, &r)| match a {
                Ok(a) => {
                    let (ty, i) = gets.slot(a);
                    Source::Recorder(ty, i)
                }
                Err(slot) => Source::Exchange(self.var(r).base_type, slot),
            })
            .collect();
        Recorder {
            columns,
            gets,
            buffers,
            row: vec![0.0; recorded.len()],
        }
    }
}
