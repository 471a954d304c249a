//! The serial radio link of the seed: one broadcast packet per command
//! interval carrying every robot's command in fixed point.
//!
//! The format on the wire (all integers little-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 2 | sync `a5 5a` |
//! | 1 | sequence number, wrapping (the receiver counts gaps as lost packets) |
//! | 1 | robot count `n`, at most [`MAX_ROBOTS`] |
//! | 9 × n | per robot: id (bits 0–6) with the dribbler in bit 7; forward and left velocity, mm/s, `i16`; turn rate, mrad/s, `i16`; kick speed, cm/s, `u16` |
//! | 2 | CRC-16/CCITT-FALSE over everything after the sync |
//!
//! [`encode`] and [`decode`] handle one whole packet; [`Deframer`] finds
//! packets in a byte stream from a serial port, where bytes are lost, doubled
//! or garbled, and resynchronises on the sync word.
//!
//! ```
//! use pipeline::radio::{decode, encode};
//! use pipeline::RadioCommand;
//!
//! let cmd = RadioCommand {
//!     robot_id: 3, forward_mm_per_s: 1200, left_mm_per_s: -40,
//!     omega_mrad_per_s: 500, kick_cm_per_s: 0, dribble: true,
//! };
//! let bytes = encode(17, &[cmd]).unwrap();
//! let packet = decode(&bytes).unwrap();
//! assert_eq!((packet.seq, packet.commands), (17, vec![cmd]));
//! ```

use crate::{PipelineError, RadioCommand, RobotCommand};

/// The two bytes every packet starts with.
pub const SYNC: [u8; 2] = [0xa5, 0x5a];
/// Robots one packet can carry (a Division A team plus spares).
pub const MAX_ROBOTS: usize = 16;
/// Bytes before the per-robot records: sync, sequence, count.
const HEADER_LEN: usize = 4;
/// Bytes per robot record.
const ROBOT_LEN: usize = 9;
/// Bytes of the trailing CRC.
const CRC_LEN: usize = 2;
/// Robot ids fit in seven bits; bit 7 is the dribbler.
const DRIBBLE_BIT: u8 = 0x80;

/// Total length of a packet carrying `robots` commands.
pub const fn packet_len(robots: usize) -> usize {
    HEADER_LEN + ROBOT_LEN * robots + CRC_LEN
}

/// A decoded packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// The sequence number on the wire.
    pub seq: u8,
    /// The commands, in the order they were sent.
    pub commands: Vec<RadioCommand>,
}

/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xffff), as small
/// microcontrollers compute it without a table.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xffff;
    for &b in bytes {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 { (crc << 1) ^ 0x1021 } else { crc << 1 };
        }
    }
    crc
}

