use crate::{PipelineError, TimeNs};

/// How a frame's bytes encode pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// 3 bytes a pixel, red green blue.
    Rgb8,
    /// 3 bytes a pixel, blue green red.
    Bgr8,
    /// 2 bytes a pixel, YUV 4:2:2 as Y0 U Y1 V (what most USB cameras give).
    Yuyv,
    /// 1 byte a pixel, grey.
    Mono8,
}

impl PixelFormat {
    /// Bytes per pixel (YUYV averages two).
    pub fn bytes_per_pixel(self) -> u32 {
        match self {
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
            PixelFormat::Yuyv => 2,
            PixelFormat::Mono8 => 1,
        }
    }

    /// The name `foxglove.RawImage` uses for the format.
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Rgb8 => "rgb8",
            PixelFormat::Bgr8 => "bgr8",
            PixelFormat::Yuyv => "yuyv",
            PixelFormat::Mono8 => "mono8",
        }
    }

    /// The format `foxglove.RawImage` calls by this name.
    pub fn from_name(name: &str) -> Result<PixelFormat, PipelineError> {
        Ok(match name {
            "rgb8" => PixelFormat::Rgb8,
            "bgr8" | "8UC3" => PixelFormat::Bgr8,
            "yuyv" | "yuv422_yuy2" => PixelFormat::Yuyv,
            "mono8" | "8UC1" => PixelFormat::Mono8,
            other => return Err(PipelineError::UnknownPixelFormat(other.to_owned())),
        })
    }
}

/// One raw image from one camera: the pipeline's main input.
///
/// Stored in logs as `foxglove.RawImage` on `/camera/{camera_id}/image`, with
/// `frame_seq` as the MCAP message sequence and `capture_ns` as publish time.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Which camera took it.
    pub camera_id: u8,
    /// The camera's frame counter (wraps after 2^32 frames, 828 days at 60 fps);
    /// repeats mark duplicated frames.
    pub frame_seq: u32,
    /// When the sensor captured it.
    pub capture_ns: TimeNs,
    /// Width in pixels.
    pub width_px: u32,
    /// Height in pixels.
    pub height_px: u32,
    /// Pixel layout of `data`.
    pub pixel_format: PixelFormat,
    /// Row-major pixel bytes, rows packed without padding. Shared, so a frame read from a log is a view
    /// into its chunk and a copy of the message does not copy the pixels.
    pub data: bytes::Bytes,
}

impl CameraFrame {
    /// A black RGB frame, for tests and placeholders in tools.
    pub fn black(camera_id: u8, frame_seq: u32, capture_ns: TimeNs, width_px: u32, height_px: u32) -> CameraFrame {
        CameraFrame {
            camera_id,
            frame_seq,
            capture_ns,
            width_px,
            height_px,
            pixel_format: PixelFormat::Rgb8,
            data: vec![0; width_px as usize * height_px as usize * 3].into(),
        }
    }

    /// Bytes in one row.
    pub fn row_bytes(&self) -> u32 {
        self.width_px.saturating_mul(self.pixel_format.bytes_per_pixel())
    }

    /// Checks that `data` holds exactly the pixels the size and format call for.
    pub fn validate(&self) -> Result<(), PipelineError> {
        let expected = u64::from(self.row_bytes()) * u64::from(self.height_px);
        if self.data.len() as u64 != expected {
            return Err(PipelineError::FrameSize {
                camera_id: self.camera_id,
                frame_seq: self.frame_seq,
                width_px: self.width_px,
                height_px: self.height_px,
                format: self.pixel_format.name(),
                expected,
                actual: self.data.len() as u64,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_names_round_trip() {
        for f in [PixelFormat::Rgb8, PixelFormat::Bgr8, PixelFormat::Yuyv, PixelFormat::Mono8] {
            assert_eq!(PixelFormat::from_name(f.name()).unwrap(), f);
        }
        assert!(PixelFormat::from_name("jpeg").is_err());
    }

    #[test]
    fn validate_catches_short_frames() {
        let mut frame = CameraFrame::black(1, 9, TimeNs::ZERO, 4, 3);
        assert!(frame.validate().is_ok());
        frame.data.truncate(frame.data.len() - 1);
        let text = frame.validate().unwrap_err().to_string();
        assert!(text.contains("needs 36 bytes, got 35"), "{text}");
    }
}
