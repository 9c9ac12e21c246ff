//! Four emulated drives in a line in front of the model's plant: a frame comes in, passes
//! each ESC in bus order (the first one marks the source MAC's U/L bit, as a real first
//! device does), goes back out; mailbox requests are served after it; a process-data frame
//! (one whose logical write reached the drives) steps the drives and the plant once.
//!
//! The winches: a drive's torque becomes its cable's tension (torque x gear / drum radius,
//! slack below zero); a closed brake locks the drum, and its cable then holds like a stiff
//! rope at the length it was locked at ([`ROPE_STIFFNESS_N_M`], critically damped), so a
//! platform on closed brakes sags by the rope's stretch and no more.

use crate::coe;
use crate::drive::{Brake, Drive};
use crate::esc::{Esc, Place};
use crate::faults::{Injection, Injections};
use crate::sii;
use cdpr_ethercat::drives::DriveFile;
use cdpr_ethercat::frame::{Datagrams, FrameError};
use cdpr_model::Vec4;
use cdpr_model::dynamics::{Plant, PlantError};
use cdpr_model::scenario::Scenario;
use cdpr_model::{Vec3, kinematics::Frame};

/// The locked rope's stiffness, N/m (a 2 mm steel rope of a few metres).
pub const ROPE_STIFFNESS_N_M: f64 = 2.0e5;

/// One SubDevice: its ESC and the drive behind it.
pub struct Unit {
    pub esc: Esc,
    pub drive: Drive,
    /// Where the rope was locked (length, tension) while the brake is closed.
    locked: Option<(f64, f64)>,
    /// A mailbox reply waiting for SM1 (behind an emergency).
    reply: Option<[u8; 256]>,
}

/// Counts of what the segment did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SegmentBooks {
    pub frames: u64,
    pub malformed: u64,
    /// Frames that carried process data, and plant steps (more when frames stop: the
    /// drives run on).
    pub process_frames: u64,
    pub steps: u64,
    pub emergencies: u64,
}

/// A stay of the platform on (or between) its brakes: from the first brake not open to all
/// open again, with how far the platform sank meanwhile.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Hold {
    pub from_s: f64,
    /// `None`: still held at the end.
    pub to_s: Option<f64>,
    /// The platform's height when the hold began, and the lowest it was during it, metres.
    pub z_start_m: f64,
    pub z_min_m: f64,
}

impl Hold {
    /// How far the platform dropped during the hold, metres.
    pub fn drop_m(&self) -> f64 {
        (self.z_start_m - self.z_min_m).max(0.0)
    }
}

/// How many holds a run keeps (the rest are counted).
pub const HOLDS: usize = 256;

/// What the segment tells the socket to do with a frame it answered.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Answer {
    /// Send the reply twice.
    pub duplicate: bool,
    /// Hold the reply back this long, seconds.
    pub late_s: f64,
    /// Do not send it.
    pub drop: bool,
}

/// The emulated segment and its plant.
pub struct Segment {
    pub units: Vec<Unit>,
    plant: Plant,
    frame: Frame,
    dt_s: f64,
    damping: f64,
    injections: Injections,
    pub books: SegmentBooks,
    /// The tensions the cables carried in the last step, by cable.
    applied_n: Vec4,
    /// The platform's holds, the one going on last.
    pub holds: Vec<Hold>,
    pub holds_lost: u64,
    /// A step in which a tension was not finite (never: the drives clamp).
    pub nan_steps: u64,
}

/// Why a segment cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    #[error("the start position holds no weight with these cables")]
    Start,
    #[error("the plant failed: {0}")]
    Plant(#[from] PlantError),
}

