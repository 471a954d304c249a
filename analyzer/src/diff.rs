//! Message against message: decoded, walked field by field as JSON values,
//! with tolerances for named fields; and streams of messages paired per topic.

use crate::AnalyzerError;
use pipeline::{Family, Message, TimeNs};
use recorder::{RecorderError, Undecoded};
use serde_json::Value;
use std::collections::{BTreeMap, VecDeque};

/// Absolute tolerances for named numeric fields; every other field is compared exactly.
///
/// A field is named by its family and its path with the array indices left
/// out: `world.robots.x_mm` is every robot's `x_mm` in `/world`,
/// `commands.commands.forward_mm_per_s` every command's forward speed,
/// `detections.balls.x_mm` the balls of every camera. A name also covers
/// what is below it (`world.ball` is every number in the ball). Family
/// names: `detections`, `referee`, `tick`, `world`, `decision`, `commands`,
/// `radio`, `truth`, `timing`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Tolerances {
    by_field: BTreeMap<String, f64>,
}

impl Tolerances {
    /// Parses `FIELD=VALUE` texts such as `world.robots.x_mm=0.01`.
    pub fn parse<S: AsRef<str>>(texts: &[S]) -> Result<Tolerances, AnalyzerError> {
        let mut by_field = BTreeMap::new();
        for text in texts {
            let text = text.as_ref();
            let bad = |reason: &str| AnalyzerError::BadTolerance { text: text.to_owned(), reason: reason.to_owned() };
            let (field, value) =
                text.split_once('=').ok_or_else(|| bad("write it as FIELD=VALUE, e.g. world.robots.x_mm=0.01"))?;
            let field = field.trim();
            let family = field.split('.').next().unwrap_or("");
            if !Family::ALL.into_iter().any(|f| family_key(f) == family) {
                let names: Vec<&str> = Family::ALL.into_iter().map(family_key).filter(|n| !n.is_empty()).collect();
                return Err(bad(&format!("the field must start with a family: {}", names.join(", "))));
            }
            if field.contains('[') {
                return Err(bad("leave the array indices out: world.robots.x_mm covers every robot"));
            }
            let value: f64 = value.trim().parse().map_err(|_| bad("the tolerance is not a number"))?;
            if !value.is_finite() || value < 0.0 {
                return Err(bad("the tolerance must be a finite number, zero or more"));
            }
            by_field.insert(field.to_owned(), value);
        }
        Ok(Tolerances { by_field })
    }

    /// Whether no field has a tolerance.
    pub fn is_empty(&self) -> bool {
        self.by_field.is_empty()
    }

    /// The tolerance of a field named without indices (the longest name that covers it).
    fn of(&self, name: &str) -> Option<f64> {
        let mut best: Option<(usize, f64)> = None;
        for (field, &tol) in &self.by_field {
            let covers = name == field || (name.starts_with(field.as_str()) && name[field.len()..].starts_with('.'));
            if covers && best.is_none_or(|(len, _)| field.len() > len) {
                best = Some((field.len(), tol));
            }
        }
        best.map(|(_, tol)| tol)
    }
}

/// The name of a family in tolerance fields (empty for camera frames, which are never compared).
pub fn family_key(family: Family) -> &'static str {
    match family {
        Family::CameraFrame => "",
        Family::Detections => "detections",
        Family::Referee => "referee",
        Family::Tick => "tick",
        Family::World => "world",
        Family::Decision => "decision",
        Family::Commands => "commands",
        Family::Radio => "radio",
        Family::SimTruth => "truth",
        Family::Timing => "timing",
    }
}

/// Where two messages first differ.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FieldDiff {
    /// The field path, e.g. `commands[2].forward_mm_per_s` (empty: the whole message).
    pub path: String,
    /// The recorded value (`None`: the field is not there).
    pub old: Option<Value>,
    /// The new value.
    pub new: Option<Value>,
}

