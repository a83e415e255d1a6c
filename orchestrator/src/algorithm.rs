//! The fixed-step master algorithm of DESIGN §5.
//!
//! Build a [`Master`] with a [`SystemBuilder`]: add components (any [`Slave`]), connect outputs to
//! inputs by name, set start values and parameter overrides, choose what to record. `build`
//! resolves every name to a value reference, orders the connections by the declared
//! direct-feedthrough dependencies (reporting an algebraic loop with the variables on it) and
//! preallocates every buffer, so [`Master::run`] makes no name lookup and no heap allocation per
//! step.
//!
//! One run:
//! 1. `fmi2SetupExperiment` on every slave; start values and overrides set (Instantiated state).
//! 2. `fmi2EnterInitializationMode`; connected values propagated in topological order;
//!    `fmi2ExitInitializationMode`.
//! 3. For k = 0 … N−1 with t_k = t_start + k·h (an integer step count, never accumulated):
//!    - Gauss–Seidel: propagate the connections stage by stage in dependency order (e.g. plant
//!      outputs → controller inputs, then controller outputs → plant inputs), record row k, then
//!      `fmi2DoStep(t_k, h)` on every slave;
//!    - Jacobi: read every connected output, record row k, set every input, step every slave.
//! 4. At t_N = t_end: propagate once more (no step) and record the final row.
//!
//! `build` also compiles the exchanges into flat lists of operations (gets, copies, sets, the
//! record point), one for initialization and one each for a communication point with and without
//! a recorded row, so the loop runs through a list instead of walking stages and batches. The
//! loop reaches the slaves through the crate's `ports`: straight to the FMUs' C functions
//! ([`fmi2::import::StepCalls`]) when every component is an FMU, through the [`Slave`] trait
//! otherwise; both run the same lists.
//!
//! A failing call stops the run with a [`MasterError::Slave`] naming the component, the FMI
//! function, the time, the status and the FMU's last log lines; observers are finished first, so
//! rows written before the failure are kept.

use std::collections::HashMap;
use std::fmt;
use std::time::{Duration, Instant};

use fmi2::model_description::{BaseType, Causality};

use crate::observer::{Column, Grid, Observer};
use crate::ports::{Buffers, DirectPorts, Ports, TraitPorts};
use crate::slave::{
    ModelInfo, Slave, SlaveError, Value, VariableInfo, base_type_name, causality_name,
};

/// Order in which the master exchanges values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Algorithm {
    /// Outputs are read and inputs set stage by stage in dependency order, so a slave with
    /// direct feedthrough sees its inputs at t_k before its outputs at t_k are read (default).
    #[default]
    GaussSeidel,
    /// All connected outputs are read before any input is set: every slave sees the others'
    /// outputs of the previous communication point.
    Jacobi,
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Algorithm::GaussSeidel => "gauss-seidel",
            Algorithm::Jacobi => "jacobi",
        })
    }
}

/// The experiment: start time, stop time, communication step size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    /// t_start (s).
    pub start: f64,
    /// t_end (s); `stop − start` must be a whole number of steps.
    pub stop: f64,
    /// h (s), > 0.
    pub step: f64,
    /// Relative tolerance passed to `fmi2SetupExperiment`, if any.
    pub tolerance: Option<f64>,
}

/// Relative tolerance when deciding whether a duration is a whole number of steps.
const GRID_TOLERANCE: f64 = 1e-6;

/// How many whole steps of `step` fit in `duration`, if it is (within 1e-6 of a step) a whole
/// number of them.
pub fn whole_steps(duration: f64, step: f64) -> Option<u64> {
    if !(step > 0.0 && step.is_finite() && duration.is_finite() && duration >= 0.0) {
        return None;
    }
    let n = (duration / step).round();
    ((duration / step - n).abs() <= GRID_TOLERANCE && n <= u64::MAX as f64).then_some(n as u64)
}

impl Experiment {
    /// The communication grid, or an error if the times are not finite, the step is not
    /// positive, or `stop − start` is not a whole number of steps.
    pub fn grid(&self) -> Result<Grid, MasterError> {
        let bad = |m: String| Err(MasterError::Experiment(m));
        if !(self.start.is_finite() && self.stop.is_finite()) {
            return bad(format!(
                "start time {} and stop time {} must be finite",
                self.start, self.stop
            ));
        }
        if !(self.step > 0.0 && self.step.is_finite()) {
            return bad(format!(
                "step size {} must be positive and finite",
                self.step
            ));
        }
        if self.stop < self.start {
            return bad(format!(
                "stop time {} is before start time {}",
                self.stop, self.start
            ));
        }
        match whole_steps(self.stop - self.start, self.step) {
            Some(steps) => Ok(Grid {
                start: self.start,
                step: self.step,
                steps,
            }),
            None => bad(format!(
                "stop time − start time = {} is not a whole number of steps of {} s",
                self.stop - self.start,
                self.step
            )),
        }
    }
}

