//! The drive file: one entry per winch, what the bridge must know of each drive before it may
//! enable one (identity, place on the bus, PDO mapping, calibration, limits, homing), and the
//! units it implies: encoder counts to cable length, cable tension to per-mille torque.
//!
//! A file is checked whole when it is read ([`DriveFile::parse`]): every error names the drive
//! and the field, so a wrong file is refused before any torque is enabled.

use serde::Deserialize;
use std::f64::consts::PI;
use std::path::Path;

/// The longest cable the rig's frame can have (the diagonal of 4 m x 4 m x 3 m), metres.
pub const MAX_CABLE_M: f64 = 6.403;

/// A drive file, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveFile {
    pub bus: BusSettings,
    /// Ordered by the cable they drive (0..4).
    pub drives: Vec<Drive>,
}

/// What the file says of the bus and of faults.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSettings {
    /// The sync-manager watchdog each drive is given (0x0420), milliseconds: a drive whose
    /// outputs stop for this long leaves OP and brakes.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: f64,
    /// After a drive fault or a link loss: rejoin (brakes held until every drive is enabled
    /// again with its pre-load) or end the run.
    #[serde(default)]
    pub on_fault: OnFault,
    /// How long the pre-load torque is held before the brakes are released, milliseconds.
    #[serde(default = "default_preload_ms")]
    pub preload_ms: f64,
}

impl Default for BusSettings {
    fn default() -> Self {
        BusSettings {
            watchdog_ms: default_watchdog_ms(),
            on_fault: OnFault::default(),
            preload_ms: default_preload_ms(),
        }
    }
}

fn default_watchdog_ms() -> f64 {
    20.0
}

fn default_preload_ms() -> f64 {
    50.0
}

/// What the bridge does after a drive fault or a link loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OnFault {
    #[default]
    Rejoin,
    End,
}

/// One entry of the mapping: an object's index, subindex and size in bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdoEntry {
    pub index: u16,
    #[serde(default)]
    pub sub: u8,
    pub bits: u8,
}

impl PdoEntry {
    /// The entry as CoE maps it (0x1600 / 0x1A00 subentries): index, subindex, bits.
    pub fn mapping_word(&self) -> u32 {
        (u32::from(self.index) << 16) | (u32::from(self.sub) << 8) | u32::from(self.bits)
    }

    pub fn from_mapping_word(w: u32) -> Self {
        PdoEntry {
            index: (w >> 16) as u16,
            sub: (w >> 8) as u8,
            bits: w as u8,
        }
    }
}

/// How a drive's counts are tied to its cable's length.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Homing {
    /// `absolute`: the encoder keeps its count over power cycles, so the reference holds at
    /// every start. (`after_move`, a homing move to a switch, is not supported yet.)
    pub kind: HomingKind,
    /// The count (0x6064) at which the cable is `length_m` long.
    pub reference_count: i64,
    pub length_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HomingKind {
    Absolute,
    AfterMove,
}

/// One winch drive as the file gives it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    pub name: String,
    /// The cable it winds (0..4, the model's anchor order).
    pub cable: usize,
    /// Its position on the bus (0: first after the MainDevice).
    pub position: usize,
    pub vendor_id: u32,
    pub product_code: u32,
    /// Encoder counts per motor revolution.
    pub counts_per_rev: u32,
    /// Motor revolutions per drum revolution.
    pub gear_ratio: f64,
    pub drum_radius_m: f64,
    /// +1: a positive torque pulls the cable in (tension); -1: the motor is mounted the other
    /// way.
    pub torque_sign: i8,
    /// +1: counts rise as the cable pays out (lengthens).
    #[serde(default = "plus_one")]
    pub count_sign: i8,
    /// The motor's rated torque (0x6076), mN·m: the unit of the per-mille torques.
    pub rated_torque_mnm: u32,
    /// The drive-side torque limit (0x6072), per mille of the rated torque.
    pub max_torque_permille: u16,
    /// The drive-side speed limit (0x6080), motor rpm.
    pub max_speed_rpm: u32,
    pub homing: Homing,
    /// Outputs (RxPDO 0x1600, on SM2), in order.
    #[serde(default = "default_rx_pdo")]
    pub rx_pdo: Vec<PdoEntry>,
    /// Inputs (TxPDO 0x1A00, on SM3), in order.
    #[serde(default = "default_tx_pdo")]
    pub tx_pdo: Vec<PdoEntry>,
    /// The quick-stop option code (0x605A) and the fault reaction code (0x605E) the drive is
    /// given: 1 or 2 each, so that the drive holds its torque while its brake closes
    /// (`docs/ethercat.md`).
    #[serde(default = "default_quick_stop_option")]
    pub quick_stop_option: i16,
    #[serde(default = "default_fault_reaction")]
    pub fault_reaction: i16,
}

