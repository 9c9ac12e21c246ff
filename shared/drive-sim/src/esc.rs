//! One SubDevice's EtherCAT Slave Controller (ETG.1000.4, and Beckhoff's ESC datasheet for the
//! register map): 8 KiB of memory, registers below 0x1000 and process RAM above, through which
//! each datagram of a passing frame is answered and counted.
//!
//! - Addressing: auto-increment (the position, incremented by every device), configured
//!   station address (0x0010), broadcast, and logical through the FMMUs (0x0600 + 16 n).
//! - Working counter: +1 for a read, +1 for a write, +3 for a read-write at one device; a
//!   logical read-write +1 if a read FMMU matched and +2 if a write FMMU did. A refused access
//!   (an empty mailbox read, a full mailbox written) leaves it unchanged.
//! - Read-only registers (type, features, DL status, AL status and code, sync-manager status,
//!   the EEPROM's status bits) keep their value whatever is written.
//! - The AL state machine (0x0120 / 0x0130 / 0x0134): INIT, PRE-OP, SAFE-OP, OP with the
//!   status codes of refused transitions; the sync-manager watchdog (0x0400, 0x0420).
//! - The SII EEPROM interface (0x0500-0x050F): reads of 8 bytes at a word address.
//! - The mailbox: a write reaching the last byte of SM0's window is a request, served by the
//!   caller ([`Esc::take_request`]); a reply put in SM1 is read once ([`Esc::put_reply`]).

use crate::coe::AlState;
use cdpr_ethercat::frame::{Command, Datagram};

pub const MEMORY: usize = 0x2000;

/// Registers.
pub mod reg {
    pub const TYPE: u16 = 0x0000;
    pub const FEATURES: u16 = 0x0008;
    pub const STATION_ADDRESS: u16 = 0x0010;
    pub const DL_STATUS: u16 = 0x0110;
    pub const AL_CONTROL: u16 = 0x0120;
    pub const AL_STATUS: u16 = 0x0130;
    pub const AL_STATUS_CODE: u16 = 0x0134;
    pub const WATCHDOG_DIVIDER: u16 = 0x0400;
    pub const WATCHDOG_PDI: u16 = 0x0410;
    pub const WATCHDOG_SM: u16 = 0x0420;
    pub const WATCHDOG_SM_STATUS: u16 = 0x0440;
    pub const EEPROM_CONFIG: u16 = 0x0500;
    pub const EEPROM_CONTROL: u16 = 0x0502;
    pub const EEPROM_ADDRESS: u16 = 0x0504;
    pub const EEPROM_DATA: u16 = 0x0508;
    pub const FMMU: u16 = 0x0600;
    pub const SM: u16 = 0x0800;
    pub const DC_RECEIVE_TIME: u16 = 0x0900;
    pub const DC_SYSTEM_TIME: u16 = 0x0910;
}

/// AL status codes (ETG.1000.6 table 11).
pub mod code {
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    pub const UNKNOWN_STATE: u16 = 0x0012;
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    pub const SM_WATCHDOG: u16 = 0x001B;
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
}

/// What a sync manager's registers say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncManager {
    pub start: u16,
    pub len: u16,
    pub control: u8,
    pub enabled: bool,
}

impl SyncManager {
    fn contains(&self, a: usize) -> bool {
        self.enabled
            && self.len > 0
            && a >= usize::from(self.start)
            && a < usize::from(self.start) + usize::from(self.len)
    }

    fn last(&self) -> usize {
        usize::from(self.start) + usize::from(self.len) - 1
    }
}

/// What an ESC's position in the line says about its ports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Port 1 leads to the next device.
    Middle,
    /// Port 1 is open: the frame turns back here.
    Last,
}

/// The process-data sizes the device behind the ESC needs to go to SAFE-OP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessData {
    pub output_bytes: u16,
    pub input_bytes: u16,
}

/// Counts of what the ESC saw (its part of the bus books).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EscBooks {
    pub datagrams: u64,
    pub refused_transitions: u64,
    pub watchdog_trips: u64,
    pub mailbox_requests: u64,
    /// Datagrams addressed to this ESC at an address it does not have (past its memory):
    /// answered with the working counter unchanged.
    pub unmapped: u64,
}

