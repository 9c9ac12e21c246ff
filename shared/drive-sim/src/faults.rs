//! What the emulator injects on command (`drives-sim-proc --inject`): faults of the bus (a
//! reply sent twice, a reply held back, replies dropped) and of the drives (a fault with its
//! error code, an emergency message), each at a frame of the start-up or a time of the run.
//!
//! An injection is written `WHEN:WHAT`: `WHEN` is `frame=N` (the N-th frame answered, start-up
//! included) or `t=S` (seconds of simulated time: steps x period); `WHAT` is `duplicate`,
//! `late=MS`, `drop=MS`, `fault=POSITION[:CODE]`, `emergency=POSITION[:CODE]`.

use crate::drive::error;
use crate::segment::Answer;

/// When an injection is due.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum When {
    Frame(u64),
    Time(f64),
}

/// What is injected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Injection {
    /// The next reply is sent twice.
    Duplicate,
    /// The next reply is held back this long, seconds.
    Late(f64),
    /// Replies are dropped this long, seconds (a link loss seen from the MainDevice).
    Drop(f64),
    /// The drive at this bus position faults with this CiA 402 error code.
    DriveFault { position: usize, code: u16 },
    /// The drive at this bus position sends an emergency message with this code.
    Emergency { position: usize, code: u16 },
}

/// The injections of a run, in the order given.
#[derive(Debug, Clone, Default)]
pub struct Injections {
    planned: Vec<(When, Injection, bool)>,
    answer: Answer,
    /// Replies are dropped until this simulated time.
    drop_until_s: Option<f64>,
    /// How many injections fired, by kind (the emulator's report).
    pub fired: Vec<(When, Injection)>,
}

/// Why an injection could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("injection {text:?}: {why} (write WHEN:WHAT, e.g. t=2.5:fault=1:0x2320 or frame=40:emergency=0)")]
pub struct InjectionError {
    pub text: String,
    pub why: &'static str,
}

impl Injections {
    pub fn parse(texts: &[String]) -> Result<Self, InjectionError> {
        let mut planned = Vec::with_capacity(texts.len());
        for text in texts {
            let bad = |why| InjectionError {
                text: text.clone(),
                why,
            };
            let (when, what) = text
                .split_once(':')
                .ok_or_else(|| bad("no ':' between WHEN and WHAT"))?;
            let when = if let Some(n) = when.strip_prefix("frame=") {
                When::Frame(n.parse().map_err(|_| bad("frame=N needs a whole number"))?)
            } else if let Some(s) = when.strip_prefix("t=") {
                let t: f64 = s.parse().map_err(|_| bad("t=S needs seconds"))?;
                if !(t.is_finite() && t >= 0.0) {
                    return Err(bad("t=S must be finite and not negative"));
                }
                When::Time(t)
            } else {
                return Err(bad("WHEN is frame=N or t=S"));
            };
            let (kind, arg) = what.split_once('=').unwrap_or((what, ""));
            let ms = |a: &str| -> Result<f64, InjectionError> {
                let v: f64 = a.parse().map_err(|_| bad("needs milliseconds"))?;
                if !(v.is_finite() && v > 0.0 && v <= 60_000.0) {
                    return Err(bad("milliseconds must be within (0, 60000]"));
                }
                Ok(v / 1000.0)
            };
            let drive = |a: &str, default: u16| -> Result<(usize, u16), InjectionError> {
                let (p, c) = a.split_once(':').unwrap_or((a, ""));
                let position: usize = p.parse().map_err(|_| bad("needs the drive's bus position (0..3)"))?;
                if position >= 4 {
                    return Err(bad("the bus position must be 0..3"));
                }
                let code = if c.is_empty() {
                    default
                } else {
                    let hex = c.trim_start_matches("0x");
                    u16::from_str_radix(hex, 16).map_err(|_| bad("the code is a hexadecimal u16"))?
                };
                Ok((position, code))
            };
            let injection = match kind {
                "duplicate" => Injection::Duplicate,
                "late" => Injection::Late(ms(arg)?),
                "drop" => Injection::Drop(ms(arg)?),
                "fault" => {
                    let (position, code) = drive(arg, error::INJECTED)?;
                    Injection::DriveFault { position, code }
                }
                "emergency" => {
                    let (position, code) = drive(arg, 0x8611)?;
                    Injection::Emergency { position, code }
                }
                _ => {
                    return Err(bad(
                        "WHAT is duplicate, late=MS, drop=MS, fault=P[:CODE] or emergency=P[:CODE]",
                    ));
                }
            };
            planned.push((when, injection, false));
        }
        Ok(Injections {
            planned,
            fired: Vec::with_capacity(texts.len()),
            ..Injections::default()
        })
    }

    /// The next injection due at `frames` answered and simulated time `t_s`, once each.
    pub fn due(&mut self, frames: u64, t_s: f64) -> Option<Injection> {
        let (when, what, fired) = self.planned.iter_mut().find(|(w, _, fired)| {
            !*fired
                && match *w {
                    When::Frame(n) => frames >= n,
                    When::Time(t) => t_s >= t,
                }
        })?;
        *fired = true;
        self.fired.push((*when, *what));
        Some(*what)
    }

    /// Applies a bus injection to the next answers (a drive's is the segment's).
    pub fn bus(&mut self, injection: Injection, t_s: f64) {
        match injection {
            Injection::Duplicate => self.answer.duplicate = true,
            Injection::Late(s) => self.answer.late_s = s,
            Injection::Drop(s) => self.drop_until_s = Some(t_s + s),
            Injection::DriveFault { .. } | Injection::Emergency { .. } => {}
        }
    }

    /// What to do with the reply to the frame answered at `t_s` (and forgets the one-shot
    /// parts).
    pub fn take_answer(&mut self, t_s: f64) -> Answer {
        let mut a = std::mem::take(&mut self.answer);
        if let Some(until) = self.drop_until_s {
            if t_s < until {
                a.drop = true;
            } else {
                self.drop_until_s = None;
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injections_read_and_fire_once_in_order() {
        let texts: Vec<String> = ["frame=3:emergency=1", "t=0.5:fault=2:0x8611", "t=1:late=40"]
            .map(String::from)
            .to_vec();
        let mut i = Injections::parse(&texts).expect("parses");
        assert_eq!(i.due(2, 0.0), None);
        assert_eq!(
            i.due(3, 0.0),
            Some(Injection::Emergency {
                position: 1,
                code: 0x8611
            })
        );
        assert_eq!(i.due(4, 0.0), None);
        assert_eq!(
            i.due(100, 0.7),
            Some(Injection::DriveFault {
                position: 2,
                code: 0x8611
            })
        );
        assert_eq!(i.due(100, 2.0), Some(Injection::Late(0.04)));
        assert_eq!(i.due(100, 2.0), None);
        assert_eq!(i.fired.len(), 3);
    }

    #[test]
    fn bad_injections_are_refused_by_what_is_wrong() {
        for (text, why) in [
            ("fault=1", "no ':'"),
            ("x=1:duplicate", "WHEN"),
            ("t=-1:duplicate", "negative"),
            ("t=1:fault=7", "0..3"),
            ("t=1:late=abc", "milliseconds"),
            ("t=1:explode", "WHAT"),
        ] {
            let e = Injections::parse(&[text.to_string()]).expect_err(text);
            assert!(e.to_string().contains(why), "{text}: {e}");
        }
    }
}
