//! Writing modelDescription.xml (work in progress).
use super::ModelDescription;

/// Serialize to XML text.
pub fn to_xml(_md: &ModelDescription) -> String {
    String::new()
}