/// One emulated ESC.
pub struct Esc {
    mem: Box<[u8; MEMORY]>,
    sii: Vec<u8>,
    state: AlState,
    error: bool,
    code: u16,
    place: Place,
    process: ProcessData,
    /// The mailbox's fill: SM0 holds a request, SM1 a reply.
    sm0_full: bool,
    sm1_full: bool,
    request_pending: bool,
    /// When SM2 (the outputs) was last written, ns (the watchdog's start).
    last_outputs_ns: Option<u64>,
    /// Outputs were written by the frame being processed.
    outputs_written: bool,
    pub books: EscBooks,
}

impl Esc {
    /// An ESC in INIT with the SII image `sii`, at `place` in the line.
    pub fn new(sii: Vec<u8>, place: Place, process: ProcessData) -> Self {
        let mut esc = Esc {
            mem: Box::new([0; MEMORY]),
            sii,
            state: AlState::Init,
            error: false,
            code: 0,
            place,
            process,
            sm0_full: false,
            sm1_full: false,
            request_pending: false,
            last_outputs_ns: None,
            outputs_written: false,
            books: EscBooks::default(),
        };
        esc.mem[0] = 0x11; // type: an ET1100-like ESC
        esc.mem[1] = 0x02;
        esc.mem[4] = 8; // FMMUs
        esc.mem[5] = 8; // sync managers
        esc.mem[6] = 8; // process RAM, KiB
        esc.mem[7] = 0x0F; // ports 0 and 1 MII
        // Watchdog defaults: 100 us ticks, 100 ms for the sync managers and the PDI.
        esc.put16(reg::WATCHDOG_DIVIDER, 0x09C2);
        esc.put16(reg::WATCHDOG_PDI, 1000);
        esc.put16(reg::WATCHDOG_SM, 1000);
        esc.assert_read_only();
        esc
    }

    /// The process-data sizes the device now maps (after a remap in PRE-OP).
    pub fn set_process(&mut self, process: ProcessData) {
        self.process = process;
    }

    pub fn state(&self) -> AlState {
        self.state
    }

    /// The AL status code and whether the error flag is up.
    pub fn status(&self) -> (bool, u16) {
        (self.error, self.code)
    }

    pub fn station_address(&self) -> u16 {
        self.get16(reg::STATION_ADDRESS)
    }

    /// The sync manager `n` as its registers say.
    pub fn sync_manager(&self, n: usize) -> SyncManager {
        let at = usize::from(reg::SM) + 8 * n;
        SyncManager {
            start: u16::from_le_bytes([self.mem[at], self.mem[at + 1]]),
            len: u16::from_le_bytes([self.mem[at + 2], self.mem[at + 3]]),
            control: self.mem[at + 4],
            enabled: self.mem[at + 6] & 1 != 0,
        }
    }

    /// The outputs (SM2's window), if it is configured.
    pub fn outputs(&self) -> Option<&[u8]> {
        let sm = self.sync_manager(2);
        (sm.enabled && sm.len == self.process.output_bytes)
            .then(|| &self.mem[usize::from(sm.start)..usize::from(sm.start) + usize::from(sm.len)])
    }

    /// The inputs (SM3's window) for the device to fill.
    pub fn inputs_mut(&mut self) -> Option<&mut [u8]> {
        let sm = self.sync_manager(3);
        (sm.enabled && sm.len == self.process.input_bytes)
            .then(|| &mut self.mem[usize::from(sm.start)..usize::from(sm.start) + usize::from(sm.len)])
    }

    /// Whether the frame just processed wrote the outputs (and clears it).
    pub fn take_outputs_written(&mut self) -> bool {
        std::mem::take(&mut self.outputs_written)
    }

