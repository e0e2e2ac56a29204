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
        Error::Semantic(offset, message) => match field_error::<T>(bytes) {
            Some(why) => why,
            None => match offset {
                Some(at) => format!("at byte {at}: {message}"),
                None => message.clone(),
            },
        },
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
