//! CDR bytes as rclpy's `serialize_message` writes them: a 4-byte encapsulation header
//! (`00 01 00 00` for little-endian plain CDR) followed by the payload.

use byteorder::{BigEndian, LittleEndian};
use serde::{Serialize, de::DeserializeOwned};

/// Encapsulation identifier of plain CDR, big-endian.
const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Encapsulation identifier of plain CDR, little-endian (what ROS 2 writes on x86 and Arm).
const CDR_LE: [u8; 2] = [0x00, 0x01];

/// Why bytes could not be turned into a message, or a message into bytes.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("CDR data is {len} bytes long, shorter than its 4-byte encapsulation header")]
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// An encapsulation other than plain CDR (XCDR2, parameter lists, ...).
    #[error("unsupported CDR encapsulation {0:02x?}: expected 00 00 (CDR_BE) or 00 01 (CDR_LE)")]
    Encapsulation([u8; 2]),
    /// The payload did not decode as the message (truncated, wrong type, bad UTF-8, ...).
    #[error("CDR payload does not decode: {0}")]
    Payload(#[from] cdr_encoding::Error),
}

/// Serialises a message as little-endian plain CDR with its encapsulation header.
pub fn to_cdr<T: Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    let payload = cdr_encoding::to_vec::<T, LittleEndian>(message)?;
    let mut bytes = Vec::with_capacity(payload.len() + 4);
    bytes.extend_from_slice(&CDR_LE);
    bytes.extend_from_slice(&[0, 0]);
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Reads a message from plain CDR bytes (either byte order) with their encapsulation header.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort { len: bytes.len() });
    }
    let payload = &bytes[4..];
    let (message, _consumed) = match [bytes[0], bytes[1]] {
        CDR_LE => cdr_encoding::from_bytes::<T, LittleEndian>(payload)?,
        CDR_BE => cdr_encoding::from_bytes::<T, BigEndian>(payload)?,
        other => return Err(CdrError::Encapsulation(other)),
    };
    Ok(message)
}
