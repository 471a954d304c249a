use thiserror::Error;

/// Everything that can go wrong inside the pipeline crate.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// A structured message could not be turned into or read from JSON.
    #[error("{family} message is not valid JSON for schema version {version}: {source}")]
    Json {
        /// The message family being encoded or decoded.
        family: &'static str,
        /// The schema version this build reads and writes.
        version: u32,
        /// What serde_json said.
        #[source]
        source: serde_json::Error,
    },
    /// A camera frame's byte count does not match its size and pixel format.
    #[error(
        "camera {camera_id} frame {frame_seq}: {width_px}x{height_px} {format} needs {expected} bytes, got {actual}"
    )]
    FrameSize {
        /// Camera the frame came from.
        camera_id: u8,
        /// Frame sequence number.
        frame_seq: u32,
        /// Width in pixels.
        width_px: u32,
        /// Height in pixels.
        height_px: u32,
        /// Pixel format name.
        format: &'static str,
        /// Bytes the size and format call for.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// A pixel format name that no camera or log should carry.
    #[error("unknown pixel format {0:?} (known: rgb8, bgr8, yuyv, mono8)")]
    UnknownPixelFormat(String),
    /// A message holds NaN or an infinity, which JSON cannot carry.
    #[error("{family} message holds a NaN or infinite number, which a log cannot carry; fix the stage that made it")]
    NotFinite {
        /// The message family.
        family: &'static str,
    },
    /// A frame vision cannot read.
    #[error("camera {camera_id}: {reason}")]
    UnsupportedFrame {
        /// The camera.
        camera_id: u8,
        /// Why.
        reason: String,
    },
    /// Structured JSON was asked of the frame family, which is stored as an image.
    #[error("camera frames are images, not JSON messages")]
    FrameIsNotJson,
    /// A radio packet does not start with the sync word.
    #[error("radio packet starts with {found:02x?}, not the sync word a5 5a: the link is out of step or not ours")]
    RadioSync {
        /// The first two bytes.
        found: [u8; 2],
    },
    /// A radio packet is shorter or longer than its robot count says.
    #[error("radio packet is {actual} bytes, its header calls for {expected}: it was cut short or run together")]
    RadioLength {
        /// Bytes the header calls for.
        expected: usize,
        /// Bytes present.
        actual: usize,
    },
    /// A radio packet's checksum does not match its contents.
    #[error("radio packet CRC is {saved:04x}, its bytes give {calculated:04x}: it was garbled on the link")]
    RadioCrc {
        /// The CRC in the packet.
        saved: u16,
        /// The CRC of the bytes received.
        calculated: u16,
    },
    /// More robots than a packet can carry.
    #[error("radio packet for {count} robots; at most {max} fit in one")]
    RadioRobotCount {
        /// Robots asked for.
        count: usize,
        /// The most one packet carries.
        max: usize,
    },
    /// A robot id too large for the packet's seven id bits.
    #[error("robot id {robot_id} does not fit the radio's ids 0 to 127")]
    RadioRobotId {
        /// The id.
        robot_id: u8,
    },
}
