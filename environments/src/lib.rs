//! The plants the learning controller ships for, each declared once as an [`Environment`]
//! (docs/design.md §11): names and units, a parameter table, `F(x)`, `G(x)`, a default
//! reference, the controller's defaults and a demo mismatch scenario. The plant FMU, the
//! controller FMU, the docs and the tools all read these declarations.
//!
//! - [`environment`]: the trait and its tables;
//! - [`model`]: an environment with parameter values, as the plant's simulation and as the
//!   controller's model ([`believed_model`]);
//! - [`helicopter`]: the 2-DOF laboratory helicopter of the original notebook;
//! - [`arm2`]: a 2-link planar arm with gravity, Coriolis terms, friction and a payload;
//! - [`attitude`]: 3-axis rigid-body attitude (a quadrotor's attitude loop).

#![warn(missing_docs)]

pub mod arm2;
pub mod attitude;
pub mod environment;
pub mod helicopter;
pub mod model;

pub use arm2::Arm2;
pub use attitude::Attitude;
pub use environment::{Environment, Lower, Parameter, ParameterValues, Quantity};
pub use helicopter::Helicopter;
pub use model::{Model, believed_model, demo_factors};
