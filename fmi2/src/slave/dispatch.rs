//! Dense dispatch tables for the hot `fmi2Get*`/`fmi2Set*` calls, built once from the variable
//! table: index = value reference, one getter per variable of the type, and one setter table
//! per [`SetPhase`] holding only the setters allowed in that phase.
//!
//! A master calls get/set several times per communication step; with these tables a value
//! costs one bounds check, one `Option` test and one indirect call, instead of a type match, a
//! settable-rule evaluation and a second table lookup. Anything the tables refuse (unknown
//! value reference, wrong type, not settable now) goes to the cold path, which builds the
//! message from the full [`Variable`] table.

use super::state::InstanceState;
use super::variable::{Access, Getter, SetPhase, Setter, Variable};

/// One table, index = value reference.
type Table<F> = Box<[Option<F>]>;

/// Getters and per-phase setters of one base type `T`, indexed by value reference.
pub struct TypedDispatch<M, T> {
    get: Table<Getter<M, T>>,
    /// `set[phase as usize][vr]`: the setter, present only if `vr` may be set in that phase.
    set: [Table<Setter<M, T>>; 3],
}

impl<M, T> TypedDispatch<M, T> {
    fn build(
        variables: &[Variable<M>],
        accessors: impl Fn(&Access<M>) -> Option<(&Getter<M, T>, &Option<Setter<M, T>>)>,
    ) -> Self {
        let get = variables
            .iter()
            .map(|v| accessors(&v.access).map(|(g, _)| g.clone()))
            .collect();
        let set_in = |phase: SetPhase| {
            variables
                .iter()
                .map(|v| match accessors(&v.access) {
                    Some((_, Some(s))) if v.settable(phase) => Some(s.clone()),
                    _ => None,
                })
                .collect()
        };
        TypedDispatch {
            get,
            set: [
                set_in(SetPhase::Instantiated),
                set_in(SetPhase::Initialization),
                set_in(SetPhase::Stepping),
            ],
        }
    }

    /// The getter of `vr`, `None` if `vr` is unknown or of another type.
    #[inline]
    pub fn getter(&self, vr: u32) -> Option<&Getter<M, T>> {
        self.get.get(vr as usize).and_then(Option::as_ref)
    }

    /// The setter table of the phase an instance in `state` sets in, index = value reference
    /// (for a caller that checks every value reference once and then sets without looking
    /// again). That phase's index is
    /// `min(state, 2)`: Instantiated and InitializationMode are the first two states and
    /// every later one sets as Stepping (a test in `instance` pins this). A plain index,
    /// because a match from state to phase compiles to a chain of conditional moves.
    #[inline]
    pub fn setters_in(&self, state: InstanceState) -> &[Option<Setter<M, T>>] {
        &self.set[(state as usize).min(2)]
    }
}

/// The tables of the numeric base types (strings are neither hot nor `Copy`).
pub struct Dispatch<M> {
    /// `fmi2Real` variables.
    pub real: TypedDispatch<M, f64>,
    /// `fmi2Integer` variables.
    pub integer: TypedDispatch<M, i32>,
    /// `fmi2Boolean` variables.
    pub boolean: TypedDispatch<M, bool>,
}

impl<M> Dispatch<M> {
    /// Build the tables from the variable table.
    pub fn build(variables: &[Variable<M>]) -> Self {
        Dispatch {
            real: TypedDispatch::build(variables, |a| match a {
                Access::Real(g, s) => Some((g, s)),
                _ => None,
            }),
            integer: TypedDispatch::build(variables, |a| match a {
                Access::Integer(g, s) => Some((g, s)),
                _ => None,
            }),
            boolean: TypedDispatch::build(variables, |a| match a {
                Access::Boolean(g, s) => Some((g, s)),
                _ => None,
            }),
        }
    }
}
