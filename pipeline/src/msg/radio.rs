use crate::TimeNs;
use serde::{Deserialize, Serialize};

/// One radio packet: the exact bytes sent and what they say.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RadioPacket {
    /// The tick the packet was made at.
    pub now_ns: TimeNs,
    /// The packet's sequence number on the link.
    pub packet_seq: u32,
    /// The bytes on the wire, as lowercase hex.
    #[serde(with = "hex_bytes")]
    #[schemars(with = "String")]
    pub bytes: Vec<u8>,
    /// The decoded commands, sorted by robot id.
    pub decoded: Vec<RadioCommand>,
}

/// One robot's command as carried by the radio, in the link's fixed-point units.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RadioCommand {
    /// Robot id.
    pub robot_id: u8,
    /// Forward velocity, millimetres per second.
    pub forward_mm_per_s: i16,
    /// Left velocity, millimetres per second.
    pub left_mm_per_s: i16,
    /// Turn rate, milliradians per second.
    pub omega_mrad_per_s: i16,
    /// Kick speed, centimetres per second; zero for no kick.
    pub kick_cm_per_s: u16,
    /// Dribbler on.
    pub dribble: bool,
}

mod hex_bytes {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        const DIGITS: &[u8; 16] = b"0123456789abcdef";
        let mut text = String::with_capacity(bytes.len() * 2);
        for b in bytes {
            text.push(char::from(DIGITS[usize::from(b >> 4)]));
            text.push(char::from(DIGITS[usize::from(b & 0xf)]));
        }
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        if text.len() % 2 != 0 {
            return Err(D::Error::custom("hex bytes need an even number of digits"));
        }
        let digit = |c: u8| match c {
            b'0'..=b'9' => Ok(c - b'0'),
            b'a'..=b'f' => Ok(c - b'a' + 10),
            b'A'..=b'F' => Ok(c - b'A' + 10),
            _ => Err(D::Error::custom(format!("{:?} is not a hex digit", char::from(c)))),
        };
        text.as_bytes().chunks_exact(2).map(|pair| Ok(digit(pair[0])? << 4 | digit(pair[1])?)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Radio bytes survive the JSON round trip exactly, whatever they are.
        #[test]
        fn bytes_round_trip(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
            let packet = RadioPacket { now_ns: TimeNs(1), packet_seq: 2, bytes, decoded: vec![] };
            let json = serde_json::to_string(&packet).unwrap();
            prop_assert_eq!(serde_json::from_str::<RadioPacket>(&json).unwrap(), packet);
        }
    }

    #[test]
    fn bytes_are_readable_hex() {
        let packet = RadioPacket { now_ns: TimeNs(0), packet_seq: 0, bytes: vec![0xa5, 0x01], decoded: vec![] };
        assert!(serde_json::to_string(&packet).unwrap().contains("\"bytes\":\"a501\""));
        let bad = r#"{"now_ns":0,"packet_seq":0,"bytes":"a5z1","decoded":[]}"#;
        assert!(serde_json::from_str::<RadioPacket>(bad).unwrap_err().to_string().contains("hex digit"));
    }
}
