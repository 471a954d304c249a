//! The calibration tool's one error type.

use thiserror::Error;

/// What went wrong in the calibration tool.
#[derive(Debug, Error)]
pub enum CalibrateError {
    /// A file could not be read or written.
    #[error("{path}: cannot {action}")]
    Io {
        /// The file.
        path: String,
        /// What was being done (read, write).
        action: &'static str,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// An image file is not a PNG this tool reads.
    #[error(
        "{path}: not an image this tool reads ({reason}); give an 8-bit RGB or RGBA PNG, as `wingers sim render` writes"
    )]
    BadImage {
        /// The file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A log holds no camera frame where one was asked for.
    #[error("{path}: {reason}")]
    NoFrame {
        /// The log.
        path: String,
        /// Which frame was missing, and what the log has.
        reason: String,
    },
    /// An edit names something that is not there (a label, a region, a slice).
    #[error("{0}")]
    BadEdit(String),
    /// Reading or writing the calibration file, loading a preset or reading the log failed.
    #[error(transparent)]
    Recorder(#[from] recorder::RecorderError),
    /// The window could not be opened or ran into an error.
    #[error("the calibration window: {0}; is there a display (DISPLAY set, an X server or Xvfb running)?")]
    Window(String),
}
