//! The message model: every input and output of the pipeline, as recorded.
//!
//! Messages are grouped in families; each family has a schema name and a
//! version, bumped whenever a field changes meaning or shape, so a reader
//! can tell an old log from a new one before it misreads a field.

mod ai;
mod frame;
mod game;
mod radio;
mod sim;
mod vision;
mod world;

pub use ai::{Alternative, Decision, DecisionNode, RobotCommand, RobotCommands};
pub use frame::{CameraFrame, PixelFormat};
pub use game::{GameState, RefereeCommand, RefereeUpdate, Tick};
pub use radio::{RadioCommand, RadioPacket};
pub use sim::{BallTruth, DropCount, RobotTruth, SimTruth, StageLatency, Timing};
pub use vision::{BallDetection, Blob, Detections, RobotDetection};
pub use world::{BallState, Possession, RobotState, WorldState};

use crate::PipelineError;
use serde::{Deserialize, Serialize};

/// A point on the field in millimetres, field frame (origin at the centre spot,
/// x towards the yellow goal, y to the left of x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Point2Mm {
    /// x in millimetres.
    pub x_mm: f64,
    /// y in millimetres.
    pub y_mm: f64,
}

/// A team, by the colour of its robots' centre marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Team {
    /// Blue centre marker.
    Blue,
    /// Yellow centre marker.
    Yellow,
}

/// The message families, one per kind of record in a log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Family {
    /// Raw camera frames.
    CameraFrame,
    /// Blobs, robots and balls found in one frame.
    Detections,
    /// Referee commands and game state changes.
    Referee,
    /// The pipeline's tick times.
    Tick,
    /// Filtered and predicted world state.
    World,
    /// The behaviour tree chosen at a tick.
    Decision,
    /// Per-robot commands and planned paths.
    Commands,
    /// Radio packets as sent.
    Radio,
    /// Simulator ground truth.
    SimTruth,
    /// Wall-clock latencies and drops.
    Timing,
}

impl Family {
    /// Every family, in topic order.
    pub const ALL: [Family; 10] = [
        Family::CameraFrame,
        Family::Detections,
        Family::Referee,
        Family::Tick,
        Family::World,
        Family::Decision,
        Family::Commands,
        Family::Radio,
        Family::SimTruth,
        Family::Timing,
    ];

    /// The schema name recorded in logs.
    pub fn schema_name(self) -> &'static str {
        match self {
            Family::CameraFrame => "foxglove.RawImage",
            Family::Detections => "wingers.Detections",
            Family::Referee => "wingers.RefereeUpdate",
            Family::Tick => "wingers.Tick",
            Family::World => "wingers.WorldState",
            Family::Decision => "wingers.Decision",
            Family::Commands => "wingers.RobotCommands",
            Family::Radio => "wingers.RadioPacket",
            Family::SimTruth => "wingers.SimTruth",
            Family::Timing => "wingers.Timing",
        }
    }

    /// The family's schema version that this build writes and reads.
    pub fn version(self) -> u32 {
        // All families are at their first version; bump one when its shape changes.
        1
    }

    /// Whether re-running the pipeline must reproduce this family exactly.
    /// Timing is wall-clock and never compared; truth and inputs are not outputs.
    pub fn is_pipeline_output(self) -> bool {
        matches!(self, Family::Detections | Family::World | Family::Decision | Family::Commands | Family::Radio)
    }

    /// The family's JSON Schema (draft 2020-12), or `None` for camera frames,
    /// which are stored as `foxglove.RawImage` protobuf.
    pub fn json_schema(self) -> Option<serde_json::Value> {
        fn of<T: schemars::JsonSchema>() -> serde_json::Value {
            serde_json::to_value(schemars::schema_for!(T)).unwrap_or_default()
        }
        Some(match self {
            Family::CameraFrame => return None,
            Family::Detections => of::<Detections>(),
            Family::Referee => of::<RefereeUpdate>(),
            Family::Tick => of::<Tick>(),
            Family::World => of::<WorldState>(),
            Family::Decision => of::<Decision>(),
            Family::Commands => of::<RobotCommands>(),
            Family::Radio => of::<RadioPacket>(),
            Family::SimTruth => of::<SimTruth>(),
            Family::Timing => of::<Timing>(),
        })
    }

    /// The family whose schema carries this name.
    pub fn from_schema_name(name: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.schema_name() == name)
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.schema_name())
    }
}

