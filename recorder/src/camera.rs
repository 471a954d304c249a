//! Real cameras for live play: a [`FrameSource`] per camera, each read on its own
//! thread by the live loop, frames stamped with the time the driver captured them.
//!
//! `v4l:/dev/videoN[@WIDTHxHEIGHT]` opens a Video4Linux device (cargo feature
//! `v4l`, whose build needs `libclang-dev`); without the feature such a camera is
//! refused with what to do. A camera that stalls or vanishes is reopened every
//! reopen interval while the other cameras go on; the world model marks it stale
//! until its frames return.

use crate::RecorderError;
use pipeline::CameraFrame;
use std::fmt;
use std::str::FromStr;
use std::time::Duration;

/// A camera named on the command line (`--camera v4l:/dev/video0@640x480`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraSpec {
    /// The device path.
    pub device: String,
    /// The frame size asked of the driver (`None`: the driver's current one).
    pub size_px: Option<(u32, u32)>,
}

impl FromStr for CameraSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<CameraSpec, String> {
        let Some(rest) = text.strip_prefix("v4l:") else {
            return Err(format!("{text:?} is not a camera: give v4l:/dev/videoN, optionally @WIDTHxHEIGHT"));
        };
        let (device, size_px) = match rest.rsplit_once('@') {
            Some((device, size)) => {
                let parsed = size.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)));
                match parsed {
                    Some((w, h)) if w > 0 && h > 0 => (device, Some((w, h))),
                    _ => return Err(format!("{size:?} in {text:?} is not a frame size: write it like 640x480")),
                }
            }
            None => (rest, None),
        };
        if device.is_empty() {
            return Err(format!("{text:?} names no device: give v4l:/dev/videoN"));
        }
        Ok(CameraSpec { device: device.to_owned(), size_px })
    }
}

impl fmt::Display for CameraSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "v4l:{}", self.device)?;
        if let Some((w, h)) = self.size_px {
            write!(f, "@{w}x{h}")?;
        }
        Ok(())
    }
}

/// A frame as a camera delivered it.
#[derive(Debug, Clone)]
pub struct Captured {
    /// The frame; its `camera_id` and `capture_ns` are set by the live loop.
    pub frame: CameraFrame,
    /// How long before delivery the sensor captured it (the driver's timestamp against the clock now).
    pub age: Duration,
}

/// Where a camera's frames come from.
pub trait FrameSource: Send {
    /// The camera's name in messages, e.g. `v4l:/dev/video0`.
    fn name(&self) -> String;
    /// Opens (or reopens) the camera.
    fn open(&mut self) -> Result<(), RecorderError>;
    /// The next frame, waiting at most `timeout`; `Ok(None)` when none came in that time.
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Captured>, RecorderError>;
}

/// The camera a spec names.
pub fn open_source(spec: &CameraSpec) -> Result<Box<dyn FrameSource>, RecorderError> {
    #[cfg(feature = "v4l")]
    {
        let mut camera = v4l_camera::V4lCamera::new(spec.clone());
        camera.open()?;
        Ok(Box::new(camera))
    }
    #[cfg(not(feature = "v4l"))]
    {
        Err(RecorderError::Camera {
            camera: spec.to_string(),
            action: "open".into(),
            reason: "this build has no Video4Linux support".into(),
            hint:
                "build with `cargo build --release --features v4l` (needs libclang-dev: apt-get install libclang-dev)"
                    .into(),
        })
    }
}

#[cfg(feature = "v4l")]
mod v4l_camera {
    use super::{CameraSpec, Captured, FrameSource};
    use crate::RecorderError;
    use pipeline::{CameraFrame, PixelFormat, TimeNs};
    use std::time::Duration;
    use v4l::buffer::Type;
    use v4l::io::mmap::Stream;
    use v4l::io::traits::CaptureStream;
    use v4l::video::Capture;
    use v4l::{Device, FourCC};

    /// A Video4Linux capture device read through memory-mapped buffers.
    pub struct V4lCamera {
        spec: CameraSpec,
        /// The stream holds the device's handle itself.
        stream: Option<Stream<'static>>,
        format: Option<(u32, u32, PixelFormat)>,
    }

    impl V4lCamera {
        pub fn new(spec: CameraSpec) -> V4lCamera {
            V4lCamera { spec, stream: None, format: None }
        }

