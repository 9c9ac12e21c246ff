//! The EtherCAT bridge against the emulated drives, over real frames on a veth pair in a
//! network namespace of its own (`rig-proc run --plant ethercat-sim`, through the launcher).
//!
//! These need root (a namespace, a veth pair, raw sockets), as `scripts/test.sh` runs them.

use cdpr_rig::Mode;
use cdpr_rig::launch::job::{self, JobArgs, PlantKind};
use cdpr_tests::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn require_root() {
    // SAFETY: a plain getter.
    let uid = unsafe { libc::geteuid() };
    assert_eq!(
        uid, 0,
        "the EtherCAT tests need root (network namespaces, veth pairs, raw sockets): run them as scripts/test.sh does"
    );
}

fn bin_dir() -> PathBuf {
    binary("bridge-proc").parent().expect("target/<profile>").to_path_buf()
}

/// A run through the bus: `rig-proc run --plant ethercat-sim` with these settings.
/// `capture`: the bridge's pcap of every frame.
#[allow(clippy::too_many_arguments)]
fn bus_run(
    rig: &str,
    dir: &Path,
    mode: Mode,
    seconds: f64,
    config: Option<&Path>,
    drives: Option<&Path>,
    inject: &[&str],
    capture: Option<&Path>,
) -> job::JobEnd {
    let args = JobArgs {
        duration: Some(seconds),
        mode,
        out: Some(dir.to_path_buf()),
        config: config.map(Path::to_path_buf),
        gains: None,
        rig: Some(rig.to_string()),
        no_record: false,
        record_every: 1,
        live: None,
        limit_s: Some(seconds + 90.0),
        plant: PlantKind::EthercatSim,
        drives: drives.map(Path::to_path_buf),
        bus_capture: capture.map(Path::to_path_buf),
        inject: inject.iter().map(|s| s.to_string()).collect(),
    };
    job::run(&args, &bin_dir(), &AtomicBool::new(false)).unwrap_or_else(|e| panic!("{e}"))
}

/// The example drive file with its homing on the encoders' own grid: the reference count's
/// length is a whole number of counts, so the bridge's lengths fall on the grid a simulated
/// encoder of one count's resolution has.
fn drives_on_the_grid(dir: &Path) -> (PathBuf, f64, f64) {
    let file = cdpr_ethercat_example();
    let d = &file.drives[0];
    let q = d.length_per_count_m();
    let reference = (2.0 / q).round() as i64;
    let text = std::fs::read_to_string(example_path())
        .expect("example drive file")
        .replace(
            "homing = { kind = \"absolute\", reference_count = 0, length_m = 2.0 }",
            &format!(
                "homing = {{ kind = \"absolute\", reference_count = {reference}, length_m = {:?} }}",
                reference as f64 * q
            ),
        );
    // The brakes open 20 ms after the enable (the emulated drives'), and the bridge's hand-over
    // takes 3 exchanges more than its pre-load (the enable reaches the drives, their
    // statusword comes back, the loop's first tick): with 17 ms, tick 0 is the first step on
    // open brakes, as plant-proc's tick 0 is the first on its winches. (Longer, and the
    // platform moves off its start on the quantised pre-load before tick 0.)
    let text = text.replace("preload_ms = 50", "preload_ms = 17");
    let path = dir.join("drives.toml");
    std::fs::write(&path, text).expect("write drives");
    (path, q, d.tension_per_permille_n())
}

fn example_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/ethercat/drives.toml")
}

/// The file's drive at bus position `i`.
fn drive_at(file: &cdpr_ethercat::drives::DriveFile, i: usize) -> &cdpr_ethercat::drives::Drive {
    file.drives
        .iter()
        .find(|d| d.position == i)
        .expect("a drive at the position")
}

fn cdpr_ethercat_example() -> cdpr_ethercat::drives::DriveFile {
    cdpr_ethercat::drives::DriveFile::parse(&std::fs::read_to_string(example_path()).expect("example")).expect("parses")
}

