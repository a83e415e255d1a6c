//! Saved FMU states (`fmi2GetFMUstate`) and their byte form (`fmi2SerializeFMUstate`).
//!
//! The byte form carries a header so that garbage, truncated bytes or a state of another model
//! are rejected instead of being decoded into nonsense:
//!
//! ```text
//! magic "FMI2RSst" | format u32 | id length u16 | model identifier | guid length u16 | guid
//! | payload length u64 | CRC-32 of payload u32 | payload (postcard)
//! ```
//! All integers little-endian.

use super::logger::Experiment;
use super::state::InstanceState;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

const MAGIC: &[u8; 8] = b"FMI2RSst";
const FORMAT: u32 = 1;
/// Marks a live [`SavedState`] allocation, to catch foreign or freed pointers early.
pub const STATE_TAG: u64 = 0x464d_4932_5253_5354;

/// Everything that evolves in an instance: restoring it gives bit-identical outputs.
#[derive(Clone, Serialize, Deserialize)]
pub struct SavedState<M> {
    /// Always [`STATE_TAG`] for a live state.
    #[serde(skip, default = "state_tag")]
    pub tag: u64,
    /// The state machine state.
    pub state: InstanceState,
    /// The FMU's time.
    pub time: f64,
    /// The experiment.
    pub experiment: Experiment,
    /// The model.
    pub model: M,
}

fn state_tag() -> u64 {
    STATE_TAG
}

/// Why serialized bytes were rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StateError {
    /// Shorter than the header says.
    #[error("serialized FMU state is truncated: {got} bytes, expected {expected}")]
    Truncated {
        /// Bytes given.
        got: usize,
        /// Bytes the header requires.
        expected: usize,
    },
    /// Not a state written by this runtime.
    #[error("serialized FMU state has no valid header (not written by this FMU)")]
    BadMagic,
    /// Bytes after the payload (a state is exactly as long as its header says).
    #[error("serialized FMU state has {extra} bytes after its payload")]
    Trailing {
        /// How many.
        extra: usize,
    },
    /// Another format version.
    #[error("serialized FMU state has format version {0}, this FMU reads version {FORMAT}")]
    Version(u32),
    /// Another model or another version of the model.
    #[error("serialized FMU state belongs to {model} {guid}, not to this FMU ({expected})")]
    OtherModel {
        /// Model identifier in the bytes.
        model: String,
        /// GUID in the bytes.
        guid: String,
        /// This FMU's identifier and GUID.
        expected: String,
    },
    /// The checksum does not match the payload.
    #[error("serialized FMU state is corrupt: checksum mismatch")]
    Checksum,
    /// The payload does not decode.
    #[error("serialized FMU state does not decode: {0}")]
    Decode(String),
}

/// Encode a saved state with its header.
pub fn serialize<M: Serialize>(
    s: &SavedState<M>,
    model_identifier: &str,
    guid: &str,
) -> Result<Vec<u8>, StateError> {
    let payload = postcard::to_allocvec(s).map_err(|e| StateError::Decode(e.to_string()))?;
    let mut out = Vec::with_capacity(payload.len() + 64 + guid.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    for text in [model_identifier, guid] {
        out.extend_from_slice(&(text.len() as u16).to_le_bytes());
        out.extend_from_slice(text.as_bytes());
    }
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], StateError> {
        let end = self.pos.checked_add(n).ok_or(StateError::BadMagic)?;
        if end > self.bytes.len() {
            return Err(StateError::Truncated {
                got: self.bytes.len(),
                expected: end,
            });
        }
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, StateError> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().expect("2 bytes"),
        ))
    }
    fn u32(&mut self) -> Result<u32, StateError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn text(&mut self) -> Result<String, StateError> {
        let n = self.u16()? as usize;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
}

/// Decode bytes written by [`serialize`] for the same model and GUID.
pub fn deserialize<M: DeserializeOwned>(
    bytes: &[u8],
    model_identifier: &str,
    guid: &str,
) -> Result<SavedState<M>, StateError> {
    let mut r = Reader { bytes, pos: 0 };
    if r.take(MAGIC.len()).map_err(|_| StateError::BadMagic)? != MAGIC {
        return Err(StateError::BadMagic);
    }
    let version = r.u32()?;
    if version != FORMAT {
        return Err(StateError::Version(version));
    }
    let model = r.text()?;
    let g = r.text()?;
    if model != model_identifier || g != guid {
        return Err(StateError::OtherModel {
            model,
            guid: g,
            expected: format!("{model_identifier} {guid}"),
        });
    }
    let len = r.u64()?;
    let crc = r.u32()?;
    let len = usize::try_from(len).map_err(|_| StateError::BadMagic)?;
    let payload = r.take(len)?;
    if r.pos != bytes.len() {
        return Err(StateError::Trailing {
            extra: bytes.len() - r.pos,
        });
    }
    if crc32fast::hash(payload) != crc {
        return Err(StateError::Checksum);
    }
    let (state, rest): (SavedState<M>, _) =
        postcard::take_from_bytes(payload).map_err(|e| StateError::Decode(e.to_string()))?;
    if !rest.is_empty() {
        return Err(StateError::Decode(format!(
            "{} bytes of the payload are left over",
            rest.len()
        )));
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> SavedState<Vec<f64>> {
        SavedState {
            tag: STATE_TAG,
            state: InstanceState::StepComplete,
            time: 1.25,
            experiment: Experiment::default(),
            model: vec![1.0, f64::NAN, -0.0],
        }
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let bytes = serialize(&sample(), "M", "{g}").unwrap();
        let back: SavedState<Vec<f64>> = deserialize(&bytes, "M", "{g}").unwrap();
        assert_eq!(back.time, 1.25);
        let bits: Vec<u64> = back.model.iter().map(|v| v.to_bits()).collect();
        let want: Vec<u64> = sample().model.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, want);
    }

    #[test]
    fn rejects_garbage_truncation_corruption_and_other_models() {
        let bytes = serialize(&sample(), "M", "{g}").unwrap();
        assert_eq!(
            deserialize::<Vec<f64>>(b"hello world, not a state", "M", "{g}").err(),
            Some(StateError::BadMagic)
        );
        assert!(matches!(
            deserialize::<Vec<f64>>(&bytes[..bytes.len() - 3], "M", "{g}"),
            Err(StateError::Truncated { .. })
        ));
        let mut bad = bytes.clone();
        *bad.last_mut().unwrap() ^= 0x55;
        assert_eq!(
            deserialize::<Vec<f64>>(&bad, "M", "{g}").err(),
            Some(StateError::Checksum)
        );
        assert!(matches!(
            deserialize::<Vec<f64>>(&bytes, "Other", "{g}"),
            Err(StateError::OtherModel { .. })
        ));
        assert!(matches!(
            deserialize::<Vec<f64>>(&[], "M", "{g}"),
            Err(StateError::BadMagic)
        ));
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            deserialize::<Vec<f64>>(&longer, "M", "{g}").err(),
            Some(StateError::Trailing { extra: 1 })
        );
    }
}
