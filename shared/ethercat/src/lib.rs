//! What both ends of the rig's EtherCAT bus share: the bridge (`cdpr-bridge`, the MainDevice
//! side) and the emulated drives (`cdpr-drive-sim`, the SubDevices).
//!
//! - [`frame`]: EtherCAT frames and their datagrams, read and answered in place;
//! - [`socket`]: the raw Ethernet socket on a named interface, and [`pcap`] its capture;
//! - [`cia402`]: the drive profile's objects, statusword states and controlword commands;
//! - [`drives`]: the drive file (one entry per winch) and its units: counts to cable length,
//!   tension to per-mille torque.
//!
//! `../shared/ethercat-notes.md` (beside the repository) has the facts these are built on.

pub mod cia402;
pub mod drives;
pub mod frame;
pub mod pcap;
pub mod socket;