/// What the processes of a run said (for a failure's message).
fn logs(dir: &Path) -> String {
    ["plant", "controller", "disturbance", "drives-sim"]
        .iter()
        .map(|n| {
            format!(
                "{n}.log: {}",
                std::fs::read_to_string(dir.join(format!("{n}.log"))).unwrap_or_default()
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The applied tensions of a trace, by tick.
fn tensions(dir: &Path) -> Vec<[f64; 4]> {
    read_trace(dir).iter().map(|r| [r[7], r[8], r[9], r[10]]).collect()
}

#[test]
fn in_lockstep_two_bus_runs_are_identical_and_follow_the_simulation_with_its_delay_and_quantisation() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let (drives, length_q, tension_q) = drives_on_the_grid(tmp.path());
    // The simulation with what the bus adds: one tick of delay, encoder counts, per-mille
    // torques; otherwise ideal winches, no noise, no disturbance (the emulated drives have none).
    let config = tmp.path().join("cmp.toml");
    std::fs::write(
        &config,
        format!(
            "[disturbance]\nkind = \"none\"\n\n[realism]\nsetting = \"realistic\"\nencoder-resolution-m = {length_q:?}\nlength-noise-m = 0.0\nactuator-lag-s = 0.0\ntension-rate-n-s = inf\ndelay-ticks = 1\ntension-quantum-n = {tension_q:?}\n"
        ),
    )
    .expect("write config");
    let seconds = 4.0;
    let a = tmp.path().join("bus-a");
    let b = tmp.path().join("bus-b");
    for dir in [&a, &b] {
        let end = bus_run(
            "lockstep-eq",
            dir,
            Mode::Lockstep,
            seconds,
            Some(&config),
            Some(&drives),
            &[],
            None,
        );
        assert!(
            end.failed.is_empty(),
            "{:?}: {}\n{}",
            end.failed,
            end.summary,
            logs(dir)
        );
    }
    let (ta, tb) = (tensions(&a), tensions(&b));
    assert_eq!(ta.len(), 4000);
    assert_eq!(ta, tb, "two lockstep runs through the bus give the same tensions");
    let books = report(&a);
    let bus = books.bus.as_ref().expect("bus books");
    assert_eq!(
        (books.lost_samples, bus.lost_exchanges, bus.wkc_mismatches, bus.not_op),
        (0, 0, 0, 0)
    );
    // The bus books in the recording: every tick's exchange, whole, its round trip, the
    // drives enabled on the torques sent, and the books so far as the report has them.
    let reading = cdpr_record::reader::read(&a.join("run.mcap")).unwrap_or_else(|e| panic!("{e}"));
    let recorded = &reading.bus;
    assert_eq!(
        recorded.iter().map(|b| b.tick).collect::<Vec<_>>(),
        (0..4000).collect::<Vec<_>>()
    );
    for b in recorded {
        assert!(b.exchanged && b.returned, "{b:?}");
        assert_eq!((b.working_counter, b.expected_working_counter), (12, 12));
        assert!(b.round_trip_us.is_some_and(|us| us > 0.0), "{b:?}");
        assert_eq!(b.phase, "running");
        assert_eq!(b.drive_states, ["operation enabled"; 4]);
        assert_eq!(b.error_code, [0; 4]);
    }
    let pairs = |w: &[cdpr_record::channels::BusMessage]| w[0].exchanges + 1 == w[1].exchanges;
    assert!(recorded.windows(2).all(pairs), "one exchange per tick");
    let last = recorded.last().expect("a last tick");
    assert!(
        last.exchanges < bus.exchanges,
        "the report's count goes on past the last tick (the stop)"
    );
    assert_eq!(last.stray_replies, bus.stray_replies);
    // The torques sent are the tensions applied: each drive's target, in its rated torque's
    // per mille, is its cable's applied tension through the drive file's units.
    let file = cdpr_ethercat::drives::DriveFile::read(&drives).expect("drive file");
    for (b, t) in recorded.iter().zip(&ta).skip(1) {
        for d in &file.drives {
            assert_eq!(
                i64::from(d.torque_permille(t[d.cable])),
                b.target_permille[d.position],
                "tick {}",
                b.tick
            );
        }
    }

    let sim = tmp.path().join("sim");
    let mut r = rig_run(&unique_rig("lockstep-eq-sim"), &sim);
    r.config = Some(config.clone());
    r.plant_args = ["--mode", "lockstep", "--duration", "4", "--trace"]
        .map(String::from)
        .to_vec();
    let o = launch(&r);
    assert!(o.plant.status.success(), "{}", stderr(&o.plant));
    let ts = tensions(&sim);
    assert_eq!(ts.len(), ta.len());
    // Per tick, the largest difference of a cable's tension, in quanta.
    let mut quanta: Vec<f64> = ta
        .iter()
        .zip(&ts)
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0f64, f64::max) / tension_q)
        .collect();
    quanta.sort_by(f64::total_cmp);
    let at = |share: f64| quanta[((quanta.len() - 1) as f64 * share) as usize];
    let (median, p99, worst) = (at(0.5), at(0.99), at(1.0));
    let rmse = |d: &Path| report(d).tracking.rmse_m;
    let (bus_rmse, sim_rmse) = (rmse(&a), rmse(&sim));
    eprintln!(
        "bus against simulation, tension difference per tick in quanta of {tension_q:.4} N: median {median:.2}, p99 {p99:.2}, max {worst:.2}; RMSE {bus_rmse:.4e} m (from the encoders) against {sim_rmse:.4e} m"
    );
    // The same loop: within one quantum at every tick (on this machine, 0 at every tick and
    // the same RMSE to the last digit), and the same tracking.
    let close = worst <= 1.0 + 1e-9 && (bus_rmse - sim_rmse).abs() <= 1e-3 * sim_rmse;
    if !close {
        let kept = tmp.keep();
        panic!("the bus run is not the simulation's (runs kept in {})", kept.display());
    }
}

/// The repository's root.
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Python venv of scripts/python-env.sh (with pysoem).
fn python() -> PathBuf {
    let o = std::process::Command::new(repo().join("scripts/python-env.sh"))
        .output()
        .expect("python-env.sh starts");
    assert!(o.status.success(), "python-env.sh: {}", stderr(&o));
    PathBuf::from(stdout(&o).trim())
}

#[test]
fn soem_scans_the_emulated_drives_brings_them_to_op_and_sees_their_refusals() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    // A master and its devices run at real-time priority: SOEM gives a frame 2 ms, and a mailbox
    // reply read too late is lost (the device emptied its mailbox), on a loaded machine too.
    let config = tmp.path().join("fifo.toml");
    std::fs::write(&config, "[rig]\nfifo-priority = 20\n").expect("write config");
    let rig = unique_rig("soem");
    let common = ["--rig", &rig, "--config", config.to_str().expect("utf-8")]
        .map(String::from)
        .to_vec();
    let seg = cdpr_rig::launch::ethercat::Segment::create(&rig, &bin_dir(), &common, &Default::default(), tmp.path())
        .unwrap_or_else(|e| panic!("{e}"));
    let o = std::process::Command::new("chrt")
        .args(["-f", "20"])
        .arg(python())
        .arg(repo().join("python/tools/soem_check.py"))
        .arg(&seg.interface)
        .output()
        .expect("chrt and python start");
    let sim_report = seg.report_path().to_path_buf();
    let ended = seg.finish(std::time::Duration::from_secs(5)).expect("the segment ends");
    assert!(o.status.success(), "soem_check.py: {}", stderr(&o));
    assert_eq!(ended, "exit 0");
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON object");
    let file = cdpr_ethercat_example();
    assert_eq!(v["found"], 4, "{v}");
    for (i, s) in v["slaves"].as_array().expect("slaves").iter().enumerate() {
        let d = drive_at(&file, i);
        assert_eq!(
            (s["vendor"].as_u64(), s["product"].as_u64()),
            (Some(u64::from(d.vendor_id)), Some(u64::from(d.product_code)))
        );
        assert_eq!(s["name"], "CDPR-WINCH-402");
        assert_eq!(
            v["sii_vendor"][i].as_u64(),
            Some(u64::from(d.vendor_id)),
            "the vendor id read from the SII"
        );
    }
    assert_eq!(
        v["sii_protocols"],
        serde_json::json!([4, 4, 4, 4]),
        "CoE in the SII's mailbox protocols"
    );
    // Each drive's PDOs as its EEPROM has them (SOEM's EEPROM reads): RxPDO 0x1600 on SM2 and
    // TxPDO 0x1A00 on SM3, entry for entry the drive file's mapping.
    let entries = |list: &[cdpr_ethercat::drives::PdoEntry]| {
        list.iter()
            .map(|e| serde_json::json!({"index": e.index, "sub": e.sub, "bits": e.bits}))
            .collect::<Vec<_>>()
    };
    for (i, pdos) in v["sii_pdos"].as_array().expect("sii_pdos").iter().enumerate() {
        let d = drive_at(&file, i);
        assert_eq!(
            pdos["rx"],
            serde_json::json!([{"index": 0x1600, "sm": 2, "entries": entries(&d.rx_pdo)}]),
            "drive {i}'s RxPDO in its EEPROM"
        );
        assert_eq!(
            pdos["tx"],
            serde_json::json!([{"index": 0x1A00, "sm": 3, "entries": entries(&d.tx_pdo)}]),
            "drive {i}'s TxPDO in its EEPROM"
        );
    }
    // A register read (2 bytes back), and a read past the ESC's memory: the working counter
    // unchanged (SOEM's WkcError), and the device counted it (not a lost frame).
    assert_eq!(v["al_status_read"], 2);
    assert_eq!(v["unmapped_read"], "working counter unchanged");
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sim_report).expect("drives-sim.json")).expect("JSON");
    let unmapped: Vec<u64> = sim["drives"]
        .as_array()
        .expect("drives")
        .iter()
        .map(|d| d["unmapped_datagrams"].as_u64().expect("a count"))
        .collect();
    assert_eq!(
        unmapped,
        [1, 0, 0, 0],
        "the one read past the memory, at the first drive"
    );
    assert_eq!(
        v["output_bytes"],
        serde_json::json!([7, 7, 7, 7]),
        "the RxPDO's 7 bytes"
    );
    assert_eq!(
        v["input_bytes"],
        serde_json::json!([15, 15, 15, 15]),
        "the TxPDO's 15 bytes"
    );
    assert_eq!((v["safe_op"].as_bool(), v["op"].as_bool()), (Some(true), Some(true)));
    assert_eq!(
        v["rated_torque_mnm"],
        serde_json::json!([640, 640, 640, 640]),
        "0x6076 by SDO"
    );
    assert_eq!(
        v["mode"],
        serde_json::json!([0, 0, 0, 0]),
        "0x6060 by SDO: the drive's own default before a bridge sets it"
    );
    assert_eq!(v["unknown_object"], 0x0602_0000, "an unknown object's abort code");
    assert_eq!(
        (v["wkc_last"].as_u64(), v["expected_wkc"].as_u64()),
        (Some(12), Some(12))
    );
    // Shutdown in the outputs: every drive "ready to switch on" (0x21 under 0x6F), remote.
    for sw in v["statuswords"].as_array().expect("statuswords") {
        assert_eq!(sw.as_u64().map(|w| w & 0x6F), Some(0x21), "{sw}");
    }
    // 300 ms without process data: every drive to SAFE-OP with its error bit and 0x001B.
    for s in v["after_silence"].as_array().expect("after silence") {
        assert_eq!(
            (s["state"].as_u64(), s["al_status"].as_u64()),
            (Some(0x14), Some(0x1B)),
            "{s}"
        );
    }
    // INIT straight to OP: refused, INIT with its error bit and 0x0011.
    assert_eq!(v["init_to_op"], serde_json::json!({"state": 0x11, "al_status": 0x11}));
}