impl Segment {
    /// The drives of `file` (in bus order) in front of the plant of `scenario`, its brakes
    /// closed at the start with the ropes carrying the weight.
    pub fn new(file: &DriveFile, scenario: &Scenario, injections: Injections) -> Result<Self, SegmentError> {
        let plant = scenario.plant();
        let start = plant.state.position_m;
        let hold = scenario
            .frame
            .jacobian(&start)
            .and_then(|j| cdpr_model::tension::pseudo_inverse(&j, &scenario.weight_n()))
            .ok_or(SegmentError::Start)?
            .tensions_n;
        let lengths = scenario.frame.cable_lengths(&start);
        let mut by_position: Vec<_> = file.drives.iter().collect();
        by_position.sort_by_key(|d| d.position);
        let n = by_position.len();
        let units = by_position
            .into_iter()
            .enumerate()
            .map(|(i, spec)| {
                let drive = Drive::new(spec.clone());
                let id = sii::Identity {
                    vendor_id: spec.vendor_id,
                    product_code: spec.product_code,
                    revision: 1,
                    serial: i as u32 + 1,
                };
                let image = sii::image(
                    &id,
                    &cdpr_ethercat::drives::default_rx_pdo(),
                    &cdpr_ethercat::drives::default_tx_pdo(),
                );
                let place = if i + 1 == n { Place::Last } else { Place::Middle };
                let esc = Esc::new(image, place, drive.process_data());
                let mut unit = Unit {
                    esc,
                    drive,
                    locked: Some((lengths[spec.cable], hold[spec.cable])),
                    reply: None,
                };
                unit.drive.sense(lengths[spec.cable], 0.0);
                unit
            })
            .collect();
        let mass = plant.params.mass_kg;
        let mut seg = Segment {
            units,
            frame: scenario.frame,
            dt_s: scenario.dt_s,
            damping: 2.0 * (ROPE_STIFFNESS_N_M * mass / 4.0).sqrt(),
            plant,
            injections,
            books: SegmentBooks::default(),
            applied_n: hold,
            holds: Vec::with_capacity(HOLDS),
            holds_lost: 0,
            nan_steps: 0,
        };
        let z = seg.plant.state.position_m.z;
        seg.holds.push(Hold {
            from_s: 0.0,
            to_s: None,
            z_start_m: z,
            z_min_m: z,
        });
        seg.refresh_inputs();
        Ok(seg)
    }

