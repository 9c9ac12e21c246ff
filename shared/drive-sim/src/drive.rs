//! The device behind each emulated ESC: a CiA 402 servo drive in cyclic synchronous torque,
//! with a holding brake, on a winch whose drum winds one cable.
//!
//! - Its object dictionary ([`Dictionary`]): identity, PDO mapping and assignment (writable in
//!   PRE-OP), the profile's objects with their types, access and ranges.
//! - Its state machine ([`cia402::device_transition`]), stepped once per process-data cycle
//!   from the controlword; faults it raises itself: the outputs lost in OP (the sync-manager
//!   watchdog, code 0x8130 here), the motor over 0x6080 (0x8400), an injected fault.
//! - Torque: the target (0x6071) clamped to 0x6072 and applied at once, only in "operation
//!   enabled" with mode 10. The tension it gives is torque x gear / drum radius.
//! - The brake: closed but in "operation enabled"; it opens [`BRAKE_OPEN_S`] after the enable
//!   (the cable held meanwhile) and closes in [`BRAKE_CLOSE_S`]. On a quick stop (0x605A = 1,
//!   2, 5, 6), a disable, and a fault with 0x605E = 1 or 2, the drive holds the last torque
//!   while the brake closes; with 0x605E = 0 it drops the torque at once (the motor coasts
//!   while the brake closes: what a suspended load must not get).

use crate::coe::{Abort, AlState, Dictionary};
use cdpr_ethercat::cia402::{self, Command, DriveState, object, status};
use cdpr_ethercat::drives::{self, PdoEntry};

/// How long the brake takes to open after the enable, and to close, seconds.
pub const BRAKE_OPEN_S: f64 = 0.020;
pub const BRAKE_CLOSE_S: f64 = 0.010;

/// CiA 402 error codes the drive raises.
pub mod error {
    /// Communication: the process data stopped (the sync-manager watchdog) in OP.
    pub const COMMUNICATION: u16 = 0x8130;
    /// Motor speed over 0x6080.
    pub const OVERSPEED: u16 = 0x8400;
    /// An injected drive fault (power stage: short circuit, here on command).
    pub const INJECTED: u16 = 0x2320;
}

/// Where the brake is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Brake {
    Closed,
    /// Opening since this many seconds.
    Opening(f64),
    Open,
    /// Closing since this many seconds; `hold`: the torque is held meanwhile.
    Closing(f64, bool),
}

/// One emulated drive.
#[derive(Debug, Clone)]
pub struct Drive {
    pub spec: drives::Drive,
    state: DriveState,
    controlword: u16,
    mode: i8,
    target_torque: i16,
    max_torque: u16,
    rated_torque: u32,
    max_speed_rpm: u32,
    quick_stop_option: i16,
    fault_reaction: i16,
    rx: [u32; 8],
    rx_len: u8,
    tx: [u32; 8],
    tx_len: u8,
    error_code: u16,
    torque_actual: i16,
    /// The torque held while the brake closes.
    held_torque: i16,
    brake: Brake,
    /// The encoder's count (wraps at int32, as 0x6064 does) and its rate, counts/s.
    position: i32,
    velocity: i32,
    /// An emergency message to send (its error code), once.
    pub emergency: Option<u16>,
    /// Target torques over 0x6072 (clamped by the drive; a bridge should never send one).
    pub over_limit: u64,
}

impl Drive {
    /// A drive in "switch on disabled" with the brake closed, its dictionary as `spec`
    /// (the file the drive's maker would ship it with) but its mode, limits and mapping at the
    /// drive's own defaults: the bridge must write them.
    pub fn new(spec: drives::Drive) -> Self {
        let mut rx = [0u32; 8];
        let mut tx = [0u32; 8];
        let (drx, dtx) = (drives::default_rx_pdo(), drives::default_tx_pdo());
        for (i, e) in drx.iter().enumerate() {
            rx[i] = e.mapping_word();
        }
        for (i, e) in dtx.iter().enumerate() {
            tx[i] = e.mapping_word();
        }
        Drive {
            state: DriveState::SwitchOnDisabled,
            controlword: 0,
            mode: 0,
            target_torque: 0,
            // The drive's factory limits: the bridge writes the file's.
            max_torque: 3000,
            rated_torque: spec.rated_torque_mnm,
            max_speed_rpm: 6000,
            quick_stop_option: 2,
            fault_reaction: 0,
            rx,
            rx_len: drx.len() as u8,
            tx,
            tx_len: dtx.len() as u8,
            error_code: 0,
            torque_actual: 0,
            held_torque: 0,
            brake: Brake::Closed,
            position: 0,
            velocity: 0,
            emergency: None,
            over_limit: 0,
            spec,
        }
    }