/// tshark's fields of the frames of `pcap` that `filter` keeps, one line each.
fn tshark(pcap: &Path, filter: &str, fields: &[&str]) -> Vec<String> {
    let mut cmd = std::process::Command::new("tshark");
    cmd.arg("-r").arg(pcap).args(["-Y", filter, "-T", "fields"]);
    for f in fields {
        cmd.args(["-e", f]);
    }
    let o = cmd.output().expect("tshark starts (scripts/setup.sh installs it)");
    assert!(o.status.success(), "tshark: {}", stderr(&o));
    stdout(&o).lines().map(str::to_string).collect()
}

#[test]
fn wiresharks_dissector_reads_the_capture_as_ethercat_one_exchange_per_tick_and_the_start_up() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let pcap = tmp.path().join("bus.pcap");
    let dir = tmp.path().join("run");
    let end = bus_run(
        &unique_rig("tshark"),
        &dir,
        Mode::Lockstep,
        2.0,
        None,
        None,
        &[],
        Some(&pcap),
    );
    assert!(end.failed.is_empty(), "{:?}\n{}", end.failed, logs(&dir));
    let books = report(&dir);
    let bus = books.bus.as_ref().expect("bus books");
    assert_eq!(
        bus.captured_frames,
        Some(bus.frames_sent + bus.frames_returned + bus.stray_replies + bus.frames_ignored)
    );
    // The cyclic exchange: one LRW per exchange (the run's 2000 ticks and those before and
    // after it), each back from the drives (source 12:10:..) with working counter 12.
    let replies = tshark(
        &pcap,
        "ecat.sub1.cmd == 0x0c && eth.src == 12:10:10:10:10:10",
        &["ecat.sub1.cnt"],
    );
    if replies.len() as u64 != bus.exchanges {
        let kept = tmp.keep();
        panic!(
            "{} LRW replies for {} exchanges (kept in {})",
            replies.len(),
            bus.exchanges,
            kept.display()
        );
    }
    assert!(bus.exchanges >= 2000);
    assert!(replies.iter().all(|c| c == "12"), "every working counter 12");
    // The start-up: EEPROM reads, each drive's state requests in order, the SDO writes.
    let eeprom = tshark(
        &pcap,
        "ecat.cmd == 5 && ecat.ado == 0x0502 && eth.src == 10:10:10:10:10:10",
        &["ecat.adp"],
    );
    assert!(eeprom.len() >= 4 * 10, "{} EEPROM reads", eeprom.len());
    let states = tshark(
        &pcap,
        "ecat.cmd == 5 && ecat.ado == 0x0120 && eth.src == 10:10:10:10:10:10",
        &["ecat.adp", "ecat.reg.alctrl"],
    );
    // A start-up attempt that failed (said in the warnings) begins again from the scan: each
    // attempt asks for PRE-OP at most once (one that failed in the scan, before it, not at
    // all), and the last goes on to SAFE-OP and OP.
    let attempts = 1 + books.warnings.iter().filter(|w| w.contains("start-up attempt")).count();
    for station in ["0x1000", "0x1001", "0x1002", "0x1003"] {
        let asked: Vec<&str> = states
            .iter()
            .filter(|l| l.starts_with(station))
            .filter_map(|l| l.split('\t').nth(1))
            .collect();
        // The start-up's last attempt: PRE-OP, SAFE-OP, OP (the stop's own requests follow).
        let up = ["0x0002", "0x0004", "0x0008"];
        let last = asked.windows(3).rposition(|w| w == up);
        let pre_op = last.map(|at| asked[..=at].iter().filter(|s| **s == "0x0002").count());
        assert!(
            pre_op.is_some_and(|n| (1..=attempts).contains(&n)),
            "{station}: PRE-OP at most once per start-up attempt ({:?}), the last then SAFE-OP and OP: {asked:?}",
            books.warnings
        );
    }
    let sdos = tshark(
        &pcap,
        "ecat_mailbox.coe.sdoidx && eth.src == 10:10:10:10:10:10",
        &["ecat.adp", "ecat_mailbox.coe.sdoidx"],
    );
    for object in [
        "0x6060", "0x6072", "0x6080", "0x605a", "0x605e", "0x1600", "0x1a00", "0x1c12", "0x1c13",
    ] {
        let drives = sdos
            .iter()
            .filter(|l| l.ends_with(object))
            .map(|l| l.split('\t').next())
            .collect::<std::collections::BTreeSet<_>>();
        assert_eq!(drives.len(), 4, "an SDO to {object} for each drive");
    }
}