    /// Simulated time: steps x period.
    pub fn t_s(&self) -> f64 {
        self.books.steps as f64 * self.dt_s
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    pub fn applied_n(&self) -> &Vec4 {
        &self.applied_n
    }

    /// Answers `frame` in place at `now_ns` (see the module's text).
    pub fn answer(&mut self, frame: &mut [u8], now_ns: u64) -> Result<Answer, FrameError> {
        let walk = match Datagrams::new(frame) {
            Ok(w) => w,
            Err(e) => {
                self.books.malformed += 1;
                return Err(e);
            }
        };
        self.books.frames += 1;
        for u in &mut self.units {
            u.esc.check_watchdog(now_ns);
            let mut each = walk;
            while let Some(mut d) = each.next(frame) {
                u.esc.process(frame, &mut d, now_ns);
            }
        }
        // The first device sets the U/L bit of the source address.
        frame[6] |= 0x02;
        while let Some(injection) = self.injections.due(self.books.frames, self.t_s()) {
            self.inject(injection);
        }
        let process = self.take_outputs();
        self.serve_mailboxes();
        if process {
            self.books.process_frames += 1;
            self.step();
        } else {
            self.refresh_inputs();
        }
        Ok(self.due_answer())
    }

    fn inject(&mut self, injection: Injection) {
        match injection {
            Injection::DriveFault { position, code } => {
                if let Some(u) = self.units.iter_mut().find(|u| u.drive.spec.position == position) {
                    u.drive.fault(code);
                }
            }
            Injection::Emergency { position, code } => {
                if let Some(u) = self.units.iter_mut().find(|u| u.drive.spec.position == position) {
                    u.drive.emergency = Some(code);
                }
            }
            bus => {
                let t_s = self.t_s();
                self.injections.bus(bus, t_s)
            }
        }
    }

    /// Hands each drive the outputs its ESC was just written (in OP); whether any were.
    fn take_outputs(&mut self) -> bool {
        let mut any = false;
        for u in &mut self.units {
            let written = u.esc.take_outputs_written();
            if written
                && u.esc.state() == coe::AlState::Op
                && let Some(o) = u.esc.outputs()
            {
                let mut buf = [0u8; 32];
                let n = o.len().min(32);
                buf[..n].copy_from_slice(&o[..n]);
                u.drive.take_outputs(&buf[..n]);
            }
            any |= written;
        }
        any
    }

    /// The drives and the plant run one period without a frame (the bus is quiet: the
    /// drives' own cycle goes on).
    pub fn idle(&mut self, now_ns: u64) {
        for u in &mut self.units {
            u.esc.check_watchdog(now_ns);
        }
        while let Some(injection) = self.injections.due(self.books.frames, self.t_s()) {
            self.inject(injection);
        }
        self.step();
    }

    /// Serves each mailbox request; an emergency the drive raised goes out first when SM1 is
    /// free (so one raised while an SDO is answered comes before the SDO's reply, as a real
    /// drive's may), the reply waiting until the emergency was read.
    fn serve_mailboxes(&mut self) {
        for u in &mut self.units {
            if let Some(request) = u.esc.take_request() {
                let n = u.esc.reply_len().min(256);
                let mut reply = [0u8; 256];
                let state = u.esc.state();
                if coe::serve(&request[..n], &mut u.drive, state, &mut reply[..n]).is_some() {
                    u.reply = Some(reply);
                }
                u.esc.set_process(u.drive.process_data());
            }
            let n = u.esc.reply_len().min(256);
            // In PRE-OP (the start-up's SDOs) an emergency waits for a request to answer, so
            // that it comes in the middle of an SDO; from SAFE-OP on it goes out at once.
            let now = match u.esc.state() {
                coe::AlState::PreOp => u.reply.is_some(),
                s => s >= coe::AlState::SafeOp,
            };
            if let Some(code) = u.drive.emergency
                && !u.esc.reply_waiting()
                && now
            {
                let mut reply = [0u8; 256];
                coe::emergency(&mut reply[..n], code, 0x01, 0);
                u.esc.put_reply(&reply[..n]);
                u.drive.emergency = None;
                self.books.emergencies += 1;
            }
            if let Some(reply) = u.reply
                && !u.esc.reply_waiting()
            {
                u.esc.put_reply(&reply[..n]);
                u.reply = None;
            }
        }
    }

    /// One period of the drives and the plant.
    fn step(&mut self) {
        let dt = self.dt_s;
        let p = self.plant.state.position_m;
        let v = self.plant.state.velocity_m_s;
        let lengths = self.frame.cable_lengths(&p);
        let rates = self.frame.cable_rates(&p, &v).unwrap_or_else(Vec4::zeros);
        let mut tensions = Vec4::zeros();
        for u in &mut self.units {
            let valid = u.esc.state() == coe::AlState::Op;
            u.drive.cycle(valid, dt);
            let c = u.drive.spec.cable;
            tensions[c] = match (u.drive.brake(), u.locked) {
                (Brake::Closed, Some((l0, t0))) => {
                    (t0 + ROPE_STIFFNESS_N_M * (lengths[c] - l0) + self.damping * rates[c]).max(0.0)
                }
                (Brake::Closed, None) => {
                    // Locked now, at this length and the tension it carried.
                    let t0 = self.applied_n[c];
                    u.locked = Some((lengths[c], t0));
                    t0
                }
                (Brake::Opening(_), Some((l0, t0))) => {
                    // Still held: the motor's torque takes the load over as the brake lifts.
                    (t0 + ROPE_STIFFNESS_N_M * (lengths[c] - l0) + self.damping * rates[c]).max(0.0)
                }
                _ => {
                    u.locked = None;
                    u.drive.tension_n().max(0.0)
                }
            };
            if u.drive.brake() == Brake::Open {
                u.locked = None;
            }
        }
        self.applied_n = tensions;
        self.nan_steps += u64::from((tensions * 0.0).sum().is_nan());
        // A plant that cannot be integrated (on an anchor) stands still; the bridge sees it
        // in the encoders.
        let _ = self.plant.step(&tensions, &Vec3::zeros(), dt);
        self.books.steps += 1;
        self.book_hold();
        self.refresh_inputs();
    }

    /// The holds' books after a step.
    fn book_hold(&mut self) {
        let t = self.t_s();
        let z = self.plant.state.position_m.z;
        let all_open = self.units.iter().all(|u| u.drive.brake() == Brake::Open);
        let room = self.holds.len() < HOLDS;
        let open_hold = self.holds.last_mut().filter(|h| h.to_s.is_none());
        match (open_hold, all_open) {
            (Some(h), true) => h.to_s = Some(t),
            (Some(h), false) => h.z_min_m = h.z_min_m.min(z),
            (None, false) if room => self.holds.push(Hold {
                from_s: t,
                to_s: None,
                z_start_m: z,
                z_min_m: z,
            }),
            (None, false) => self.holds_lost += 1,
            (None, true) => {}
        }
    }

    /// The largest drop of any hold, metres.
    pub fn max_drop_m(&self) -> f64 {
        self.holds.iter().map(Hold::drop_m).fold(0.0, f64::max)
    }

    fn refresh_inputs(&mut self) {
        let p = self.plant.state.position_m;
        let v = self.plant.state.velocity_m_s;
        let lengths = self.frame.cable_lengths(&p);
        let rates = self.frame.cable_rates(&p, &v).unwrap_or_else(Vec4::zeros);
        for u in &mut self.units {
            let c = u.drive.spec.cable;
            u.drive.sense(lengths[c], rates[c]);
            let drive = &u.drive;
            if let Some(inputs) = u.esc.inputs_mut() {
                drive.write_inputs(inputs);
            }
        }
    }

    fn due_answer(&mut self) -> Answer {
        let t_s = self.t_s();
        self.injections.take_answer(t_s)
    }

    /// What was injected so far.
    pub fn injected(&self) -> &[(crate::faults::When, Injection)] {
        &self.injections.fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_ethercat::drives::EXAMPLE;
    use cdpr_ethercat::frame::{Command, FrameBuilder, station};

    fn segment() -> Segment {
        let file = DriveFile::parse(EXAMPLE).expect("example");
        Segment::new(&file, &Scenario::paper(), Injections::default()).expect("segment")
    }

    /// The working counters of a frame's datagrams after the segment answered it.
    fn wkcs(seg: &mut Segment, frame: &mut [u8]) -> Vec<u16> {
        seg.answer(frame, 0).expect("answered");
        let mut walk = Datagrams::new(frame).expect("still a frame");
        let mut out = Vec::new();
        while let Some(d) = walk.next(frame) {
            out.push(d.wkc(frame));
        }
        out
    }

    #[test]
    fn datagrams_are_counted_by_the_devices_they_reach_and_nowhere_else() {
        let mut seg = segment();
        // Station addresses 0x1000.. by position, as a MainDevice gives them.
        let mut f = FrameBuilder::new([0x10; 6]);
        for i in 0..4u16 {
            f = f.push(
                Command::Apwr,
                i as u8,
                station(0u16.wrapping_sub(i), 0x0010),
                &(0x1000 + i).to_le_bytes(),
            );
        }
        let mut frame = f.build();
        assert_eq!(wkcs(&mut seg, &mut frame), [1, 1, 1, 1]);
        assert_eq!(frame[6], 0x12, "the first device set the U/L bit of the source address");
        let mut frame = FrameBuilder::new([0x10; 6])
            .push(Command::Brd, 0, station(0, 0x0000), &[0])
            .push(Command::Fprd, 1, station(0x1002, 0x0130), &[0, 0])
            .push(Command::Fprd, 2, station(0x2000, 0x0130), &[0, 0])
            .push(Command::Lrd, 3, 0x0001_0000, &[0; 8])
            .push(Command::Fpwr, 4, station(0x1001, 0x1080), &[0; 4])
            .build();
        // Broadcast: all four; one station; an unknown station and an unmapped logical address:
        // none; a write into the mailbox-in window (SM1 not configured yet, plain memory): one.
        assert_eq!(wkcs(&mut seg, &mut frame), [4, 1, 0, 0, 1]);
    }

    #[test]
    fn an_invalid_state_request_is_refused_with_its_code_and_a_reset_acknowledges_it() {
        let mut seg = segment();
        let mut frame = FrameBuilder::new([0x10; 6])
            .push(Command::Bwr, 0, station(0, 0x0120), &0x0008u16.to_le_bytes())
            .build();
        seg.answer(&mut frame, 0).expect("answered");
        for u in &seg.units {
            assert_eq!(u.esc.state(), coe::AlState::Init);
            assert_eq!(u.esc.status(), (true, crate::esc::code::INVALID_STATE_CHANGE));
        }
        let mut frame = FrameBuilder::new([0x10; 6])
            .push(Command::Bwr, 0, station(0, 0x0120), &0x0011u16.to_le_bytes())
            .build();
        seg.answer(&mut frame, 0).expect("answered");
        assert!(seg.units.iter().all(|u| u.esc.status() == (false, 0)));
    }
}
