"""Checks the rig's emulated EtherCAT drives with SOEM (PyPI `pysoem`), a master nobody here
wrote: scan, identity, PDO sizes, SII words, each drive's PDOs read from its EEPROM (the SII's
TxPDO and RxPDO categories, through SOEM's EEPROM access), SDO reads, SAFE-OP and OP, a
process-data exchange, and four refusals (an invalid AL transition, the sync-manager watchdog,
an unknown object, a read of an address the ESC does not have). Prints one JSON object of what
it saw; the Rust test `tests/ethercat.rs` judges it.

    python soem_check.py IFACE
"""

import json
import struct
import sys
import time

import pysoem


# SII categories (ETG.1000.6 / ETG.2010): where they begin (word address), and the PDO kinds.
SII_CATEGORIES = 0x40
SII_END = 0xFFFF
SII_TXPDO = 50
SII_RXPDO = 51


def sii_words(slave, word: int, count: int) -> bytes:
    """`count` words of the EEPROM from `word` on, read through SOEM (4 bytes a read)."""
    data = b""
    while len(data) < 2 * count:
        data += slave.eeprom_read(word + len(data) // 2)
    return data[: 2 * count]


def sii_pdos(slave) -> dict:
    """The TxPDO and RxPDO categories of the slave's EEPROM: per PDO its index, sync manager
    and entries (index, subindex, bit length)."""
    pdos = {"tx": [], "rx": []}
    word = SII_CATEGORIES
    for _ in range(64):
        kind, size = struct.unpack("<HH", sii_words(slave, word, 2))
        if kind == SII_END:
            break
        if kind in (SII_TXPDO, SII_RXPDO):
            data = sii_words(slave, word + 2, size)
            at = 0
            while at + 8 <= len(data):
                index, n, sm, _sync, _name, _flags = struct.unpack_from("<HBBBBH", data, at)
                at += 8
                entries = []
                for _ in range(n):
                    e_index, e_sub, _e_name, _e_type, e_bits, _e_flags = struct.unpack_from("<HBBBBH", data, at)
                    at += 8
                    entries.append({"index": e_index, "sub": e_sub, "bits": e_bits})
                pdos["tx" if kind == SII_TXPDO else "rx"].append({"index": index, "sm": sm, "entries": entries})
        word += 2 + size
    return pdos


def main(ifname: str) -> None:
    out = {}
    m = pysoem.Master()
    m.open(ifname)
    try:
        out["found"] = m.config_init()
        out["slaves"] = [
            {"name": s.name, "vendor": s.man, "product": s.id, "revision": s.rev} for s in m.slaves
        ]
        # SII words read through the EEPROM interface: vendor id (0x08) and the mailbox
        # protocols (0x1C).
        out["sii_vendor"] = [struct.unpack("<I", s.eeprom_read(0x08))[0] for s in m.slaves]
        out["sii_protocols"] = [struct.unpack("<H", s.eeprom_read(0x1C)[:2])[0] for s in m.slaves]
        out["sii_pdos"] = [sii_pdos(s) for s in m.slaves]
        # A register the ESC has (AL status) and an address it does not (its 8 KiB end at
        # 0x2000): the second read comes back with the working counter unchanged.
        out["al_status_read"] = len(m.slaves[0]._fprd(0x0130, 2))
        try:
            m.slaves[0]._fprd(0x7FF0, 4)
            out["unmapped_read"] = "read"
        except pysoem.WkcError:
            out["unmapped_read"] = "working counter unchanged"
        m.config_map()
        out["output_bytes"] = [len(s.output) for s in m.slaves]
        out["input_bytes"] = [len(s.input) for s in m.slaves]
        out["safe_op"] = m.state_check(pysoem.SAFEOP_STATE, 2_000_000) == pysoem.SAFEOP_STATE
        out["mode"] = [struct.unpack("<b", s.sdo_read(0x6060, 0))[0] for s in m.slaves]
        out["rated_torque_mnm"] = [struct.unpack("<I", s.sdo_read(0x6076, 0))[0] for s in m.slaves]
        try:
            m.slaves[0].sdo_read(0x1234, 0)
            out["unknown_object"] = "read"
        except pysoem.SdoError as e:
            out["unknown_object"] = e.abort_code
        m.state = pysoem.OP_STATE
        m.write_state()
        wkc = []
        for _ in range(200):
            for s in m.slaves:
                # Controlword: shutdown; target torque 0; max torque 800; mode 10.
                s.output = struct.pack("<HhHb", 0x0006, 0, 800, 10)
            m.send_processdata()
            wkc.append(m.receive_processdata(2000))
            time.sleep(0.001)
            if m.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE and len(wkc) > 20:
                break
        out["op"] = m.state_check(pysoem.OP_STATE, 50_000) == pysoem.OP_STATE
        out["wkc_last"] = wkc[-1]
        out["expected_wkc"] = m.expected_wkc
        out["statuswords"] = [struct.unpack("<H", bytes(s.input)[:2])[0] for s in m.slaves]
        # The sync-manager watchdog: no process data for 300 ms (the ESC's default is 100 ms).
        time.sleep(0.3)
        m.read_state()
        out["after_silence"] = [{"state": s.state, "al_status": s.al_status} for s in m.slaves]
        # An invalid transition: INIT straight to OP (the watchdog's error acknowledged first).
        s0 = m.slaves[0]
        s0.state = pysoem.INIT_STATE | pysoem.STATE_ACK
        s0.write_state()
        s0.state_check(pysoem.INIT_STATE, 1_000_000)
        s0.state = pysoem.OP_STATE
        s0.write_state()
        time.sleep(0.05)
        m.read_state()
        out["init_to_op"] = {"state": s0.state, "al_status": s0.al_status}
    finally:
        m.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