/// The emulated drives' books of a run (`drives-sim.json`).
fn sim_books(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("drives-sim.json")).expect("drives-sim.json")).expect("JSON")
}

/// What must hold of every bus run: the platform never dropped 1 mm (at an enable, a fault,
/// a link loss, the stop), no tension was not finite, no torque over a drive's limit.
fn assert_held_safely(dir: &Path) {
    let sim = sim_books(dir);
    let drop = sim["max_drop_m"].as_f64().expect("max_drop_m");
    assert!(
        drop < 1e-3,
        "the platform dropped {:.3} mm: {}",
        drop * 1e3,
        sim["holds"]
    );
    assert_eq!(sim["nan_steps"], 0);
    for d in sim["drives"].as_array().expect("drives") {
        assert_eq!(d["torques_over_limit"], 0, "{d}");
    }
    let books = report(dir);
    let bus = books.bus.as_ref().expect("bus books");
    assert_eq!((bus.torques_not_finite, books.faults.nan_applied), (0, 0));
}

#[test]
fn a_drive_fault_and_a_link_loss_hold_the_platform_on_its_brakes_and_the_bridge_rejoins() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    let rig = unique_rig("faults");
    let (host, _) = cdpr_rig::launch::ethercat::interfaces(&rig);
    // The link: down for 100 ms, about 1.5 s into the run (after the bridge said its drives
    // are in OP), well before the drive fault at 5 s: on a loaded machine the rejoin from one
    // takes longer, and they must not overlap.
    let log = dir.join("plant.log");
    let cut = std::thread::spawn(move || {
        let up = |state: &str| {
            std::process::Command::new("ip")
                .args(["link", "set", &host, state])
                .status()
                .is_ok_and(|s| s.success())
        };
        let began = std::time::Instant::now();
        while !std::fs::read_to_string(&log).is_ok_and(|l| l.contains("drives in OP")) {
            assert!(began.elapsed().as_secs() < 60, "the drives never came to OP");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let down = up("down");
        std::thread::sleep(std::time::Duration::from_millis(100));
        down && up("up")
    });
    // The processes on SCHED_FIFO, as on a rig: a loaded machine's other work does not keep
    // the bridge off the CPU for the ten exchanges after which the bus counts as failed (and
    // the brakes would close on a platform in motion, a hold of its own this test does not
    // make).
    let config = tmp.path().join("fifo.toml");
    std::fs::write(&config, "[rig]\nfifo-priority = 20\n").expect("write config");
    let end = bus_run(
        &rig,
        &dir,
        Mode::Realtime,
        9.0,
        Some(&config),
        None,
        &["t=5:fault=1:0x2320"],
        None,
    );
    let cut = cut.join();
    assert!(end.failed.is_empty(), "{:?}\n{}", end.failed, logs(&dir));
    assert!(
        cut.expect("the link's thread"),
        "the link went down and up\n{}",
        logs(&dir)
    );
    assert_held_safely(&dir);
    let books = report(&dir);
    let bus = books.bus.as_ref().expect("bus books");
    // The drive and its code, said; then the drives' own watchdog faults of the link loss.
    assert!(
        bus.faults
            .iter()
            .any(|f| f.contains("drive winch-2 (position 1) fault, error code 0x2320")),
        "{:?}",
        bus.faults
    );
    assert!(
        bus.faults.iter().any(|f| f.contains("error code 0x8130")),
        "{:?}",
        bus.faults
    );
    assert!(
        books
            .warnings
            .iter()
            .any(|w| w.contains("winch-2") && w.contains("0x2320"))
    );
    // Held for each, then running again (the file says rejoin).
    let phases = &bus.phases;
    let held = |what: &str| {
        phases
            .iter()
            .position(|p| p.contains("holding on the brakes") && p.contains(what))
    };
    let fault = held("faulted, error code 0x2320").unwrap_or_else(|| panic!("held for the drive fault: {phases:?}"));
    let link = held("the bus failed").unwrap_or_else(|| panic!("held for the link loss: {phases:?}"));
    for at in [fault, link] {
        assert!(
            phases[at..]
                .iter()
                .any(|p| p.contains("running the controller's tensions")),
            "{phases:?}"
        );
    }
    assert!(phases.last().is_some_and(|p| p.contains("the run ended")), "{phases:?}");
    assert_eq!(books.ticks, 9000, "the run went on to its end");
}