/// Why a system could not be built or a run failed.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// Two components with one name.
    #[error("duplicate component name {0:?}")]
    DuplicateComponent(String),
    /// A name that is not a component of the system.
    #[error("unknown component {name:?} (components: {known})")]
    UnknownComponent {
        /// The name given.
        name: String,
        /// The components there are, comma-separated.
        known: String,
    },
    /// A name that is not a variable of the component.
    #[error("component {component:?} ({model}) has no variable {variable:?}")]
    UnknownVariable {
        /// Component.
        component: String,
        /// Its model name.
        model: String,
        /// The name given.
        variable: String,
    },
    /// A connection that cannot be made (types, causalities, an input connected twice).
    #[error("connection {from} → {to}: {reason}")]
    BadConnection {
        /// `component.variable` of the source.
        from: String,
        /// `component.variable` of the target.
        to: String,
        /// What is wrong.
        reason: String,
    },
    /// A start value or override that cannot be applied.
    #[error("cannot set {target} = {value}: {reason}")]
    BadStartValue {
        /// `component.variable`.
        target: String,
        /// The value.
        value: String,
        /// Why.
        reason: String,
    },
    /// A cycle of connections through direct feedthrough (Gauss–Seidel cannot order it).
    #[error(
        "algebraic loop: {} (each output depends directly on the input before it; break the \
         loop, or use the Jacobi algorithm, which delays every connection by one step)",
        cycle.join(" → ")
    )]
    AlgebraicLoop {
        /// The variables around the loop, `component.variable`, starting and ending at the same
        /// output.
        cycle: Vec<String>,
    },
    /// Bad experiment settings.
    #[error("experiment: {0}")]
    Experiment(String),
    /// A slave call failed during the run.
    #[error("component {component:?}: {error} (at t = {time:?} s)")]
    Slave {
        /// Component name.
        component: String,
        /// Simulation time of the failure.
        time: f64,
        /// The failed call.
        error: SlaveError,
    },
    /// An observer could not write.
    #[error("writing results: {0}")]
    Observer(#[from] std::io::Error),
    /// [`Master::run`] was called again without [`Master::reset`] in between.
    #[error("this system has already run: reset it (fmi2Reset) before running it again")]
    AlreadyRun,
}

/// A variable of a component, resolved to indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarRef {
    /// Index of the component in the system.
    pub component: usize,
    /// Index of the variable in the component's [`ModelInfo::variables`].
    pub variable: usize,
}

/// A connection from an output to an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Connection {
    /// The output.
    pub from: VarRef,
    /// The input.
    pub to: VarRef,
}

struct Component {
    name: String,
    slave: Box<dyn Slave>,
}

impl AsMut<dyn Slave + 'static> for Component {
    fn as_mut(&mut self) -> &mut (dyn Slave + 'static) {
        self.slave.as_mut()
    }
}

/// Whether `value` may be set on `v` (labelled `label`) before initialization: same base type,
/// and a variable the master may set (an input, a parameter, or one with a start value).
fn check_start(label: &str, v: &VariableInfo, value: &Value) -> Result<(), MasterError> {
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
    connections: Vec<Connection>,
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
    pub fn model_info(&self, index: usize) -> &ModelInfo {
        self.components[index].slave.model_info()
    }

    /// Names of the components, in order.
    pub fn component_names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// Resolve `component`.`variable`.
    pub fn resolve(&self, component: &str, variable: &str) -> Result<VarRef, MasterError> {
        let c = self.component_index(component)?;
        let info = self.model_info(c);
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
        &self.model_info(r.component).variables[r.variable]
    }

    fn label(&self, r: VarRef) -> String {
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
            None => self
                .components
                .iter()
                .enumerate()
                .flat_map(|(c, comp)| {
                    comp.slave
                        .model_info()
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| {
                            v.causality == Causality::Output && v.base_type != BaseType::String
                        })
                        .map(move |(v, _)| VarRef {
                            component: c,
                            variable: v,
                        })
                })
                .collect(),
        };
        let order = match topological_stages(&self) {
            Ok(stages) => Order::Staged(stages),
            Err(cycle) => match algorithm {
                Algorithm::GaussSeidel => return Err(MasterError::AlgebraicLoop { cycle }),
                Algorithm::Jacobi => {
                    log::warn!(
                        "algebraic loop {} is broken by the Jacobi algorithm's one-step delay; \
                         initialization propagates it only once",
                        cycle.join(" → ")
                    );
                    Order::Cyclic
                }
            },
        };
        let mut buffers = Buffers::default();
        let all: Vec<usize> = (0..self.connections.len()).collect();
        let mut init_stages: Vec<Stage> = match &order {
            Order::Staged(stages) => stages
                .iter()
                .map(|s| Stage::new(&self, s, &mut buffers))
                .collect(),
            Order::Cyclic => vec![Stage::new(&self, &all, &mut buffers)],
        };
        let mut step_stages = match algorithm {
            Algorithm::GaussSeidel => None,
            Algorithm::Jacobi => Some(Stage::new(&self, &all, &mut buffers)),
        };
        let jacobi = step_stages.is_some();
        let mut exchange_stages: Vec<&mut Stage> = match &mut step_stages {
            Some(j) => vec![j],
            None => init_stages.iter_mut().collect(),
        };
        let record = RecordPlan::new(&self, &recorded, &mut exchange_stages, jacobi, &mut buffers);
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
        let programs = Programs::compile(&init_stages, step_stages.as_ref());
        Ok(Master {
            algorithm,
            components: self.components,
            start_values,
            stage_count: init_stages.len(),
            programs,
            record,
            columns,
            buffers,
            connection_labels,
            run_start_values: Vec::new(),
            ran: false,
            last_time: 0.0,
        })
    }
}

enum Order {
    Staged(Vec<Vec<usize>>),
    Cyclic,
}