    pub fn state(&self) -> DriveState {
        self.state
    }

    pub fn brake(&self) -> Brake {
        self.brake
    }

    pub fn error_code(&self) -> u16 {
        self.error_code
    }

    /// The limits as the bridge set them (0x6072, 0x6080) and the mode (0x6060).
    pub fn settings(&self) -> (u16, u32, i8) {
        (self.max_torque, self.max_speed_rpm, self.mode)
    }

    fn rx_entries(&self) -> impl Iterator<Item = PdoEntry> + '_ {
        self.rx[..usize::from(self.rx_len)]
            .iter()
            .map(|&w| PdoEntry::from_mapping_word(w))
    }

    fn tx_entries(&self) -> impl Iterator<Item = PdoEntry> + '_ {
        self.tx[..usize::from(self.tx_len)]
            .iter()
            .map(|&w| PdoEntry::from_mapping_word(w))
    }

    /// The process data's sizes by the present mapping, bytes.
    pub fn process_data(&self) -> crate::esc::ProcessData {
        let bits = |it: &mut dyn Iterator<Item = PdoEntry>| it.map(|e| u16::from(e.bits)).sum::<u16>().div_ceil(8);
        crate::esc::ProcessData {
            output_bytes: bits(&mut self.rx_entries()),
            input_bytes: bits(&mut self.tx_entries()),
        }
    }

    /// Takes the outputs of a cycle (by the RxPDO mapping).
    pub fn take_outputs(&mut self, outputs: &[u8]) {
        let mut at = 0usize;
        for i in 0..usize::from(self.rx_len) {
            let e = PdoEntry::from_mapping_word(self.rx[i]);
            let n = usize::from(e.bits) / 8;
            let Some(b) = outputs.get(at..at + n) else { return };
            match e.index {
                object::CONTROLWORD => self.set_controlword(u16::from_le_bytes([b[0], b[1]])),
                object::TARGET_TORQUE => {
                    self.target_torque = i16::from_le_bytes([b[0], b[1]]);
                    self.over_limit += u64::from(self.target_torque.unsigned_abs() > self.max_torque);
                }
                object::MAX_TORQUE => self.max_torque = u16::from_le_bytes([b[0], b[1]]).min(4000),
                object::MODES_OF_OPERATION => self.mode = b[0] as i8,
                _ => {}
            }
            at += n;
        }
    }

    fn set_controlword(&mut self, cw: u16) {
        let command = Command::decode(cw, self.controlword);
        self.controlword = cw;
        let next = cia402::device_transition(self.state, command);
        if next == self.state {
            return;
        }
        match (self.state, next) {
            (_, DriveState::OperationEnabled) => {
                self.brake = Brake::Opening(0.0);
            }
            (DriveState::OperationEnabled, DriveState::QuickStopActive) => {
                self.close_brake(true);
            }
            (DriveState::OperationEnabled, _) => self.close_brake(true),
            (DriveState::QuickStopActive, _) => self.close_brake(true),
            (DriveState::Fault, _) => self.error_code = 0,
            _ => {}
        }
        self.state = next;
    }

    fn close_brake(&mut self, hold: bool) {
        match self.brake {
            Brake::Closed | Brake::Closing(..) => {}
            _ => {
                self.held_torque = if hold { self.torque_actual } else { 0 };
                self.brake = Brake::Closing(0.0, hold);
            }
        }
    }

    /// A fault the drive raises (with its reaction 0x605E), and its emergency message.
    pub fn fault(&mut self, code: u16) {
        if matches!(self.state, DriveState::Fault | DriveState::FaultReactionActive) {
            return;
        }
        let hold = self.fault_reaction == 1 || self.fault_reaction == 2;
        self.close_brake(hold);
        self.error_code = code;
        self.emergency = Some(code);
        self.state = DriveState::FaultReactionActive;
    }

    /// One process-data cycle of `dt_s`: `valid`: the ESC is in OP with the outputs just taken
    /// (else the outputs are lost: a fault if the drive was enabled).
    pub fn cycle(&mut self, valid: bool, dt_s: f64) {
        if !valid && matches!(self.state, DriveState::OperationEnabled | DriveState::QuickStopActive) {
            self.fault(error::COMMUNICATION);
        }
        // Quick stop with options 1 and 2 ends in "switch on disabled" once the brake holds.
        self.brake = match self.brake {
            Brake::Opening(t) if t + dt_s >= BRAKE_OPEN_S => Brake::Open,
            Brake::Opening(t) => Brake::Opening(t + dt_s),
            Brake::Closing(t, _) if t + dt_s >= BRAKE_CLOSE_S => Brake::Closed,
            Brake::Closing(t, hold) => Brake::Closing(t + dt_s, hold),
            b => b,
        };
        if self.brake == Brake::Closed {
            match self.state {
                DriveState::FaultReactionActive => self.state = DriveState::Fault,
                DriveState::QuickStopActive if matches!(self.quick_stop_option, 1 | 2) => {
                    self.state = DriveState::SwitchOnDisabled
                }
                _ => {}
            }
        }
        let max = self.max_torque as i16;
        self.torque_actual = match (self.state, self.brake) {
            (DriveState::OperationEnabled, _) if self.mode == cia402::MODE_CST => self.target_torque.clamp(-max, max),
            (_, Brake::Closing(_, true)) => self.held_torque,
            _ => 0,
        };
    }

    /// Whether the torque was clamped to 0x6072 this cycle.
    fn limited(&self) -> bool {
        self.state == DriveState::OperationEnabled && self.target_torque.unsigned_abs() > self.max_torque
    }

    /// The motor's torque this cycle, per mille of the rated torque (0x6077).
    pub fn torque_actual(&self) -> i16 {
        self.torque_actual
    }

    /// The cable tension the motor gives this cycle, newtons (0 if the brake holds it).
    pub fn tension_n(&self) -> f64 {
        let per_permille = f64::from(self.rated_torque) * 1e-6 * self.spec.gear_ratio / self.spec.drum_radius_m;
        f64::from(self.torque_actual) * f64::from(self.spec.torque_sign) * per_permille
    }

    /// The encoder follows the cable: its length and rate (the winch's truth).
    pub fn sense(&mut self, length_m: f64, rate_m_s: f64) {
        let count = self.spec.count_at(length_m);
        self.position = count as i32;
        let counts_s = rate_m_s / self.spec.length_per_count_m() * f64::from(self.spec.count_sign);
        self.velocity = counts_s.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        let rpm = counts_s.abs() / f64::from(self.spec.counts_per_rev) * 60.0;
        if rpm > f64::from(self.max_speed_rpm) && self.state == DriveState::OperationEnabled {
            self.fault(error::OVERSPEED);
        }
    }

    /// The inputs of a cycle (by the TxPDO mapping).
    pub fn write_inputs(&self, inputs: &mut [u8]) {
        let mut at = 0usize;
        for i in 0..usize::from(self.tx_len) {
            let e = PdoEntry::from_mapping_word(self.tx[i]);
            let n = usize::from(e.bits) / 8;
            let Some(b) = inputs.get_mut(at..at + n) else { return };
            match e.index {
                object::STATUSWORD => b.copy_from_slice(&self.statusword().to_le_bytes()),
                object::POSITION_ACTUAL => b.copy_from_slice(&self.position.to_le_bytes()),
                object::VELOCITY_ACTUAL => b.copy_from_slice(&self.velocity.to_le_bytes()),
                object::TORQUE_ACTUAL => b.copy_from_slice(&self.torque_actual.to_le_bytes()),
                object::MODES_DISPLAY => b[0] = self.mode as u8,
                object::ERROR_CODE => b.copy_from_slice(&self.error_code.to_le_bytes()),
                _ => b.fill(0),
            }
            at += n;
        }
    }

    pub fn statusword(&self) -> u16 {
        let mut sw = self.state.statusword_bits() | status::REMOTE;
        if matches!(
            self.state,
            DriveState::SwitchedOn | DriveState::OperationEnabled | DriveState::QuickStopActive
        ) {
            sw |= status::VOLTAGE_ENABLED;
        }
        if self.limited() {
            sw |= status::INTERNAL_LIMIT;
        }
        sw
    }
}