/// One recorded message of any family.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A raw camera frame.
    CameraFrame(CameraFrame),
    /// Vision output for one frame.
    Detections(Detections),
    /// A referee command or game state change.
    Referee(RefereeUpdate),
    /// A pipeline tick.
    Tick(Tick),
    /// The world at a tick.
    World(WorldState),
    /// The behaviour decision at a tick.
    Decision(Decision),
    /// Robot commands at a tick.
    Commands(RobotCommands),
    /// A radio packet.
    Radio(RadioPacket),
    /// Simulator ground truth.
    SimTruth(SimTruth),
    /// Wall-clock timing.
    Timing(Timing),
}

impl Message {
    /// The message's family.
    pub fn family(&self) -> Family {
        match self {
            Message::CameraFrame(_) => Family::CameraFrame,
            Message::Detections(_) => Family::Detections,
            Message::Referee(_) => Family::Referee,
            Message::Tick(_) => Family::Tick,
            Message::World(_) => Family::World,
            Message::Decision(_) => Family::Decision,
            Message::Commands(_) => Family::Commands,
            Message::Radio(_) => Family::Radio,
            Message::SimTruth(_) => Family::SimTruth,
            Message::Timing(_) => Family::Timing,
        }
    }

    /// The camera a frame or detection message belongs to.
    pub fn camera_id(&self) -> Option<u8> {
        match self {
            Message::CameraFrame(f) => Some(f.camera_id),
            Message::Detections(d) => Some(d.camera_id),
            _ => None,
        }
    }

    /// The message as JSON (every family but camera frames).
    pub fn to_json(&self) -> Result<Vec<u8>, PipelineError> {
        let mut out = Vec::new();
        self.write_json(&mut out)?;
        Ok(out)
    }

    /// Appends the message as JSON to `out` (every family but camera frames).
    pub fn write_json(&self, out: &mut Vec<u8>) -> Result<(), PipelineError> {
        let family = self.family();
        let start = out.len();
        let result = match self {
            Message::CameraFrame(_) => return Err(PipelineError::FrameIsNotJson),
            Message::Detections(m) => serde_json::to_writer(&mut *out, m),
            Message::Referee(m) => serde_json::to_writer(&mut *out, m),
            Message::Tick(m) => serde_json::to_writer(&mut *out, m),
            Message::World(m) => serde_json::to_writer(&mut *out, m),
            Message::Decision(m) => serde_json::to_writer(&mut *out, m),
            Message::Commands(m) => serde_json::to_writer(&mut *out, m),
            Message::Radio(m) => serde_json::to_writer(&mut *out, m),
            Message::SimTruth(m) => serde_json::to_writer(&mut *out, m),
            Message::Timing(m) => serde_json::to_writer(&mut *out, m),
        };
        result.map_err(|source| PipelineError::Json {
            family: family.schema_name(),
            version: family.version(),
            source,
        })?;
        // JSON has no NaN or infinity: serde_json writes them as null, which
        // would not read back. Optional fields write null too, so only then check.
        let written = &out[start..];
        if memchr::memmem::find(written, b"null").is_some() && Message::from_json(family, written).is_err() {
            out.truncate(start);
            return Err(PipelineError::NotFinite { family: family.schema_name() });
        }
        Ok(())
    }

