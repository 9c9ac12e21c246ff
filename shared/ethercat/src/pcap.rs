//! A pcap capture of the bus (`--bus-capture FILE`): every frame sent and received, with its
//! time, in the classic format Wireshark and tshark read (link type Ethernet).

use std::io::{self, BufWriter, Write};
use std::path::Path;

/// A capture being written. Frames are buffered (64 KiB), so a frame costs a copy, not a
/// syscall; [`Capture::finish`] flushes.
pub struct Capture {
    out: BufWriter<std::fs::File>,
    frames: u64,
}

impl Capture {
    /// Creates `path` with the pcap global header (microsecond times, snap length 65535).
    pub fn create(path: &Path) -> io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(&0xA1B2_C3D4u32.to_le_bytes())?;
        out.write_all(&2u16.to_le_bytes())?;
        out.write_all(&4u16.to_le_bytes())?;
        out.write_all(&0i32.to_le_bytes())?;
        out.write_all(&0u32.to_le_bytes())?;
        out.write_all(&65535u32.to_le_bytes())?;
        out.write_all(&1u32.to_le_bytes())?;
        Ok(Capture { out, frames: 0 })
    }

    /// Appends one frame seen at `unix_ns` (nanoseconds since 1970).
    pub fn frame(&mut self, unix_ns: u64, frame: &[u8]) -> io::Result<()> {
        let len = frame.len() as u32;
        self.out.write_all(&((unix_ns / 1_000_000_000) as u32).to_le_bytes())?;
        self.out
            .write_all(&((unix_ns % 1_000_000_000 / 1000) as u32).to_le_bytes())?;
        self.out.write_all(&len.to_le_bytes())?;
        self.out.write_all(&len.to_le_bytes())?;
        self.out.write_all(frame)?;
        self.frames += 1;
        Ok(())
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flushes the capture; the file is complete after this.
    pub fn finish(mut self) -> io::Result<u64> {
        self.out.flush()?;
        Ok(self.frames)
    }
}

/// Nanoseconds since 1970 (the capture's clock).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
