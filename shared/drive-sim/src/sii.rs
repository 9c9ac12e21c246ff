//! The SII EEPROM image (ETG.1000.6, ETG.2010): what a MainDevice reads of a SubDevice before
//! anything else. Word-addressed: the identity in words 0x08-0x0F, the standard mailbox in
//! 0x18-0x1C, then categories from word 0x40 (type, length in words, data) up to 0xFFFF.

use cdpr_ethercat::drives::PdoEntry;

/// Where the sync managers' windows sit in the ESC's memory, and how long the mailboxes are.
pub const MAILBOX_OUT: u16 = 0x1000;
pub const MAILBOX_IN: u16 = 0x1080;
pub const MAILBOX_LEN: u16 = 128;
pub const OUTPUTS: u16 = 0x1100;
pub const INPUTS: u16 = 0x1180;

/// The sync managers' control bytes: mailbox write / read, buffered write with the watchdog
/// enabled / buffered read.
pub const SM_CONTROL: [u8; 4] = [0x26, 0x22, 0x64, 0x20];

/// Who a SubDevice says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub vendor_id: u32,
    pub product_code: u32,
    pub revision: u32,
    pub serial: u32,
}

/// The order string the General category names (`sd.name()` in ethercrab, `name` in SOEM).
pub const ORDER: &str = "CDPR-WINCH-402";
/// The device name string.
pub const NAME: &str = "cdpr-rig emulated winch drive (CiA 402 CST)";

/// Category types.
const STRINGS: u16 = 10;
const GENERAL: u16 = 30;
const FMMU: u16 = 40;
const SYNC_MANAGER: u16 = 41;
const TX_PDO: u16 = 50;
const RX_PDO: u16 = 51;

/// The image of a drive with this identity and PDO mapping, as bytes (an even number).
pub fn image(id: &Identity, rx: &[PdoEntry], tx: &[PdoEntry]) -> Vec<u8> {
    let mut w = vec![0u16; 0x40];
    // Words 0-6: PDI control and configuration (none), station alias 0; word 7: checksum.
    w[0] = 0x0C80;
    w[7] = u16::from(checksum(&w));
    let put32 = |w: &mut [u16], at: usize, v: u32| {
        w[at] = v as u16;
        w[at + 1] = (v >> 16) as u16;
    };
    put32(&mut w, 0x08, id.vendor_id);
    put32(&mut w, 0x0A, id.product_code);
    put32(&mut w, 0x0C, id.revision);
    put32(&mut w, 0x0E, id.serial);
    // Standard mailbox: out (rx) offset and size, in (tx) offset and size, protocols (CoE).
    w[0x18] = MAILBOX_OUT;
    w[0x19] = MAILBOX_LEN;
    w[0x1A] = MAILBOX_IN;
    w[0x1B] = MAILBOX_LEN;
    w[0x1C] = 0x0004;
    // EEPROM size (in KiBit, minus 1) and version.
    w[0x3E] = 1;
    w[0x3F] = 1;
    let mut bytes: Vec<u8> = w.iter().flat_map(|v| v.to_le_bytes()).collect();

    // Strings: 1 = order, 2 = name, 3 = group.
    let mut strings = vec![3u8];
    for s in [ORDER, NAME, "Drives"] {
        strings.push(s.len() as u8);
        strings.extend_from_slice(s.as_bytes());
    }
    category(&mut bytes, STRINGS, &strings);

    // General (32 bytes): group 3, image 0, order 1, name 2; CoE details: SDO enabled (bit 0);
    // FoE, EoE none; flags 0; current on E-bus 0; physical port 0x11 (two MII ports).
    let mut general = [0u8; 32];
    general[0] = 3;
    general[2] = 1;
    general[3] = 2;
    general[5] = 0x01;
    general[14] = 0x11;
    category(&mut bytes, GENERAL, &general);

    // FMMUs: 0 outputs, 1 inputs, 2 mailbox status, 3 unused.
    category(&mut bytes, FMMU, &[1, 2, 3, 0xFF]);

    // Sync managers 0-3: start, length, control, status, enable, type.
    let rx_bytes = bytes_of(rx);
    let tx_bytes = bytes_of(tx);
    let mut sms = Vec::new();
    for (i, (start, len, kind)) in [
        (MAILBOX_OUT, MAILBOX_LEN, 1u8),
        (MAILBOX_IN, MAILBOX_LEN, 2),
        (OUTPUTS, rx_bytes, 3),
        (INPUTS, tx_bytes, 4),
    ]
    .into_iter()
    .enumerate()
    {
        sms.extend_from_slice(&start.to_le_bytes());
        sms.extend_from_slice(&len.to_le_bytes());
        sms.extend_from_slice(&[SM_CONTROL[i], 0, 1, kind]);
    }
    category(&mut bytes, SYNC_MANAGER, &sms);

    // The PDOs (read by MainDevices without CoE, and by tools).
    category(&mut bytes, TX_PDO, &pdo(0x1A00, 3, tx));
    category(&mut bytes, RX_PDO, &pdo(0x1600, 2, rx));

    bytes.extend_from_slice(&0xFFFFu16.to_le_bytes());
    bytes.extend_from_slice(&0u16.to_le_bytes());
    bytes
}

