//! The wire encoding: every message is one CBOR map (RFC 8949) whose keys are the
//! field names of the Rust struct, so any CBOR library decodes it (Python `cbor2`,
//! C `tinycbor`, …). Decoding checks, in order: size, CBOR well-formedness, protocol
//! version, then the message's own `validate`.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{
    ArmCommand, ArmState, CoordinatorStatus, EmergencyStop, MessageError, PROTOCOL_VERSION,
};

/// Largest payload a receiver accepts, bytes (a 7-joint state is about 1.2 KiB).
pub const MAX_PAYLOAD: usize = 64 * 1024;

/// Why a payload could not be turned into a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Larger than [`MAX_PAYLOAD`].
    #[error("payload of {0} bytes exceeds {MAX_PAYLOAD}")]
    TooLarge(usize),
    /// Not CBOR, or not a map of the expected shape.
    #[error("not a valid message: {0}")]
    Malformed(String),
    /// Decoded, but refused by validation (version, sizes, finite values).
    #[error(transparent)]
    Invalid(#[from] MessageError),
}

impl DecodeError {
    /// A short, stable name of the defect, for counters (`too_large`, `malformed`,
    /// or the validation's [`MessageError::kind`]).
    pub fn kind(&self) -> &'static str {
        match self {
            DecodeError::TooLarge(_) => "too_large",
            DecodeError::Malformed(_) => "malformed",
            DecodeError::Invalid(e) => e.kind(),
        }
    }
}

#[derive(serde::Deserialize)]
struct VersionOnly {
    version: u16,
}

/// Serialises a message to CBOR.
pub fn encode<T: Serialize>(message: &T, out: &mut Vec<u8>) {
    out.clear();
    ciborium::into_writer(message, &mut *out).expect("writing CBOR into a Vec cannot fail");
}

/// Decodes any message without a version field (size and CBOR checks only), e.g. the
/// simulated hardware's.
pub fn decode_any<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_PAYLOAD {
        return Err(DecodeError::TooLarge(bytes.len()));
    }
    ciborium::from_reader(bytes)
        .map_err(|e| DecodeError::Malformed(crate::plain_errors::explain::<T>(bytes, &e)))
}

/// A message with a protocol version field.
trait Versioned {
    fn version(&self) -> u16;
}

macro_rules! versioned {
    ($($t:ty),*) => {$(
        impl Versioned for $t {
            fn version(&self) -> u16 {
                self.version
            }
        }
    )*};
}
versioned!(ArmState, ArmCommand, EmergencyStop, CoordinatorStatus);

/// One pass over the bytes; only when they do not decode is the version read on its
/// own, so that a message of another version is named as such rather than as
/// malformed. (Reading the version first cost a second pass, and ciborium skips the
/// fields it ignores slowly: a state took 20 µs, 6.7 µs in one pass — `core_cycle` bench.)
fn decode<T: DeserializeOwned + Versioned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_PAYLOAD {
        return Err(DecodeError::TooLarge(bytes.len()));
    }
    let version_error = |got: u16| Err(MessageError::Version { got }.into());
    match ciborium::from_reader::<T, _>(bytes) {
        Ok(m) if m.version() != PROTOCOL_VERSION => version_error(m.version()),
        Ok(m) => Ok(m),
        Err(e) => match ciborium::from_reader::<VersionOnly, _>(bytes) {
            Ok(v) if v.version != PROTOCOL_VERSION => version_error(v.version),
            _ => Err(DecodeError::Malformed(crate::plain_errors::explain::<T>(
                bytes, &e,
            ))),
        },
    }
}

/// Decodes and validates an arm state for an arm with `dof` joints.
pub fn decode_state(
    bytes: &[u8],
    dof: impl Fn(u16) -> Option<usize>,
) -> Result<ArmState, DecodeError> {
    let s: ArmState = decode(bytes)?;
    let n = dof(s.arm).ok_or(MessageError::UnknownArm(s.arm))?;
    s.validate(n)?;
    Ok(s)
}

/// Decodes and validates a command.
pub fn decode_command(bytes: &[u8]) -> Result<ArmCommand, DecodeError> {
    let c: ArmCommand = decode(bytes)?;
    c.validate()?;
    Ok(c)
}

/// Decodes and validates an emergency stop.
pub fn decode_estop(bytes: &[u8]) -> Result<EmergencyStop, DecodeError> {
    let e: EmergencyStop = decode(bytes)?;
    e.validate()?;
    Ok(e)
}