        fn fail(&self, action: &str, e: impl std::fmt::Display) -> RecorderError {
            RecorderError::Camera {
                camera: self.spec.to_string(),
                action: action.into(),
                reason: e.to_string(),
                hint: "check that the camera is plugged in, that the path is right (v4l2-ctl --list-devices) and that \
                       you may open it (the video group)"
                    .into(),
            }
        }
    }

    /// CLOCK_MONOTONIC now, which is what V4L2 drivers stamp buffers with.
    fn monotonic_ns() -> i64 {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        t.tv_sec as i64 * 1_000_000_000 + t.tv_nsec as i64
    }

    impl FrameSource for V4lCamera {
        fn name(&self) -> String {
            self.spec.to_string()
        }

        fn open(&mut self) -> Result<(), RecorderError> {
            self.stream = None;
            let device = Device::with_path(&self.spec.device).map_err(|e| self.fail("open", e))?;
            let mut format = device.format().map_err(|e| self.fail("read the format of", e))?;
            if let Some((w, h)) = self.spec.size_px {
                format.width = w;
                format.height = h;
            }
            format.fourcc = FourCC::new(b"YUYV");
            let format = device.set_format(&format).map_err(|e| self.fail("set the format of", e))?;
            let pixel_format = match &format.fourcc.repr {
                b"YUYV" => PixelFormat::Yuyv,
                b"RGB3" => PixelFormat::Rgb8,
                b"BGR3" => PixelFormat::Bgr8,
                b"GREY" => PixelFormat::Mono8,
                other => {
                    return Err(self.fail(
                        "use",
                        format!("it delivers {}, not YUYV, RGB3, BGR3 or GREY", String::from_utf8_lossy(other)),
                    ));
                }
            };
            let stream =
                Stream::with_buffers(&device, Type::VideoCapture, 4).map_err(|e| self.fail("stream from", e))?;
            self.format = Some((format.width, format.height, pixel_format));
            self.stream = Some(stream);
            Ok(())
        }

        fn next_frame(&mut self, timeout: Duration) -> Result<Option<Captured>, RecorderError> {
            let Some((width_px, height_px, pixel_format)) = self.format else {
                return Err(self.fail("read", "it is not open"));
            };
            let Some(stream) = self.stream.as_mut() else { return Err(self.fail("read", "it is not open")) };
            stream.set_timeout(timeout);
            let (data, meta) = match stream.next() {
                Ok(got) => got,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(None),
                Err(e) => {
                    self.stream = None;
                    return Err(self.fail("read a frame from", e));
                }
            };
            let stamped_ns = meta.timestamp.sec as i64 * 1_000_000_000 + meta.timestamp.usec as i64 * 1_000;
            let age_ns = (monotonic_ns() - stamped_ns).clamp(0, 1_000_000_000);
            let used = (meta.bytesused as usize).min(data.len());
            let frame = CameraFrame {
                camera_id: 0,
                frame_seq: meta.sequence,
                capture_ns: TimeNs::ZERO,
                width_px,
                height_px,
                pixel_format,
                data: foxglove::bytes::Bytes::copy_from_slice(&data[..used]),
            };
            Ok(Some(Captured { frame, age: Duration::from_nanos(age_ns as u64) }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_specs_parse_and_print_back() {
        for text in ["v4l:/dev/video0", "v4l:/dev/video2@640x480"] {
            assert_eq!(text.parse::<CameraSpec>().unwrap().to_string(), text);
        }
        assert_eq!("v4l:/dev/video1@1920x1080".parse::<CameraSpec>().unwrap().size_px, Some((1920, 1080)));
        for bad in ["/dev/video0", "v4l:", "v4l:/dev/video0@640", "v4l:/dev/video0@0x480", "usb:/dev/video0"] {
            assert!(bad.parse::<CameraSpec>().is_err(), "{bad}");
        }
    }

    #[cfg(not(feature = "v4l"))]
    #[test]
    fn without_the_feature_a_camera_is_refused_saying_how_to_build_it() {
        let spec: CameraSpec = "v4l:/dev/video0".parse().unwrap();
        let e = open_source(&spec).err().expect("no v4l in this build").to_string();
        assert!(e.contains("--features v4l") && e.contains("libclang-dev"), "{e}");
    }
}
