//! From power-on to OP: the drives found on the bus and checked against the drive file, then
//! configured by SDO in PRE-OP, before any of them may be enabled.
//!
//! 1. Scan (ethercrab's `init`), again until [`FIND_WITHIN`] if nobody answers yet.
//! 2. As many drives as the file has, each with the file's identity at its position.
//! 3. Per drive, in PRE-OP: the mode (0x6060 = 10, cyclic synchronous torque), the PDO
//!    mapping and assignment of the file (0x1600 / 0x1C12, 0x1A00 / 0x1C13), the drive-side
//!    limits (0x6072 max torque, 0x6080 max speed) so that no bridge bug can exceed them, the
//!    quick-stop and fault reactions (0x605A, 0x605E), each read back; the rated torque (0x6076)
//!    must be the file's, since every torque is in its per mille; and the sync-manager
//!    watchdog (registers 0x0400 and 0x0420), which ethercrab leaves at the ESC's default.
//! 4. SAFE-OP and OP; a refusal is named by the drive's AL status code.
//!
//! Every refusal is a [`StartError`] naming the drive and what was wrong; all come before any
//! torque is enabled.

use crate::bus::{Bus, MAX_DRIVES, MAX_PDI};
use cdpr_ethercat::cia402::{self, object};
use cdpr_ethercat::drives::{self, Drive, DriveFile};
use ethercrab::subdevice_group::{Op, PreOp};
use ethercrab::{SubDeviceGroup, std::ethercat_now};
use std::time::{Duration, Instant};

/// How long the bridge looks for drives before it gives up.
pub const FIND_WITHIN: Duration = Duration::from_secs(10);

/// The group in OP.
pub type Group = SubDeviceGroup<MAX_DRIVES, MAX_PDI, ethercrab::DefaultLock, Op>;

/// Where each drive's objects are in its process data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Layout {
    pub controlword: usize,
    pub target_torque: usize,
    pub max_torque: Option<usize>,
    pub mode: Option<usize>,
    pub statusword: usize,
    pub position: usize,
    pub velocity: Option<usize>,
    pub torque: Option<usize>,
    pub error_code: Option<usize>,
}

impl Layout {
    /// The offsets of a checked drive entry's mapping (the file's check made sure the needed
    /// ones are mapped).
    pub fn of(d: &Drive) -> Self {
        let rx = |i| drives::offset_of(&d.rx_pdo, i);
        let tx = |i| drives::offset_of(&d.tx_pdo, i);
        Layout {
            controlword: rx(object::CONTROLWORD).unwrap_or(0),
            target_torque: rx(object::TARGET_TORQUE).unwrap_or(0),
            max_torque: rx(object::MAX_TORQUE),
            mode: rx(object::MODES_OF_OPERATION),
            statusword: tx(object::STATUSWORD).unwrap_or(0),
            position: tx(object::POSITION_ACTUAL).unwrap_or(0),
            velocity: tx(object::VELOCITY_ACTUAL),
            torque: tx(object::TORQUE_ACTUAL),
            error_code: tx(object::ERROR_CODE),
        }
    }
}

/// The drives in OP, with each drive's entry of the file by bus position.
pub struct Started {
    pub group: Group,
    /// The file's drives in bus order.
    pub drives: Vec<Drive>,
    pub layouts: Vec<Layout>,
    /// Start-up attempts that failed before this one, said.
    pub warnings: Vec<String>,
}

/// Why the bridge refused to start (exit code 2 for the file's and the bus's mismatches).
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("no drive answered on {interface} within {within:?} (is the cable in, the drives powered?)")]
    NoDrives { interface: String, within: Duration },
    #[error("{found} drives on the bus, the drive file has {expected}")]
    Count { found: usize, expected: usize },
    #[error(
        "drive {name:?} at position {position}: the bus has vendor {found_vendor:#010x} product {found_product:#010x}, the file says vendor {vendor:#010x} product {product:#010x}"
    )]
    Identity {
        name: String,
        position: usize,
        vendor: u32,
        product: u32,
        found_vendor: u32,
        found_product: u32,
    },
    #[error("drive {name:?}: {what}: {error}")]
    Sdo { name: String, what: String, error: String },
    #[error("drive {name:?}: {what}")]
    Mismatch { name: String, what: String },
    #[error("the drives did not reach {state}: {detail}")]
    State { state: &'static str, detail: String },
    #[error("the bus: {0}")]
    Bus(String),
    #[error("stopped before the drives were started")]
    Stopped,
    #[error("ethercrab panicked on a drive's reply ({0})")]
    Panicked(String),
}

