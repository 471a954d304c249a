//! The graphical colour calibration tool (`wingers calibrate`).
//!
//! A person calibrates vision's HSV table by hand, as in the seed: clicks on
//! the camera image sample pixels, which appear as points on the hue ×
//! value plane of their saturation slice; boxes drawn there (and cells
//! painted with the brush or cleared with the eraser) give those colours a
//! label; a live preview shows the image segmented through the table and
//! the blobs, robots and ball that [`pipeline::vision::Vision`] finds with
//! it. [`Session`] holds the calibration and every operation on it as plain
//! Rust, tested without a window; [`CalibrateApp`] is the egui window over
//! it, and [`run_window`] opens that window with eframe.
//!
//! ```
//! use calibrate::{FrameSource, Session};
//! use pipeline::{CameraFrame, PixelFormat, TimeNs};
//!
//! // A 4×4 frame of pure orange pixels, as camera 0 of the small field sees it.
//! let frame = CameraFrame {
//!     camera_id: 0, frame_seq: 0, capture_ns: TimeNs(0), width_px: 4, height_px: 4,
//!     pixel_format: PixelFormat::Rgb8, data: [255u8, 120, 10].repeat(16).into(),
//! };
//! let preset = recorder::sim::Preset::load("small-2005").unwrap();
//! let source = FrameSource { description: "orange".into(), preset };
//! let mut session = Session::new(frame, source, Session::empty_calibration(), None).unwrap();
//! session.set_active_label_by_name("orange").unwrap();
//! assert_eq!(session.sample(2.0, 2.0, 1.0), 4); // the four pixels round the point
//! session.region_from_samples(1).unwrap();
//! assert_eq!(session.preview().pixels_per_label[1], 16); // every pixel is orange now
//! assert!(session.undo());
//! assert_eq!(session.preview().pixels_per_label[1], 0);
//! ```
#![deny(missing_docs)]

mod app;
mod error;
mod session;
mod source;

pub use app::{CalibrateApp, Layout, Tool};
pub use error::CalibrateError;
pub use session::{
    FrameSource, HUE_BINS, Preview, RegionEdge, SAT_SLICES, Sample, Session, TableTiming, VALUE_BINS, build_tables,
    region_holds,
};
pub use source::{from_image, from_log, load_png};

use pipeline::TimeNs;
use std::path::PathBuf;

/// Where `wingers calibrate` takes its frame from and what it edits.
#[derive(Debug, Clone)]
pub struct Options {
    /// A PNG image (`--image`).
    pub image: Option<PathBuf>,
    /// A recorded log with camera frames (`--log`).
    pub log: Option<PathBuf>,
    /// Which camera: of the log, or the one of the preset that took the image.
    pub camera_id: u8,
    /// The frame at or after this log time.
    pub time: TimeNs,
    /// The preset of the camera that took the image (a log names its own).
    pub preset: String,
    /// The calibration file: loaded if it exists, saved to.
    pub calibration: PathBuf,
}

/// The session `options` ask for: the frame, and the calibration file if it
/// exists; otherwise the log's own calibration (for a log), or an empty one
/// with the SSL labels.
pub fn open(options: &Options) -> Result<Session, CalibrateError> {
    let (frame, source, from_log_meta) = match (&options.image, &options.log) {
        (Some(image), None) => {
            let (frame, source) = from_image(image, &options.preset, options.camera_id)?;
            (frame, source, None)
        }
        (None, Some(log)) => from_log(log, options.camera_id, options.time)?,
        _ => {
            return Err(CalibrateError::BadEdit(
                "give the frame to calibrate: --image FILE.png, or --log LOG.mcap with --camera N and --time T".into(),
            ));
        }
    };
    let calibration = if options.calibration.exists() {
        recorder::calibration::load(&options.calibration)?
    } else {
        from_log_meta.unwrap_or_else(Session::empty_calibration)
    };
    Session::new(frame, source, calibration, Some(options.calibration.clone()))
}

/// Opens the calibration window (eframe, OpenGL through glow) and returns when it is closed.
pub fn run_window(session: Session) -> Result<(), CalibrateError> {
    let title = format!("wingers calibrate — {}", session.source().description);
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_inner_size([1500.0, 960.0]).with_title(title.clone()),
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    };
    eframe::run_native(&title, options, Box::new(|_cc| Ok(Box::new(CalibrateApp::new(session)))))
        .map_err(|e| CalibrateError::Window(e.to_string()))
}