/// Group the connections into stages: a connection's source output depends (by direct
/// feedthrough) only on inputs set by connections of earlier stages. Returns the variables of a
/// cycle if there is one.
fn topological_stages(sys: &SystemBuilder) -> Result<Vec<Vec<usize>>, Vec<String>> {
    let conns = &sys.connections;
    // The connection feeding each input.
    let feeding: HashMap<VarRef, usize> =
        conns.iter().enumerate().map(|(i, c)| (c.to, i)).collect();
    // deps[i]: connections whose targets the source of connection i depends on.
    let deps: Vec<Vec<usize>> = conns
        .iter()
        .map(|c| {
            sys.model_info(c.from.component)
                .feedthrough_inputs(c.from.variable)
                .into_iter()
                .filter_map(|input| {
                    feeding
                        .get(&VarRef {
                            component: c.from.component,
                            variable: input,
                        })
                        .copied()
                })
                .collect()
        })
        .collect();
    // Depth-first search for the level of each connection, with cycle detection.
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done(usize),
    }
    let mut mark = vec![Mark::New; conns.len()];
    fn visit(
        i: usize,
        deps: &[Vec<usize>],
        mark: &mut [Mark],
        path: &mut Vec<usize>,
    ) -> Result<usize, Vec<usize>> {
        match mark[i] {
            Mark::Done(l) => return Ok(l),
            Mark::Open => {
                let at = path.iter().position(|&p| p == i).unwrap_or(0);
                return Err(path[at..].to_vec());
            }
            Mark::New => {}
        }
        mark[i] = Mark::Open;
        path.push(i);
        let mut level = 0;
        for &d in &deps[i] {
            level = level.max(visit(d, deps, mark, path)? + 1);
        }
        path.pop();
        mark[i] = Mark::Done(level);
        Ok(level)
    }
    let mut stages: Vec<Vec<usize>> = Vec::new();
    for i in 0..conns.len() {
        let mut path = Vec::new();
        match visit(i, &deps, &mut mark, &mut path) {
            Ok(l) => {
                if stages.len() <= l {
                    stages.resize(l + 1, Vec::new());
                }
            }
            Err(cycle) => {
                // cycle = [c_a, c_b, …] where c_a depends on c_b, …: walk it in the direction
                // of the data flow: … → c_b.from → c_b.to ⇒ c_a.from → c_a.to ⇒ …
                let mut names: Vec<String> = Vec::new();
                for &c in cycle.iter().rev() {
                    names.push(sys.label(conns[c].from));
                    names.push(sys.label(conns[c].to));
                }
                if let Some(first) = names.first().cloned() {
                    names.push(first);
                }
                return Err(names);
            }
        }
    }
    for (i, m) in mark.iter().enumerate() {
        if let Mark::Done(l) = m {
            stages[*l].push(i);
        }
    }
    Ok(stages)
}

/// One batched get (or set) of a component: value references and a slice of a typed buffer.
struct Batch {
    component: usize,
    ty: BaseType,
    vrs: Vec<u32>,
    offset: usize,
    /// For a get: the same get extended by recorded outputs of the component, used at the
    /// communication points where a row is recorded (one FMI call instead of two).
    wide: Option<WideGet>,
}

impl Batch {
    /// Append `vr` to the batch of `(component, ty)` in `batches`, made at the end if there is
    /// none yet (first-seen order); returns (batch, position in it).
    fn append(batches: &mut Vec<Batch>, component: usize, ty: BaseType, vr: u32) -> (usize, usize) {
        let b = match batches
            .iter()
            .position(|b| b.component == component && b.ty == ty)
        {
            Some(b) => b,
            None => {
                batches.push(Batch {
                    component,
                    ty,
                    vrs: Vec::new(),
                    offset: 0,
                    wide: None,
                });
                batches.len() - 1
            }
        };
        batches[b].vrs.push(vr);
        (b, batches[b].vrs.len() - 1)
    }
}

/// A get batch's value references followed by recorded-only outputs, read into their own
/// region of the exchange buffers. The batch's own values are normally moved to the start of
/// that region ([`Stage::relocate`]); where they could not be, the first `vrs.len()` values
/// are copied to the batch's usual region after the get.
struct WideGet {
    vrs: Vec<u32>,
    offset: usize,
}

/// Connections exchanged together: every get, then every set.
struct Stage {
    gets: Vec<Batch>,
    sets: Vec<Batch>,
    /// (source index, target index) into the typed buffers, per type.
    copies: Vec<(BaseType, usize, usize)>,
    /// Each output read by this stage: its type and index into the typed buffers.
    sources: Vec<(VarRef, BaseType, usize)>,
    /// The inputs this stage sets.
    targets: Vec<VarRef>,
}

impl Stage {
    fn new(sys: &SystemBuilder, conns: &[usize], buffers: &mut Buffers) -> Stage {
        let mut gets: Vec<Batch> = Vec::new();
        let mut sets: Vec<Batch> = Vec::new();
        let mut copies: Vec<(BaseType, usize, usize)> = Vec::new();
        // Group by (component, type), keeping first-seen order.
        let mut get_slot: HashMap<VarRef, (usize, usize)> = HashMap::new();
        let group = |batches: &mut Vec<Batch>, r: VarRef, ty: BaseType| -> (usize, usize) {
            let vr = sys.var(r).value_reference;
            Batch::append(batches, r.component, ty, vr)
        };
        let mut get_pos = Vec::new();
        let mut set_pos = Vec::new();
        for &i in conns {
            let c = sys.connections[i];
            let ty = sys.var(c.from).base_type;
            let g = match get_slot.get(&c.from) {
                Some(&g) => g,
                None => {
                    let g = group(&mut gets, c.from, ty);
                    get_slot.insert(c.from, g);
                    g
                }
            };
            let s = group(&mut sets, c.to, ty);
            get_pos.push(g);
            set_pos.push((s, ty));
        }
        for b in gets.iter_mut().chain(sets.iter_mut()) {
            b.offset = buffers.alloc(b.ty, b.vrs.len());
        }
        for (&(gb, gi), &((sb, si), ty)) in get_pos.iter().zip(&set_pos) {
            copies.push((ty, gets[gb].offset + gi, sets[sb].offset + si));
        }
        // A set batch whose values are a run of read values in the same order (a component's
        // outputs wired to another's inputs one to one, the usual case) reads them where the
        // get left them: no copies for it.
        for b in &mut sets {
            let n = b.vrs.len();
            let mine = |&&(ty, _, to): &&(BaseType, usize, usize)| {
                ty == b.ty && (b.offset..b.offset + n).contains(&to)
            };
            let feeding: Vec<&(BaseType, usize, usize)> = copies.iter().filter(mine).collect();
            let Some(&&(_, first, _)) = feeding.iter().find(|c| c.2 == b.offset) else {
                continue;
            };
            let in_order = feeding.len() == n
                && feeding
                    .iter()
                    .all(|&&(_, from, to)| from.checked_sub(first) == Some(to - b.offset));
            if in_order {
                let (ty, lo, hi) = (b.ty, b.offset, b.offset + n);
                copies.retain(|&(t, _, to)| !(t == ty && (lo..hi).contains(&to)));
                b.offset = first;
            }
        }
        let mut sources: Vec<(VarRef, BaseType, usize)> = get_slot
            .iter()
            .map(|(&r, &(b, i))| (r, gets[b].ty, gets[b].offset + i))
            .collect();
        sources.sort_by_key(|&(_, _, i)| i);
        let targets = conns.iter().map(|&i| sys.connections[i].to).collect();
        Stage {
            gets,
            sets,
            copies,
            sources,
            targets,
        }
    }

