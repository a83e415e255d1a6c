//! Reading modelDescription.xml (work in progress).
use super::ModelDescription;

/// Error reading a model description.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ReadError(pub String);

/// Parse modelDescription.xml text.
pub fn parse(_xml: &str) -> Result<ModelDescription, ReadError> {
    Err(ReadError("not yet implemented".into()))
}
