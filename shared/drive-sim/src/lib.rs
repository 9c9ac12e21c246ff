//! The rig's emulated EtherCAT drives: what `scripts/rig.sh --plant ethercat-sim` puts on
//! the far end of a veth pair, so that the bridge meets the bus a real machine has.
//!
//! - [`esc`]: one SubDevice's EtherCAT Slave Controller: its register space, how it answers
//!   each datagram and counts it, its FMMUs and sync managers, the AL state machine with its
//!   status codes, the sync-manager watchdog, the SII EEPROM interface and the mailbox;
//! - [`sii`]: the SII EEPROM image (identity, mailbox, sync managers, FMMUs, PDOs, strings);
//! - [`coe`]: CANopen over EtherCAT: the SDO server behind the mailbox;
//! - [`drive`]: the device behind each ESC, a CiA 402 drive in cyclic synchronous torque with
//!   its object dictionary, state machine, limits, brake and winch;
//! - [`segment`]: four of them in a line in front of the model's plant: one frame in, one
//!   frame out, the plant stepped once per process-data frame;
//! - [`faults`]: what the emulator injects on command (bus and drive faults).
//!
//! Everything here is pure: no sockets, no clocks (the caller passes the time), so tests run
//! frames through it in memory; `drives-sim-proc` puts it on a raw socket.

pub mod coe;
pub mod drive;
pub mod esc;
pub mod faults;
pub mod segment;
pub mod serve;
pub mod sii;