    /// Move the values of get batch `b` to offset `to` (the start of its wide get, see
    /// [`WideGet`]): the extended get then fills them itself, and no copy of them is needed
    /// when a row is recorded. Every index of the stage into the old region follows: the
    /// batch's offset, the copies' sources, the sources read by the record plan, and a set
    /// batch that reads its values where the get leaves them. Returns the old offset, or `None`
    /// (nothing moved) when a set batch reads a run only partly in the region.
    fn relocate(&mut self, b: usize, to: usize) -> Option<usize> {
        let (ty, from, n) = (self.gets[b].ty, self.gets[b].offset, self.gets[b].vrs.len());
        let inside = |i: usize| (from..from + n).contains(&i);
        let straddles = self.sets.iter().any(|s| {
            let (lo, hi) = (s.offset, s.offset + s.vrs.len());
            s.ty == ty && lo < from + n && from < hi && !(from <= lo && hi <= from + n)
        });
        if straddles {
            return None;
        }
        let moved = |i: usize| if inside(i) { i - from + to } else { i };
        self.gets[b].offset = to;
        for s in self.sets.iter_mut().filter(|s| s.ty == ty) {
            s.offset = moved(s.offset);
        }
        for c in self.copies.iter_mut().filter(|c| c.0 == ty) {
            c.1 = moved(c.1);
        }
        for src in self.sources.iter_mut().filter(|src| src.1 == ty) {
            src.2 = moved(src.2);
        }
        Some(from)
    }
}

/// Where a recorded value comes from.
#[derive(Clone, Copy)]
enum Source {
    /// The record plan's own get: type and index into its buffers.
    Own(BaseType, usize),
    /// A value the connections' exchange read at this communication point and that nothing set
    /// since can have changed: type and index into the master's exchange buffers.
    Exchanged(BaseType, usize),
}

/// Which variables to record and where each goes in the row.
struct RecordPlan {
    batches: Vec<Batch>,
    buffers: Buffers,
    /// Per column: where its value is.
    columns: Vec<Source>,
    /// When every column is a Real the exchange read: the columns as runs of consecutive
    /// indices into the exchange buffers' Reals, `(first, length)`, in row order.
    exchanged_real_runs: Option<Vec<(usize, usize)>>,
    row: Vec<f64>,
}

/// `indices` as runs of consecutive values, `(first, length)`, in order.
fn runs(indices: &[usize]) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &i in indices {
        match runs.last_mut() {
            Some((first, n)) if *first + *n == i => *n += 1,
            _ => runs.push((i, 1)),
        }
    }
    runs
}

/// Where the exchange of `stages` (in order; all gets of a stage before its sets) leaves the
/// value of output `r` valid at record time, if it reads it: not when a set after the read (in
/// that stage or a later one) goes to an input of the same component that `r` depends on
/// directly. With `jacobi` the row is recorded between the gets and the sets.
fn exchanged(sys: &SystemBuilder, stages: &[&Stage], jacobi: bool, r: VarRef) -> Option<Source> {
    for (s, stage) in stages.iter().enumerate() {
        let Some(&(_, ty, i)) = stage.sources.iter().find(|(v, _, _)| *v == r) else {
            continue;
        };
        if jacobi {
            return Some(Source::Exchanged(ty, i));
        }
        let deps = sys.model_info(r.component).feedthrough_inputs(r.variable);
        let changed = stages[s..].iter().any(|st| {
            st.targets
                .iter()
                .any(|t| t.component == r.component && deps.contains(&t.variable))
        });
        return (!changed).then_some(Source::Exchanged(ty, i));
    }
    None
}

/// The exchange get batch, `(stage, batch)`, that can also read a recorded output of
/// component `c` and type `ty`: one whose values are still valid at record time. Gauss–Seidel:
/// no set to any input of `c` in that stage (sets follow the gets) or a later one (conservative:
/// feedthrough or not). Jacobi: any (the row is recorded between the gets and the sets).
fn piggyback_batch(
    stages: &[&Stage],
    jacobi: bool,
    c: usize,
    ty: BaseType,
) -> Option<(usize, usize)> {
    stages.iter().enumerate().find_map(|(s, stage)| {
        let b = stage
            .gets
            .iter()
            .position(|b| b.component == c && b.ty == ty)?;
        let set_later = !jacobi
            && stages[s..]
                .iter()
                .any(|st| st.targets.iter().any(|t| t.component == c));
        (!set_later).then_some((s, b))
    })
}

/// Where the plan takes one recorded value from, before the buffers are laid out.
enum Slot {
    /// Read by the exchange anyway.
    Exchanged(Source),
    /// Appended to the exchange get `extensions[e]`, at position `j` of its extra values.
    Piggyback(usize, usize),
    /// The plan's own get: batch and position.
    Own(usize, usize),
}