/// The first field where `new` differs from `old` beyond the tolerances, or `None` when they agree.
pub fn first_difference(old: &Message, new: &Message, tolerances: &Tolerances) -> Option<FieldDiff> {
    if old == new {
        return None;
    }
    let family = old.family();
    if family != new.family() {
        return Some(FieldDiff {
            path: String::new(),
            old: Some(family.schema_name().into()),
            new: Some(new.family().schema_name().into()),
        });
    }
    // Frames are not JSON; they are inputs and never compared, but say so if asked.
    let (Ok(old_json), Ok(new_json)) = (json_value(old), json_value(new)) else {
        return Some(FieldDiff { path: String::new(), old: None, new: None });
    };
    let mut walk = Walk { tolerances, name: family_key(family).to_owned(), path: String::new() };
    walk.value(&old_json, &new_json)
}

fn json_value(message: &Message) -> Result<Value, ()> {
    let bytes = message.to_json().map_err(|_| ())?;
    serde_json::from_slice(&bytes).map_err(|_| ())
}

struct Walk<'a> {
    tolerances: &'a Tolerances,
    /// The field's name without indices, family first (for the tolerances).
    name: String,
    /// The field's path with indices (for the report).
    path: String,
}

impl Walk<'_> {
    fn diff(&self, old: Option<&Value>, new: Option<&Value>) -> Option<FieldDiff> {
        Some(FieldDiff { path: self.path.clone(), old: old.cloned(), new: new.cloned() })
    }

    fn value(&mut self, old: &Value, new: &Value) -> Option<FieldDiff> {
        match (old, new) {
            (Value::Object(a), Value::Object(b)) => {
                for (key, va) in a {
                    let (name_len, path_len) = self.push_key(key);
                    let found = match b.get(key) {
                        Some(vb) => self.value(va, vb),
                        None => self.diff(Some(va), None),
                    };
                    self.pop(name_len, path_len);
                    if found.is_some() {
                        return found;
                    }
                }
                // A field only the new message has.
                let (key, vb) = b.iter().find(|(k, _)| !a.contains_key(*k))?;
                let (name_len, path_len) = self.push_key(key);
                let found = self.diff(None, Some(vb));
                self.pop(name_len, path_len);
                found
            }
            (Value::Array(a), Value::Array(b)) => {
                for i in 0..a.len().max(b.len()) {
                    let path_len = self.path.len();
                    self.path.push_str(&format!("[{i}]"));
                    let found = match (a.get(i), b.get(i)) {
                        (Some(va), Some(vb)) => self.value(va, vb),
                        (va, vb) => self.diff(va, vb),
                    };
                    self.path.truncate(path_len);
                    if found.is_some() {
                        return found;
                    }
                }
                None
            }
            (Value::Number(a), Value::Number(b)) => {
                if a == b {
                    return None;
                }
                let close = match (a.as_f64(), b.as_f64(), self.tolerances.of(&self.name)) {
                    (Some(x), Some(y), Some(tol)) => (x - y).abs() <= tol,
                    _ => false,
                };
                if close { None } else { self.diff(Some(old), Some(new)) }
            }
            _ if old == new => None,
            _ => self.diff(Some(old), Some(new)),
        }
    }

    fn push_key(&mut self, key: &str) -> (usize, usize) {
        let lens = (self.name.len(), self.path.len());
        self.name.push('.');
        self.name.push_str(key);
        if !self.path.is_empty() {
            self.path.push('.');
        }
        self.path.push_str(key);
        lens
    }

    fn pop(&mut self, name_len: usize, path_len: usize) {
        self.name.truncate(name_len);
        self.path.truncate(path_len);
    }
}

/// Where in the match a message belongs, written out only for a divergence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum At {
    BeforeFirstTick,
    Tick(u64),
    AfterTick(u64),
    Frame(u32),
}

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            At::BeforeFirstTick => write!(f, "before the first tick"),
            At::Tick(seq) => write!(f, "tick {seq}"),
            At::AfterTick(seq) => write!(f, "after tick {seq}"),
            At::Frame(seq) => write!(f, "frame {seq}"),
        }
    }
}

/// One side's message waiting for its partner.
#[derive(Debug, Clone)]
pub(crate) struct Side {
    pub(crate) receive_ns: TimeNs,
    /// `tick 12`, `frame 40`: where in the match it belongs.
    pub(crate) at: At,
    pub(crate) message: Message,
}