fn plus_one() -> i8 {
    1
}

/// 0x605A = 2: slow down on the quick-stop ramp, then disable (the brake closes).
fn default_quick_stop_option() -> i16 {
    2
}

/// 0x605E = 2: stop on the quick-stop ramp, then disable: in torque mode the drive holds its
/// torque while the brake closes (0 would drop the torque at once: a hanging load falls).
fn default_fault_reaction() -> i16 {
    2
}

/// Controlword, target torque, max torque, mode (7 bytes).
pub fn default_rx_pdo() -> Vec<PdoEntry> {
    vec![
        PdoEntry {
            index: 0x6040,
            sub: 0,
            bits: 16,
        },
        PdoEntry {
            index: 0x6071,
            sub: 0,
            bits: 16,
        },
        PdoEntry {
            index: 0x6072,
            sub: 0,
            bits: 16,
        },
        PdoEntry {
            index: 0x6060,
            sub: 0,
            bits: 8,
        },
    ]
}

/// Statusword, position, velocity, torque, mode display, error code (15 bytes).
pub fn default_tx_pdo() -> Vec<PdoEntry> {
    vec![
        PdoEntry {
            index: 0x6041,
            sub: 0,
            bits: 16,
        },
        PdoEntry {
            index: 0x6064,
            sub: 0,
            bits: 32,
        },
        PdoEntry {
            index: 0x606C,
            sub: 0,
            bits: 32,
        },
        PdoEntry {
            index: 0x6077,
            sub: 0,
            bits: 16,
        },
        PdoEntry {
            index: 0x6061,
            sub: 0,
            bits: 8,
        },
        PdoEntry {
            index: 0x603F,
            sub: 0,
            bits: 16,
        },
    ]
}

/// The objects a mapping may carry, with their size in bits.
const MAPPABLE: [(u16, u8, bool); 11] = [
    // (index, bits, output)
    (0x6040, 16, true),
    (0x6071, 16, true),
    (0x6072, 16, true),
    (0x6060, 8, true),
    (0x6041, 16, false),
    (0x6064, 32, false),
    (0x606C, 32, false),
    (0x6077, 16, false),
    (0x6061, 8, false),
    (0x603F, 16, false),
    (0x0000, 0, false),
];

/// Why a drive file is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveFileError {
    #[error("drive file {path}: {message}")]
    Read { path: String, message: String },
    #[error("drive file: {0}")]
    Syntax(String),
    #[error("drive file: {0} drives, the rig's robot has 4 cables (one drive per cable)")]
    Count(usize),
    #[error("drive {name:?}: {field} = {value}: {why}")]
    Field {
        name: String,
        field: &'static str,
        value: String,
        why: &'static str,
    },
    #[error("drive file: {0}")]
    Bus(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    bus: BusSettings,
    drive: Vec<Drive>,
}

impl DriveFile {
    pub fn read(path: &Path) -> Result<Self, DriveFileError> {
        let text = std::fs::read_to_string(path).map_err(|e| DriveFileError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse(&text)
    }

    /// Parses and checks a whole file.
    pub fn parse(text: &str) -> Result<Self, DriveFileError> {
        let raw: RawFile = toml::from_str(text).map_err(|e| DriveFileError::Syntax(e.message().to_string()))?;
        let b = raw.bus;
        if !(b.watchdog_ms >= 2.0 && b.watchdog_ms <= 6000.0) {
            return Err(DriveFileError::Bus(format!(
                "bus.watchdog_ms = {}: must be within [2, 6000] ms (at least two cycles)",
                b.watchdog_ms
            )));
        }
        if !(b.preload_ms >= 0.0 && b.preload_ms <= 5000.0) {
            return Err(DriveFileError::Bus(format!(
                "bus.preload_ms = {}: must be within [0, 5000] ms",
                b.preload_ms
            )));
        }
        if raw.drive.len() != 4 {
            return Err(DriveFileError::Count(raw.drive.len()));
        }
        let mut drives = raw.drive;
        for d in &drives {
            d.check()?;
        }
        for (what, key) in [("cable", 0), ("position", 1)] {
            let mut seen = [false; 4];
            for d in &drives {
                let v = if key == 0 { d.cable } else { d.position };
                if seen[v] {
                    return Err(d.field(what, v, "another drive has it too (each must be unique)"));
                }
                seen[v] = true;
            }
        }
        drives.sort_by_key(|d| d.cable);
        Ok(DriveFile { bus: raw.bus, drives })
    }
}

impl Drive {
    fn field(&self, field: &'static str, value: impl std::fmt::Display, why: &'static str) -> DriveFileError {
        DriveFileError::Field {
            name: self.name.clone(),
            field,
            value: value.to_string(),
            why,
        }
    }