#[test]
fn with_on_fault_end_a_drive_fault_ends_the_run_on_the_brakes_and_says_which_drive() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let drives = tmp.path().join("drives.toml");
    let text = std::fs::read_to_string(example_path())
        .expect("example")
        .replace("on_fault = \"rejoin\"", "on_fault = \"end\"");
    std::fs::write(&drives, text).expect("write drives");
    let dir = tmp.path().join("run");
    let end = bus_run(
        &unique_rig("fault-end"),
        &dir,
        Mode::Lockstep,
        4.0,
        None,
        Some(&drives),
        &["t=1:fault=3:0x7300"],
        None,
    );
    assert_eq!(end.failed.len(), 1, "{:?}", end.failed);
    assert!(end.failed[0].starts_with("bridge-proc exit 1"), "{:?}", end.failed);
    let log = std::fs::read_to_string(dir.join("plant.log")).expect("plant.log");
    assert!(
        log.contains("the drives were stopped: a drive faulted and the drive file says on_fault = \"end\""),
        "{log}"
    );
    assert_held_safely(&dir);
    let books = report(&dir);
    assert!(
        books.stopped_early && books.ticks < 4000,
        "ended early: {} ticks",
        books.ticks
    );
    let bus = books.bus.as_ref().expect("bus books");
    assert!(
        bus.faults
            .iter()
            .any(|f| f.contains("drive winch-4 (position 3) fault, error code 0x7300")),
        "{:?}",
        bus.faults
    );
    assert!(
        bus.phases
            .last()
            .is_some_and(|p| p.contains("held for good: drive at position 3 faulted")),
        "{:?}",
        bus.phases
    );
    // The recording (lossless in lockstep) shows it tick by tick: the drive at position 3 in
    // "fault" with its code from the fault on, the group held for good after it, the others
    // taken out of "operation enabled" on the brakes.
    let reading = cdpr_record::reader::read(&dir.join("run.mcap")).unwrap_or_else(|e| panic!("{e}"));
    let faulted = reading
        .bus
        .iter()
        .position(|b| b.error_code[3] == 0x7300)
        .unwrap_or_else(|| panic!("no tick shows 0x7300: {:?}", reading.bus.last()));
    // (The emulated drives' second 1 began with their first exchange, before the run's tick 0.)
    let at = &reading.bus[faulted];
    assert!(at.tick > 900, "{at:?}");
    assert!(
        reading.bus[..faulted]
            .iter()
            .all(|b| b.phase == "running" && b.error_code == [0; 4])
    );
    assert!(
        reading.bus[faulted..].iter().all(|b| b.error_code[3] == 0x7300
            && ["fault reaction active", "fault"].contains(&b.drive_states[3].as_str())
            && b.phase != "running"),
        "{:?}",
        reading.bus[faulted..]
            .iter()
            .map(|b| (&b.drive_states[3], &b.phase))
            .collect::<Vec<_>>()
    );
    let last = reading.bus.last().expect("a last tick");
    assert_eq!(
        (last.phase.as_str(), last.drive_states[3].as_str()),
        ("held for good", "fault"),
        "{last:?}"
    );
    assert!(last.drive_states.iter().all(|s| s != "operation enabled"), "{last:?}");
}

