//! CANopen over EtherCAT: the SDO server behind a SubDevice's mailbox (ETG.1000.6 §5.6).
//!
//! A request is a mailbox header (length, address, channel, type 3 = CoE with a counter), a CoE
//! header (service 2 = SDO request) and the SDO: a command byte, index, subindex, 4 data bytes
//! (more for a sized download). Expedited and sized uploads and downloads are served; segmented
//! transfers and complete access are refused with their abort codes, as a small drive would.

/// Why an SDO was refused: the abort codes of CiA 301.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abort {
    /// Unsupported access (complete access, segmented transfer).
    Unsupported,
    WriteReadOnly,
    ReadWriteOnly,
    NoObject,
    NoSubindex,
    /// The data's length does not match the object's.
    Length,
    /// The value is outside the object's range.
    Range,
    /// Not in the present device state (mapping outside PRE-OP).
    State,
    /// Command specifier not valid.
    Command,
}

impl Abort {
    pub fn code(self) -> u32 {
        match self {
            Abort::Unsupported => 0x0601_0000,
            Abort::ReadWriteOnly => 0x0601_0001,
            Abort::WriteReadOnly => 0x0601_0002,
            Abort::NoObject => 0x0602_0000,
            Abort::Length => 0x0607_0010,
            Abort::NoSubindex => 0x0609_0011,
            Abort::Range => 0x0609_0030,
            Abort::State => 0x0800_0022,
            Abort::Command => 0x0504_0001,
        }
    }
}

/// The AL state an SDO arrives in (what may be written depends on it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum AlState {
    Init = 1,
    PreOp = 2,
    Boot = 3,
    SafeOp = 4,
    Op = 8,
}

impl AlState {
    pub fn from_bits(v: u8) -> Option<Self> {
        Some(match v {
            1 => AlState::Init,
            2 => AlState::PreOp,
            3 => AlState::Boot,
            4 => AlState::SafeOp,
            8 => AlState::Op,
            _ => return None,
        })
    }
}

/// An object dictionary an SDO server reads and writes.
pub trait Dictionary {
    /// Reads `index:sub` into `out`; returns its length in bytes.
    fn upload(&self, index: u16, sub: u8, out: &mut [u8; 64]) -> Result<usize, Abort>;
    /// Writes `data` to `index:sub` in `state`.
    fn download(&mut self, index: u16, sub: u8, data: &[u8], state: AlState) -> Result<(), Abort>;
}

/// Mailbox type of CoE.
pub const MAILBOX_COE: u8 = 3;
const SERVICE_EMERGENCY: u16 = 1;
const SERVICE_SDO_REQUEST: u16 = 2;
const SERVICE_SDO_RESPONSE: u16 = 3;
/// The mailbox and CoE headers.
const HEADERS: usize = 8;

/// Serves the mailbox request in `request` (a whole SM0 window): writes the reply into `reply`
/// (the SM1 window's length) and returns its mailbox length, or `None` for a request that
/// gets no reply (not CoE, not an SDO request, shorter than its headers).
pub fn serve(request: &[u8], dict: &mut impl Dictionary, state: AlState, reply: &mut [u8]) -> Option<usize> {
    if request.len() < HEADERS + 8 || reply.len() < HEADERS + 8 + 4 {
        return None;
    }
    let len = usize::from(u16::from_le_bytes([request[0], request[1]]));
    let kind = request[5] & 0x0F;
    let counter = (request[5] >> 4) & 0x07;
    let coe = u16::from_le_bytes([request[6], request[7]]);
    if kind != MAILBOX_COE || coe >> 12 != SERVICE_SDO_REQUEST || len < 10 || 6 + len > request.len() {
        return None;
    }
    let sdo = &request[HEADERS..6 + len];
    let command = sdo[0];
    let index = u16::from_le_bytes([sdo[1], sdo[2]]);
    let sub = sdo[3];
    reply.fill(0);
    let answer = if command & 0x10 != 0 {
        Err(Abort::Unsupported)
    } else {
        match command >> 5 {
            // Download initiate.
            1 => download(sdo, index, sub, dict, state).map(|()| (0x60, 0)),
            // Upload initiate.
            2 => upload(index, sub, dict, &mut reply[HEADERS + 4..]),
            _ => Err(Abort::Command),
        }
    };
    // An abort is an "Abort SDO Transfer" request (CoE service 2), not a response
    // (ETG.1000.6 5.6.2.7: SOEM takes a response with command 0x80 for a sized upload).
    let (cmd, extra, service) = match answer {
        Ok((cmd, extra)) => (cmd, extra, SERVICE_SDO_RESPONSE),
        Err(abort) => {
            reply[HEADERS + 4..HEADERS + 8].copy_from_slice(&abort.code().to_le_bytes());
            (0x80, 0, SERVICE_SDO_REQUEST)
        }
    };
    reply[HEADERS] = cmd;
    reply[HEADERS + 1..HEADERS + 3].copy_from_slice(&index.to_le_bytes());
    reply[HEADERS + 3] = sub;
    let mailbox_len = 10 + extra;
    header(reply, mailbox_len, counter, service);
    Some(mailbox_len)
}

/// An emergency message (CoE service 1): error code, error register, 5 manufacturer bytes.
pub fn emergency(reply: &mut [u8], code: u16, register: u8, counter: u8) -> usize {
    reply.fill(0);
    reply[HEADERS..HEADERS + 2].copy_from_slice(&code.to_le_bytes());
    reply[HEADERS + 2] = register;
    header(reply, 10, counter, SERVICE_EMERGENCY);
    10
}

