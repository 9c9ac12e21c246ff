//! A recording whose writer was killed (SIGKILL, a power cut) made whole again: the file is cut
//! after its last complete record and closed with a data-end record and a footer without a
//! summary, so that any MCAP reader opens it and reads every complete message (in a chunked
//! file, every message of the complete chunks). What the writer had not yet written out of its
//! buffer is lost. MCAP allows a file
//! without a summary section (the footer's `summary_start` 0): readers then scan it.
//!
//! Records are `opcode (u8), length (u64 LE), body`, after the 8-byte magic; see the MCAP
//! specification, "Records".

use crate::RecordError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The MCAP magic, at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_FOOTER: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;

/// What the recovery did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recovery {
    /// The file ended with its footer and magic already: nothing to do.
    Complete,
    /// Cut after its last complete record and closed.
    Closed {
        /// Bytes kept (the complete records), and the file's length before.
        kept: u64,
        length: u64,
        /// Complete chunks kept.
        chunks: u64,
    },
}

/// Makes the recording at `path` readable if its writer did not close it (see the module's
/// text). A file that is not MCAP at all is an error, and is left as it is.
pub fn recover(path: &Path) -> Result<Recovery, RecordError> {
    let content = |what: String| RecordError::Content {
        path: path.to_path_buf(),
        what,
    };
    let bytes = crate::read_file(path)?;
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(content(format!(
            "{} bytes, not starting with the MCAP magic: not a recording to recover",
            bytes.len()
        )));
    }
    if bytes.len() >= 2 * MAGIC.len() && bytes.ends_with(MAGIC) {
        return Ok(Recovery::Complete);
    }
    let (kept, chunks, ended) = complete_records(&bytes);
    let mut tail = Vec::with_capacity(64);
    if !ended {
        // Data end: its CRC of the data section, 0 = not computed.
        record(&mut tail, OP_DATA_END, &0u32.to_le_bytes());
    }
    // Footer: no summary (summary_start 0, summary_offset_start 0), summary CRC 0.
    let mut footer = [0u8; 20];
    footer[16..].copy_from_slice(&0u32.to_le_bytes());
    record(&mut tail, OP_FOOTER, &footer);
    tail.extend_from_slice(MAGIC);
    write_replacing(path, &bytes[..kept], &tail)?;
    Ok(Recovery::Closed {
        kept: kept as u64,
        length: bytes.len() as u64,
        chunks,
    })
}

/// Where the complete records end (after the magic), how many chunks they hold, and whether the
/// last of them is a data-end record (the writer had begun its summary).
fn complete_records(bytes: &[u8]) -> (usize, u64, bool) {
    let mut at = MAGIC.len();
    let mut chunks = 0;
    while let Some(header) = bytes.get(at..at + 9) {
        let op = header[0];
        let length = u64::from_le_bytes(header[1..9].try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(length)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .filter(|&e| e <= bytes.len())
        else {
            break;
        };
        if op == OP_DATA_END {
            // What follows is the summary, perhaps cut: the data section ends here.
            return (end, chunks, true);
        }
        chunks += u64::from(op == OP_CHUNK);
        at = end;
    }
    (at, chunks, false)
}

fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// Writes `head` and `tail` to a file beside `path` and renames it over `path`, so that a
/// failure halfway leaves the original.
fn write_replacing(path: &Path, head: &[u8], tail: &[u8]) -> Result<(), RecordError> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".recovering");
    let temporary = path.with_file_name(name);
    let write = |target: &PathBuf| -> std::io::Result<()> {
        let mut f = std::fs::File::create(target)?;
        f.write_all(head)?;
        f.write_all(tail)?;
        f.sync_all()?;
        std::fs::rename(target, path)
    };
    write(&temporary).map_err(|source| {
        let _ = std::fs::remove_file(&temporary);
        RecordError::Flush {
            path: path.to_path_buf(),
            source,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small complete MCAP file of a few chunks, written by the mcap crate.
    fn complete() -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .chunk_size(Some(256))
            .create(&mut out)
            .expect("writer");
        let channel = w
            .add_channel(0, "/tick", "json", &std::collections::BTreeMap::new())
            .expect("channel");
        for i in 0..200u64 {
            let data = format!("{{\"tick\":{i}}}");
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: i,
                    publish_time: i,
                },
                data.as_bytes(),
            )
            .expect("message");
        }
        w.finish().expect("finish");
        drop(w);
        out.into_inner()
    }

    fn messages(bytes: &[u8]) -> Vec<u64> {
        mcap::MessageStream::new(bytes)
            .expect("a readable file")
            .map(|m| m.expect("a message").log_time)
            .collect()
    }

    #[test]
    fn a_file_cut_anywhere_opens_in_mcaps_reader_with_every_complete_chunks_messages() {
        let whole = complete();
        let all = messages(&whole);
        assert_eq!(all.len(), 200);
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("cut.mcap");
        let mut seen_chunks = std::collections::BTreeSet::new();
        for cut in (9..whole.len() - 1).step_by(37) {
            std::fs::write(&path, &whole[..cut]).expect("write");
            let recovery = recover(&path).expect("recovered");
            let fixed = std::fs::read(&path).expect("read");
            // The mcap crate's own reader (magic at both ends), and its summary reader.
            let got = messages(&fixed);
            assert!(mcap::read::Summary::read(&fixed).is_ok(), "cut at {cut}");
            assert_eq!(got[..], all[..got.len()], "cut at {cut}: a prefix, in order");
            if let Recovery::Closed { chunks, .. } = recovery {
                seen_chunks.insert(chunks);
            }
        }
        assert!(seen_chunks.len() > 3, "cuts fell into too few chunks: {seen_chunks:?}");
        std::fs::write(&path, &whole).expect("write");
        assert_eq!(recover(&path).expect("complete"), Recovery::Complete);
        assert_eq!(
            std::fs::read(&path).expect("read"),
            whole,
            "a complete file is left alone"
        );
        std::fs::write(&path, b"not mcap").expect("write");
        assert!(recover(&path).is_err());
        assert_eq!(std::fs::read(&path).expect("read"), b"not mcap");
    }
}