/// The example drive file with `from` replaced by `to` (the first time; every time with
/// `all`).
fn example_with(from: &str, to: &str, all: bool) -> String {
    let text = std::fs::read_to_string(example_path()).expect("example");
    assert!(text.contains(from), "the example has {from:?}");
    if all {
        text.replace(from, to)
    } else {
        text.replacen(from, to, 1)
    }
}

#[test]
fn every_bad_drive_file_is_refused_by_name_with_exit_2_before_the_bus_opens() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let three = {
        let t = std::fs::read_to_string(example_path()).expect("example");
        let last = t.rfind("[[drive]]").expect("a drive");
        t[..last].to_string()
    };
    let cases: Vec<(&str, String, &str)> = vec![
        ("not TOML", "[[drive]\nname =".into(), "drive file:"),
        (
            "an unknown field",
            example_with("gear_ratio = 10.0", "gear_ratio = 10.0\ngear = 3", false),
            "unknown field",
        ),
        ("three drives", three, "3 drives, the rig's robot has 4 cables"),
        (
            "a cable twice",
            example_with("cable = 1", "cable = 0", false),
            "cable = 0: another drive has it too",
        ),
        (
            "a position twice",
            example_with("position = 3", "position = 2", false),
            "position = 2: another drive has it too",
        ),
        (
            "no gear",
            example_with("gear_ratio = 10.0", "gear_ratio = 0.0", false),
            "gear_ratio = 0",
        ),
        (
            "a drum of 2 m",
            example_with("drum_radius_m = 0.03", "drum_radius_m = 2.0", false),
            "drum_radius_m = 2",
        ),
        (
            "a torque sign of 0",
            example_with("torque_sign = 1", "torque_sign = 0", false),
            "torque_sign = 0",
        ),
        (
            "no torque allowed",
            example_with("max_torque_permille = 800", "max_torque_permille = 0", false),
            "max_torque_permille = 0",
        ),
        (
            "a rated torque of 0",
            example_with("rated_torque_mnm = 640", "rated_torque_mnm = 0", false),
            "rated_torque_mnm = 0",
        ),
        (
            "a fault reaction that drops the torque",
            example_with(
                "max_speed_rpm = 3000",
                "max_speed_rpm = 3000\nfault_reaction = 0",
                false,
            ),
            "fault_reaction = 0",
        ),
        (
            "a quick stop that drops the torque",
            example_with(
                "max_speed_rpm = 3000",
                "max_speed_rpm = 3000\nquick_stop_option = 0",
                false,
            ),
            "quick_stop_option = 0",
        ),
        (
            "a homing move",
            example_with("kind = \"absolute\"", "kind = \"after_move\"", false),
            "homing.kind = after_move",
        ),
        (
            "a 9 m cable",
            example_with("length_m = 2.0", "length_m = 9.0", false),
            "homing.length_m = 9",
        ),
        (
            "an encoder int32 cannot hold",
            example_with("counts_per_rev = 4096", "counts_per_rev = 4000000000", false),
            "more counts than int32 holds",
        ),
        (
            "a mapping without the target torque",
            example_with(
                "max_speed_rpm = 3000",
                "max_speed_rpm = 3000\nrx_pdo = [{ index = 0x6040, bits = 16 }]",
                false,
            ),
            "rx_pdo = 0x6071: is needed and not mapped",
        ),
        (
            "a mapping with an object of the wrong size",
            example_with(
                "max_speed_rpm = 3000",
                "max_speed_rpm = 3000\ntx_pdo = [{ index = 0x6041, bits = 16 }, { index = 0x6064, bits = 16 }]",
                false,
            ),
            "wrong size",
        ),
        (
            "a watchdog of 1 ms",
            example_with("watchdog_ms = 20", "watchdog_ms = 1", false),
            "bus.watchdog_ms = 1",
        ),
    ];
    for (what, text, said) in &cases {
        let path = tmp.path().join("bad.toml");
        std::fs::write(&path, text).expect("write");
        let o = run(
            "bridge-proc",
            &[
                "--rig",
                &unique_rig("bad-file"),
                "--interface",
                "lo",
                "--drives",
                path.to_str().expect("utf-8"),
            ],
        );
        assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(said), "{what}: expected {said:?} in {err:?}");
        assert!(err.starts_with("bridge-proc: drive"), "{what}: {err}");
    }
    let o = run(
        "bridge-proc",
        &["--rig", &unique_rig("bad-if"), "--interface", "nosuch0"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("there is no network interface \"nosuch0\""),
        "{}",
        stderr(&o)
    );
}

