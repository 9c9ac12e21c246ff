//! CiA 402 (IEC 61800-7-201), the drive profile: the objects the bridge uses, the states a
//! statusword shows, and the controlword commands that move a drive between them.
//!
//! Both ends use this module: the bridge reads statuswords and writes controlwords
//! ([`next_command`]); the emulated drive runs the state machine ([`device_transition`]).

/// The objects of the profile the rig uses, with their CoE index.
pub mod object {
    pub const ERROR_CODE: u16 = 0x603F;
    pub const CONTROLWORD: u16 = 0x6040;
    pub const STATUSWORD: u16 = 0x6041;
    /// What the drive does on a quick stop (i16).
    pub const QUICK_STOP_OPTION: u16 = 0x605A;
    /// What the drive does on a fault (i16).
    pub const FAULT_REACTION_OPTION: u16 = 0x605E;
    pub const MODES_OF_OPERATION: u16 = 0x6060;
    pub const MODES_DISPLAY: u16 = 0x6061;
    pub const POSITION_ACTUAL: u16 = 0x6064;
    pub const VELOCITY_ACTUAL: u16 = 0x606C;
    /// Target torque (i16), per mille of the rated torque.
    pub const TARGET_TORQUE: u16 = 0x6071;
    /// Max torque (u16), per mille of the rated torque: the drive clamps every target to it.
    pub const MAX_TORQUE: u16 = 0x6072;
    /// Motor rated torque (u32), mN·m.
    pub const RATED_TORQUE: u16 = 0x6076;
    pub const TORQUE_ACTUAL: u16 = 0x6077;
    /// Max motor speed (u32), rpm: the drive faults above it.
    pub const MAX_MOTOR_SPEED: u16 = 0x6080;
    pub const DEVICE_TYPE: u16 = 0x1000;
    pub const IDENTITY: u16 = 0x1018;
    pub const RX_PDO_MAPPING: u16 = 0x1600;
    pub const TX_PDO_MAPPING: u16 = 0x1A00;
    pub const RX_PDO_ASSIGN: u16 = 0x1C12;
    pub const TX_PDO_ASSIGN: u16 = 0x1C13;
}

/// Cyclic synchronous torque mode (0x6060 = 10).
pub const MODE_CST: i8 = 10;

/// Device type 0x1000 of a CiA 402 servo drive.
pub const DEVICE_TYPE_SERVO: u32 = 0x0002_0192;

/// The states of the drive's power state machine, as the statusword shows them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveState {
    NotReadyToSwitchOn,
    SwitchOnDisabled,
    ReadyToSwitchOn,
    SwitchedOn,
    OperationEnabled,
    QuickStopActive,
    FaultReactionActive,
    Fault,
}

impl DriveState {
    /// The state a statusword shows (masks 0x4F and 0x6F); `None` for a word no state has.
    pub fn from_statusword(sw: u16) -> Option<Self> {
        use DriveState::*;
        match sw & 0x4F {
            0x00 => return Some(NotReadyToSwitchOn),
            0x40 => return Some(SwitchOnDisabled),
            0x0F => return Some(FaultReactionActive),
            0x08 => return Some(Fault),
            _ => {}
        }
        match sw & 0x6F {
            0x21 => Some(ReadyToSwitchOn),
            0x23 => Some(SwitchedOn),
            0x27 => Some(OperationEnabled),
            0x07 => Some(QuickStopActive),
            _ => None,
        }
    }

    /// The statusword's state bits for this state (bits 0-3, 5, 6).
    pub fn statusword_bits(self) -> u16 {
        use DriveState::*;
        match self {
            NotReadyToSwitchOn => 0x00,
            SwitchOnDisabled => 0x40,
            ReadyToSwitchOn => 0x21,
            SwitchedOn => 0x23,
            OperationEnabled => 0x27,
            QuickStopActive => 0x07,
            FaultReactionActive => 0x0F,
            Fault => 0x08,
        }
    }

    pub fn name(self) -> &'static str {
        use DriveState::*;
        match self {
            NotReadyToSwitchOn => "not ready to switch on",
            SwitchOnDisabled => "switch on disabled",
            ReadyToSwitchOn => "ready to switch on",
            SwitchedOn => "switched on",
            OperationEnabled => "operation enabled",
            QuickStopActive => "quick stop active",
            FaultReactionActive => "fault reaction active",
            Fault => "fault",
        }
    }
}

/// Statusword bits beside the state.
pub mod status {
    /// Voltage enabled.
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    pub const WARNING: u16 = 1 << 7;
    /// Remote: the drive takes its controlword from the bus.
    pub const REMOTE: u16 = 1 << 9;
    /// Internal limit active (here: the target torque was clamped to 0x6072).
    pub const INTERNAL_LIMIT: u16 = 1 << 11;
}

/// Controlword commands (bits 0-3 and 7).
pub mod control {
    pub const SHUTDOWN: u16 = 0x0006;
    pub const SWITCH_ON: u16 = 0x0007;
    pub const ENABLE_OPERATION: u16 = 0x000F;
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset: acts on the rising edge.
    pub const FAULT_RESET: u16 = 0x0080;
}

