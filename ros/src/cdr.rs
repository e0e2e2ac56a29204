//! CDR bodies as rmw_zenoh sends them: a 4-byte encapsulation header (CDR, little
//! endian: `00 01 00 00`) and the body, aligned from the byte after the header.

use byteorder::LittleEndian;
use serde::{Serialize, de::DeserializeOwned};

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a payload did not decode.
#[derive(Debug, PartialEq)]
pub enum CdrError {
    /// Shorter than its header.
    Short(usize),
    /// Not little-endian plain CDR (the header's bytes).
    Encapsulation([u8; 4]),
    /// The body did not decode (the codec's reason).
    Body(String),
}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CdrError::Short(n) => write!(f, "payload of {n} bytes has no CDR header"),
            CdrError::Encapsulation(h) => {
                write!(
                    f,
                    "encapsulation {h:02x?} is not little-endian CDR (00 01 00 00)"
                )
            }
            CdrError::Body(e) => write!(f, "CDR body: {e}"),
        }
    }
}

impl std::error::Error for CdrError {}

/// `msg` as a ROS 2 payload.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg)
        .expect("the bridge's messages hold only CDR-encodable fields");
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    out
}

/// A ROS 2 payload as `T`.
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    if payload.len() < 4 {
        return Err(CdrError::Short(payload.len()));
    }
    let header: [u8; 4] = payload[..4].try_into().expect("four bytes");
    // The options bytes (2..4) carry padding counts; the kind is in the first two.
    if header[..2] != CDR_LE[..2] {
        return Err(CdrError::Encapsulation(header));
    }
    cdr_encoding::from_bytes::<T, LittleEndian>(&payload[4..])
        .map(|(v, _)| v)
        .map_err(|e| CdrError::Body(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, StringMsg, Time};

    #[test]
    fn a_header_is_its_stamp_then_its_frame_with_the_nul() {
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        };
        assert_eq!(
            encode(&h),
            [
                0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0
            ]
        );
        assert_eq!(decode::<Header>(&encode(&h)).unwrap(), h);
    }

    #[test]
    fn bad_payloads_are_named() {
        assert_eq!(decode::<StringMsg>(&[0, 1]), Err(CdrError::Short(2)));
        assert_eq!(
            decode::<StringMsg>(&[0, 0, 0, 0, 1, 0, 0, 0, 0]),
            Err(CdrError::Encapsulation([0, 0, 0, 0]))
        );
        assert!(matches!(
            decode::<StringMsg>(&[0, 1, 0, 0, 9, 0, 0, 0, b'a']),
            Err(CdrError::Body(_))
        ));
    }
}
