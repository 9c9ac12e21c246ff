//! A run through an EtherCAT bus without hardware (`scripts/rig.sh --plant ethercat-sim`): a
//! network namespace of its own holding one end of a veth pair, the emulated drives
//! (drives-sim-proc) on that end, and bridge-proc in the plant's place on the other.
//!
//! [`Segment::create`] makes the namespace and the pair and starts the drives; the segment is
//! removed by [`Segment::finish`] at the run's end, and by its drop on every other way out
//! (a failure, Ctrl-C), so no namespace or interface is left behind.

use super::{LaunchError, Process, Sink};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// What the emulated segment is started with.
#[derive(Debug, Clone, Default)]
pub struct SegmentOptions {
    /// The drive file (both ends; default: the built-in one).
    pub drives: Option<PathBuf>,
    /// One step per frame only (lockstep runs), else real time.
    pub frames_pace: bool,
    /// drives-sim-proc's injections (`WHEN:WHAT`).
    pub inject: Vec<String>,
    /// A capture on the drives' end (every frame in and out).
    pub capture: Option<PathBuf>,
    /// Only the first N drives of the file on the bus.
    pub only: Option<usize>,
    /// No drives: a bare echo of every frame (the benchmark's ping-pong).
    pub echo: bool,
}

/// The namespace, the veth pair and the emulated drives of one run.
pub struct Segment {
    pub namespace: String,
    /// The bridge's end of the pair (in the launcher's namespace).
    pub interface: String,
    sim_interface: String,
    drives: Option<Process>,
    report: PathBuf,
}

/// Why the segment could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    #[error(
        "--plant ethercat-sim needs {0} to create a network namespace and a veth pair and to open raw sockets: run as root (sudo), or give rig-proc, bridge-proc and drives-sim-proc the capabilities"
    )]
    Capabilities(&'static str),
    #[error("{what} failed: {detail}")]
    Command { what: String, detail: String },
    #[error("{0}")]
    Launch(#[from] LaunchError),
}

fn ip(args: &[&str]) -> Result<(), SegmentError> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| SegmentError::Command {
            what: format!("ip {}", args.join(" ")),
            detail: format!("{e} (is iproute2 installed?)"),
        })?;
    if out.status.success() {
        return Ok(());
    }
    Err(SegmentError::Command {
        what: format!("ip {}", args.join(" ")),
        detail: String::from_utf8_lossy(&out.stderr).trim().to_string(),
    })
}

/// The bridge's and the drives' ends of the veth pair of `rig`'s segment. Interface names
/// have 15 bytes: a short hash of the rig's name tells runs apart.
pub fn interfaces(rig: &str) -> (String, String) {
    let tag = rig.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    }) & 0xFF_FFFF;
    (format!("ecm{tag:06x}"), format!("ecs{tag:06x}"))
}

impl Segment {
    /// Makes the namespace and the pair for `rig` and starts drives-sim-proc of `bin_dir` in
    /// it with `common` (the rig's arguments) and `opts`; its log and books go into `out`.
    pub fn create(
        rig: &str,
        bin_dir: &Path,
        common: &[String],
        opts: &SegmentOptions,
        out: &Path,
    ) -> Result<Self, SegmentError> {
        if let Some(missing) = cdpr_ethercat::socket::missing_capabilities() {
            return Err(SegmentError::Capabilities(missing));
        }
        // Interface names have 15 bytes: a short hash of the rig's name tells runs apart.
        let tag = rig.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        }) & 0xFF_FFFF;
        let mut segment = Segment {
            namespace: format!("cdpr-{rig}"),
            interface: format!("ecm{tag:06x}"),
            sim_interface: format!("ecs{tag:06x}"),
            drives: None,
            report: out.join("drives-sim.json"),
        };
        ip(&["netns", "add", &segment.namespace])?;
        // From here on the drop removes what was made.
        ip(&[
            "link",
            "add",
            &segment.interface,
            "type",
            "veth",
            "peer",
            "name",
            &segment.sim_interface,
            "netns",
            &segment.namespace,
        ])?;
        ip(&["link", "set", &segment.interface, "up"])?;
        ip(&["-n", &segment.namespace, "link", "set", &segment.sim_interface, "up"])?;
        let sim = bin_dir.join("drives-sim-proc");
        let mut args: Vec<String> = vec![
            "netns".into(),
            "exec".into(),
            segment.namespace.clone(),
            sim.to_string_lossy().into_owned(),
        ];
        args.extend(common.iter().cloned());
        args.extend([
            "--interface".into(),
            segment.sim_interface.clone(),
            "--pace".into(),
            if opts.frames_pace { "frames" } else { "real-time" }.into(),
            "--report".into(),
            segment.report.to_string_lossy().into_owned(),
        ]);
        if let Some(d) = &opts.drives {
            args.extend(["--drives".into(), d.to_string_lossy().into_owned()]);
        }
        if let Some(c) = &opts.capture {
            args.extend(["--capture".into(), c.to_string_lossy().into_owned()]);
        }
        if opts.echo {
            args.push("--echo".into());
        }
        if let Some(n) = opts.only {
            args.extend(["--only".into(), n.to_string()]);
        }
        for i in &opts.inject {
            args.extend(["--inject".into(), i.clone()]);
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let sink = Sink::Files {
            stdout: PathBuf::from("/dev/null"),
            stderr: out.join("drives-sim.log"),
            echo: false,
        };
        // `ip netns exec` execs the program: the pid is drives-sim-proc's.
        segment.drives = Some(Process::start_program(Path::new("ip"), "drives-sim-proc", &a, &sink)?);
        Ok(segment)
    }

    /// Ends the emulated drives (Ctrl-C: they write their books) and removes the namespace
    /// and the pair; how the drives ended.
    pub fn finish(mut self, within: Duration) -> Result<String, SegmentError> {
        let ended = match self.drives.take() {
            Some(mut p) => {
                p.signal(libc::SIGINT);
                let out = p.finish(within)?;
                super::process::ended(&out.status)
            }
            None => "not started".into(),
        };
        self.remove();
        Ok(ended)
    }

    /// The emulated drives' books, once they have ended.
    pub fn report_path(&self) -> &Path {
        &self.report
    }

    fn remove(&mut self) {
        // Deleting the namespace deletes the pair with it.
        let _ = ip(&["netns", "del", &self.namespace]);
        let _ = ip(&["link", "del", &self.interface]);
    }
}

impl Drop for Segment {
    fn drop(&mut self) {
        if let Some(mut p) = self.drives.take() {
            p.signal(libc::SIGINT);
            let _ = p.finish(Duration::from_secs(2));
        }
        self.remove();
    }
}
