//! The radio link: where the pipeline's packets go, the simulator's robots or
//! a serial port with real ones on the far end.
//!
//! [`SerialRadio`] writes each packet and flushes it; when a write fails (the
//! radio unplugged, the far end gone) it counts the packet lost, closes the
//! port and tries to open it again every [`SerialRadio::reopen_interval`],
//! counting every packet that found the link down. Play never waits for it.

use crate::RecorderError;
use std::fmt;
use std::io::Write;
use std::time::{Duration, Instant};

/// Serial speed when `serial:PATH` names none.
pub const DEFAULT_BAUD: u32 = 115_200;

/// Where radio packets go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RadioTarget {
    /// Into the simulator, to our simulated robots' firmware.
    Sim,
    /// A serial port (`serial:PATH[@BAUD]`), real robots on the far end.
    Serial {
        /// The port, e.g. `/dev/ttyUSB0`.
        path: String,
        /// Bits per second.
        baud: u32,
    },
}

impl std::str::FromStr for RadioTarget {
    type Err = String;
    fn from_str(text: &str) -> Result<RadioTarget, String> {
        if text == "sim" {
            return Ok(RadioTarget::Sim);
        }
        let Some(rest) = text.strip_prefix("serial:") else {
            return Err(format!(
                "radio {text:?}: write `sim` or `serial:PATH[@BAUD]`, e.g. serial:/dev/ttyUSB0@115200"
            ));
        };
        let (path, baud) = match rest.rsplit_once('@') {
            Some((path, baud)) => {
                let baud = baud.parse::<u32>().ok().filter(|b| *b > 0).ok_or_else(|| {
                    format!("radio {text:?}: {baud:?} is not a speed in bits per second, e.g. @115200")
                })?;
                (path, baud)
            }
            None => (rest, DEFAULT_BAUD),
        };
        if path.is_empty() {
            return Err(format!("radio {text:?}: the port is missing, e.g. serial:/dev/ttyUSB0"));
        }
        Ok(RadioTarget::Serial { path: path.to_owned(), baud })
    }
}

impl fmt::Display for RadioTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RadioTarget::Sim => f.write_str("sim"),
            RadioTarget::Serial { path, baud } => write!(f, "serial:{path}@{baud}"),
        }
    }
}

/// What became of one packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Written (and flushed).
    Sent,
    /// Not written: the link is down or the write failed.
    Lost,
}

/// Counters of a link since it was opened, all cumulative.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkCounts {
    /// Packets written.
    pub sent: u64,
    /// Packets not written (link down, write failed, queue full).
    pub lost: u64,
    /// Writes or reopenings that failed.
    pub errors: u64,
    /// Times the link came back after going down.
    pub reconnects: u64,
}

/// A place radio packets are written to, on the radio thread.
pub trait RadioLink: Send {
    /// Writes one packet; never blocks for long.
    fn send(&mut self, bytes: &[u8]) -> Delivery;
    /// What happened so far.
    fn counts(&self) -> LinkCounts;
    /// The first errors, as messages, oldest first (a few, not every repeat).
    fn errors(&self) -> Vec<String> {
        Vec::new()
    }
}

/// Error messages a link keeps (the counts go on regardless).
const ERRORS_KEPT: usize = 20;

/// The serial radio, with reconnection.
pub struct SerialRadio {
    path: String,
    baud: u32,
    port: Option<Box<dyn serialport::SerialPort>>,
    /// When a closed port is tried again.
    next_open: Instant,
    /// How often a lost port is tried again.
    pub reopen_interval: Duration,
    counts: LinkCounts,
    errors: Vec<String>,
}

/// Longest a write waits for room in the port's buffer before it counts as failed.
const WRITE_TIMEOUT: Duration = Duration::from_millis(20);

impl SerialRadio {
    /// Opens the port; an error here (wrong path, no permission) stops play before it starts.
    pub fn open(path: &str, baud: u32) -> Result<SerialRadio, RecorderError> {
        let port = open_port(path, baud)?;
        Ok(SerialRadio {
            path: path.to_owned(),
            baud,
            port: Some(port),
            next_open: Instant::now(),
            reopen_interval: Duration::from_millis(500),
            counts: LinkCounts::default(),
            errors: Vec::new(),
        })
    }

    fn note(&mut self, error: RecorderError) {
        self.counts.errors += 1;
        if self.errors.len() < ERRORS_KEPT {
            self.errors.push(error.to_string());
        }
    }
}

fn open_port(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>, RecorderError> {
    serialport::new(path, baud).timeout(WRITE_TIMEOUT).open().map_err(|e| RecorderError::Radio {
        port: path.to_owned(),
        action: "open".into(),
        reason: e.to_string(),
    })
}

impl RadioLink for SerialRadio {
    fn send(&mut self, bytes: &[u8]) -> Delivery {
        let now = Instant::now();
        if self.port.is_none() && now >= self.next_open {
            match open_port(&self.path, self.baud) {
                Ok(port) => {
                    self.port = Some(port);
                    self.counts.reconnects += 1;
                }
                Err(e) => {
                    self.note(e);
                    self.next_open = now + self.reopen_interval;
                }
            }
        }
        let Some(port) = self.port.as_mut() else {
            self.counts.lost += 1;
            return Delivery::Lost;
        };
        match port.write_all(bytes).and_then(|()| port.flush()) {
            Ok(()) => {
                self.counts.sent += 1;
                Delivery::Sent
            }
            Err(e) => {
                // The port is closed so the next attempt opens it afresh (a replugged adapter is a new device).
                self.port = None;
                self.next_open = now + self.reopen_interval;
                self.counts.lost += 1;
                let error = RecorderError::Radio {
                    port: self.path.clone(),
                    action: "write a packet to".into(),
                    reason: e.to_string(),
                };
                self.note(error);
                Delivery::Lost
            }
        }
    }

    fn counts(&self) -> LinkCounts {
        self.counts.clone()
    }

    fn errors(&self) -> Vec<String> {
        self.errors.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_with_and_without_a_speed() {
        assert_eq!("sim".parse(), Ok(RadioTarget::Sim));
        assert_eq!(
            "serial:/dev/ttyUSB0".parse(),
            Ok(RadioTarget::Serial { path: "/dev/ttyUSB0".into(), baud: DEFAULT_BAUD })
        );
        assert_eq!(
            "serial:/dev/pts/3@57600".parse(),
            Ok(RadioTarget::Serial { path: "/dev/pts/3".into(), baud: 57_600 })
        );
        assert!("serial:".parse::<RadioTarget>().unwrap_err().contains("port is missing"));
        assert!("serial:/dev/x@fast".parse::<RadioTarget>().unwrap_err().contains("bits per second"));
        assert!("usb".parse::<RadioTarget>().unwrap_err().contains("serial:PATH"));
        let t: RadioTarget = "serial:/dev/pts/3@57600".parse().unwrap();
        assert_eq!(t.to_string().parse(), Ok(t));
    }

    #[test]
    fn a_missing_port_is_a_clear_error() {
        let e = SerialRadio::open("/dev/no-such-radio", 115_200).err().unwrap().to_string();
        assert!(e.contains("/dev/no-such-radio") && e.contains("open"), "{e}");
    }
}