    /// Answers one datagram of a passing frame (see the module's text), at `now_ns`.
    pub fn process(&mut self, frame: &mut [u8], d: &mut Datagram, now_ns: u64) {
        self.books.datagrams += 1;
        let adp = d.adp();
        let ado = d.ado();
        let station = self.station_address();
        let (counted, wkc_add) = match d.command {
            Command::Nop => (false, 0),
            Command::Aprd | Command::Apwr | Command::Aprw | Command::Armw => {
                let here = adp == 0;
                d.set_address(frame, cdpr_ethercat::frame::station(adp.wrapping_add(1), ado));
                self.addressed(frame, d, here, now_ns)
            }
            Command::Fprd | Command::Fpwr | Command::Fprw | Command::Frmw => {
                self.addressed(frame, d, adp == station, now_ns)
            }
            Command::Brd | Command::Bwr | Command::Brw => {
                d.set_address(frame, cdpr_ethercat::frame::station(adp.wrapping_add(1), ado));
                self.addressed(frame, d, true, now_ns)
            }
            Command::Lrd | Command::Lwr | Command::Lrw => self.logical(frame, d, now_ns),
        };
        if counted {
            let wkc = d.wkc(frame).wrapping_add(wkc_add);
            d.set_wkc(frame, wkc);
        }
    }

    /// A register access at this device (`here`), or an ARMW/FRMW's write elsewhere.
    fn addressed(&mut self, frame: &mut [u8], d: &Datagram, here: bool, now_ns: u64) -> (bool, u16) {
        let ado = usize::from(d.ado());
        let data = d.data_mut(frame);
        if ado + data.len() > MEMORY {
            self.books.unmapped += u64::from(here);
            return (false, 0);
        }
        let (read, write, or) = match d.command {
            Command::Aprd | Command::Fprd => (here, false, false),
            Command::Brd => (true, false, true),
            Command::Apwr | Command::Fpwr | Command::Bwr => (false, here, false),
            Command::Aprw | Command::Fprw | Command::Brw => (here, here, false),
            // Read at the addressed device, write at the others.
            Command::Armw | Command::Frmw => (here, !here, false),
            _ => (false, false, false),
        };
        if !read && !write {
            return (false, 0);
        }
        if !self.access(ado, data, read, write, or, now_ns) {
            return (false, 0);
        }
        let wkc = match (read, write) {
            (true, true) => 3,
            _ => 1,
        };
        (true, wkc)
    }

    /// A logical access through the FMMUs.
    fn logical(&mut self, frame: &mut [u8], d: &Datagram, now_ns: u64) -> (bool, u16) {
        let start = u64::from(d.address);
        let end = start + d.len as u64;
        let (mut read_hit, mut write_hit) = (false, false);
        let data = d.data_mut(frame);
        // Writes first, from the frame's own data; then reads over them.
        for pass in [2u8, 1] {
            for n in 0..16 {
                let at = usize::from(reg::FMMU) + 16 * n;
                let f = &self.mem[at..at + 16];
                if f[12] & 1 == 0 {
                    continue;
                }
                let kind = f[11];
                let wants = match d.command {
                    Command::Lrd => 1,
                    Command::Lwr => 2,
                    _ => 3,
                };
                if kind & pass == 0 || wants & pass == 0 {
                    continue;
                }
                let lstart = u64::from(u32::from_le_bytes([f[0], f[1], f[2], f[3]]));
                let len = u64::from(u16::from_le_bytes([f[4], f[5]]));
                let pstart = u64::from(u16::from_le_bytes([f[8], f[9]]));
                let lo = start.max(lstart);
                let hi = end.min(lstart + len);
                if lo >= hi {
                    continue;
                }
                let phys = (pstart + lo - lstart) as usize;
                let bytes = &mut data[(lo - start) as usize..(hi - start) as usize];
                if phys + bytes.len() > MEMORY {
                    continue;
                }
                let ok = self.access(phys, bytes, pass == 1, pass == 2, false, now_ns);
                if ok {
                    if pass == 1 {
                        read_hit = true;
                    } else {
                        write_hit = true;
                    }
                }
            }
        }
        let wkc = u16::from(read_hit) + 2 * u16::from(write_hit);
        (wkc > 0, wkc)
    }