/// Rounds to the nearest integer and clamps into `i16`; a non-finite value sends zero.
fn to_i16(x: f64) -> i16 {
    if !x.is_finite() {
        return 0;
    }
    libm::round(x).clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// A planned command in the link's fixed point: velocities rounded to whole
/// mm/s and mrad/s, kick to cm/s, each saturating at what the field holds.
pub fn quantise(command: &RobotCommand) -> RadioCommand {
    let kick_cm_per_s = if command.kick_mm_per_s.is_finite() {
        libm::round(command.kick_mm_per_s / 10.0).clamp(0.0, f64::from(u16::MAX)) as u16
    } else {
        0
    };
    RadioCommand {
        robot_id: command.robot_id,
        forward_mm_per_s: to_i16(command.forward_mm_per_s),
        left_mm_per_s: to_i16(command.left_mm_per_s),
        omega_mrad_per_s: to_i16(command.omega_rad_per_s * 1000.0),
        kick_cm_per_s,
        dribble: command.dribble,
    }
}

/// The bytes of one packet with sequence number `seq`.
pub fn encode(seq: u8, commands: &[RadioCommand]) -> Result<Vec<u8>, PipelineError> {
    if commands.len() > MAX_ROBOTS {
        return Err(PipelineError::RadioRobotCount { count: commands.len(), max: MAX_ROBOTS });
    }
    let mut out = Vec::with_capacity(packet_len(commands.len()));
    out.extend_from_slice(&SYNC);
    out.push(seq);
    out.push(commands.len() as u8);
    for c in commands {
        if c.robot_id & DRIBBLE_BIT != 0 {
            return Err(PipelineError::RadioRobotId { robot_id: c.robot_id });
        }
        out.push(c.robot_id | if c.dribble { DRIBBLE_BIT } else { 0 });
        out.extend_from_slice(&c.forward_mm_per_s.to_le_bytes());
        out.extend_from_slice(&c.left_mm_per_s.to_le_bytes());
        out.extend_from_slice(&c.omega_mrad_per_s.to_le_bytes());
        out.extend_from_slice(&c.kick_cm_per_s.to_le_bytes());
    }
    let crc = crc16(&out[SYNC.len()..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Reads one whole packet; anything but exactly one valid packet is an error.
pub fn decode(bytes: &[u8]) -> Result<Packet, PipelineError> {
    if bytes.len() < packet_len(0) {
        return Err(PipelineError::RadioLength { expected: packet_len(0), actual: bytes.len() });
    }
    if bytes[..2] != SYNC {
        return Err(PipelineError::RadioSync { found: [bytes[0], bytes[1]] });
    }
    let count = usize::from(bytes[3]);
    if count > MAX_ROBOTS {
        return Err(PipelineError::RadioRobotCount { count, max: MAX_ROBOTS });
    }
    let expected = packet_len(count);
    if bytes.len() != expected {
        return Err(PipelineError::RadioLength { expected, actual: bytes.len() });
    }
    let body = &bytes[SYNC.len()..expected - CRC_LEN];
    let saved = u16::from_le_bytes([bytes[expected - 2], bytes[expected - 1]]);
    let calculated = crc16(body);
    if saved != calculated {
        return Err(PipelineError::RadioCrc { saved, calculated });
    }
    let commands = bytes[HEADER_LEN..expected - CRC_LEN]
        .chunks_exact(ROBOT_LEN)
        .map(|r| {
            let word = |i: usize| [r[i], r[i + 1]];
            RadioCommand {
                robot_id: r[0] & !DRIBBLE_BIT,
                dribble: r[0] & DRIBBLE_BIT != 0,
                forward_mm_per_s: i16::from_le_bytes(word(1)),
                left_mm_per_s: i16::from_le_bytes(word(3)),
                omega_mrad_per_s: i16::from_le_bytes(word(5)),
                kick_cm_per_s: u16::from_le_bytes(word(7)),
            }
        })
        .collect();
    Ok(Packet { seq: bytes[2], commands })
}

/// What a [`Deframer`] has seen go wrong, for the record.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeframeCounts {
    /// Packets decoded.
    pub packets: u64,
    /// Bytes thrown away while looking for a sync word.
    pub skipped_bytes: u64,
    /// Candidate packets whose CRC did not match.
    pub bad_crc: u64,
    /// Candidate packets with an impossible robot count.
    pub bad_count: u64,
    /// Packets missing between sequence numbers received.
    pub lost_packets: u64,
    /// Packets whose sequence number was not ahead of the last one (repeated or late).
    pub repeated_packets: u64,
}

/// Finds packets in a byte stream, as a robot's receiver does.
#[derive(Debug, Default)]
pub struct Deframer {
    buffer: Vec<u8>,
    last_seq: Option<u8>,
    counts: DeframeCounts,
}

impl Deframer {
    /// An empty deframer.
    pub fn new() -> Deframer {
        Deframer::default()
    }

    /// What has been seen so far.
    pub fn counts(&self) -> DeframeCounts {
        self.counts
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// The next whole packet in the bytes pushed so far, if one is complete.
    /// Garbage before it is skipped and counted; a bad candidate (CRC or
    /// count) is skipped by one byte, so a sync word inside it is still found.
    pub fn next_packet(&mut self) -> Option<Packet> {
        loop {
            let start = self.buffer.windows(2).position(|w| w == SYNC);
            let Some(start) = start else {
                // Keep a trailing first sync byte: its partner may be in the next read.
                let keep = usize::from(self.buffer.last() == Some(&SYNC[0]));
                self.discard(self.buffer.len() - keep);
                return None;
            };
            self.discard(start);
            if self.buffer.len() < HEADER_LEN {
                return None;
            }
            let count = usize::from(self.buffer[3]);
            if count > MAX_ROBOTS {
                self.counts.bad_count += 1;
                self.discard(1);
                continue;
            }
            let len = packet_len(count);
            if self.buffer.len() < len {
                return None;
            }
            match decode(&self.buffer[..len]) {
                Ok(packet) => {
                    self.buffer.drain(..len);
                    self.counts.packets += 1;
                    // Ahead by 1 to 128 is new (the gap lost); anything else repeats or is late.
                    let ahead = self.last_seq.map(|last| packet.seq.wrapping_sub(last));
                    match ahead {
                        Some(0) | Some(129..=255) => self.counts.repeated_packets += 1,
                        Some(step) => {
                            self.counts.lost_packets += u64::from(step - 1);
                            self.last_seq = Some(packet.seq);
                        }
                        None => self.last_seq = Some(packet.seq),
                    }
                    return Some(packet);
                }
                Err(_) => {
                    self.counts.bad_crc += 1;
                    self.discard(1);
                }
            }
        }
    }

    fn discard(&mut self, n: usize) {
        self.counts.skipped_bytes += n as u64;
        self.buffer.drain(..n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn command() -> impl Strategy<Value = RadioCommand> {
        (0u8..16, any::<i16>(), any::<i16>(), any::<i16>(), any::<u16>(), any::<bool>()).prop_map(
            |(robot_id, forward_mm_per_s, left_mm_per_s, omega_mrad_per_s, kick_cm_per_s, dribble)| RadioCommand {
                robot_id,
                forward_mm_per_s,
                left_mm_per_s,
                omega_mrad_per_s,
                kick_cm_per_s,
                dribble,
            },
        )
    }

    proptest! {
        /// Every packet that can be encoded decodes to what was sent.
        #[test]
        fn encode_decode_round_trip(seq in any::<u8>(), commands in proptest::collection::vec(command(), 0..=MAX_ROBOTS)) {
            let bytes = encode(seq, &commands).unwrap();
            prop_assert_eq!(bytes.len(), packet_len(commands.len()));
            prop_assert_eq!(decode(&bytes).unwrap(), Packet { seq, commands });
        }

        /// Any single flipped bit is caught (by the sync, count, length or CRC check).
        #[test]
        fn single_bit_errors_are_rejected(commands in proptest::collection::vec(command(), 1..6), bit in any::<usize>()) {
            let mut bytes = encode(9, &commands).unwrap();
            let bit = bit % (bytes.len() * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
            prop_assert!(decode(&bytes).is_err());
        }

        /// Packets in a stream cut at arbitrary points, with garbage between
        /// them, are all found, in order.
        #[test]
        fn deframer_finds_packets_across_reads(
            packets in proptest::collection::vec(proptest::collection::vec(command(), 0..4), 1..8),
            garbage in proptest::collection::vec(any::<u8>(), 0..12),
            cut in 1usize..17,
        ) {
            let mut stream = Vec::new();
            for (seq, p) in packets.iter().enumerate() {
                stream.extend_from_slice(&garbage);
                stream.extend_from_slice(&encode(seq as u8, p).unwrap());
            }
            let mut deframer = Deframer::new();
            let mut found = Vec::new();
            for piece in stream.chunks(cut) {
                deframer.push(piece);
                while let Some(p) = deframer.next_packet() {
                    found.push(p);
                }
            }
            // Garbage may by chance hold a valid packet only with a correct CRC; every real one is there in order.
            let seqs: Vec<u8> = found.iter().map(|p| p.seq).collect();
            let mut want = 0u8;
            for s in seqs {
                if s == want {
                    want += 1;
                }
            }
            prop_assert_eq!(usize::from(want), packets.len());
        }

        /// Quantising never panics and saturates instead of wrapping.
        #[test]
        fn quantise_saturates(v in any::<f64>(), kick in any::<f64>()) {
            let c = quantise(&RobotCommand {
                robot_id: 1, forward_mm_per_s: v, left_mm_per_s: -v, omega_rad_per_s: v,
                kick_mm_per_s: kick, dribble: false, path: vec![],
            });
            if v.is_finite() && v > 40_000.0 {
                prop_assert_eq!(c.forward_mm_per_s, i16::MAX);
                prop_assert_eq!(c.left_mm_per_s, i16::MIN);
            }
        }
    }

    /// The CRC is the standard CCITT-FALSE one (its published check value).
    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0x29b1);
    }

    /// Each kind of bad packet gets its own error, and the message says what was wrong.
    #[test]
    fn bad_packets_say_why() {
        let good = encode(1, &[RadioCommand { robot_id: 2, ..Default::default() }]).unwrap();
        let mut bad_sync = good.clone();
        bad_sync[0] = 0;
        assert!(matches!(decode(&bad_sync), Err(PipelineError::RadioSync { .. })));
        assert!(matches!(decode(&good[..good.len() - 1]), Err(PipelineError::RadioLength { .. })));
        let mut bad_crc = good.clone();
        bad_crc[5] ^= 0xff;
        let err = decode(&bad_crc).unwrap_err();
        assert!(matches!(err, PipelineError::RadioCrc { .. }));
        assert!(err.to_string().contains("CRC"), "{err}");
        let mut too_many = good.clone();
        too_many[3] = 200;
        assert!(matches!(decode(&too_many), Err(PipelineError::RadioRobotCount { .. })));
        assert!(matches!(
            encode(0, &[RadioCommand { robot_id: 130, ..Default::default() }]),
            Err(PipelineError::RadioRobotId { robot_id: 130 })
        ));
    }

    /// A packet received twice counts as repeated, not as 255 lost.
    #[test]
    fn deframer_counts_a_doubled_packet_as_repeated() {
        let mut deframer = Deframer::new();
        for seq in [7u8, 8, 8, 9] {
            deframer.push(&encode(seq, &[]).unwrap());
        }
        while deframer.next_packet().is_some() {}
        assert_eq!(deframer.counts().lost_packets, 0);
        assert_eq!(deframer.counts().repeated_packets, 1);
    }

    /// Gaps in the sequence numbers are counted as lost packets, across the wrap.
    #[test]
    fn deframer_counts_lost_packets_across_wrap() {
        let mut deframer = Deframer::new();
        for seq in [250u8, 251, 254, 255, 2] {
            deframer.push(&encode(seq, &[]).unwrap());
        }
        while deframer.next_packet().is_some() {}
        assert_eq!(deframer.counts().packets, 5);
        assert_eq!(deframer.counts().lost_packets, 2 + 2);
    }
}