/// Decodes a coordinator status (version checked; it is for people and recorders,
/// nothing controls on it).
pub fn decode_status(bytes: &[u8]) -> Result<CoordinatorStatus, DecodeError> {
    decode(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::state;
    use proptest::prelude::*;

    #[test]
    fn state_and_command_round_trip_and_stay_small() {
        let s = state();
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        assert!(buf.len() < 1500, "{} bytes", buf.len());
        assert_eq!(decode_state(&buf, |_| Some(6)).unwrap(), s);
        assert_eq!(
            decode_state(&buf, |_| None),
            Err(DecodeError::Invalid(MessageError::UnknownArm(0)))
        );
        assert!(matches!(
            decode_state(&buf, |_| Some(7)),
            Err(DecodeError::Invalid(MessageError::Size { .. }))
        ));
    }

    #[test]
    fn other_versions_truncation_and_garbage_are_refused() {
        let mut s = state();
        s.version = 2;
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        assert_eq!(
            decode_state(&buf, |_| Some(6)),
            Err(DecodeError::Invalid(MessageError::Version { got: 2 }))
        );
        encode(&state(), &mut buf);
        buf.truncate(buf.len() / 2);
        assert!(matches!(
            decode_state(&buf, |_| Some(6)),
            Err(DecodeError::Malformed(_))
        ));
        assert!(matches!(
            decode_command(b"hello"),
            Err(DecodeError::Malformed(_))
        ));
        assert!(matches!(
            decode_command(&vec![0u8; MAX_PAYLOAD + 1]),
            Err(DecodeError::TooLarge(_))
        ));
        let mut nan = state();
        nan.twist[2] = f64::NAN;
        encode(&nan, &mut buf);
        assert_eq!(
            decode_state(&buf, |_| Some(6)),
            Err(DecodeError::Invalid(MessageError::NotFinite {
                field: "twist"
            }))
        );
    }

    /// `bytes` re-encoded with every whole real written as a CBOR integer, as Python's
    /// `cbor2` does for a client's `0` or `2`.
    fn whole_reals_as_integers(bytes: &[u8]) -> Vec<u8> {
        fn walk(v: ciborium::Value) -> ciborium::Value {
            use ciborium::Value as C;
            match v {
                C::Float(f) if f.is_finite() && f.fract() == 0.0 && f.abs() < 1e15 => {
                    C::Integer((f as i64).into())
                }
                C::Array(a) => C::Array(a.into_iter().map(walk).collect()),
                C::Map(m) => C::Map(m.into_iter().map(|(k, v)| (k, walk(v))).collect()),
                other => other,
            }
        }
        let tree: ciborium::Value = ciborium::from_reader(bytes).unwrap();
        let mut out = Vec::new();
        ciborium::into_writer(&walk(tree), &mut out).unwrap();
        out
    }

    /// `message` with its whole reals sent as integers decodes to the same message
    /// (compared by its encoding: not every message type has `PartialEq`).
    fn integers_decode_as_reals<T: Serialize + DeserializeOwned>(message: &T) {
        let mut plain = Vec::new();
        encode(message, &mut plain);
        let ints = whole_reals_as_integers(&plain);
        assert_ne!(ints, plain, "the sample has whole reals to rewrite");
        let back: T = decode_any(&ints).unwrap_or_else(|e| panic!("{e}"));
        let mut again = Vec::new();
        encode(&back, &mut again);
        assert_eq!(again, plain);
    }

    #[test]
    fn integers_are_accepted_for_reals_in_every_message() {
        let mut s = state();
        s.q = vec![0.0, -1.0, 2.0, 0.5, -3.0, 1.0];
        integers_decode_as_reals(&s);
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        assert_eq!(
            decode_state(&whole_reals_as_integers(&buf), |_| Some(6)),
            Ok(s)
        );
        let command = ArmCommand {
            version: PROTOCOL_VERSION,
            arm: 1,
            seq: 2,
            state_seq: 1,
            state_sample_time_ns: 5,
            send_time_ns: 6,
            deadline_ns: 7,
            d: [0.0, 1.0, -2.0, 0.25, 0.0, 3.0],
            cancelled: [0.0; 6],
            cancel_age_ns: 0,
            mode: crate::CommandMode::Run,
            gripper: crate::GripperCommand::Keep,
        };
        integers_decode_as_reals(&command);
        encode(&command, &mut buf);
        assert_eq!(decode_command(&whole_reals_as_integers(&buf)), Ok(command));
        let mut task = crate::task::TaskRequest::carry_to(crate::Pose {
            position: [0.5, 0.0, 1.0],
            orientation: [1.0, 0.0, 0.0, 0.0],
        });
        task.lift = 0.0;
        integers_decode_as_reals(&task);
        integers_decode_as_reals(&crate::sim_io::SimSensors {
            arm: 0,
            time_ns: 1,
            q: vec![0.0, 1.0, -1.0, 0.5, 0.0, 0.0],
            qd: vec![0.0; 6],
            wrench: [0.0, 0.0, -10.0, 0.0, 0.0, 0.0],
            fault: None,
        });
        integers_decode_as_reals(&crate::sim_io::SimTorque {
            arm: 1,
            seq: 4,
            tau: vec![0.0, 12.0, -3.0, 0.5, 0.0, 1.0],
            gripper: crate::GripperCommand::Close,
            recover: false,
        });
        integers_decode_as_reals(&crate::sim_io::WorldTruth {
            time_ns: 3,
            object_pose: crate::Pose {
                position: [0.45, 0.0, 1.0],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            object_twist: [0.0; 6],
            arms: vec![crate::sim_io::ArmTruth {
                q: vec![0.0, 2.0],
                qd: vec![0.0; 2],
                tau_command: vec![1.0, -5.0],
                tau_applied: vec![1.0, -5.0],
                grasp_wrench: [0.0; 6],
                tool_wrench: Some([0.0, -2.0, 0.0, 0.0, 0.0, 0.0]),
                grasp_gap: 0.0,
                gripper_closed: true,
                sensor_zero: None,
                holding: true,
            }],
            object_resting: false,
        });
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
            let _ = decode_state(&bytes, |_| Some(6));
            let _ = decode_command(&bytes);
        }

        #[test]
        fn flipped_bytes_of_a_valid_state_are_refused_or_valid(pos in 0usize..1000, bit in 0u8..8) {
            let mut buf = Vec::new();
            encode(&state(), &mut buf);
            let i = pos % buf.len();
            buf[i] ^= 1 << bit;
            if let Ok(s) = decode_state(&buf, |_| Some(6)) {
                // Whatever got through passed validation: finite and well-sized.
                prop_assert!(s.validate(6).is_ok());
            }
        }
    }
}
