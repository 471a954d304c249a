//! The team brain of wingers: a pure, deterministic state machine.
//!
//! Inputs are camera frames (with capture time and camera id), referee
//! commands and tick times; outputs are detections, the filtered world, the
//! behaviour decision, robot commands and radio packets. Every one of them is
//! a [`Message`], the unit the log records and the viewer shows. The pipeline
//! never reads a clock, never draws unseeded randomness and never lets map
//! order reach an output, so re-running it over a log's inputs reproduces
//! the log's outputs exactly.
//!
//! This crate holds no I/O: files, cameras, radios and viewers live in
//! `recorder`. Lengths on the field are millimetres (`_mm`), angles radians
//! (`_rad`), times nanoseconds ([`TimeNs`]).
//!
//! ```
//! use pipeline::{Family, Message, Tick, TimeNs};
//!
//! let tick = Message::Tick(Tick { tick_seq: 7, now_ns: TimeNs::from_millis(231) });
//! assert_eq!(tick.family(), Family::Tick);
//! let json = tick.to_json().unwrap();
//! assert_eq!(Message::from_json(Family::Tick, &json).unwrap(), tick);
//! ```
#![deny(missing_docs)]

pub mod ai;
mod camera;
mod error;
mod field;
pub mod geom;
mod msg;
mod pattern;
pub mod planning;
pub mod radio;
mod rng;
mod team;
mod time;
pub mod tracking;
pub mod vision;
pub mod world;

pub use camera::CameraModel;
pub use error::PipelineError;
pub use field::{FieldGeometry, Side};
pub use msg::{
    Alternative, BallDetection, BallState, BallTruth, Blob, CameraFrame, Decision, DecisionNode, Detections, DropCount,
    Family, GameState, Message, PixelFormat, Point2Mm, Possession, RadioCommand, RadioPacket, RefereeCommand,
    RefereeUpdate, RobotCommand, RobotCommands, RobotDetection, RobotState, RobotTruth, SimTruth, StageLatency, Team,
    Tick, Timing, WorldState,
};
pub use pattern::{MarkerSpot, PatternLayout};
pub use rng::SeededRng;
pub use team::{Pipeline, PipelineConfig, TickOutput, TickStage};
pub use time::TimeNs;