/// bridge-proc (with its peers, through the launcher) against emulated drives built from the
/// example file, `only` of them on the bus, given the drive file `bridge_file`.
fn refused_by_the_bus(test: &str, bridge_file: &str, only: Option<usize>) -> (String, serde_json::Value) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).expect("run dir");
    let file = tmp.path().join("bridge.toml");
    std::fs::write(&file, bridge_file).expect("write");
    let rig = unique_rig(test);
    let seg = {
        let common = vec!["--rig".to_string(), rig.clone()];
        let opts = cdpr_rig::launch::ethercat::SegmentOptions {
            only,
            ..Default::default()
        };
        cdpr_rig::launch::ethercat::Segment::create(&rig, &bin_dir(), &common, &opts, &dir)
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let mut r = rig_run(&rig, &dir);
    r.plant_program = "bridge-proc".into();
    r.plant_args = [
        "--mode",
        "lockstep",
        "--duration",
        "1",
        "--interface",
        &seg.interface,
        "--drives",
    ]
    .map(String::from)
    .to_vec();
    r.plant_args.push(file.to_string_lossy().into_owned());
    r.limit = std::time::Duration::from_secs(60);
    let o = launch(&r);
    let report_path = seg.report_path().to_path_buf();
    seg.finish(std::time::Duration::from_secs(5)).expect("the segment ends");
    assert_eq!(o.plant.status.code(), Some(2), "{}", stderr(&o.plant));
    let sim = serde_json::from_str(&std::fs::read_to_string(report_path).expect("drives-sim.json")).expect("JSON");
    (stderr(&o.plant), sim)
}

#[test]
fn drives_that_do_not_match_the_file_are_refused_with_exit_2_and_never_enabled() {
    require_root();
    for (what, file, only, said) in [
        (
            "a wrong identity",
            example_with("product_code = 0x00402001", "product_code = 0x00402099", false),
            None,
            "product 0x00402001, the file says vendor 0x00000cd9 product 0x00402099",
        ),
        (
            "fewer drives than the file",
            std::fs::read_to_string(example_path()).expect("example"),
            Some(3),
            "3 drives on the bus, the drive file has 4",
        ),
        (
            "another rated torque",
            example_with("rated_torque_mnm = 640", "rated_torque_mnm = 700", false),
            None,
            "its rated torque (0x6076) is 640 mN·m, the file says 700",
        ),
    ] {
        let (err, sim) = refused_by_the_bus("refused", &file, only);
        assert!(err.contains(said), "{what}: expected {said:?} in {err}");
        // No drive was enabled: no brake ever opened (the start's hold never ended).
        let holds = sim["holds"].as_array().expect("holds");
        assert!(holds.len() == 1 && holds[0]["to_s"].is_null(), "{what}: {holds:?}");
        for d in sim["drives"].as_array().expect("drives") {
            assert_eq!(d["drive_state"], "switch on disabled", "{what}: {d}");
        }
    }
}

