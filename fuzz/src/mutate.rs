//! Seeded mutations of a valid message: byte-level (flips, interesting bytes,
//! insertions, deletions, truncation, splices with another message) and
//! structure-aware (decode the CBOR, change one value — a float to NaN or ±∞, an
//! integer to an extreme, an array's length, a value's type, a map key — and encode
//! it again). Structure-aware mutations get past the CBOR parser into validation
//! and the cores, where the interesting defects are.

use ciborium::Value;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Bytes that tend to matter in CBOR: major-type boundaries, float headers
/// (0xf9–0xfb), break (0xff), lengths at the edge of one byte.
const INTERESTING: [u8; 12] = [
    0x00, 0x01, 0x17, 0x18, 0x7f, 0x80, 0x9f, 0xbf, 0xf9, 0xfa, 0xfb, 0xff,
];

/// Floats that break arithmetic or validation.
const BAD_FLOATS: [f64; 8] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN_POSITIVE,
    -0.0,
    1e300,
    -1e300,
];

/// A deterministic mutator over a corpus of valid encodings.
#[derive(Debug, Clone)]
pub struct Mutator {
    rng: ChaCha8Rng,
}

impl Mutator {
    /// A mutator with its own seed.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One to four stacked mutations of a corpus entry, or (1 in 16) random bytes.
    pub fn next(&mut self, corpus: &[Vec<u8>]) -> Vec<u8> {
        if self.rng.random_range(0..16) == 0 {
            let n = self.rng.random_range(0..512);
            return (0..n).map(|_| self.rng.random()).collect();
        }
        let mut bytes = corpus[self.rng.random_range(0..corpus.len())].clone();
        for _ in 0..self.rng.random_range(1..=4) {
            if self.rng.random_bool(0.6) {
                self.structural(&mut bytes);
            } else {
                self.bytewise(&mut bytes, corpus);
            }
        }
        bytes
    }

    fn bytewise(&mut self, bytes: &mut Vec<u8>, corpus: &[Vec<u8>]) {
        if bytes.is_empty() {
            bytes.push(self.rng.random());
            return;
        }
        let i = self.rng.random_range(0..bytes.len());
        match self.rng.random_range(0..7) {
            0 => bytes[i] ^= 1 << self.rng.random_range(0..8),
            1 => bytes[i] = INTERESTING[self.rng.random_range(0..INTERESTING.len())],
            2 => {
                let n = self.rng.random_range(1..16);
                let extra: Vec<u8> = (0..n).map(|_| self.rng.random()).collect();
                bytes.splice(i..i, extra);
            }
            3 => {
                let end = (i + self.rng.random_range(1..32)).min(bytes.len());
                bytes.drain(i..end);
            }
            4 => bytes.truncate(i),
            5 => {
                // Repeat a range (oversized arrays, repeated keys).
                let end = (i + self.rng.random_range(1..64)).min(bytes.len());
                let copy = bytes[i..end].to_vec();
                bytes.splice(i..i, copy);
            }
            _ => {
                // Splice: our head, another message's tail.
                let other = &corpus[self.rng.random_range(0..corpus.len())];
                let j = self.rng.random_range(0..=other.len());
                bytes.truncate(i);
                bytes.extend_from_slice(&other[j..]);
            }
        }
    }

    fn structural(&mut self, bytes: &mut Vec<u8>) {
        let Ok(mut value) = ciborium::from_reader::<Value, _>(&bytes[..]) else {
            return;
        };
        let n = count(&value);
        let target = self.rng.random_range(0..n.max(1));
        let mut seen = 0;
        self.mutate_nth(&mut value, target, &mut seen);
        bytes.clear();
        // Writing a Value into a Vec cannot fail.
        let _ = ciborium::into_writer(&value, &mut *bytes);
    }

    /// Mutates the `target`-th node of a pre-order walk.
    fn mutate_nth(&mut self, v: &mut Value, target: usize, seen: &mut usize) -> bool {
        if *seen == target {
            self.mutate_node(v);
            return true;
        }
        *seen += 1;
        match v {
            Value::Array(items) => items.iter_mut().any(|x| self.mutate_nth(x, target, seen)),
            Value::Map(entries) => entries
                .iter_mut()
                .any(|(_, x)| self.mutate_nth(x, target, seen)),
            _ => false,
        }
    }

    fn mutate_node(&mut self, v: &mut Value) {
        match (self.rng.random_range(0..4), &mut *v) {
            (0..=2, Value::Float(f)) => *f = BAD_FLOATS[self.rng.random_range(0..BAD_FLOATS.len())],
            (0..=2, Value::Integer(i)) => {
                *i = match self.rng.random_range(0..5) {
                    0 => 0.into(),
                    1 => u64::MAX.into(),
                    2 => (-1i64).into(),
                    3 => (i128::from(*i) + 1).try_into().unwrap_or(0.into()),
                    _ => (i128::from(*i) - 1).try_into().unwrap_or(0.into()),
                }
            }
            (0..=1, Value::Array(items)) => {
                if items.is_empty() || self.rng.random_bool(0.5) {
                    let extra = items.last().cloned().unwrap_or(Value::Float(0.0));
                    let n = self.rng.random_range(1..8);
                    items.extend(std::iter::repeat_n(extra, n));
                } else {
                    let n = self.rng.random_range(1..=items.len());
                    items.truncate(items.len() - n);
                }
            }
            (0..=1, Value::Map(entries)) if !entries.is_empty() => {
                let i = self.rng.random_range(0..entries.len());
                if self.rng.random_bool(0.5) {
                    entries.remove(i);
                } else {
                    // A duplicate key with a different value.
                    let (k, _) = entries[i].clone();
                    entries.push((k, Value::Null));
                }
            }
            (0..=2, Value::Bool(b)) => *b = !*b,
            (0..=2, Value::Text(t)) => {
                let n = self.rng.random_range(0..1000);
                *t = "x".repeat(n);
            }
            _ => {
                // A different type altogether.
                *v = match self.rng.random_range(0..6) {
                    0 => Value::Null,
                    1 => Value::Text("nan".into()),
                    2 => Value::Bytes(vec![0; 8]),
                    3 => Value::Array(vec![]),
                    4 => Value::Map(vec![]),
                    _ => Value::Float(f64::NAN),
                }
            }
        }
    }
}

fn count(v: &Value) -> usize {
    1 + match v {
        Value::Array(items) => items.iter().map(count).sum(),
        Value::Map(entries) => entries.iter().map(|(_, x)| count(x)).sum(),
        _ => 0,
    }
}