impl RecordPlan {
    /// Plan the gets of `recorded`, reusing the values the exchange already read (see
    /// [`exchanged`]) so that no variable is read twice per communication point, and
    /// appending the others to an exchange get of the same component where their values are
    /// valid at record time (see [`piggyback_batch`]), so that recording a row costs no FMI
    /// call of its own. The extended gets are laid out at the end of `buffers`.
    fn new(
        sys: &SystemBuilder,
        recorded: &[VarRef],
        stages: &mut [&mut Stage],
        jacobi: bool,
        buffers: &mut Buffers,
    ) -> RecordPlan {
        let mut batches: Vec<Batch> = Vec::new();
        // (stage, batch, extra value references) of each extended exchange get.
        let mut extensions: Vec<(usize, usize, Vec<u32>)> = Vec::new();
        let mut at = Vec::new();
        {
            let view: Vec<&Stage> = stages.iter().map(|s| &**s).collect();
            for &r in recorded {
                if let Some(src) = exchanged(sys, &view, jacobi, r) {
                    at.push(Slot::Exchanged(src));
                    continue;
                }
                let ty = sys.var(r).base_type;
                let vr = sys.var(r).value_reference;
                if let Some((st, b)) = piggyback_batch(&view, jacobi, r.component, ty) {
                    let e = match extensions.iter().position(|x| (x.0, x.1) == (st, b)) {
                        Some(e) => e,
                        None => {
                            extensions.push((st, b, Vec::new()));
                            extensions.len() - 1
                        }
                    };
                    extensions[e].2.push(vr);
                    at.push(Slot::Piggyback(e, extensions[e].2.len() - 1));
                    continue;
                }
                let (b, i) = Batch::append(&mut batches, r.component, ty, vr);
                at.push(Slot::Own(b, i));
            }
        }
        // Lay out the extended gets, moving each batch's own values to the start of its wide
        // region: (type, offset of the first extra value) per extension, and the moves made
        // (type, old offset, length, new offset), which the columns read from the exchange
        // follow too.
        let mut moves = Vec::new();
        let extra_at: Vec<(BaseType, usize)> = extensions
            .into_iter()
            .map(|(st, b, extra)| {
                let stage = &mut *stages[st];
                let (ty, n) = (stage.gets[b].ty, stage.gets[b].vrs.len());
                let vrs: Vec<u32> = stage.gets[b].vrs.iter().chain(&extra).copied().collect();
                let offset = buffers.alloc(ty, vrs.len());
                stage.gets[b].wide = Some(WideGet { vrs, offset });
                if let Some(old) = stage.relocate(b, offset) {
                    moves.push((ty, old, n, offset));
                }
                (ty, offset + n)
            })
            .collect();
        for a in &mut at {
            if let Slot::Exchanged(Source::Exchanged(ty, i)) = a
                && let Some(&(_, old, _, new)) = moves
                    .iter()
                    .find(|&&(t, old, n, _)| t == *ty && (old..old + n).contains(i))
            {
                *i = *i - old + new;
            }
        }
        let mut own = Buffers::default();
        for b in &mut batches {
            b.offset = own.alloc(b.ty, b.vrs.len());
        }
        let columns: Vec<Source> = at
            .iter()
            .map(|a| match *a {
                Slot::Own(b, i) => Source::Own(batches[b].ty, batches[b].offset + i),
                Slot::Piggyback(e, j) => Source::Exchanged(extra_at[e].0, extra_at[e].1 + j),
                Slot::Exchanged(src) => src,
            })
            .collect();
        let exchanged_real_runs = columns
            .iter()
            .map(|c| match *c {
                Source::Exchanged(BaseType::Real, i) => Some(i),
                _ => None,
            })
            .collect::<Option<Vec<usize>>>()
            .map(|at| runs(&at));
        RecordPlan {
            batches,
            buffers: own,
            columns,
            exchanged_real_runs,
            row: vec![0.0; recorded.len()],
        }
    }

    /// Fill the row from the plan's own buffers and the exchange buffers, any type.
    fn assemble_row(&mut self, exchanged: &Buffers) {
        for (slot, &src) in self.row.iter_mut().zip(&self.columns) {
            let (b, ty, i) = match src {
                Source::Own(ty, i) => (&self.buffers, ty, i),
                Source::Exchanged(ty, i) => (exchanged, ty, i),
            };
            *slot = match ty {
                BaseType::Real => b.real[i],
                BaseType::Integer => b.integer[i] as f64,
                BaseType::Boolean => f64::from(u8::from(b.boolean[i])),
                BaseType::String => f64::NAN,
            };
        }
    }
}

/// What a finished run reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Communication steps taken (N).
    pub steps: u64,
    /// The grid.
    pub grid: Grid,
    /// Wall time of initialization, stepping and finishing the observers.
    pub wall_time: Duration,
    /// Wall time of the stepping loop alone: the N communication steps (exchange, record,
    /// `fmi2DoStep`) and the final exchange at t_end; initialization not included.
    pub loop_time: Duration,
    /// Wall time of finishing the observers after `fmi2Terminate`: flushing, and for an
    /// observer that works on its own thread (a background CSV writer), waiting for the rows
    /// it had not yet written when the loop ended. `loop_time + finish_time` is how long the
    /// results took to be complete after initialization.
    pub finish_time: Duration,
}

/// A built system, ready to run.
///
/// A master runs once; [`reset`](Self::reset) (`fmi2Reset` on every slave) makes it ready for
/// another run with the same instances, e.g. the next scenario of a sweep. Start values given
/// with [`set_start`](Self::set_start) apply to the next run only.
pub struct Master {
    algorithm: Algorithm,
    components: Vec<Component>,
    start_values: Vec<(usize, u32, Value)>,
    /// Number of Gauss–Seidel stages.
    stage_count: usize,
    /// The exchanges of initialization and of every communication point, as op lists.
    programs: Programs,
    record: RecordPlan,
    columns: Vec<Column>,
    buffers: Buffers,
    connection_labels: Vec<(String, String)>,
    /// Start values for the next run only, applied after `start_values`.
    run_start_values: Vec<(usize, u32, Value)>,
    /// Whether the slaves have been initialized since they were built or reset.
    ran: bool,
    /// The time the slaves were last at (for an error of `reset`).
    last_time: f64,
}