    /// Reads (or ORs) and/or writes memory at `at`; `false` when the ESC refuses it (a full
    /// mailbox written, an empty one read).
    fn access(&mut self, at: usize, data: &mut [u8], read: bool, write: bool, or: bool, now_ns: u64) -> bool {
        let end = at + data.len();
        let sm0 = self.sync_manager(0);
        let sm1 = self.sync_manager(1);
        let sm2 = self.sync_manager(2);
        let touches = |sm: &SyncManager| (at..end).any(|a| sm.contains(a));
        if write && touches(&sm0) && self.sm0_full {
            return false;
        }
        if read && touches(&sm1) && !self.sm1_full {
            return false;
        }
        if read && write {
            for (i, b) in data.iter_mut().enumerate() {
                std::mem::swap(b, &mut self.mem[at + i]);
            }
        } else if read && or {
            for (i, b) in data.iter_mut().enumerate() {
                *b |= self.mem[at + i];
            }
        } else if read {
            data.copy_from_slice(&self.mem[at..end]);
        } else if write {
            self.mem[at..end].copy_from_slice(data);
        }
        if write {
            if touches(&sm0) && (at..end).contains(&sm0.last()) {
                self.sm0_full = true;
                self.request_pending = true;
                self.books.mailbox_requests += 1;
            }
            if touches(&sm2) {
                self.outputs_written = true;
                self.last_outputs_ns = Some(now_ns);
            }
            self.after_write(at, end);
        }
        if read && touches(&sm1) && (at..end).contains(&sm1.last()) {
            self.sm1_full = false;
        }
        self.assert_read_only();
        true
    }

    /// What a register write sets off.
    fn after_write(&mut self, at: usize, end: usize) {
        let hit = |r: u16, len: usize| at < usize::from(r) + len && end > usize::from(r);
        if hit(reg::EEPROM_CONTROL, 2) {
            let control = self.get16(reg::EEPROM_CONTROL);
            if control & 0x0100 != 0 {
                // Read: 8 bytes from the word address.
                let word = self.get16(reg::EEPROM_ADDRESS) as usize;
                for i in 0..8 {
                    let b = self.sii.get(2 * word + i).copied().unwrap_or(0xFF);
                    self.mem[usize::from(reg::EEPROM_DATA) + i] = b;
                }
            }
            // The command is done at once (never busy); only the read-only bits stay.
            self.put16(reg::EEPROM_CONTROL, control & !0x0700);
        }
        if hit(reg::AL_CONTROL, 2) {
            let control = self.get16(reg::AL_CONTROL);
            self.request_state(control as u8);
        }
    }

    /// The AL state machine: a request written to 0x0120.
    fn request_state(&mut self, control: u8) {
        let acknowledge = control & 0x10 != 0;
        let requested = control & 0x0F;
        if acknowledge {
            self.error = false;
            self.code = 0;
        }
        let Some(to) = AlState::from_bits(requested) else {
            self.refuse(code::UNKNOWN_STATE);
            return;
        };
        if to == self.state {
            return;
        }
        if to > self.state && self.error {
            // An error must be acknowledged before going up.
            return;
        }
        use AlState::*;
        let refusal = match (self.state, to) {
            (_, Boot) => Some(code::BOOTSTRAP_NOT_SUPPORTED),
            (_, Init) => None,
            (Init, PreOp) => {
                let (m0, m1) = (self.sync_manager(0), self.sync_manager(1));
                (!(m0.enabled && m1.enabled && m0.len > 0 && m1.len > 0)).then_some(code::INVALID_MAILBOX_CONFIG)
            }
            (PreOp, SafeOp) => {
                let (out, inp) = (self.sync_manager(2), self.sync_manager(3));
                if self.process.output_bytes > 0 && !(out.enabled && out.len == self.process.output_bytes) {
                    Some(code::INVALID_OUTPUT_CONFIG)
                } else if self.process.input_bytes > 0 && !(inp.enabled && inp.len == self.process.input_bytes) {
                    Some(code::INVALID_INPUT_CONFIG)
                } else {
                    None
                }
            }
            (SafeOp, Op) => None,
            (Op | SafeOp, PreOp) | (Op, SafeOp) => None,
            _ => Some(code::INVALID_STATE_CHANGE),
        };
        match refusal {
            Some(c) => self.refuse(c),
            None => {
                if to == Op {
                    // The watchdog starts at the transition.
                    self.last_outputs_ns = None;
                }
                if to <= PreOp {
                    self.last_outputs_ns = None;
                }
                if to == Init {
                    self.sm0_full = false;
                    self.sm1_full = false;
                    self.request_pending = false;
                }
                self.state = to;
            }
        }
    }

    fn refuse(&mut self, code: u16) {
        self.error = true;
        self.code = code;
        self.books.refused_transitions += 1;
        self.assert_read_only();
    }