fn put<const N: usize>(out: &mut [u8; 64], v: [u8; N]) -> Result<usize, Abort> {
    out[..N].copy_from_slice(&v);
    Ok(N)
}

fn exact<const N: usize>(data: &[u8]) -> Result<[u8; N], Abort> {
    data.try_into().map_err(|_| Abort::Length)
}

impl Dictionary for Drive {
    fn upload(&self, index: u16, sub: u8, out: &mut [u8; 64]) -> Result<usize, Abort> {
        let only0 = |v: Result<usize, Abort>| if sub == 0 { v } else { Err(Abort::NoSubindex) };
        match index {
            object::DEVICE_TYPE => only0(put(out, cia402::DEVICE_TYPE_SERVO.to_le_bytes())),
            0x1008 => {
                let name = crate::sii::ORDER.as_bytes();
                out[..name.len()].copy_from_slice(name);
                only0(Ok(name.len()))
            }
            object::IDENTITY => match sub {
                0 => put(out, [4u8]),
                1 => put(out, self.spec.vendor_id.to_le_bytes()),
                2 => put(out, self.spec.product_code.to_le_bytes()),
                3 => put(out, 1u32.to_le_bytes()),
                4 => put(out, (self.spec.position as u32 + 1).to_le_bytes()),
                _ => Err(Abort::NoSubindex),
            },
            object::RX_PDO_MAPPING | object::TX_PDO_MAPPING => {
                let (map, len) = if index == object::RX_PDO_MAPPING {
                    (&self.rx, self.rx_len)
                } else {
                    (&self.tx, self.tx_len)
                };
                match sub {
                    0 => put(out, [len]),
                    1..=8 => put(out, map[usize::from(sub) - 1].to_le_bytes()),
                    _ => Err(Abort::NoSubindex),
                }
            }
            // The sync managers' communication types: mailbox out, mailbox in, outputs, inputs.
            0x1C00 => match sub {
                0 => put(out, [4u8]),
                1..=4 => put(out, [sub]),
                _ => Err(Abort::NoSubindex),
            },
            object::RX_PDO_ASSIGN | object::TX_PDO_ASSIGN => match sub {
                0 => put(out, [1u8]),
                1 => put(
                    out,
                    if index == object::RX_PDO_ASSIGN {
                        object::RX_PDO_MAPPING
                    } else {
                        object::TX_PDO_MAPPING
                    }
                    .to_le_bytes(),
                ),
                _ => Err(Abort::NoSubindex),
            },
            object::ERROR_CODE => only0(put(out, self.error_code.to_le_bytes())),
            object::CONTROLWORD => only0(put(out, self.controlword.to_le_bytes())),
            object::STATUSWORD => only0(put(out, self.statusword().to_le_bytes())),
            object::QUICK_STOP_OPTION => only0(put(out, self.quick_stop_option.to_le_bytes())),
            object::FAULT_REACTION_OPTION => only0(put(out, self.fault_reaction.to_le_bytes())),
            object::MODES_OF_OPERATION => only0(put(out, [self.mode as u8])),
            object::MODES_DISPLAY => only0(put(out, [self.mode as u8])),
            object::POSITION_ACTUAL => only0(put(out, self.position.to_le_bytes())),
            object::VELOCITY_ACTUAL => only0(put(out, self.velocity.to_le_bytes())),
            object::TARGET_TORQUE => only0(put(out, self.target_torque.to_le_bytes())),
            object::MAX_TORQUE => only0(put(out, self.max_torque.to_le_bytes())),
            object::RATED_TORQUE => only0(put(out, self.rated_torque.to_le_bytes())),
            object::TORQUE_ACTUAL => only0(put(out, self.torque_actual.to_le_bytes())),
            object::MAX_MOTOR_SPEED => only0(put(out, self.max_speed_rpm.to_le_bytes())),
            _ => Err(Abort::NoObject),
        }
    }

