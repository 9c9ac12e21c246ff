//! EtherCAT frames and their datagrams (ETG.1000.4), read and answered in place.
//!
//! An Ethernet II frame of EtherType 0x88A4 carries a 2-byte EtherCAT header (11-bit length,
//! type 1) and one or more datagrams: command, index, a 32-bit address (position or station
//! address and register offset, or a logical address), an 11-bit length with the more-follows
//! bit, an interrupt word, the data and the working counter. A SubDevice reads and writes the
//! data and the counter as the frame passes and changes nothing else, so a datagram here is a
//! view into the frame's own bytes: [`Datagrams`] walks them without copying or allocating.

/// The EtherType of EtherCAT.
pub const ETHERTYPE: u16 = 0x88A4;
/// Destination, source and EtherType.
pub const ETHERNET_HEADER: usize = 14;
/// The EtherCAT frame header.
pub const FRAME_HEADER: usize = 2;
/// Command, index, address, length and interrupt.
pub const DATAGRAM_HEADER: usize = 10;
/// The working counter after the data.
pub const WKC_LEN: usize = 2;

/// A datagram's command (the ones a MainDevice sends to SubDevices).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Nop,
    /// Auto-increment (position) addressed read, write, read-write.
    Aprd,
    Apwr,
    Aprw,
    /// Configured-address (station) addressed.
    Fprd,
    Fpwr,
    Fprw,
    /// Broadcast.
    Brd,
    Bwr,
    Brw,
    /// Logical (through the FMMUs).
    Lrd,
    Lwr,
    Lrw,
    /// Read at the addressed device, write at every other (auto-increment or station address).
    Armw,
    Frmw,
}

impl Command {
    pub fn from_code(code: u8) -> Option<Self> {
        use Command::*;
        Some(match code {
            0 => Nop,
            1 => Aprd,
            2 => Apwr,
            3 => Aprw,
            4 => Fprd,
            5 => Fpwr,
            6 => Fprw,
            7 => Brd,
            8 => Bwr,
            9 => Brw,
            10 => Lrd,
            11 => Lwr,
            12 => Lrw,
            13 => Armw,
            14 => Frmw,
            _ => return None,
        })
    }

    pub fn code(self) -> u8 {
        use Command::*;
        match self {
            Nop => 0,
            Aprd => 1,
            Apwr => 2,
            Aprw => 3,
            Fprd => 4,
            Fpwr => 5,
            Fprw => 6,
            Brd => 7,
            Bwr => 8,
            Brw => 9,
            Lrd => 10,
            Lwr => 11,
            Lrw => 12,
            Armw => 13,
            Frmw => 14,
        }
    }
}

/// Why bytes are not an EtherCAT frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("{0} bytes is shorter than an Ethernet and EtherCAT header")]
    Short(usize),
    #[error("EtherType {0:#06x} is not EtherCAT's 0x88a4")]
    NotEthercat(u16),
    #[error("EtherCAT frame type {0} is not 1 (datagrams)")]
    FrameType(u8),
    #[error("the EtherCAT header says {said} bytes of datagrams, the frame has {has}")]
    Length { said: usize, has: usize },
    #[error("datagram {index} at byte {offset} runs past the frame's datagrams")]
    Datagram { index: usize, offset: usize },
    #[error("datagram {index} has command code {code}, which is not one of ETG.1000's")]
    UnknownCommand { index: usize, code: u8 },
}

/// Where one datagram sits in its frame, and what its header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Datagram {
    pub command: Command,
    pub index: u8,
    /// The 32-bit address field: ADP in the low word and ADO in the high word, or a logical
    /// address.
    pub address: u32,
    /// Its data: `data_at..data_at + len` of the frame.
    pub data_at: usize,
    pub len: usize,
    /// The working counter's offset in the frame.
    pub wkc_at: usize,
}

impl Datagram {
    /// The position or station address (auto-increment and configured addressing).
    pub fn adp(&self) -> u16 {
        self.address as u16
    }

    /// The register offset (auto-increment and configured addressing).
    pub fn ado(&self) -> u16 {
        (self.address >> 16) as u16
    }

    pub fn data<'f>(&self, frame: &'f [u8]) -> &'f [u8] {
        &frame[self.data_at..self.data_at + self.len]
    }

    pub fn data_mut<'f>(&self, frame: &'f mut [u8]) -> &'f mut [u8] {
        &mut frame[self.data_at..self.data_at + self.len]
    }

    pub fn wkc(&self, frame: &[u8]) -> u16 {
        u16::from_le_bytes([frame[self.wkc_at], frame[self.wkc_at + 1]])
    }

    pub fn set_wkc(&self, frame: &mut [u8], wkc: u16) {
        frame[self.wkc_at..self.wkc_at + 2].copy_from_slice(&wkc.to_le_bytes());
    }

    /// Rewrites the address field (an auto-increment address is incremented by each device).
    pub fn set_address(&mut self, frame: &mut [u8], address: u32) {
        self.address = address;
        let at = self.data_at - DATAGRAM_HEADER + 2;
        frame[at..at + 4].copy_from_slice(&address.to_le_bytes());
    }
}

/// The datagrams of a frame, in order; checked once by [`Datagrams::new`].
#[derive(Debug, Clone, Copy)]
pub struct Datagrams {
    at: usize,
    end: usize,
    more: bool,
}

