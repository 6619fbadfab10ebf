//! Reading a run log back ([`read_log`]), also from a file cut short.

use super::{
    ClearanceMsg, DutiesMsg, LoadMsg, LogError, MeasuredMsg, TensionsMsg, TipMsg, UnreachableMsg,
    topics,
};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// A run log read back by [`read_log`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogData {
    /// True when the file ends with its summary and footer (finished, by `finish` or `Drop`);
    /// false for a file cut short (SIGKILL), of which every chunk up to the cut was read.
    pub complete: bool,
    /// Where reading stopped on a record that could not be read (a corrupted chunk: a flipped
    /// bit, a bad CRC), and why; `None` when every record read. What came before it is kept.
    pub damage: Option<String>,
    /// Metadata records by name (`run`, `outcome`).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages per topic (every topic, including the Foxglove ones).
    pub counts: BTreeMap<String, usize>,
    /// `/tensions/desired`.
    pub desired: Vec<TensionsMsg>,
    /// `/tensions/measured`.
    pub measured: Vec<MeasuredMsg>,
    /// `/duties`.
    pub duties: Vec<DutiesMsg>,
    /// `/tip/reference`.
    pub reference: Vec<TipMsg>,
    /// `/tip/estimated`.
    pub estimated: Vec<TipMsg>,
    /// `/tip/true`.
    pub true_tip: Vec<TipMsg>,
    /// `/load/estimate`.
    pub load: Vec<LoadMsg>,
    /// `/load/true`.
    pub true_load: Vec<LoadMsg>,
    /// `/reference/unreachable`.
    pub unreachable: Vec<UnreachableMsg>,
    /// Number of backbone points of the last `/robot/backbone` scene.
    pub last_backbone_points: usize,
    /// The entity ids of the last `/scene/world` (a task's world: `obstacle/NAME`,
    /// `object/NAME`, `target/NAME`).
    pub scene_entities: Vec<String>,
    /// `/body/clearance`.
    pub clearance: Vec<ClearanceMsg>,
}

impl LogData {
    /// Messages on `topic`.
    pub fn count(&self, topic: &str) -> usize {
        self.counts.get(topic).copied().unwrap_or(0)
    }
}

/// Reads a run log: every message of every complete chunk, and the metadata. A file cut short
/// (SIGKILL) is read up to its last complete chunk and reported with `complete = false`.
pub fn read_log(path: &Path) -> Result<LogData, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_log_bytes(path, &bytes)
}

/// [`read_log`] on bytes already in memory (`path` only names them in errors).
pub fn read_log_bytes(path: &Path, bytes: &[u8]) -> Result<LogData, LogError> {
    if bytes.len() < mcap::MAGIC.len() || &bytes[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(LogError::NotALog {
            path: path.to_path_buf(),
            reason: "no MCAP magic at the start".to_string(),
        });
    }
    let mut data = LogData {
        complete: mcap::read::footer(bytes).is_ok() && bytes.ends_with(mcap::MAGIC),
        ..LogData::default()
    };
    // Chunk CRCs checked: a flipped bit in a chunk is damage, not a message that decodes to
    // something else.
    let options = mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs;
    // Metadata records sit between chunks; a cut file ends the scan with an error.
    if let Ok(reader) = mcap::read::LinearReader::new_with_options(bytes, options) {
        for record in reader {
            match record {
                Ok(mcap::records::Record::Metadata(m)) => {
                    data.metadata.insert(m.name, m.metadata);
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    let stream =
        mcap::MessageStream::new_with_options(bytes, options).map_err(|source| LogError::Mcap {
            path: path.to_path_buf(),
            source,
        })?;
    for (read, message) in stream.enumerate() {
        let message = match message {
            Ok(m) => m,
            Err(e) => {
                // A chunk cut short (a file that did not finish: `complete` says so) or
                // damaged: everything before it has been read.
                if data.complete {
                    data.damage = Some(format!("unreadable after {read} messages: {e}"));
                }
                break;
            }
        };
        let topic = message.channel.topic.clone();
        // A message that does not parse is damage too (chunk CRCs are checked only at the
        // chunk's end, after its messages): what came before it is kept.
        if let Err(e) = add_message(&mut data, &topic, &message.data) {
            data.damage = Some(format!(
                "unreadable after {read} messages: message {} on {topic} does not parse: {e}",
                read + 1
            ));
            break;
        }
        *data.counts.entry(topic).or_insert(0) += 1;
    }
    Ok(data)
}

/// Files one message of `topic` in `data`.
fn add_message(data: &mut LogData, topic: &str, raw: &[u8]) -> Result<(), serde_json::Error> {
    match topic {
        topics::DESIRED_TENSIONS => data.desired.push(serde_json::from_slice(raw)?),
        topics::MEASURED_TENSIONS => data.measured.push(serde_json::from_slice(raw)?),
        topics::DUTIES => data.duties.push(serde_json::from_slice(raw)?),
        topics::REFERENCE_TIP => data.reference.push(serde_json::from_slice(raw)?),
        topics::ESTIMATED_TIP => data.estimated.push(serde_json::from_slice(raw)?),
        topics::TRUE_TIP => data.true_tip.push(serde_json::from_slice(raw)?),
        topics::LOAD => data.load.push(serde_json::from_slice(raw)?),
        topics::TRUE_LOAD => data.true_load.push(serde_json::from_slice(raw)?),
        topics::UNREACHABLE => data.unreachable.push(serde_json::from_slice(raw)?),
        topics::BACKBONE => {
            let v: Value = serde_json::from_slice(raw)?;
            data.last_backbone_points = v["entities"][0]["lines"][0]["points"]
                .as_array()
                .map_or(0, Vec::len);
        }
        topics::SCENE => {
            let v: Value = serde_json::from_slice(raw)?;
            data.scene_entities = v["entities"]
                .as_array()
                .map(|es| {
                    es.iter()
                        .filter_map(|e| e["id"].as_str().map(str::to_string))
                        .collect()
                })
                .unwrap_or_default();
        }
        topics::CLEARANCE => data.clearance.push(serde_json::from_slice(raw)?),
        _ => {}
    }
    Ok(())
}