impl fmt::Debug for Master {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Master")
            .field("algorithm", &self.algorithm)
            .field(
                "components",
                &self.components.iter().map(|c| &c.name).collect::<Vec<_>>(),
            )
            .field("connections", &self.connection_labels)
            .field("columns", &self.columns)
            .finish()
    }
}

/// A failed call of component `c` at time `t`.
fn fail(
    components: &[Component],
    c: usize,
    time: f64,
) -> impl FnOnce(SlaveError) -> MasterError + '_ {
    move |error| MasterError::Slave {
        component: components[c].name.clone(),
        time,
        error,
    }
}

/// Why the stepping loop stopped early: a call of a component failed (with the small error of
/// its [`Ports`], made into a [`MasterError::Slave`] once the loop has let go of the
/// components), or an observer failed.
enum Stop<E> {
    Call {
        component: usize,
        time: f64,
        error: E,
    },
    Master(MasterError),
}

impl<E> From<MasterError> for Stop<E> {
    fn from(e: MasterError) -> Self {
        Stop::Master(e)
    }
}

impl<E> From<std::io::Error> for Stop<E> {
    fn from(e: std::io::Error) -> Self {
        Stop::Master(e.into())
    }
}

/// `map_err` for a call of component `c` at `time`.
fn stop<E>(component: usize, time: f64) -> impl FnOnce(E) -> Stop<E> {
    move |error| Stop::Call {
        component,
        time,
        error,
    }
}

/// One step of an exchange, resolved to indices at build time.
#[derive(Debug, Clone)]
enum Op {
    /// `fmi2Get*` of `vrs` into the buffers at `offset`.
    Get {
        component: usize,
        ty: BaseType,
        vrs: Box<[u32]>,
        offset: usize,
    },
    /// `fmi2Set*` of `vrs` from the buffers at `offset`.
    Set {
        component: usize,
        ty: BaseType,
        vrs: Box<[u32]>,
        offset: usize,
    },
    /// One value from an output's slot to an input's slot.
    Copy {
        ty: BaseType,
        from: usize,
        to: usize,
    },
    /// `n` values from a wide get's region to the batch's usual region.
    CopyRun {
        ty: BaseType,
        from: usize,
        n: usize,
        to: usize,
    },
    /// Record the row (the observers that want this communication point).
    Record,
}

/// An exchange as a flat list of [`Op`]s: the stages' batches, copies and the record point in
/// the order the algorithm makes them. The loop runs through it without looking at stages,
/// batches or options.
#[derive(Debug, Default)]
struct Program {
    ops: Vec<Op>,
}

impl Program {
    /// The gets of `stage` (with `recording`, the extended ones that also read the recorded
    /// outputs) and the copies from outputs to inputs.
    fn gets(&mut self, stage: &Stage, recording: bool) {
        for b in &stage.gets {
            match &b.wide {
                Some(w) if recording => {
                    self.ops.push(Op::Get {
                        component: b.component,
                        ty: b.ty,
                        vrs: w.vrs.clone().into(),
                        offset: w.offset,
                    });
                    if w.offset != b.offset {
                        // Not relocated (see `Stage::relocate`).
                        self.ops.push(Op::CopyRun {
                            ty: b.ty,
                            from: w.offset,
                            n: b.vrs.len(),
                            to: b.offset,
                        });
                    }
                }
                _ => self.ops.push(Op::Get {
                    component: b.component,
                    ty: b.ty,
                    vrs: b.vrs.clone().into(),
                    offset: b.offset,
                }),
            }
        }
        for &(ty, from, to) in &stage.copies {
            self.ops.push(Op::Copy { ty, from, to });
        }
    }

    /// The sets of `stage`.
    fn sets(&mut self, stage: &Stage) {
        for b in &stage.sets {
            self.ops.push(Op::Set {
                component: b.component,
                ty: b.ty,
                vrs: b.vrs.clone().into(),
                offset: b.offset,
            });
        }
    }

    /// Gauss–Seidel: every stage's gets then sets, in order; then the row if `recording`.
    fn staged(stages: &[Stage], recording: bool) -> Program {
        let mut p = Program::default();
        for stage in stages {
            p.gets(stage, recording);
            p.sets(stage);
        }
        if recording {
            p.ops.push(Op::Record);
        }
        p
    }

    /// Jacobi: every get, the row if `recording`, then every set.
    fn jacobi(stage: &Stage, recording: bool) -> Program {
        let mut p = Program::default();
        p.gets(stage, recording);
        if recording {
            p.ops.push(Op::Record);
        }
        p.sets(stage);
        p
    }
}

/// The master's exchanges: at initialization, and at a communication point with and without a
/// recorded row.
#[derive(Debug)]
struct Programs {
    init: Program,
    step: Program,
    step_recording: Program,
}

impl Programs {
    /// From the initialization (and Gauss–Seidel) stages and the Jacobi stage, if chosen.
    fn compile(stages: &[Stage], jacobi: Option<&Stage>) -> Programs {
        let (step, step_recording) = match jacobi {
            None => (
                Program::staged(stages, false),
                Program::staged(stages, true),
            ),
            Some(j) => (Program::jacobi(j, false), Program::jacobi(j, true)),
        };
        Programs {
            init: Program::staged(stages, false),
            step,
            step_recording,
        }
    }
}

/// What the stepping loop works on: the master's plan, borrowed apart from its components
/// (which the [`Ports`] hold).
struct Plan<'a> {
    programs: &'a Programs,
    record: &'a mut RecordPlan,
    buffers: &'a mut Buffers,
}