impl StartError {
    /// Bad input (the file does not match the bus): exit code 2; anything else: 1.
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            StartError::NoDrives { .. }
                | StartError::Count { .. }
                | StartError::Identity { .. }
                | StartError::Mismatch { .. }
        )
    }
}

/// How many times the start-up is tried when a drive's reply broke it (an emergency message
/// in the middle of an SDO, a reply that does not decode).
pub const ATTEMPTS: usize = 3;

/// Brings the drives of `file` on `bus` to OP (see the module's text); `interface` names the
/// bus in messages. A start-up that a drive's reply broke (an error of the bus, an SDO or a
/// state change, or a panic inside ethercrab, which asserts that no emergency message comes
/// during an SDO) is tried again from the scan, [`ATTEMPTS`] times in all; each such attempt
/// is said in `Started::warnings`. A mismatch with the file is never tried again.
pub fn start(
    bus: &mut Bus,
    file: &DriveFile,
    interface: &str,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Started, StartError> {
    let mut warnings = Vec::new();
    for attempt in 1..=ATTEMPTS {
        let main = bus.main;
        let txrx = &mut bus.txrx;
        let result = without_panic_output(|| txrx.run(start_async(main, file, interface, stop)));
        let error = match result {
            Ok(Ok(mut started)) => {
                started.warnings = warnings;
                return Ok(started);
            }
            Ok(Err(e)) if e.is_usage() || matches!(e, StartError::Stopped) => return Err(e),
            Ok(Err(e)) => e,
            Err(message) => StartError::Panicked(message),
        };
        let said = format!("start-up attempt {attempt} of {ATTEMPTS} failed: {error}");
        eprintln!(
            "bridge-proc: {said}{}",
            if attempt < ATTEMPTS { "; starting again" } else { "" }
        );
        if attempt == ATTEMPTS {
            return Err(error);
        }
        warnings.push(said);
    }
    Err(StartError::Stopped)
}

/// Runs `f`, catching a panic (its message) without the default hook's printing it.
fn without_panic_output<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    result.map_err(|payload| {
        payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic without a message".into())
            .replace('\n', " ")
    })
}

async fn start_async(
    main: &'static ethercrab::MainDevice<'static>,
    file: &DriveFile,
    interface: &str,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Started, StartError> {
    let began = Instant::now();
    let group: SubDeviceGroup<MAX_DRIVES, MAX_PDI, ethercrab::DefaultLock, PreOp> = loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(StartError::Stopped);
        }
        match main.init_single_group::<MAX_DRIVES, MAX_PDI>(ethercat_now).await {
            Ok(g) if !g.is_empty() => break g,
            _ if began.elapsed() < FIND_WITHIN => async_io::Timer::after(Duration::from_millis(200)).await,
            _ => {
                return Err(StartError::NoDrives {
                    interface: interface.to_string(),
                    within: FIND_WITHIN,
                });
            }
        };
    };
    if group.len() != file.drives.len() {
        return Err(StartError::Count {
            found: group.len(),
            expected: file.drives.len(),
        });
    }
    let mut in_order: Vec<Drive> = file.drives.clone();
    in_order.sort_by_key(|d| d.position);
    for (sd, d) in group.iter(main).zip(&in_order) {
        let id = sd.identity();
        if id.vendor_id != d.vendor_id || id.product_id != d.product_code {
            return Err(StartError::Identity {
                name: d.name.clone(),
                position: d.position,
                vendor: d.vendor_id,
                product: d.product_code,
                found_vendor: id.vendor_id,
                found_product: id.product_id,
            });
        }
    }
    for (sd, d) in group.iter(main).zip(&in_order) {
        configure(&sd, d, file).await?;
    }
    let group = group.into_op(main).await.map_err(|e| StartError::State {
        state: "OP",
        detail: e.to_string(),
    });
    let group = match group {
        Ok(g) => g,
        Err(mut e) => {
            // Name each drive's refusal by its AL status code.
            let mut codes = Vec::new();
            if let Ok(g) = main.init_single_group::<MAX_DRIVES, MAX_PDI>(ethercat_now).await {
                for (sd, d) in g.iter(main).zip(&in_order) {
                    if let Ok((state, code)) = sd.status().await {
                        codes.push(format!("{}: {state:?}, AL status {code}", d.name));
                    }
                }
            }
            if let StartError::State { detail, .. } = &mut e
                && !codes.is_empty()
            {
                *detail = format!("{detail} ({})", codes.join("; "));
            }
            return Err(e);
        }
    };
    let layouts = in_order.iter().map(Layout::of).collect();
    Ok(Started {
        group,
        drives: in_order,
        layouts,
        warnings: Vec::new(),
    })
}