    fn check(&self) -> Result<(), DriveFileError> {
        if self.cable >= 4 {
            return Err(self.field("cable", self.cable, "must be 0, 1, 2 or 3"));
        }
        if self.position >= 4 {
            return Err(self.field("position", self.position, "must be 0..3 (four drives on the bus)"));
        }
        if self.counts_per_rev < 16 {
            return Err(self.field(
                "counts_per_rev",
                self.counts_per_rev,
                "fewer than 16 counts per revolution",
            ));
        }
        if !(self.gear_ratio >= 0.1 && self.gear_ratio <= 1000.0) {
            return Err(self.field("gear_ratio", self.gear_ratio, "must be within [0.1, 1000]"));
        }
        if !(self.drum_radius_m >= 0.005 && self.drum_radius_m <= 0.5) {
            return Err(self.field("drum_radius_m", self.drum_radius_m, "must be within [0.005, 0.5] m"));
        }
        for (field, sign) in [("torque_sign", self.torque_sign), ("count_sign", self.count_sign)] {
            if sign != 1 && sign != -1 {
                return Err(self.field(field, sign, "must be +1 or -1"));
            }
        }
        if self.rated_torque_mnm == 0 || self.rated_torque_mnm > 1_000_000 {
            return Err(self.field(
                "rated_torque_mnm",
                self.rated_torque_mnm,
                "must be within [1, 1000000] mN·m",
            ));
        }
        if self.max_torque_permille == 0 || self.max_torque_permille > 4000 {
            return Err(self.field(
                "max_torque_permille",
                self.max_torque_permille,
                "must be within [1, 4000] per mille",
            ));
        }
        if self.max_speed_rpm == 0 || self.max_speed_rpm > 20_000 {
            return Err(self.field("max_speed_rpm", self.max_speed_rpm, "must be within [1, 20000] rpm"));
        }
        let h = &self.homing;
        if h.kind != HomingKind::Absolute {
            return Err(self.field(
                "homing.kind",
                "after_move",
                "a homing move is not supported yet: use an absolute encoder",
            ));
        }
        if !(h.length_m > 0.0 && h.length_m <= MAX_CABLE_M) {
            return Err(self.field(
                "homing.length_m",
                h.length_m,
                "must be within (0, 6.403] m (the frame's diagonal)",
            ));
        }
        if h.reference_count.abs() > i64::from(i32::MAX) {
            return Err(self.field(
                "homing.reference_count",
                h.reference_count,
                "outside the encoder's int32",
            ));
        }
        // A full cable of the frame must fit in the encoder's int32 counts.
        let span = MAX_CABLE_M / self.length_per_count_m();
        if span > f64::from(i32::MAX) {
            return Err(self.field(
                "counts_per_rev",
                self.counts_per_rev,
                "with this gear and drum, 6.4 m of cable is more counts than int32 holds",
            ));
        }
        if !(self.quick_stop_option == 1 || self.quick_stop_option == 2) {
            return Err(self.field(
                "quick_stop_option",
                self.quick_stop_option,
                "must be 1 or 2 (stop, then disable: the brake closes); others leave a suspended platform on zero torque",
            ));
        }
        if !(self.fault_reaction == 1 || self.fault_reaction == 2) {
            return Err(self.field(
                "fault_reaction",
                self.fault_reaction,
                "must be 1 or 2 (stop, then disable: the torque is held while the brake closes); 0 drops the torque at once and a hanging load falls",
            ));
        }
        self.check_mapping("rx_pdo", &self.rx_pdo, true, &[0x6040, 0x6071])?;
        self.check_mapping("tx_pdo", &self.tx_pdo, false, &[0x6041, 0x6064])?;
        Ok(())
    }

    fn check_mapping(
        &self,
        field: &'static str,
        entries: &[PdoEntry],
        output: bool,
        needed: &[u16],
    ) -> Result<(), DriveFileError> {
        if entries.is_empty() || entries.len() > 8 {
            return Err(self.field(field, entries.len(), "must map 1 to 8 objects"));
        }
        for e in entries {
            let known = MAPPABLE
                .iter()
                .find(|(i, _, o)| *i == e.index && *o == output && *i != 0);
            match known {
                None => {
                    return Err(self.field(
                        field,
                        format!("{:#06x}", e.index),
                        "not an object the bridge can map in this direction",
                    ));
                }
                Some((_, bits, _)) if *bits != e.bits || e.sub != 0 => {
                    return Err(self.field(
                        field,
                        format!("{:#06x}:{}:{}", e.index, e.sub, e.bits),
                        "wrong size or subindex",
                    ));
                }
                _ => {}
            }
        }
        for n in needed {
            if !entries.iter().any(|e| e.index == *n) {
                return Err(self.field(field, format!("{n:#06x}"), "is needed and not mapped"));
            }
        }
        Ok(())
    }