impl Plan<'_> {
    /// Run `program` at communication point k (t_k = `time`).
    fn execute<P: Ports>(
        &mut self,
        program: &Program,
        ports: &mut P,
        k: u64,
        time: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), Stop<P::Error>> {
        for op in &program.ops {
            match *op {
                Op::Get {
                    component,
                    ty: BaseType::Real,
                    ref vrs,
                    offset,
                } => {
                    let out = &mut self.buffers.real[offset..offset + vrs.len()];
                    ports
                        .get_real(component, vrs, out)
                        .map_err(stop(component, time))?
                }
                Op::Set {
                    component,
                    ty: BaseType::Real,
                    ref vrs,
                    offset,
                } => {
                    let values = &self.buffers.real[offset..offset + vrs.len()];
                    ports
                        .set_real(component, vrs, values)
                        .map_err(stop(component, time))?
                }
                Op::Get {
                    component,
                    ty,
                    ref vrs,
                    offset,
                } => ports
                    .get(component, ty, vrs, self.buffers, offset)
                    .map_err(stop(component, time))?,
                Op::Set {
                    component,
                    ty,
                    ref vrs,
                    offset,
                } => ports
                    .set(component, ty, vrs, self.buffers, offset)
                    .map_err(stop(component, time))?,
                Op::Copy { ty, from, to } => {
                    let b = &mut *self.buffers;
                    match ty {
                        BaseType::Real => b.real[to] = b.real[from],
                        BaseType::Integer => b.integer[to] = b.integer[from],
                        BaseType::Boolean => b.boolean[to] = b.boolean[from],
                        BaseType::String => {}
                    }
                }
                Op::CopyRun { ty, from, n, to } => self.buffers.copy_within(ty, from, n, to),
                Op::Record => self.record(ports, k, time, observers)?,
            }
        }
        Ok(())
    }

    /// Record row k for the observers that want it.
    fn record<P: Ports>(
        &mut self,
        ports: &mut P,
        k: u64,
        time: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), Stop<P::Error>> {
        let plan = &mut *self.record;
        for b in &plan.batches {
            ports
                .get(b.component, b.ty, &b.vrs, &mut plan.buffers, b.offset)
                .map_err(stop(b.component, time))?;
        }
        let row: &[f64] = match plan.exchanged_real_runs.as_deref() {
            // The common case: every column a Real the exchange read, in one run (the row is
            // a slice of the exchange buffers) or a few (copied run by run).
            Some(&[(first, n)]) => &self.buffers.real[first..first + n],
            Some(runs) => {
                let real = &self.buffers.real;
                let mut at = 0;
                for &(first, n) in runs {
                    plan.row[at..at + n].copy_from_slice(&real[first..first + n]);
                    at += n;
                }
                &plan.row
            }
            None => {
                plan.assemble_row(self.buffers);
                &plan.row
            }
        };
        // A row is recorded only when an observer wants it (see `communicate`): a single
        // observer need not be asked again.
        let only = observers.len() == 1;
        for o in observers.iter_mut() {
            if only || o.wants(k) {
                o.record(k, time, row)?;
            }
        }
        Ok(())
    }

    /// Propagate the connections at t_k and record row k if an observer wants it.
    fn communicate<P: Ports>(
        &mut self,
        ports: &mut P,
        k: u64,
        time: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), Stop<P::Error>> {
        let programs = self.programs;
        let program = if observers.iter().any(|o| o.wants(k)) {
            &programs.step_recording
        } else {
            &programs.step
        };
        self.execute(program, ports, k, time, observers)
    }

    /// The N communication steps and the final exchange at t_end.
    fn step<P: Ports>(
        &mut self,
        ports: &mut P,
        grid: &Grid,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), Stop<P::Error>> {
        let h = grid.step;
        for k in 0..grid.steps {
            let t = grid.time(k);
            self.communicate(ports, k, t, observers)?;
            for c in 0..ports.count() {
                ports.do_step(c, t, h).map_err(stop(c, t))?;
            }
            for o in observers.iter_mut() {
                o.step_done(k);
            }
        }
        self.communicate(ports, grid.steps, grid.end(), observers)
    }
}

impl Master {
    /// The recorded columns, in row order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The algorithm chosen at build time.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// Names of the components, in order.
    pub fn component_names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// The connections as `(from, to)` labels, in declaration order.
    pub fn connections(&self) -> &[(String, String)] {
        &self.connection_labels
    }

    /// Number of Gauss–Seidel stages (connections exchanged together).
    pub fn stage_count(&self) -> usize {
        self.stage_count
    }

    /// The index of the component named `name`.
    pub fn component_index(&self, name: &str) -> Option<usize> {
        self.components.iter().position(|c| c.name == name)
    }

    /// Set `component.variable` to `value` for the next run only, after (and winning over) the
    /// start values given to the [`SystemBuilder`]; a later call for the same variable replaces
    /// an earlier one. Checked like [`SystemBuilder::set_start`]. Cleared by
    /// [`reset`](Self::reset).
    pub fn set_start(
        &mut self,
        component: &str,
        variable: &str,
        value: Value,
    ) -> Result<(), MasterError> {
        let c = self
            .component_index(component)
            .ok_or_else(|| MasterError::UnknownComponent {
                name: component.to_owned(),
                known: self.component_names().join(", "),
            })?;
        let info = self.components[c].slave.model_info();
        let v = info
            .variable(variable)
            .ok_or_else(|| MasterError::UnknownVariable {
                component: component.to_owned(),
                model: info.model_name.clone(),
                variable: variable.to_owned(),
            })?;
        check_start(&format!("{component}.{variable}"), v, &value)?;
        let vr = v.value_reference;
        let ty = v.base_type;
        self.run_start_values
            .retain(|(rc, rvr, rv)| !(*rc == c && *rvr == vr && rv.base_type() == ty));
        self.run_start_values.push((c, vr, value));
        Ok(())
    }