fn header(reply: &mut [u8], mailbox_len: usize, counter: u8, service: u16) {
    reply[0..2].copy_from_slice(&(mailbox_len as u16).to_le_bytes());
    reply[2..4].copy_from_slice(&0u16.to_le_bytes());
    reply[4] = 0;
    reply[5] = MAILBOX_COE | (counter << 4);
    reply[6..8].copy_from_slice(&(service << 12).to_le_bytes());
}

fn download(sdo: &[u8], index: u16, sub: u8, dict: &mut impl Dictionary, state: AlState) -> Result<(), Abort> {
    let command = sdo[0];
    let expedited = command & 0x02 != 0;
    let sized = command & 0x01 != 0;
    let data = if expedited {
        let n = if sized {
            4 - usize::from((command >> 2) & 0x03)
        } else {
            4
        };
        &sdo[4..4 + n]
    } else {
        // A sized (normal) download: the size, then the data in this mailbox.
        if !sized {
            return Err(Abort::Unsupported);
        }
        let size = u32::from_le_bytes([sdo[4], sdo[5], sdo[6], sdo[7]]) as usize;
        sdo.get(8..8 + size).ok_or(Abort::Unsupported)?
    };
    dict.download(index, sub, data, state)
}

/// Writes the uploaded value after the SDO header (`out` starts at its data bytes) and returns
/// the reply's command byte and the bytes beyond an expedited reply.
fn upload(index: u16, sub: u8, dict: &mut impl Dictionary, out: &mut [u8]) -> Result<(u8, usize), Abort> {
    let mut value = [0u8; 64];
    let n = dict.upload(index, sub, &mut value)?;
    if n <= 4 {
        out[..n].copy_from_slice(&value[..n]);
        Ok((0x43 | (((4 - n) as u8) << 2), 0))
    } else {
        // A sized upload: the size, then the data (it must fit the mailbox).
        if out.len() < 4 + n {
            return Err(Abort::Unsupported);
        }
        out[..4].copy_from_slice(&(n as u32).to_le_bytes());
        out[4..4 + n].copy_from_slice(&value[..n]);
        Ok((0x41, n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One u16 object 0x6040 (writable) and one u32 0x6076 (read-only).
    struct Two {
        cw: u16,
    }

    impl Dictionary for Two {
        fn upload(&self, index: u16, sub: u8, out: &mut [u8; 64]) -> Result<usize, Abort> {
            match (index, sub) {
                (0x6040, 0) => {
                    out[..2].copy_from_slice(&self.cw.to_le_bytes());
                    Ok(2)
                }
                (0x6076, 0) => {
                    out[..4].copy_from_slice(&640u32.to_le_bytes());
                    Ok(4)
                }
                (0x6040 | 0x6076, _) => Err(Abort::NoSubindex),
                _ => Err(Abort::NoObject),
            }
        }

        fn download(&mut self, index: u16, sub: u8, data: &[u8], _: AlState) -> Result<(), Abort> {
            match (index, sub, data.len()) {
                (0x6040, 0, 2) => {
                    self.cw = u16::from_le_bytes([data[0], data[1]]);
                    Ok(())
                }
                (0x6040, 0, _) => Err(Abort::Length),
                (0x6076, _, _) => Err(Abort::WriteReadOnly),
                _ => Err(Abort::NoObject),
            }
        }
    }

    fn request(command: u8, index: u16, sub: u8, data: [u8; 4]) -> [u8; 128] {
        let mut r = [0u8; 128];
        r[0] = 10;
        r[5] = MAILBOX_COE | (5 << 4);
        r[6..8].copy_from_slice(&(2u16 << 12).to_le_bytes());
        r[8] = command;
        r[9..11].copy_from_slice(&index.to_le_bytes());
        r[11] = sub;
        r[12..16].copy_from_slice(&data);
        r
    }

    #[test]
    fn an_expedited_download_then_upload_round_trips_and_echoes_the_counter() {
        let mut d = Two { cw: 0 };
        let mut reply = [0u8; 128];
        let n = serve(
            &request(0x2B, 0x6040, 0, [0x0F, 0, 0, 0]),
            &mut d,
            AlState::PreOp,
            &mut reply,
        );
        assert_eq!(n, Some(10));
        assert_eq!((reply[5], reply[8]), (MAILBOX_COE | (5 << 4), 0x60));
        assert_eq!(d.cw, 0x0F);
        serve(&request(0x40, 0x6040, 0, [0; 4]), &mut d, AlState::PreOp, &mut reply);
        assert_eq!((reply[8], reply[12], reply[13]), (0x4B, 0x0F, 0));
        serve(&request(0x40, 0x6076, 0, [0; 4]), &mut d, AlState::PreOp, &mut reply);
        assert_eq!(reply[8], 0x43);
        assert_eq!(u32::from_le_bytes([reply[12], reply[13], reply[14], reply[15]]), 640);
    }

    #[test]
    fn refusals_carry_their_abort_codes() {
        let mut d = Two { cw: 0 };
        let mut reply = [0u8; 128];
        for (req, code) in [
            (request(0x40, 0x1234, 0, [0; 4]), 0x0602_0000u32),
            (request(0x40, 0x6040, 3, [0; 4]), 0x0609_0011),
            (request(0x23, 0x6076, 0, [1, 0, 0, 0]), 0x0601_0002),
            (request(0x2F, 0x6040, 0, [1, 0, 0, 0]), 0x0607_0010),
            (request(0x50, 0x6040, 0, [0; 4]), 0x0601_0000),
        ] {
            serve(&req, &mut d, AlState::PreOp, &mut reply);
            assert_eq!(reply[8], 0x80);
            assert_eq!(u16::from_le_bytes([reply[6], reply[7]]) >> 12, SERVICE_SDO_REQUEST);
            assert_eq!(u32::from_le_bytes([reply[12], reply[13], reply[14], reply[15]]), code);
        }
    }
}