/// The first divergence found on a topic.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Divergence {
    /// What kind: `differs`, `missing` (recorded, not made again) or `extra` (made, not recorded).
    pub kind: &'static str,
    /// Receive time of the recorded message (of the new one for `extra`), nanoseconds.
    pub receive_ns: i64,
    /// The tick or frame it belongs to, e.g. `tick 121` or `frame 40`.
    pub at: String,
    /// The first differing field.
    pub field: FieldDiff,
}

/// Messages of one topic compared.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TopicCheck {
    /// The topic.
    pub topic: String,
    /// Pairs compared.
    pub compared: u64,
    /// Pairs that differ.
    pub differing: u64,
    /// Recorded messages with no new one.
    pub missing: u64,
    /// New messages with no recorded one.
    pub extra: u64,
    /// The first divergence, if any.
    pub first: Option<Divergence>,
}

impl TopicCheck {
    /// Whether every message agreed.
    pub fn identical(&self) -> bool {
        self.differing == 0 && self.missing == 0 && self.extra == 0
    }
}

#[derive(Default)]
struct Lane {
    old: VecDeque<Side>,
    new: VecDeque<Side>,
    check: TopicCheck,
}

/// Pairs the n-th recorded message of a topic with the n-th new one, as they come.
pub(crate) struct Pairing<'a> {
    tolerances: &'a Tolerances,
    lanes: BTreeMap<String, Lane>,
    unrecordable: u64,
    /// A new message encoded, kept for its buffer.
    encoded: Vec<u8>,
}