#[test]
fn duplicate_and_late_replies_and_emergency_messages_in_the_start_up_and_the_run_are_survived_and_said() {
    require_root();
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    let inject = [
        // The start-up: a reply twice, one 40 ms late (after ethercrab's 30 ms: sent again),
        // an emergency message in the middle of an SDO (ethercrab 0.7.1 asserts there is none).
        "frame=30:duplicate",
        "frame=60:late=40",
        "frame=200:emergency=1:0x8130",
        // The run: the same three.
        "t=1:duplicate",
        "t=1.5:late=3",
        "t=2:emergency=0:0x8611",
    ];
    let end = bus_run(
        &unique_rig("injections"),
        &dir,
        Mode::Realtime,
        3.0,
        None,
        None,
        &inject,
        None,
    );
    assert!(end.failed.is_empty(), "{:?}\n{}", end.failed, logs(&dir));
    let log = std::fs::read_to_string(dir.join("plant.log")).expect("plant.log");
    assert!(!log.contains("panicked at"), "no panic reaches the user: {log}");
    assert!(
        log.contains("start-up attempt 1 of 3 failed: ethercrab panicked on a drive's reply"),
        "{log}"
    );
    assert!(log.contains("starting again"), "{log}");
    let books = report(&dir);
    assert_eq!(books.ticks, 3000);
    assert!(
        books
            .warnings
            .iter()
            .any(|w| w.contains("start-up attempt 1 of 3 failed")),
        "{:?}",
        books.warnings
    );
    let bus = books.bus.as_ref().expect("bus books");
    assert!(
        bus.stray_replies >= 2,
        "the duplicate and late replies counted stray: {}",
        bus.stray_replies
    );
    let sim = sim_books(&dir);
    assert_eq!(sim["injected"].as_array().map(Vec::len), Some(6), "{}", sim["injected"]);
    assert!(sim["segment"]["emergencies"].as_u64() >= Some(2), "{}", sim["segment"]);
    assert_held_safely(&dir);
}

#[test]
fn without_the_capabilities_the_bus_run_says_which_and_exits_2_and_ctrl_c_removes_the_segment() {
    require_root();
    // Root without CAP_NET_ADMIN and CAP_NET_RAW (dropped from the bounding set).
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("nocap");
    let o = std::process::Command::new("setpriv")
        .args(["--bounding-set", "-net_raw,-net_admin"])
        .arg(binary("rig-proc"))
        .args([
            "run",
            "--plant",
            "ethercat-sim",
            "--duration",
            "1",
            "--no-record",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("setpriv starts");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("needs CAP_NET_ADMIN and CAP_NET_RAW"),
        "{}",
        stderr(&o)
    );
    // Ctrl-C in the middle of a run: the namespace and the pair are gone after it.
    let rig = unique_rig("ctrl-c");
    let (host, _) = cdpr_rig::launch::ethercat::interfaces(&rig);
    let dir = tmp.path().join("run");
    let dir_arg = dir.to_string_lossy().into_owned();
    let mut p = Proc::start(
        "rig-proc",
        &[
            "run",
            "--plant",
            "ethercat-sim",
            "--duration",
            "60",
            "--no-record",
            "--rig",
            &rig,
            "--out",
            &dir_arg,
        ],
    );
    let began = std::time::Instant::now();
    let exists = |what: &[&str]| {
        std::process::Command::new("ip")
            .args(what)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    // In the middle of the run: the drives in OP (on a loaded machine the start-up can take
    // seconds), then a second of running.
    let in_op = || std::fs::read_to_string(dir.join("plant.log")).is_ok_and(|l| l.contains("drives in OP"));
    while !(exists(&["link", "show", &host]) && in_op()) {
        assert!(began.elapsed().as_secs() < 60, "the run never started");
        assert!(!p.has_ended(), "the launcher ended early");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_secs(1));
    p.signal(libc::SIGINT);
    let o = p.finish(std::time::Duration::from_secs(30));
    assert!(!exists(&["link", "show", &host]), "the veth pair is gone");
    assert!(
        !exists(&["netns", "pids", &format!("cdpr-{rig}")]),
        "the namespace is gone"
    );
    let books = report(&dir);
    assert!(books.stopped_early, "stopped by Ctrl-C: {}", stderr(&o));
    let sim = sim_books(&dir);
    assert!(sim["max_drop_m"].as_f64().is_some_and(|d| d < 1e-3), "{}", sim["holds"]);
}
