//! Message payloads: JSON for structured families, `foxglove.RawImage`
//! protobuf for camera frames.

use super::topics::camera_of_topic;
use foxglove::schemas::{RawImage, Timestamp};
use foxglove::{Decode, Encode};
use pipeline::{CameraFrame, Family, Message, PipelineError, PixelFormat, TimeNs};

/// Appends the payload of `message` to `out`. Frames give up their pixel
/// buffer to the encoder instead of copying it.
pub(crate) fn encode(message: Message, out: &mut Vec<u8>) -> Result<(), String> {
    match message {
        Message::CameraFrame(frame) => encode_frame(frame, out),
        other => other.write_json(out).map_err(|e| e.to_string()),
    }
}

fn encode_frame(frame: CameraFrame, out: &mut Vec<u8>) -> Result<(), String> {
    frame.validate().map_err(|e| e.to_string())?;
    let capture = frame.capture_ns.0.max(0);
    let image = RawImage {
        timestamp: Some(Timestamp::new(
            u32::try_from(capture / 1_000_000_000).unwrap_or(u32::MAX),
            (capture % 1_000_000_000) as u32,
        )),
        frame_id: format!("camera{}", frame.camera_id),
        width: frame.width_px,
        height: frame.height_px,
        encoding: frame.pixel_format.name().to_owned(),
        step: frame.row_bytes(),
        data: frame.data,
    };
    out.reserve(image.encoded_len().unwrap_or(0));
    image.encode(out).map_err(|e| e.to_string())
}

/// Decodes a payload of `family` recorded on `topic` with MCAP `sequence`.
pub(crate) fn decode(
    family: Family,
    topic: &str,
    sequence: u32,
    publish_ns: u64,
    data: foxglove::bytes::Bytes,
) -> Result<Message, String> {
    if family != Family::CameraFrame {
        return Message::from_json(family, &data).map_err(|e| e.to_string());
    }
    let camera_id = camera_of_topic(topic).ok_or_else(|| format!("{topic} is not a /camera/{{id}}/image topic"))?;
    let image = RawImage::decode(data).map_err(|e| format!("protobuf: {e}"))?;
    let pixel_format = PixelFormat::from_name(&image.encoding).map_err(|e| e.to_string())?;
    let packed_row = image.width.saturating_mul(pixel_format.bytes_per_pixel());
    if image.step != packed_row {
        return Err(format!(
            "rows of {} bytes with padding (step {}) are not supported; wingers writes packed rows",
            packed_row, image.step
        ));
    }
    let frame = CameraFrame {
        camera_id,
        frame_seq: sequence,
        capture_ns: TimeNs::from_mcap_ns(publish_ns),
        width_px: image.width,
        height_px: image.height,
        pixel_format,
        data: image.data,
    };
    frame.validate().map_err(|e: PipelineError| e.to_string())?;
    Ok(Message::CameraFrame(frame))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trip_is_exact() {
        let mut frame = CameraFrame::black(2, 77, TimeNs(5_123_456_789), 4, 2);
        frame.data = (0..frame.data.len()).map(|i| i as u8).collect::<Vec<u8>>().into();
        let mut buf = Vec::new();
        encode(Message::CameraFrame(frame.clone()), &mut buf).unwrap();
        let back = decode(Family::CameraFrame, "/camera/2/image", 77, 5_123_456_789, buf.into()).unwrap();
        assert_eq!(back, Message::CameraFrame(frame));
    }

    #[test]
    fn garbage_frame_is_an_error_not_a_panic() {
        let err = decode(Family::CameraFrame, "/camera/0/image", 0, 0, vec![0xff; 7].into()).unwrap_err();
        assert!(err.contains("protobuf"), "{err}");
    }

    #[test]
    fn frame_with_wrong_byte_count_is_refused_on_write() {
        let mut frame = CameraFrame::black(0, 0, TimeNs::ZERO, 4, 4);
        frame.data.truncate(10);
        assert!(encode(Message::CameraFrame(frame), &mut Vec::new()).unwrap_err().contains("needs 48 bytes"));
    }
}