impl<'a> Pairing<'a> {
    pub(crate) fn new(tolerances: &'a Tolerances) -> Pairing<'a> {
        Pairing { tolerances, lanes: BTreeMap::new(), unrecordable: 0, encoded: Vec::new() }
    }

    /// New messages left out because a log could not hold them.
    pub(crate) fn unrecordable(&self) -> u64 {
        self.unrecordable
    }

    fn lane(&mut self, topic: &str) -> &mut Lane {
        if !self.lanes.contains_key(topic) {
            let check = TopicCheck { topic: topic.to_owned(), ..TopicCheck::default() };
            self.lanes.insert(topic.to_owned(), Lane { check, ..Lane::default() });
        }
        self.lanes.get_mut(topic).expect("inserted above")
    }

    pub(crate) fn old(&mut self, topic: &str, side: Side) {
        self.lane(topic).old.push_back(side);
        self.pair(topic);
    }

    /// A recorded message not decoded yet. When the new message it pairs with encodes to the very
    /// bytes recorded, the two decode alike (JSON floats round trip exactly), so they agree and the
    /// recorded one is never decoded; otherwise it is decoded and compared as [`Pairing::old`] does.
    /// A payload that does not decode is an error here, as it is to the reader's `decode`.
    pub(crate) fn old_undecoded(&mut self, topic: &str, at: At, recorded: Undecoded) -> Result<(), RecorderError> {
        self.lane(topic);
        let (lanes, encoded) = (&mut self.lanes, &mut self.encoded);
        let lane = lanes.get_mut(topic).expect("made above");
        if lane.old.is_empty()
            && let Some(new) = lane.new.front()
        {
            encoded.clear();
            if new.message.write_json(encoded).is_ok() && encoded[..] == *recorded.payload() {
                lane.new.pop_front();
                lane.check.compared += 1;
                return Ok(());
            }
        }
        let entry = recorded.decode()?;
        self.old(topic, Side { receive_ns: entry.receive_ns, at, message: entry.message });
        Ok(())
    }

    pub(crate) fn new_message(&mut self, topic: &str, side: Side) {
        self.lane(topic).new.push_back(side);
        self.pair(topic);
    }

    fn pair(&mut self, topic: &str) {
        let tolerances = self.tolerances;
        let Some(lane) = self.lanes.get_mut(topic) else { return };
        while !lane.old.is_empty() && !lane.new.is_empty() {
            let (Some(old), Some(new)) = (lane.old.pop_front(), lane.new.pop_front()) else { break };
            // The recorder leaves out what JSON cannot hold (not finite), so the re-run's such message has
            // no recorded partner. Only a message unequal to a recorded (finite) one can be such.
            if old.message != new.message && new.message.to_json().is_err() {
                self.unrecordable += 1;
                lane.old.push_front(old);
                continue;
            }
            lane.check.compared += 1;
            if let Some(field) = first_difference(&old.message, &new.message, tolerances) {
                lane.check.differing += 1;
                if lane.check.first.is_none() {
                    lane.check.first = Some(Divergence {
                        kind: "differs",
                        receive_ns: old.receive_ns.0,
                        at: old.at.to_string(),
                        field,
                    });
                }
            }
        }
    }

    /// What is left unpaired is missing (recorded only) or extra (new only); topics in name order.
    pub(crate) fn finish(self) -> Vec<TopicCheck> {
        let summary = |side: &Side| {
            let json = side.message.to_json().ok().and_then(|b| serde_json::from_slice::<Value>(&b).ok());
            json.map(|v| match v {
                Value::Object(map) => Value::Object(map.into_iter().take(3).collect()),
                other => other,
            })
        };
        self.lanes
            .into_values()
            .map(|lane| {
                let mut check = lane.check;
                check.missing = lane.old.len() as u64;
                check.extra = lane.new.len() as u64;
                if check.first.is_none() {
                    let (kind, side) = match (lane.old.front(), lane.new.front()) {
                        (Some(old), _) => ("missing", Some((old, true))),
                        (None, Some(new)) => ("extra", Some((new, false))),
                        (None, None) => ("", None),
                    };
                    if let Some((s, is_old)) = side {
                        let value = summary(s);
                        let field = if is_old {
                            FieldDiff { path: String::new(), old: value, new: None }
                        } else {
                            FieldDiff { path: String::new(), old: None, new: value }
                        };
                        check.first =
                            Some(Divergence { kind, receive_ns: s.receive_ns.0, at: s.at.to_string(), field });
                    }
                }
                check
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipeline::{RobotCommand, RobotCommands};

    fn commands(speeds: &[f64]) -> Message {
        Message::Commands(RobotCommands {
            now_ns: TimeNs::from_millis(100),
            commands: speeds
                .iter()
                .enumerate()
                .map(|(i, &s)| RobotCommand {
                    robot_id: i as u8,
                    forward_mm_per_s: s,
                    left_mm_per_s: 0.0,
                    omega_rad_per_s: 0.0,
                    kick_mm_per_s: 0.0,
                    dribble: false,
                    path: Vec::new(),
                })
                .collect(),
        })
    }

    #[test]
    fn the_first_differing_field_is_named_with_its_indices() {
        let none = Tolerances::default();
        assert_eq!(first_difference(&commands(&[1.0, 2.0, 3.0]), &commands(&[1.0, 2.0, 3.0]), &none), None);
        let d = first_difference(&commands(&[1.0, 2.0, 3.0]), &commands(&[1.0, 2.0, 3.5]), &none).unwrap();
        assert_eq!(d.path, "commands[2].forward_mm_per_s");
        assert_eq!((d.old, d.new), (Some(3.0.into()), Some(3.5.into())));
        let d = first_difference(&commands(&[1.0]), &commands(&[1.0, 2.0]), &none).unwrap();
        assert_eq!((d.path.as_str(), d.old.is_none()), ("commands[1]", true));
    }

    #[test]
    fn a_tolerance_covers_its_field_and_what_is_below_it_only() {
        let old = commands(&[1.0, 2.0]);
        let new = commands(&[1.0, 2.004]);
        for (text, agrees) in [
            ("commands.commands.forward_mm_per_s=0.01", true),
            ("commands.commands=0.01", true),
            ("commands.commands.forward_mm_per_s=0.001", false),
            ("commands.commands.forward=1", false),
            ("world.commands.forward_mm_per_s=1", false),
        ] {
            let tol = Tolerances::parse(&[text]).unwrap();
            assert_eq!(first_difference(&old, &new, &tol).is_none(), agrees, "{text}");
        }
    }

    #[test]
    fn bad_tolerances_say_how_to_write_them() {
        for (text, hint) in [
            ("world.robots.x_mm", "FIELD=VALUE"),
            ("robots.x_mm=1", "family"),
            ("world.robots[0].x_mm=1", "indices"),
            ("world.robots.x_mm=-1", "zero or more"),
            ("world.robots.x_mm=abc", "not a number"),
        ] {
            let err = Tolerances::parse(&[text]).unwrap_err().to_string();
            assert!(err.contains(text) && err.contains(hint), "{err}");
        }
    }
}