    /// Drop the start values given with [`set_start`](Self::set_start) since the last reset.
    pub fn clear_run_start_values(&mut self) {
        self.run_start_values.clear();
    }

    /// Whether the master has run (initialized its slaves) since it was built or reset.
    pub fn has_run(&self) -> bool {
        self.ran
    }

    /// `fmi2Reset` on every slave: back to the Instantiated state with the FMUs' start values,
    /// ready for another [`run`](Self::run) with the same instances. The start values given
    /// to the builder are applied again by that run; those of [`set_start`](Self::set_start)
    /// are dropped.
    pub fn reset(&mut self) -> Result<(), MasterError> {
        self.run_start_values.clear();
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .reset()
                .map_err(fail(&self.components, c, self.last_time))?;
        }
        self.ran = false;
        Ok(())
    }

    /// Run the experiment, reporting rows to `observers`. On failure the observers are finished
    /// (flushed) before the error is returned.
    pub fn run(
        &mut self,
        experiment: &Experiment,
        observers: &mut [&mut dyn Observer],
    ) -> Result<RunSummary, MasterError> {
        let grid = experiment.grid()?;
        if self.ran {
            return Err(MasterError::AlreadyRun);
        }
        let started = Instant::now();
        for o in observers.iter_mut() {
            o.start(&self.columns, &grid)?;
        }
        self.ran = true;
        self.last_time = grid.start;
        let result = self.run_inner(experiment, &grid, observers);
        let finishing = Instant::now();
        let mut finish_error = None;
        for o in observers.iter_mut() {
            if let Err(e) = o.finish() {
                finish_error.get_or_insert(e);
            }
        }
        let finish_time = finishing.elapsed();
        let loop_time = result?;
        if let Some(e) = finish_error {
            return Err(e.into());
        }
        Ok(RunSummary {
            steps: grid.steps,
            grid,
            wall_time: started.elapsed(),
            loop_time,
            finish_time,
        })
    }

    /// The run after `o.start`: initialization, the stepping loop, `fmi2Terminate`. Returns
    /// the loop's wall time.
    fn run_inner(
        &mut self,
        experiment: &Experiment,
        grid: &Grid,
        observers: &mut [&mut dyn Observer],
    ) -> Result<Duration, MasterError> {
        let t0 = grid.start;
        let stop_time = grid.end();
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .setup_experiment(t0, Some(stop_time), experiment.tolerance)
                .map_err(fail(&self.components, c, t0))?;
        }
        for (c, vr, value) in &self.start_values {
            let replaced = self
                .run_start_values
                .iter()
                .any(|(rc, rvr, rv)| rc == c && rvr == vr && rv.base_type() == value.base_type());
            if replaced {
                continue;
            }
            self.components[*c]
                .slave
                .set_value(*vr, value)
                .map_err(fail(&self.components, *c, t0))?;
        }
        for (c, vr, value) in &self.run_start_values {
            self.components[*c]
                .slave
                .set_value(*vr, value)
                .map_err(fail(&self.components, *c, t0))?;
        }
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .enter_initialization_mode()
                .map_err(fail(&self.components, c, t0))?;
        }
        let mut plan = Plan {
            programs: &self.programs,
            record: &mut self.record,
            buffers: &mut self.buffers,
        };
        plan.execute(
            &self.programs.init,
            &mut TraitPorts(&mut self.components),
            0,
            t0,
            &mut [],
        )
        .map_err(|s| self.stopped(s, |_, e| e))?;
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .exit_initialization_mode()
                .map_err(fail(&self.components, c, t0))?;
        }
        let loop_started = Instant::now();
        let mut plan = Plan {
            programs: &self.programs,
            record: &mut self.record,
            buffers: &mut self.buffers,
        };
        // Straight to the FMUs' C functions when every component is an FMU; through the
        // `Slave` trait otherwise.
        let direct: Option<Vec<_>> = self
            .components
            .iter_mut()
            .map(|c| c.slave.step_calls())
            .collect();
        match direct {
            Some(calls) => {
                let stepped = plan.step(&mut DirectPorts(calls), grid, observers);
                stepped.map_err(|s| self.stopped(s, |c, e| c.slave.step_error(e)))?
            }
            None => {
                let stepped = plan.step(&mut TraitPorts(&mut self.components), grid, observers);
                stepped.map_err(|s| self.stopped(s, |_, e| e))?
            }
        }
        let loop_time = loop_started.elapsed();
        self.last_time = stop_time;
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .terminate()
                .map_err(fail(&self.components, c, stop_time))?;
        }
        Ok(loop_time)
    }

    /// The error of a loop that stopped early; `explain` makes a [`SlaveError`] of a call's
    /// error (the [`Ports`]' own kind).
    #[cold]
    fn stopped<E>(
        &self,
        stop: Stop<E>,
        explain: impl FnOnce(&Component, E) -> SlaveError,
    ) -> MasterError {
        match stop {
            Stop::Call {
                component,
                time,
                error,
            } => MasterError::Slave {
                component: self.components[component].name.clone(),
                time,
                error: explain(&self.components[component], error),
            },
            Stop::Master(e) => e,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::runs;

    #[test]
    fn runs_merge_consecutive_indices_in_order() {
        assert_eq!(runs(&[]), []);
        assert_eq!(runs(&[7]), [(7, 1)]);
        assert_eq!(runs(&[0, 1, 2, 3, 9, 10, 4]), [(0, 4), (9, 2), (4, 1)]);
        // Repeated or descending indices start new runs.
        assert_eq!(runs(&[5, 5, 4]), [(5, 1), (5, 1), (4, 1)]);
    }
}