    /// Cable length of one count, metres.
    pub fn length_per_count_m(&self) -> f64 {
        2.0 * PI * self.drum_radius_m / (f64::from(self.counts_per_rev) * self.gear_ratio)
    }

    /// The cable's length at an (unwrapped) count.
    pub fn length_m(&self, count: i64) -> f64 {
        let from_ref = (count - self.homing.reference_count) as f64 * f64::from(self.count_sign);
        self.homing.length_m + from_ref * self.length_per_count_m()
    }

    /// The count at a cable length (rounded to the nearest count).
    pub fn count_at(&self, length_m: f64) -> i64 {
        let counts = (length_m - self.homing.length_m) / self.length_per_count_m();
        self.homing.reference_count + (counts.round() as i64) * i64::from(self.count_sign)
    }

    /// Tension of one per mille of the rated torque, newtons.
    pub fn tension_per_permille_n(&self) -> f64 {
        f64::from(self.rated_torque_mnm) * 1e-6 * self.gear_ratio / self.drum_radius_m
    }

    /// The target torque (0x6071) for a cable tension, per mille, rounded and clamped to the
    /// drive file's limit (a NaN is 0: never sent).
    pub fn torque_permille(&self, tension_n: f64) -> i16 {
        let max = f64::from(self.max_torque_permille);
        let pm = (tension_n / self.tension_per_permille_n()).round().clamp(-max, max);
        let pm = if pm.is_nan() { 0.0 } else { pm };
        (pm as i16) * i16::from(self.torque_sign)
    }

    /// The cable tension of a torque (0x6071 / 0x6077), newtons.
    pub fn tension_n(&self, torque_permille: i16) -> f64 {
        f64::from(torque_permille) * f64::from(self.torque_sign) * self.tension_per_permille_n()
    }

    /// The largest tension the drive-side limit allows, newtons.
    pub fn max_tension_n(&self) -> f64 {
        f64::from(self.max_torque_permille) * self.tension_per_permille_n()
    }

    /// The size of the outputs and inputs, bytes.
    pub fn output_bytes(&self) -> usize {
        self.rx_pdo
            .iter()
            .map(|e| usize::from(e.bits))
            .sum::<usize>()
            .div_ceil(8)
    }

    pub fn input_bytes(&self) -> usize {
        self.tx_pdo
            .iter()
            .map(|e| usize::from(e.bits))
            .sum::<usize>()
            .div_ceil(8)
    }
}

/// An entry's byte offset in its mapping (`None`: not mapped).
pub fn offset_of(entries: &[PdoEntry], index: u16) -> Option<usize> {
    let mut bits = 0usize;
    for e in entries {
        if e.index == index {
            return Some(bits / 8);
        }
        bits += usize::from(e.bits);
    }
    None
}

/// The drive file of `scripts/rig.sh --plant ethercat-sim` (and a template for real drives).
pub const EXAMPLE: &str = include_str!("../drives.toml");

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> DriveFile {
        DriveFile::parse(EXAMPLE).expect("the example drive file")
    }

    #[test]
    fn the_example_file_reads_and_its_units_invert() {
        let f = example();
        assert_eq!(f.drives.len(), 4);
        for d in &f.drives {
            for l in [0.5, 2.0, 3.7, 6.0] {
                let back = d.length_m(d.count_at(l));
                assert!(
                    (back - l).abs() <= d.length_per_count_m() / 2.0 + 1e-12,
                    "{l} -> {back}"
                );
            }
            for t in [0.0, 10.0, 55.5, 120.0] {
                let back = d.tension_n(d.torque_permille(t));
                assert!(
                    (back - t).abs() <= d.tension_per_permille_n() / 2.0 + 1e-9,
                    "{t} -> {back}"
                );
            }
            assert_eq!(d.torque_permille(f64::NAN), 0);
            assert_eq!(
                d.torque_permille(1e9),
                d.max_torque_permille as i16 * d.torque_sign as i16
            );
        }
    }

    #[test]
    fn offsets_follow_the_mapping() {
        let tx = default_tx_pdo();
        assert_eq!(offset_of(&tx, 0x6041), Some(0));
        assert_eq!(offset_of(&tx, 0x6064), Some(2));
        assert_eq!(offset_of(&tx, 0x603F), Some(13));
        assert_eq!(offset_of(&tx, 0x6071), None);
    }
}