    /// The sync-manager watchdog at `now_ns`: in OP with SM2's watchdog enabled, outputs
    /// missing for its time take the device to SAFE-OP with error 0x001B. `true` when it
    /// tripped now.
    pub fn check_watchdog(&mut self, now_ns: u64) -> bool {
        if self.state != AlState::Op {
            return false;
        }
        let sm2 = self.sync_manager(2);
        let ticks = u64::from(self.get16(reg::WATCHDOG_SM));
        if sm2.control & 0x40 == 0 || ticks == 0 {
            return false;
        }
        let tick_ns = (u64::from(self.get16(reg::WATCHDOG_DIVIDER)) + 2) * 40;
        let since = *self.last_outputs_ns.get_or_insert(now_ns);
        if now_ns.saturating_sub(since) <= ticks * tick_ns {
            return false;
        }
        self.state = AlState::SafeOp;
        self.books.watchdog_trips += 1;
        self.refuse(code::SM_WATCHDOG);
        true
    }

    /// A mailbox request waiting to be served (the SM0 window); call [`Esc::put_reply`] after.
    pub fn take_request(&mut self) -> Option<[u8; 256]> {
        if !self.request_pending {
            return None;
        }
        self.request_pending = false;
        let sm0 = self.sync_manager(0);
        let mut out = [0u8; 256];
        let n = usize::from(sm0.len).min(256);
        out[..n].copy_from_slice(&self.mem[usize::from(sm0.start)..usize::from(sm0.start) + n]);
        // The request is taken: SM0 may be written again.
        self.sm0_full = false;
        self.assert_read_only();
        Some(out)
    }

    /// SM1's length (the reply's buffer).
    pub fn reply_len(&self) -> usize {
        usize::from(self.sync_manager(1).len)
    }

    /// Puts a reply in SM1; `false` when SM1 still holds one not read.
    pub fn put_reply(&mut self, reply: &[u8]) -> bool {
        if self.sm1_full {
            return false;
        }
        let sm1 = self.sync_manager(1);
        let n = usize::from(sm1.len).min(reply.len());
        let start = usize::from(sm1.start);
        self.mem[start..start + n].copy_from_slice(&reply[..n]);
        self.sm1_full = true;
        self.assert_read_only();
        true
    }

    /// Whether SM1 holds a reply not read yet.
    pub fn reply_waiting(&self) -> bool {
        self.sm1_full
    }

    /// Takes the link of port 0 down or up (a cut cable seen from this device).
    pub fn set_place(&mut self, place: Place) {
        self.place = place;
        self.assert_read_only();
    }

    fn assert_read_only(&mut self) {
        // Features: no distributed clocks (bit 2 clear), 8-byte EEPROM reads.
        self.put16(reg::FEATURES, 0x0000);
        let dl = match self.place {
            // Port 0 and 1 links up with communication; ports 2 and 3 closed.
            Place::Middle => 0x0230 | 0x0800 | 0x5000,
            // Port 1 open: its loop closed.
            Place::Last => 0x0210 | 0x0400 | 0x5000,
        };
        self.put16(reg::DL_STATUS, dl);
        let status = self.state as u16 | if self.error { 0x10 } else { 0 };
        self.put16(reg::AL_STATUS, status);
        self.put16(reg::AL_STATUS_CODE, self.code);
        for n in 0..2 {
            let at = usize::from(reg::SM) + 8 * n + 5;
            let full = if n == 0 { self.sm0_full } else { self.sm1_full };
            self.mem[at] = if full { 0x08 } else { 0x00 };
        }
        let control = self.get16(reg::EEPROM_CONTROL);
        // Bit 6: 8-byte reads; bits 11-15 (errors, busy) clear.
        self.put16(reg::EEPROM_CONTROL, (control & 0x07BF) | 0x0040);
    }

    fn get16(&self, r: u16) -> u16 {
        let a = usize::from(r);
        u16::from_le_bytes([self.mem[a], self.mem[a + 1]])
    }

    fn put16(&mut self, r: u16, v: u16) {
        let a = usize::from(r);
        self.mem[a..a + 2].copy_from_slice(&v.to_le_bytes());
    }
}