    fn download(&mut self, index: u16, sub: u8, data: &[u8], state: AlState) -> Result<(), Abort> {
        let pre_op = state == AlState::PreOp;
        match (index, sub) {
            (object::DEVICE_TYPE | 0x1008 | object::IDENTITY | 0x1C00, _) => Err(Abort::WriteReadOnly),
            (
                object::ERROR_CODE
                | object::STATUSWORD
                | object::MODES_DISPLAY
                | object::POSITION_ACTUAL
                | object::VELOCITY_ACTUAL
                | object::TORQUE_ACTUAL,
                0,
            ) => Err(Abort::WriteReadOnly),
            (object::RX_PDO_MAPPING | object::TX_PDO_MAPPING, 0..=8) => {
                if !pre_op {
                    return Err(Abort::State);
                }
                let rx = index == object::RX_PDO_MAPPING;
                if sub == 0 {
                    let [n] = exact::<1>(data)?;
                    if n > 8 {
                        return Err(Abort::Range);
                    }
                    let map = if rx { &self.rx } else { &self.tx };
                    // Every entry counted must be one this drive maps, in its direction.
                    for w in &map[..usize::from(n)] {
                        if !mappable(PdoEntry::from_mapping_word(*w), rx) {
                            return Err(Abort::Range);
                        }
                    }
                    if rx {
                        self.rx_len = n;
                    } else {
                        self.tx_len = n;
                    }
                } else {
                    let w = u32::from_le_bytes(exact::<4>(data)?);
                    if !mappable(PdoEntry::from_mapping_word(w), rx) {
                        return Err(Abort::Range);
                    }
                    let map = if rx { &mut self.rx } else { &mut self.tx };
                    map[usize::from(sub) - 1] = w;
                }
                Ok(())
            }
            (object::RX_PDO_ASSIGN | object::TX_PDO_ASSIGN, 0..=1) => {
                if !pre_op {
                    return Err(Abort::State);
                }
                let mapping = if index == object::RX_PDO_ASSIGN {
                    object::RX_PDO_MAPPING
                } else {
                    object::TX_PDO_MAPPING
                };
                match sub {
                    0 => match exact::<1>(data)? {
                        [0 | 1] => Ok(()),
                        _ => Err(Abort::Range),
                    },
                    _ => (u16::from_le_bytes(exact::<2>(data)?) == mapping)
                        .then_some(())
                        .ok_or(Abort::Range),
                }
            }
            (object::CONTROLWORD, 0) => {
                self.set_controlword(u16::from_le_bytes(exact::<2>(data)?));
                Ok(())
            }
            (object::QUICK_STOP_OPTION, 0) => {
                self.quick_stop_option = i16::from_le_bytes(exact::<2>(data)?);
                Ok(())
            }
            (object::FAULT_REACTION_OPTION, 0) => {
                self.fault_reaction = i16::from_le_bytes(exact::<2>(data)?);
                Ok(())
            }
            (object::MODES_OF_OPERATION, 0) => {
                self.mode = exact::<1>(data)?[0] as i8;
                Ok(())
            }
            (object::TARGET_TORQUE, 0) => {
                self.target_torque = i16::from_le_bytes(exact::<2>(data)?);
                Ok(())
            }
            (object::MAX_TORQUE, 0) => {
                let v = u16::from_le_bytes(exact::<2>(data)?);
                if v > 4000 {
                    return Err(Abort::Range);
                }
                self.max_torque = v;
                Ok(())
            }
            (object::RATED_TORQUE, 0) => {
                if !pre_op {
                    return Err(Abort::State);
                }
                self.rated_torque = u32::from_le_bytes(exact::<4>(data)?).max(1);
                Ok(())
            }
            (object::MAX_MOTOR_SPEED, 0) => {
                self.max_speed_rpm = u32::from_le_bytes(exact::<4>(data)?);
                Ok(())
            }
            (
                object::CONTROLWORD
                | object::ERROR_CODE
                | object::STATUSWORD
                | object::QUICK_STOP_OPTION
                | object::FAULT_REACTION_OPTION
                | object::MODES_OF_OPERATION
                | object::MODES_DISPLAY
                | object::POSITION_ACTUAL
                | object::VELOCITY_ACTUAL
                | object::TARGET_TORQUE
                | object::MAX_TORQUE
                | object::RATED_TORQUE
                | object::TORQUE_ACTUAL
                | object::MAX_MOTOR_SPEED,
                _,
            ) => Err(Abort::NoSubindex),
            _ => Err(Abort::NoObject),
        }
    }
}