    /// Reads a JSON message of the given family.
    pub fn from_json(family: Family, json: &[u8]) -> Result<Message, PipelineError> {
        fn parse<T: serde::de::DeserializeOwned>(family: Family, json: &[u8]) -> Result<T, PipelineError> {
            // Checked as UTF-8 once, the text's strings are not checked again one by one; text that
            // is not UTF-8 goes to the slice parser, which says where.
            let parsed = match std::str::from_utf8(json) {
                Ok(text) => serde_json::from_str(text),
                Err(_) => serde_json::from_slice(json),
            };
            parsed.map_err(|source| PipelineError::Json {
                family: family.schema_name(),
                version: family.version(),
                source,
            })
        }
        Ok(match family {
            Family::CameraFrame => return Err(PipelineError::FrameIsNotJson),
            Family::Detections => Message::Detections(parse(family, json)?),
            Family::Referee => Message::Referee(parse(family, json)?),
            Family::Tick => Message::Tick(parse(family, json)?),
            Family::World => Message::World(parse(family, json)?),
            Family::Decision => Message::Decision(parse(family, json)?),
            Family::Commands => Message::Commands(parse(family, json)?),
            Family::Radio => Message::Radio(parse(family, json)?),
            Family::SimTruth => Message::SimTruth(parse(family, json)?),
            Family::Timing => Message::Timing(parse(family, json)?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_names_are_unique_and_found_again() {
        for family in Family::ALL {
            assert_eq!(Family::from_schema_name(family.schema_name()), Some(family));
        }
        assert_eq!(Family::from_schema_name("wingers.Nope"), None);
    }

    #[test]
    fn every_json_family_has_an_object_schema() {
        for family in Family::ALL {
            match family.json_schema() {
                None => assert_eq!(family, Family::CameraFrame),
                Some(schema) => {
                    assert_eq!(schema["type"], "object", "{family}");
                    assert!(schema["$schema"].as_str().is_some_and(|s| s.contains("json-schema")));
                }
            }
        }
    }

    proptest::proptest! {
        /// Regression: serde_json without `float_roundtrip` misread some f64 by one ulp,
        /// which would make a replayed log differ from its recording.
        #[test]
        fn floats_survive_json_exactly(x in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO) {
            let m = Message::Commands(RobotCommands {
                now_ns: crate::TimeNs(1),
                commands: vec![RobotCommand {
                    robot_id: 1,
                    forward_mm_per_s: x,
                    left_mm_per_s: -x,
                    omega_rad_per_s: x / 3.0,
                    kick_mm_per_s: 0.0,
                    dribble: true,
                    path: vec![Point2Mm { x_mm: x, y_mm: x * 1e-7 }],
                }],
            });
            let back = Message::from_json(Family::Commands, &m.to_json().unwrap()).unwrap();
            proptest::prop_assert_eq!(back, m);
        }
    }

    #[test]
    fn non_finite_numbers_are_refused_not_written_as_null() {
        let m = Message::Tick(Tick { tick_seq: 1, now_ns: crate::TimeNs(5) });
        assert!(m.to_json().is_ok());
        let bad = Message::Commands(RobotCommands {
            now_ns: crate::TimeNs(1),
            commands: vec![RobotCommand {
                robot_id: 0,
                forward_mm_per_s: f64::NAN,
                left_mm_per_s: 0.0,
                omega_rad_per_s: 0.0,
                kick_mm_per_s: 0.0,
                dribble: false,
                path: vec![],
            }],
        });
        let err = bad.to_json().unwrap_err().to_string();
        assert!(err.contains("NaN or infinite") && err.contains("wingers.RobotCommands"), "{err}");
    }

    #[test]
    fn frames_refuse_json() {
        let frame = Message::CameraFrame(CameraFrame::black(0, 0, crate::TimeNs::ZERO, 2, 2));
        assert!(matches!(frame.to_json(), Err(PipelineError::FrameIsNotJson)));
    }

    #[test]
    fn decode_error_names_family_and_version() {
        let err = Message::from_json(Family::World, b"{\"now_ns\": \"soon\"}").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("wingers.WorldState") && text.contains("version 1"), "{text}");
    }

    /// A payload that is not UTF-8 is refused as JSON that does not decode, saying where.
    #[test]
    fn a_payload_not_utf8_is_refused_with_its_place() {
        let err = Message::from_json(Family::Tick, b"{\"tick_seq\": 1, \"now_ns\": \"\xff\"}").unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, PipelineError::Json { .. }), "{text}");
        assert!(text.contains("wingers.Tick") && text.contains("column"), "{text}");
    }
}