fn bytes_of(entries: &[PdoEntry]) -> u16 {
    entries.iter().map(|e| u16::from(e.bits)).sum::<u16>().div_ceil(8)
}

/// A PDO record: index, entry count, sync manager, DC sync, name index, flags, then 8 bytes per
/// entry (index, subindex, name, data type, bit length, flags).
fn pdo(index: u16, sm: u8, entries: &[PdoEntry]) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend_from_slice(&index.to_le_bytes());
    v.extend_from_slice(&[entries.len() as u8, sm, 0, 0, 0, 0]);
    for e in entries {
        v.extend_from_slice(&e.index.to_le_bytes());
        v.extend_from_slice(&[e.sub, 0, 0, e.bits, 0, 0]);
    }
    v
}

/// Appends a category, padded to whole words.
fn category(bytes: &mut Vec<u8>, kind: u16, data: &[u8]) {
    let words = data.len().div_ceil(2);
    bytes.extend_from_slice(&kind.to_le_bytes());
    bytes.extend_from_slice(&(words as u16).to_le_bytes());
    bytes.extend_from_slice(data);
    if data.len() % 2 == 1 {
        bytes.push(0);
    }
}

/// The CRC-8 (polynomial 0x07, initial 0xFF) of the configuration area's first 7 words.
fn checksum(words: &[u16]) -> u8 {
    let mut crc = 0xFFu8;
    for b in words[..7].iter().flat_map(|w| w.to_le_bytes()) {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x07 } else { crc << 1 };
        }
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_ethercat::drives::{default_rx_pdo, default_tx_pdo};

    fn word(img: &[u8], at: usize) -> u16 {
        u16::from_le_bytes([img[2 * at], img[2 * at + 1]])
    }

    #[test]
    fn the_image_walks_from_word_0x40_to_its_end_marker() {
        let id = Identity {
            vendor_id: 0xCD9,
            product_code: 0x0040_2001,
            revision: 1,
            serial: 7,
        };
        let img = image(&id, &default_rx_pdo(), &default_tx_pdo());
        assert_eq!(word(&img, 8) as u32 | (word(&img, 9) as u32) << 16, 0xCD9);
        assert_eq!(word(&img, 0x1C), 4, "CoE");
        let mut at = 0x40;
        let mut kinds = Vec::new();
        loop {
            let kind = word(&img, at);
            if kind == 0xFFFF {
                break;
            }
            kinds.push(kind);
            at += 2 + word(&img, at + 1) as usize;
        }
        assert_eq!(kinds, [STRINGS, GENERAL, FMMU, SYNC_MANAGER, TX_PDO, RX_PDO]);
        assert_eq!(img.len(), 2 * at + 4);
    }
}