fn mappable(e: PdoEntry, output: bool) -> bool {
    let outputs = drives::default_rx_pdo();
    let inputs = drives::default_tx_pdo();
    let list = if output { &outputs } else { &inputs };
    list.contains(&e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_ethercat::cia402::control;
    use cdpr_ethercat::drives::{DriveFile, EXAMPLE};

    fn drive() -> Drive {
        let mut d = Drive::new(DriveFile::parse(EXAMPLE).expect("example").drives[0].clone());
        d.download(object::MODES_OF_OPERATION, 0, &[10], AlState::PreOp)
            .expect("mode");
        d.download(object::FAULT_REACTION_OPTION, 0, &2i16.to_le_bytes(), AlState::PreOp)
            .expect("reaction");
        d
    }

    fn outputs(cw: u16, torque: i16) -> [u8; 7] {
        let mut o = [0u8; 7];
        o[0..2].copy_from_slice(&cw.to_le_bytes());
        o[2..4].copy_from_slice(&torque.to_le_bytes());
        o[4..6].copy_from_slice(&800u16.to_le_bytes());
        o[6] = 10;
        o
    }

    fn enable(d: &mut Drive, torque: i16) {
        for cw in [control::SHUTDOWN, control::SWITCH_ON, control::ENABLE_OPERATION] {
            d.take_outputs(&outputs(cw, torque));
            d.cycle(true, 0.001);
        }
    }

    #[test]
    fn enabling_opens_the_brake_after_its_delay_with_the_target_torque_applied() {
        let mut d = drive();
        enable(&mut d, 300);
        assert_eq!(d.state(), DriveState::OperationEnabled);
        assert!(matches!(d.brake(), Brake::Opening(_)));
        assert_eq!(d.torque_actual(), 300, "the pre-load is applied while the brake opens");
        for _ in 0..25 {
            d.take_outputs(&outputs(control::ENABLE_OPERATION, 300));
            d.cycle(true, 0.001);
        }
        assert_eq!(d.brake(), Brake::Open);
        d.take_outputs(&outputs(control::ENABLE_OPERATION, 2000));
        d.cycle(true, 0.001);
        assert_eq!(d.torque_actual(), 800, "clamped to 0x6072");
        assert_ne!(d.statusword() & status::INTERNAL_LIMIT, 0);
    }

    #[test]
    fn lost_outputs_fault_the_drive_which_holds_its_torque_while_the_brake_closes() {
        let mut d = drive();
        enable(&mut d, 300);
        for _ in 0..30 {
            d.take_outputs(&outputs(control::ENABLE_OPERATION, 300));
            d.cycle(true, 0.001);
        }
        d.cycle(false, 0.001);
        assert_eq!(d.state(), DriveState::FaultReactionActive);
        assert_eq!(
            (d.error_code(), d.emergency),
            (error::COMMUNICATION, Some(error::COMMUNICATION))
        );
        assert_eq!(d.torque_actual(), 300);
        for _ in 0..12 {
            d.cycle(false, 0.001);
        }
        assert_eq!(
            (d.state(), d.brake(), d.torque_actual()),
            (DriveState::Fault, Brake::Closed, 0)
        );
    }

    #[test]
    fn with_fault_reaction_zero_the_torque_drops_at_once() {
        let mut d = drive();
        d.download(object::FAULT_REACTION_OPTION, 0, &0i16.to_le_bytes(), AlState::PreOp)
            .expect("reaction");
        enable(&mut d, 300);
        d.fault(error::INJECTED);
        d.cycle(true, 0.001);
        assert_eq!(d.torque_actual(), 0);
    }

    #[test]
    fn the_mapping_is_writable_in_pre_op_only_and_only_with_mappable_objects() {
        let mut d = drive();
        let w = 0x6071_0010u32.to_le_bytes();
        assert_eq!(d.download(0x1600, 2, &w, AlState::SafeOp), Err(Abort::State));
        assert_eq!(d.download(0x1600, 2, &w, AlState::PreOp), Ok(()));
        assert_eq!(
            d.download(0x1600, 2, &0x6064_0020u32.to_le_bytes(), AlState::PreOp),
            Err(Abort::Range)
        );
        assert_eq!(
            d.download(0x6072, 0, &5000u16.to_le_bytes(), AlState::PreOp),
            Err(Abort::Range)
        );
        assert_eq!(
            d.download(0x6041, 0, &[0, 0], AlState::PreOp),
            Err(Abort::WriteReadOnly)
        );
    }
}