/// The command a controlword gives, as a device decodes it (bits 0-3, 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Shutdown,
    SwitchOn,
    EnableOperation,
    DisableVoltage,
    QuickStop,
    /// Switch on while already switched on and enabled: the enable bit clear (disable operation).
    DisableOperation,
    FaultReset,
}

impl Command {
    /// The command of `cw` (with `previous` for fault reset's edge).
    pub fn decode(cw: u16, previous: u16) -> Self {
        if cw & 0x80 != 0 && previous & 0x80 == 0 {
            return Command::FaultReset;
        }
        if cw & 0x02 == 0 {
            return Command::DisableVoltage;
        }
        if cw & 0x04 == 0 {
            return Command::QuickStop;
        }
        match cw & 0x0F {
            0x06 | 0x0E => Command::Shutdown,
            0x07 => Command::SwitchOn,
            0x0F => Command::EnableOperation,
            _ => Command::DisableOperation,
        }
    }
}

/// The device's state machine: where `command` takes a drive in `state` (faults aside: a
/// fault is the device's to raise).
pub fn device_transition(state: DriveState, command: Command) -> DriveState {
    use Command as C;
    use DriveState::*;
    match (state, command) {
        (NotReadyToSwitchOn, _) => SwitchOnDisabled,
        (Fault, C::FaultReset) => SwitchOnDisabled,
        (Fault | FaultReactionActive, _) => state,
        (_, C::DisableVoltage) => SwitchOnDisabled,
        (SwitchOnDisabled, C::Shutdown) => ReadyToSwitchOn,
        (SwitchOnDisabled, _) => SwitchOnDisabled,
        (ReadyToSwitchOn, C::SwitchOn) => SwitchedOn,
        (ReadyToSwitchOn, C::EnableOperation) => SwitchedOn,
        (ReadyToSwitchOn, C::QuickStop) => SwitchOnDisabled,
        (ReadyToSwitchOn, _) => ReadyToSwitchOn,
        (SwitchedOn, C::EnableOperation) => OperationEnabled,
        (SwitchedOn, C::Shutdown) => ReadyToSwitchOn,
        (SwitchedOn, C::QuickStop) => SwitchOnDisabled,
        (SwitchedOn, _) => SwitchedOn,
        (OperationEnabled, C::QuickStop) => QuickStopActive,
        (OperationEnabled, C::Shutdown) => ReadyToSwitchOn,
        (OperationEnabled, C::SwitchOn | C::DisableOperation) => SwitchedOn,
        (OperationEnabled, _) => OperationEnabled,
        (QuickStopActive, C::EnableOperation) => OperationEnabled,
        (QuickStopActive, _) => QuickStopActive,
    }
}

/// The controlword that moves a drive shown by `sw` one step towards "operation enabled"
/// (ICube's `transition()` by the same masks); `reset` allows a fault reset (a rising edge:
/// the caller alternates it with a word without bit 7). `None`: the statusword shows no state.
pub fn next_command(sw: u16, reset: bool) -> Option<u16> {
    use DriveState::*;
    Some(match DriveState::from_statusword(sw)? {
        NotReadyToSwitchOn | SwitchOnDisabled => control::SHUTDOWN,
        ReadyToSwitchOn => control::SWITCH_ON,
        SwitchedOn | OperationEnabled | QuickStopActive => control::ENABLE_OPERATION,
        FaultReactionActive => control::DISABLE_VOLTAGE,
        Fault if reset => control::FAULT_RESET,
        Fault => control::DISABLE_VOLTAGE,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [DriveState; 8] = [
        DriveState::NotReadyToSwitchOn,
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];

    #[test]
    fn every_state_reads_back_from_its_statusword_with_any_other_bits() {
        for s in ALL {
            for extra in [0, status::VOLTAGE_ENABLED, status::REMOTE | status::WARNING, 0xF000] {
                let sw = s.statusword_bits() | extra;
                // Bit 4 (voltage) and bit 5 (quick stop) of the fault states are "don't care".
                assert_eq!(DriveState::from_statusword(sw), Some(s), "{sw:#06x}");
            }
        }
    }

    #[test]
    fn the_bridges_commands_take_every_state_to_operation_enabled() {
        // Fault reaction active ends by itself (the device's own step to fault).
        for start in ALL.into_iter().filter(|&s| s != DriveState::FaultReactionActive) {
            let (mut state, mut previous) = (start, 0u16);
            for _ in 0..6 {
                let sw = state.statusword_bits();
                let cw = next_command(sw, true).expect("a state");
                // A fault reset needs its rising edge: the bridge sends it after a word without it.
                let command = Command::decode(cw, previous);
                previous = cw;
                state = device_transition(state, command);
            }
            assert_eq!(state, DriveState::OperationEnabled, "from {start:?}");
        }
    }

    #[test]
    fn a_held_fault_reset_bit_resets_once_only() {
        assert_eq!(Command::decode(0x80, 0x00), Command::FaultReset);
        assert_ne!(Command::decode(0x80, 0x80), Command::FaultReset);
    }
}
