//! Why bytes did not decode, in plain words: where (the field, with its path into
//! lists and maps, or else the byte offset) and what was expected. The decoder's own
//! errors name neither the field nor the problem in a client's terms
//! (`Semantic(Some(110), "expected bool")`); this runs only on the failure path.

use serde::de::DeserializeOwned;

/// The plain-words reason why `bytes` did not decode as a `T`, given the decoder's
/// error `e`.
pub(crate) fn explain<T: DeserializeOwned>(
    bytes: &[u8],
    e: &ciborium::de::Error<std::io::Error>,
) -> String {
    use ciborium::de::Error;
    match e {
        Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => format!(
            "the message ends early: {} bytes are not a complete CBOR item",
            bytes.len()
        ),
        Error::Io(io) => format!("could not read the message: {io}"),
        Error::Syntax(offset) => {
            format!("not CBOR: the item at byte {offset} is not well-formed")
        }
        Error::RecursionLimitExceeded => "nested too deeply".into(),
        Error::Semantic(offset, message) => {
            match shape(bytes).or_else(|| field_error::<T>(bytes)) {
                Some(why) => why,
                None => format!("at byte {}: {message}", offset.unwrap_or(0)),
            }
        }
    }
}

/// What is wrong with the bytes as CBOR, when they are not one well-formed map: where
/// the first bad item is, or what the top-level item is instead.
fn shape(bytes: &[u8]) -> Option<String> {
    use ciborium::de::Error;
    match ciborium::from_reader::<ciborium::Value, _>(bytes) {
        Ok(ciborium::Value::Map(_)) => None,
        Ok(other) => Some(format!(
            "the message is a CBOR {}, not a map of fields",
            kind(&other)
        )),
        Err(Error::Syntax(at)) => Some(format!(
            "not CBOR: the item at byte {at} is not well-formed"
        )),
        Err(Error::Semantic(Some(at), m)) => Some(format!("not CBOR: at byte {at}: {m}")),
        Err(Error::Semantic(None, m)) => Some(format!("not CBOR: the item at byte 0: {m}")),
        Err(_) => None,
    }
}

fn kind(v: &ciborium::Value) -> &'static str {
    use ciborium::Value as C;
    match v {
        C::Integer(_) => "integer",
        C::Float(_) => "float",
        C::Bytes(_) => "byte string",
        C::Text(_) => "text string",
        C::Bool(_) => "bool",
        C::Null => "null",
        C::Tag(..) => "tagged item",
        C::Array(_) => "array",
        C::Map(_) => "map",
        _ => "item",
    }
}

/// The first field that does not fit `T`, found by decoding the CBOR as a tree and
/// then into `T` while keeping the path (e.g. "field `carry[0].position[1]`: invalid
/// type: string \"a\", expected f64").
fn field_error<T: DeserializeOwned>(bytes: &[u8]) -> Option<String> {
    let tree: ciborium::Value = ciborium::from_reader(bytes).ok()?;
    let json = to_json(&tree);
    match serde_path_to_error::deserialize::<_, T>(json) {
        Ok(_) => None,
        Err(e) => {
            let path = e.path().to_string();
            let inner = e.into_inner().to_string();
            Some(if path == "." {
                inner
            } else {
                format!("field `{path}`: {inner}")
            })
        }
    }
}

/// A CBOR tree as JSON (integers and reals kept apart as numbers, bytes as lists;
/// a non-finite real becomes null, which only the error's wording can see).
fn to_json(v: &ciborium::Value) -> serde_json::Value {
    use ciborium::Value as C;
    use serde_json::Value as J;
    match v {
        C::Integer(i) => {
            let i = i128::from(*i);
            if let Ok(u) = u64::try_from(i) {
                J::from(u)
            } else if let Ok(s) = i64::try_from(i) {
                J::from(s)
            } else {
                J::from(i as f64)
            }
        }
        C::Float(f) => serde_json::Number::from_f64(*f).map_or(J::Null, J::Number),
        C::Bytes(b) => J::Array(b.iter().map(|&x| J::from(x)).collect()),
        C::Text(s) => J::String(s.clone()),
        C::Bool(b) => J::Bool(*b),
        C::Null => J::Null,
        C::Tag(_, inner) => to_json(inner),
        C::Array(a) => J::Array(a.iter().map(to_json).collect()),
        C::Map(m) => J::Object(
            m.iter()
                .map(|(k, v)| {
                    let key = match k {
                        C::Text(s) => s.clone(),
                        other => format!("{other:?}"),
                    };
                    (key, to_json(v))
                })
                .collect(),
        ),
        _ => J::Null,
    }
}

#[cfg(test)]
mod tests {
    use crate::task::TaskRequest;
    use crate::wire::decode_any;

    fn why(bytes: &[u8]) -> String {
        decode_any::<TaskRequest>(bytes).unwrap_err().to_string()
    }

    #[test]
    fn decoding_refusals_say_what_and_where_in_plain_words() {
        let mut task = Vec::new();
        crate::wire::encode(
            &TaskRequest::carry_to(crate::Pose {
                position: [0.5, 0.0, 0.35],
                orientation: [1.0, 0.0, 0.0, 0.0],
            }),
            &mut task,
        );
        let cut = why(&task[..20]);
        assert!(
            cut.contains("ends early") && cut.contains("20 bytes"),
            "{cut}"
        );
        let garbage = why(&[0xff, 0x00, 0x13]);
        assert!(
            garbage.contains("not CBOR") && garbage.contains("byte 0"),
            "{garbage}"
        );
        let list = why(&[0x82, 0x01, 0x02]);
        assert!(list.contains("a CBOR array, not a map"), "{list}");
        // A bool sent as an integer: the field, and what it should have been.
        let mut tree: ciborium::Value = ciborium::from_reader(task.as_slice()).unwrap();
        if let ciborium::Value::Map(m) = &mut tree {
            for (k, v) in m.iter_mut() {
                if *k == ciborium::Value::Text("place".into()) {
                    *v = ciborium::Value::Integer(3.into());
                }
            }
        }
        let mut bytes = Vec::new();
        ciborium::into_writer(&tree, &mut bytes).unwrap();
        let bad = why(&bytes);
        assert!(
            bad.contains("field `place`") && bad.contains("bool"),
            "{bad}"
        );
        for leak in ["Io(", "Semantic(", "Error {"] {
            assert!(!bad.contains(leak), "{bad}");
        }
    }
}