/// One drive's configuration in PRE-OP, each value read back.
async fn configure(
    sd: &ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    d: &Drive,
    file: &DriveFile,
) -> Result<(), StartError> {
    let sdo = |what: &str, e: ethercrab::error::Error| StartError::Sdo {
        name: d.name.clone(),
        what: what.to_string(),
        error: e.to_string(),
    };
    let rated: u32 = sd
        .sdo_read(object::RATED_TORQUE, 0)
        .await
        .map_err(|e| sdo("reading 0x6076 (rated torque)", e))?;
    if rated != d.rated_torque_mnm {
        return Err(StartError::Mismatch {
            name: d.name.clone(),
            what: format!(
                "its rated torque (0x6076) is {rated} mN·m, the file says {}: every torque would be off by their ratio",
                d.rated_torque_mnm
            ),
        });
    }
    sd.sdo_write(object::MODES_OF_OPERATION, 0, cia402::MODE_CST)
        .await
        .map_err(|e| sdo("writing 0x6060 = 10 (cyclic synchronous torque)", e))?;
    let rx: Vec<u32> = d.rx_pdo.iter().map(|e| e.mapping_word()).collect();
    let tx: Vec<u32> = d.tx_pdo.iter().map(|e| e.mapping_word()).collect();
    sd.sdo_write(object::RX_PDO_ASSIGN, 0, 0u8)
        .await
        .map_err(|e| sdo("clearing 0x1C12", e))?;
    sd.sdo_write_array(object::RX_PDO_MAPPING, &rx)
        .await
        .map_err(|e| sdo("writing the RxPDO mapping 0x1600", e))?;
    sd.sdo_write_array(object::RX_PDO_ASSIGN, [object::RX_PDO_MAPPING])
        .await
        .map_err(|e| sdo("assigning 0x1600 to 0x1C12", e))?;
    sd.sdo_write(object::TX_PDO_ASSIGN, 0, 0u8)
        .await
        .map_err(|e| sdo("clearing 0x1C13", e))?;
    sd.sdo_write_array(object::TX_PDO_MAPPING, &tx)
        .await
        .map_err(|e| sdo("writing the TxPDO mapping 0x1A00", e))?;
    sd.sdo_write_array(object::TX_PDO_ASSIGN, [object::TX_PDO_MAPPING])
        .await
        .map_err(|e| sdo("assigning 0x1A00 to 0x1C13", e))?;
    sd.sdo_write(object::MAX_TORQUE, 0, d.max_torque_permille)
        .await
        .map_err(|e| sdo("writing 0x6072 (max torque)", e))?;
    sd.sdo_write(object::MAX_MOTOR_SPEED, 0, d.max_speed_rpm)
        .await
        .map_err(|e| sdo("writing 0x6080 (max motor speed)", e))?;
    sd.sdo_write(object::QUICK_STOP_OPTION, 0, d.quick_stop_option)
        .await
        .map_err(|e| sdo("writing 0x605A (quick stop option)", e))?;
    sd.sdo_write(object::FAULT_REACTION_OPTION, 0, d.fault_reaction)
        .await
        .map_err(|e| sdo("writing 0x605E (fault reaction)", e))?;
    let mode: i8 = sd
        .sdo_read(object::MODES_OF_OPERATION, 0)
        .await
        .map_err(|e| sdo("reading 0x6060", e))?;
    let max: u16 = sd
        .sdo_read(object::MAX_TORQUE, 0)
        .await
        .map_err(|e| sdo("reading 0x6072", e))?;
    let speed: u32 = sd
        .sdo_read(object::MAX_MOTOR_SPEED, 0)
        .await
        .map_err(|e| sdo("reading 0x6080", e))?;
    if (mode, max, speed) != (cia402::MODE_CST, d.max_torque_permille, d.max_speed_rpm) {
        return Err(StartError::Mismatch {
            name: d.name.clone(),
            what: format!(
                "it reads back mode {mode}, max torque {max}, max speed {speed} after being given {}, {}, {}",
                cia402::MODE_CST,
                d.max_torque_permille,
                d.max_speed_rpm
            ),
        });
    }
    // The sync-manager watchdog: 100 us ticks ((2498 + 2) x 40 ns), the file's time.
    let ticks = (file.bus.watchdog_ms * 10.0).round() as u16;
    sd.register_write(0x0400u16, 2498u16)
        .await
        .map_err(|e| sdo("writing the watchdog divider (register 0x0400)", e))?;
    sd.register_write(0x0420u16, ticks)
        .await
        .map_err(|e| sdo("writing the sync-manager watchdog (register 0x0420)", e))?;
    Ok(())
}
