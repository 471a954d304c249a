//! Where each message family lives in a log: topic, schema and encoding.

use pipeline::{Family, Message};
use std::collections::BTreeMap;

/// Channel metadata key holding the family's schema version.
pub const VERSION_KEY: &str = "wingers.version";

/// The topic a message is recorded on (design §3).
pub fn topic_of(message: &Message) -> String {
    match message.camera_id() {
        Some(camera_id) => camera_topic(message.family(), camera_id),
        None => fixed_topic(message.family()).to_owned(),
    }
}

fn camera_topic(family: Family, camera_id: u8) -> String {
    match family {
        Family::CameraFrame => format!("/camera/{camera_id}/image"),
        _ => format!("/camera/{camera_id}/detections"),
    }
}

/// The topic of a family that is not per camera.
pub fn fixed_topic(family: Family) -> &'static str {
    match family {
        Family::CameraFrame => "/camera/{id}/image",
        Family::Detections => "/camera/{id}/detections",
        Family::Referee => "/referee",
        Family::Tick => "/tick",
        Family::World => "/world",
        Family::Decision => "/ai/decision",
        Family::Commands => "/ai/commands",
        Family::Radio => "/radio/tx",
        Family::SimTruth => "/sim/truth",
        Family::Timing => "/timing",
    }
}

/// The camera id in a `/camera/{id}/...` topic.
pub fn camera_of_topic(topic: &str) -> Option<u8> {
    topic.strip_prefix("/camera/")?.split('/').next()?.parse().ok()
}

/// Schema encoding, schema bytes and message encoding of a family.
pub struct SchemaDef {
    /// `protobuf` or `jsonschema`.
    pub schema_encoding: &'static str,
    /// FileDescriptorSet or JSON Schema text.
    pub schema_data: Vec<u8>,
    /// `protobuf` or `json`.
    pub message_encoding: &'static str,
}

/// The schema a family is written with.
pub fn schema_def(family: Family) -> SchemaDef {
    match family.json_schema() {
        None => {
            use foxglove::Encode;
            let data = foxglove::schemas::RawImage::get_schema().map(|s| s.data.into_owned()).unwrap_or_default();
            SchemaDef { schema_encoding: "protobuf", schema_data: data, message_encoding: "protobuf" }
        }
        Some(schema) => SchemaDef {
            schema_encoding: "jsonschema",
            schema_data: serde_json::to_vec_pretty(&schema).unwrap_or_default(),
            message_encoding: "json",
        },
    }
}

/// The channel metadata a family is written with.
pub fn channel_metadata(family: Family, camera_id: Option<u8>) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    meta.insert(VERSION_KEY.to_owned(), family.version().to_string());
    if let Some(id) = camera_id {
        meta.insert("camera_id".to_owned(), id.to_string());
    }
    meta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_topics_carry_the_id() {
        assert_eq!(camera_of_topic("/camera/3/image"), Some(3));
        assert_eq!(camera_of_topic("/camera/12/detections"), Some(12));
        assert_eq!(camera_of_topic("/world"), None);
        assert_eq!(camera_of_topic("/camera/x/image"), None);
    }

    #[test]
    fn frames_use_the_foxglove_protobuf_schema() {
        let def = schema_def(Family::CameraFrame);
        assert_eq!(def.schema_encoding, "protobuf");
        assert!(def.schema_data.windows(8).any(|w| w == b"RawImage"));
        assert_eq!(schema_def(Family::World).message_encoding, "json");
    }
}
