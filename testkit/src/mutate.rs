//! Mutations for tests that must survive bad input: text files (scenarios, arm
//! models) changed line by line, and MCAP records with one message altered (and what
//! a record holds, per topic).

use std::collections::BTreeMap;
use std::path::Path;

/// Values a number on a line may be replaced with: not finite, negative, zero, huge,
/// tiny, not a number at all.
pub const BAD_NUMBERS: [&str; 9] = [
    "nan", "inf", "-inf", "-1.0", "0.0", "1e308", "-1e-300", "1e-300", "\"x\"",
];

/// Applies `ops` — (kind, line, choice) each — to `text`'s lines: kind 0 drops the
/// line, 1 repeats it, 2 replaces its `choice`-th number by a bad value, 3 cuts it
/// short, 4 sends every quoted path elsewhere.
pub fn mutate_lines(text: &str, ops: &[(u8, usize, usize)]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for &(kind, at, choice) in ops {
        if lines.is_empty() {
            break;
        }
        let i = at % lines.len();
        match kind % 5 {
            0 => {
                lines.remove(i);
            }
            1 => {
                let copy = lines[i].clone();
                lines.insert(i, copy);
            }
            2 => lines[i] = replace_number(&lines[i], choice),
            3 => {
                let cut = choice % (lines[i].chars().count() + 1);
                lines[i] = lines[i].chars().take(cut).collect();
            }
            _ => lines[i] = lines[i].replace('"', "\"../nowhere/"),
        }
    }
    lines.join("\n")
}

/// The `choice`-th number of `line` (modulo their count) replaced by a bad value.
fn replace_number(line: &str, choice: usize) -> String {
    let starts: Vec<usize> = line
        .char_indices()
        .filter(|&(k, c)| {
            c.is_ascii_digit() && (k == 0 || !line.as_bytes()[k - 1].is_ascii_alphanumeric())
        })
        .map(|(k, _)| k)
        .collect();
    let Some(&start) = starts.get(choice % starts.len().max(1)) else {
        return line.to_string();
    };
    let end = line[start..]
        .find(|c: char| !(c.is_ascii_digit() || ".e-".contains(c)))
        .map_or(line.len(), |e| start + e);
    let bad = BAD_NUMBERS[choice % BAD_NUMBERS.len()];
    format!("{}{bad}{}", &line[..start], &line[end..])
}

/// Messages per topic in an MCAP file; every one must read, to the end: as JSON on a
/// JSON channel, as a non-empty message with a protobuf schema on the 3D view's.
pub fn mcap_topics(path: &Path) -> BTreeMap<String, u64> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut counts = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("a readable record") {
        let m = m.expect("a readable message");
        match m.channel.message_encoding.as_str() {
            "json" => {
                drop(serde_json::from_slice::<serde_json::Value>(&m.data).expect("JSON messages"))
            }
            "protobuf" => {
                let schema = m
                    .channel
                    .schema
                    .as_ref()
                    .expect("a protobuf channel has a schema");
                assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
                assert!(
                    !m.data.is_empty(),
                    "an empty message on {}",
                    m.channel.topic
                );
            }
            other => panic!("{}: unexpected encoding {other}", m.channel.topic),
        }
        *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

/// Copies the MCAP record `src` to `dst` with the `nth` message (0-based) on `topic`
/// changed by `change` (its JSON); everything else — metadata, channels, times,
/// sequence numbers — as it was. Panics when the record has no such message.
pub fn alter_record(
    src: &Path,
    dst: &Path,
    topic: &str,
    nth: usize,
    change: impl Fn(&mut serde_json::Value),
) {
    let bytes = std::fs::read(src).unwrap_or_else(|e| panic!("reading {}: {e}", src.display()));
    let file = std::io::BufWriter::new(std::fs::File::create(dst).expect("creating the copy"));
    let mut w = mcap::Writer::new(file).expect("an MCAP writer");
    for r in mcap::read::LinearReader::new(&bytes).expect("a readable record") {
        if let Ok(mcap::records::Record::Metadata(m)) = r {
            w.write_metadata(&m).expect("copying metadata");
        }
    }
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    let mut seen = 0;
    let mut altered = false;
    for m in mcap::MessageStream::new(&bytes).expect("a readable record") {
        let m = m.expect("a readable message");
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().map_or(0, |s| {
                w.add_schema(&s.name, &s.encoding, &s.data)
                    .expect("copying a schema")
            });
            w.add_channel(
                schema,
                &m.channel.topic,
                &m.channel.message_encoding,
                &m.channel.metadata,
            )
            .expect("copying a channel")
        });
        let mut data = m.data.to_vec();
        if m.channel.topic == topic {
            if seen == nth {
                let mut v: serde_json::Value = serde_json::from_slice(&data).expect("JSON");
                change(&mut v);
                data = serde_json::to_vec(&v).expect("JSON");
                altered = true;
            }
            seen += 1;
        }
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &data)
            .expect("copying a message");
    }
    w.finish().expect("finishing the copy");
    assert!(altered, "{}: no message {nth} on {topic}", src.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_dropped_repeated_and_their_numbers_spoiled() {
        let text = "a = 1.5\nb = [2, 3]\nc = \"x.toml\"";
        assert_eq!(
            mutate_lines(text, &[(0, 0, 0)]),
            "b = [2, 3]\nc = \"x.toml\""
        );
        assert_eq!(mutate_lines(text, &[(1, 2, 0)]).lines().count(), 4);
        assert_eq!(
            mutate_lines(text, &[(2, 1, 1)]),
            "a = 1.5\nb = [2, inf]\nc = \"x.toml\""
        );
        assert_eq!(
            mutate_lines(text, &[(3, 0, 3)]),
            "a =\nb = [2, 3]\nc = \"x.toml\""
        );
        assert!(mutate_lines(text, &[(4, 2, 0)]).contains("../nowhere/"));
    }
}