impl Datagrams {
    /// Checks the Ethernet and EtherCAT headers and every datagram's bounds and command.
    pub fn new(frame: &[u8]) -> Result<Self, FrameError> {
        if frame.len() < ETHERNET_HEADER + FRAME_HEADER {
            return Err(FrameError::Short(frame.len()));
        }
        let ethertype = u16::from_be_bytes([frame[12], frame[13]]);
        if ethertype != ETHERTYPE {
            return Err(FrameError::NotEthercat(ethertype));
        }
        let header = u16::from_le_bytes([frame[14], frame[15]]);
        let frame_type = (header >> 12) as u8;
        if frame_type != 1 {
            return Err(FrameError::FrameType(frame_type));
        }
        let said = usize::from(header & 0x07FF);
        let start = ETHERNET_HEADER + FRAME_HEADER;
        if start + said > frame.len() {
            return Err(FrameError::Length {
                said,
                has: frame.len() - start,
            });
        }
        let all = Datagrams {
            at: start,
            end: start + said,
            more: true,
        };
        // Checked once here, so iterating cannot fail.
        let mut walk = all;
        let mut index = 0;
        while walk.more {
            let offset = walk.at;
            match walk.step(frame) {
                Some(Ok(_)) => index += 1,
                Some(Err(code)) => return Err(FrameError::UnknownCommand { index, code }),
                None => return Err(FrameError::Datagram { index, offset }),
            }
        }
        Ok(all)
    }

    /// The next datagram, `None` past the last (or for bytes that were not checked).
    pub fn next(&mut self, frame: &[u8]) -> Option<Datagram> {
        if !self.more {
            return None;
        }
        self.step(frame)?.ok()
    }

    fn step(&mut self, frame: &[u8]) -> Option<Result<Datagram, u8>> {
        let h = frame.get(self.at..self.at + DATAGRAM_HEADER)?;
        let len_word = u16::from_le_bytes([h[6], h[7]]);
        let len = usize::from(len_word & 0x07FF);
        let data_at = self.at + DATAGRAM_HEADER;
        let wkc_at = data_at + len;
        if wkc_at + WKC_LEN > self.end {
            return None;
        }
        self.more = len_word & 0x8000 != 0;
        self.at = wkc_at + WKC_LEN;
        let Some(command) = Command::from_code(h[0]) else {
            return Some(Err(h[0]));
        };
        Some(Ok(Datagram {
            command,
            index: h[1],
            address: u32::from_le_bytes([h[2], h[3], h[4], h[5]]),
            data_at,
            len,
            wkc_at,
        }))
    }
}

/// Builds frames (a MainDevice's side: tests, the benchmark's ping-pong).
#[derive(Debug, Default)]
pub struct FrameBuilder {
    bytes: Vec<u8>,
    last_len_at: Option<usize>,
}

impl FrameBuilder {
    /// A frame from `source` to the broadcast address.
    pub fn new(source: [u8; 6]) -> Self {
        let mut bytes = Vec::with_capacity(128);
        bytes.extend_from_slice(&[0xFF; 6]);
        bytes.extend_from_slice(&source);
        bytes.extend_from_slice(&ETHERTYPE.to_be_bytes());
        bytes.extend_from_slice(&[0, 0]);
        FrameBuilder {
            bytes,
            last_len_at: None,
        }
    }

    /// Appends a datagram with `data` and a working counter of 0.
    pub fn push(mut self, command: Command, index: u8, address: u32, data: &[u8]) -> Self {
        if let Some(at) = self.last_len_at {
            self.bytes[at + 1] |= 0x80;
        }
        self.bytes.push(command.code());
        self.bytes.push(index);
        self.bytes.extend_from_slice(&address.to_le_bytes());
        self.last_len_at = Some(self.bytes.len());
        self.bytes
            .extend_from_slice(&(data.len() as u16 & 0x07FF).to_le_bytes());
        self.bytes.extend_from_slice(&[0, 0]);
        self.bytes.extend_from_slice(data);
        self.bytes.extend_from_slice(&[0, 0]);
        self
    }

    pub fn build(mut self) -> Vec<u8> {
        let len = (self.bytes.len() - ETHERNET_HEADER - FRAME_HEADER) as u16;
        let header = (len & 0x07FF) | (1 << 12);
        self.bytes[14..16].copy_from_slice(&header.to_le_bytes());
        self.bytes
    }
}

/// A station-addressed (or auto-increment) address field.
pub fn station(adp: u16, ado: u16) -> u32 {
    u32::from(adp) | (u32::from(ado) << 16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_built_frame_reads_back_datagram_by_datagram() {
        let frame = FrameBuilder::new([0x10; 6])
            .push(Command::Brd, 7, station(0, 0x0130), &[0, 0])
            .push(Command::Lrw, 8, 0x1234, &[1, 2, 3])
            .build();
        let mut walk = Datagrams::new(&frame).expect("a frame");
        let a = walk.next(&frame).expect("first");
        assert_eq!((a.command, a.index, a.ado(), a.len), (Command::Brd, 7, 0x0130, 2));
        let b = walk.next(&frame).expect("second");
        assert_eq!(
            (b.command, b.address, b.data(&frame)),
            (Command::Lrw, 0x1234, &[1u8, 2, 3][..])
        );
        assert_eq!(walk.next(&frame), None);
    }

    #[test]
    fn a_frame_with_a_datagram_past_its_end_is_refused() {
        let mut frame = FrameBuilder::new([0x10; 6])
            .push(Command::Fprd, 1, station(0x1000, 0x0130), &[0, 0])
            .build();
        // The datagram claims 40 bytes of data.
        frame[16 + 6] = 40;
        assert!(matches!(
            Datagrams::new(&frame),
            Err(FrameError::Datagram { index: 0, .. })
        ));
        let mut other = frame.clone();
        other[12] = 0x08;
        assert!(matches!(Datagrams::new(&other), Err(FrameError::NotEthercat(0x08A4))));
    }
}
