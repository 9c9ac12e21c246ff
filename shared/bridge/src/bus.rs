//! ethercrab's MainDevice over the bridge's own send and receive pump ([`crate::txrx`]).
//!
//! Timeouts: a frame of the start-up may take [`STARTUP_PDU`] and is sent again twice; the
//! cyclic exchange has its own deadline (a fraction of the period, [`crate::slot`]), after
//! which its frame is given up and counted lost (a reply after that is counted stray).

use crate::txrx::TxRx;
use cdpr_ethercat::pcap::Capture;
use cdpr_ethercat::socket::{RawSocket, SocketError};
use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, Timeouts};
use std::time::Duration;

/// Frames in flight at most, and the largest frame's data.
pub const MAX_FRAMES: usize = 16;
pub const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// Drives on the bus at most (a power of two, as ethercrab wants), and the process image's
/// bytes (inputs and outputs of all drives).
pub const MAX_DRIVES: usize = 4;
pub const MAX_PDI: usize = 128;
/// How long one frame may take in a real-time run (the start-up's; the cyclic exchange has a
/// shorter deadline of its own).
pub const STARTUP_PDU: Duration = Duration::from_millis(30);
/// How long one frame may take in a lockstep run: a bridge kept off the CPU (a loaded
/// machine) waits for its frame instead of sending it again or losing the tick, so that a
/// lockstep run is the same whatever the machine's load.
pub const LOCKSTEP_PDU: Duration = Duration::from_secs(1);

/// How long a device's EEPROM may stay busy on one read (ethercrab's default is 10 ms, a
/// real EEPROM's read takes well under one; emulated drives on a loaded machine can be kept
/// from the CPU longer, and a start-up attempt would fail on it).
pub const EEPROM_BUSY: Duration = Duration::from_millis(500);

/// The bus: a MainDevice and its send and receive loop.
pub struct Bus {
    pub main: &'static MainDevice<'static>,
    pub txrx: TxRx,
}

/// Why the bus could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("{0}")]
    Socket(#[from] SocketError),
    #[error("the raw socket: {0}")]
    TxRx(std::io::Error),
    #[error("the frame storage was split twice")]
    Storage,
    #[error("cannot create the capture {path}: {source}")]
    Capture { path: String, source: std::io::Error },
}

impl Bus {
    /// Opens the bus on `interface`; `capture`: a pcap file for every frame; `pdu`: how long a
    /// frame may take before ethercrab sends it again ([`STARTUP_PDU`], [`LOCKSTEP_PDU`]).
    pub fn open(interface: &str, capture: Option<&std::path::Path>, pdu: Duration) -> Result<Self, BusError> {
        let socket = RawSocket::open(interface)?;
        let capture = match capture {
            Some(p) => Some(Capture::create(p).map_err(|source| BusError::Capture {
                path: p.display().to_string(),
                source,
            })?),
            None => None,
        };
        // One storage per bus, for the process's life (ethercrab splits a storage once).
        let storage: &'static PduStorage<MAX_FRAMES, MAX_PDU_DATA> = Box::leak(Box::new(PduStorage::new()));
        let (tx, rx, pdu_loop) = storage.try_split().map_err(|_| BusError::Storage)?;
        let timeouts = Timeouts {
            pdu,
            eeprom: EEPROM_BUSY,
            ..Timeouts::default()
        };
        let config = MainDeviceConfig {
            retry_behaviour: RetryBehaviour::Count(2),
            // No distributed clocks: no static drift compensation at start.
            dc_static_sync_iterations: 0,
        };
        let main: &'static MainDevice<'static> = Box::leak(Box::new(MainDevice::new(pdu_loop, timeouts, config)));
        let txrx = TxRx::new(socket, tx, rx, capture).map_err(BusError::TxRx)?;
        Ok(Bus { main, txrx })
    }
}
