//! The calibration being edited and every operation on it, apart from any
//! drawing code, so each can be tested as plain Rust and the window only maps
//! clicks and keys onto them.
//!
//! The document is a [`ColourCalibration`]: the regions a person drew (boxes
//! in hue × saturation × value that can be moved and resized without being
//! drawn again) and the single cells that the brush and the eraser painted
//! over them. Every edit first keeps a copy of the document for undo.

use crate::CalibrateError;
use pipeline::vision::{ColourCalibration, HsvCell, HsvRegion, HsvTable, NearestRegionTable, RgbLut, rgb_to_hsv};
use pipeline::{CameraFrame, CameraModel, Detections, PixelFormat};
use recorder::sim::Preset;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Hue bins of the HSV table (the table's own resolution).
pub const HUE_BINS: u8 = 64;
/// Saturation slices of the HSV table.
pub const SAT_SLICES: u8 = 16;
/// Value bins of the HSV table.
pub const VALUE_BINS: u8 = 64;

/// Undo steps kept; older ones are dropped.
const UNDO_DEPTH: usize = 200;

/// A pixel a person sampled, and where its colour falls in the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sample {
    /// Image column.
    pub x_px: u32,
    /// Image row.
    pub y_px: u32,
    /// Its colour.
    pub rgb: [u8; 3],
    /// Its HSV cell.
    pub cell: HsvCell,
}

/// One side of a region box, for resizing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegionEdge {
    /// The first hue bin.
    HueLow,
    /// The last hue bin.
    HueHigh,
    /// The lowest value bin.
    ValueLow,
    /// The highest value bin.
    ValueHigh,
    /// The lowest saturation slice.
    SatLow,
    /// The highest saturation slice.
    SatHigh,
}

/// How long the last table build took, milliseconds of wall time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TableTiming {
    /// The HSV table from the regions and cells.
    pub hsv_ms: f64,
    /// The 6-bit RGB lookup table.
    pub rgb_lut_ms: f64,
    /// The nearest-region table.
    pub nearest_ms: f64,
}

impl TableTiming {
    /// All of it.
    pub fn total_ms(&self) -> f64 {
        self.hsv_ms + self.rgb_lut_ms + self.nearest_ms
    }
}

/// What vision makes of the image with the calibration as it stands.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The image segmented through the drawn table: each pixel painted its
    /// label's display colour, unlabelled pixels grey at half their brightness.
    /// RGB, the image's size.
    pub segmented_rgb: Vec<u8>,
    /// Pixels per label id (index = id; 0 is unlabelled).
    pub pixels_per_label: Vec<u32>,
    /// Blobs, robots and balls that vision finds; `None` where vision could
    /// not run on this image (see `vision_error`).
    pub detections: Option<Detections>,
    /// Why vision did not run, if it did not.
    pub vision_error: Option<String>,
    /// Robots in image pixels, for drawing: (team letter, id, x, y).
    pub robots_px: Vec<(char, u8, f64, f64)>,
    /// Balls in image pixels.
    pub balls_px: Vec<(f64, f64)>,
    /// Building vision's tables and running it on the frame, milliseconds.
    pub vision_ms: f64,
}

/// Where the frame came from and how vision sees it: the preset whose
/// camera took it, so robots come out in field coordinates.
#[derive(Debug, Clone)]
pub struct FrameSource {
    /// What to call it in the window (file name, log and time).
    pub description: String,
    /// The preset of the cameras and robot patterns.
    pub preset: Preset,
}

/// The calibration being edited, its image, samples and history.
pub struct Session {
    frame: CameraFrame,
    cells_of_pixels: Vec<HsvCell>,
    source: FrameSource,
    calibration: ColourCalibration,
    table: HsvTable,
    path: Option<PathBuf>,
    undo: Vec<ColourCalibration>,
    redo: Vec<ColourCalibration>,
    in_stroke: bool,
    unsaved: bool,
    samples: Vec<Sample>,
    slice: u8,
    active_label: usize,
    selected_region: Option<usize>,
    preview: Option<Preview>,
    last_save_timing: Option<TableTiming>,
    status: String,
    edits: u64,
}

impl Session {
    /// A session over an RGB frame, editing `calibration` (to be saved to `path`).
    pub fn new(
        frame: CameraFrame,
        source: FrameSource,
        calibration: ColourCalibration,
        path: Option<PathBuf>,
    ) -> Result<Session, CalibrateError> {
        if frame.pixel_format != PixelFormat::Rgb8 {
            return Err(CalibrateError::BadEdit(format!(
                "{}: the tool reads rgb8 frames, this one is {}",
                source.description,
                frame.pixel_format.name()
            )));
        }
        let table = calibration.table().map_err(CalibrateError::BadEdit)?;
        no_labels_is_an_error(&calibration)?;
        let cells_of_pixels = frame
            .data
            .chunks_exact(3)
            .map(|p| {
                let (h, s, v) = rgb_to_hsv(p[0], p[1], p[2]);
                HsvCell::of(h, s, v)
            })
            .collect();
        let status = format!("{}: {}×{}", source.description, frame.width_px, frame.height_px);
        Ok(Session {
            frame,
            cells_of_pixels,
            source,
            calibration,
            table,
            path,
            undo: Vec::new(),
            redo: Vec::new(),
            in_stroke: false,
            unsaved: false,
            samples: Vec::new(),
            slice: SAT_SLICES - 1,
            active_label: 0,
            selected_region: None,
            preview: None,
            last_save_timing: None,
            status,
            edits: 0,
        })
    }

    /// A calibration with the SSL labels (and their display colours) and nothing drawn.
    pub fn empty_calibration() -> ColourCalibration {
        ColourCalibration { regions: Vec::new(), cells: Vec::new(), ..ColourCalibration::ssl_default() }
    }

    // ---- what there is ----

    /// The frame being calibrated.
    pub fn frame(&self) -> &CameraFrame {
        &self.frame
    }

    /// Where the frame came from.
    pub fn source(&self) -> &FrameSource {
        &self.source
    }

    /// The calibration as it stands.
    pub fn calibration(&self) -> &ColourCalibration {
        &self.calibration
    }

    /// The HSV table the calibration describes.
    pub fn table(&self) -> &HsvTable {
        &self.table
    }

    /// The file it is saved to.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Whether there are edits since the last save or load.
    pub fn unsaved(&self) -> bool {
        self.unsaved
    }

    /// The samples, oldest first.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The saturation slice shown.
    pub fn slice(&self) -> u8 {
        self.slice
    }

    /// Index of the label the brush, the eraser and new regions use.
    pub fn active_label(&self) -> usize {
        self.active_label
    }

    /// The region selected for moving and resizing.
    pub fn selected_region(&self) -> Option<usize> {
        self.selected_region
    }

    /// How long the tables took at the last save.
    pub fn last_save_timing(&self) -> Option<TableTiming> {
        self.last_save_timing
    }

    /// A line for the status bar: what the last operation did.
    pub fn status(&self) -> &str {
        &self.status
    }

    /// How many edits there have been (undo and redo count too): a view
    /// drawn at one count is out of date at another.
    pub fn edit_count(&self) -> u64 {
        self.edits
    }

    /// Whether undo has something to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether redo has something to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The label of a table cell as drawn (0 where nothing is).
    pub fn label_at(&self, hue: u8, value: u8) -> u8 {
        self.table.get(HsvCell { hue, sat: self.slice, value })
    }

    /// The HSV cell of an image pixel.
    pub fn cell_of_pixel(&self, x_px: u32, y_px: u32) -> Option<HsvCell> {
        (x_px < self.frame.width_px && y_px < self.frame.height_px)
            .then(|| self.cells_of_pixels[(y_px * self.frame.width_px + x_px) as usize])
    }

    // ---- choices that are not edits ----

    /// Shows saturation slice `slice` (clamped to the table).
    pub fn set_slice(&mut self, slice: u8) {
        self.slice = slice.min(SAT_SLICES - 1);
    }

    /// Scrolls `delta` slices up (more saturated) or down.
    pub fn scroll_slice(&mut self, delta: i32) {
        self.slice = (i32::from(self.slice) + delta).clamp(0, i32::from(SAT_SLICES) - 1) as u8;
    }

    /// Chooses the label for the brush, the eraser and new regions.
    pub fn set_active_label(&mut self, index: usize) -> Result<(), CalibrateError> {
        if index >= self.calibration.labels.len() {
            return Err(CalibrateError::BadEdit(format!(
                "label {index}: there are {} labels",
                self.calibration.labels.len()
            )));
        }
        self.active_label = index;
        Ok(())
    }

    /// Chooses the active label by name.
    pub fn set_active_label_by_name(&mut self, name: &str) -> Result<(), CalibrateError> {
        let index = self.label_index(name)?;
        self.active_label = index;
        Ok(())
    }

    fn label_index(&self, name: &str) -> Result<usize, CalibrateError> {
        self.calibration.labels.iter().position(|l| l.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.calibration.labels.iter().map(|l| l.name.as_str()).collect();
            CalibrateError::BadEdit(format!("no label {name:?}; the labels are {}", names.join(", ")))
        })
    }

    /// Selects a region (or none) for moving and resizing.
    pub fn select_region(&mut self, index: Option<usize>) {
        self.selected_region = index.filter(|&i| i < self.calibration.regions.len());
    }

    /// The last-painted region that holds cell (`hue`, `value`) of the shown slice.
    pub fn region_at(&self, hue: u8, value: u8) -> Option<usize> {
        self.calibration.regions.iter().rposition(|r| region_holds(r, HsvCell { hue, sat: self.slice, value }))
    }

    // ---- samples ----

    /// Samples around a click at (`x_px`, `y_px`) of the image and returns
    /// how many pixels were added. A click is forgiving, as a marker is only
    /// a few pixels wide: the most colourful pixel (largest max − min of its
    /// channels) within `radius_px` stands for the colour meant, and the
    /// pixels within the radius whose cell is near its cell (hue within 4
    /// bins, saturation within 3 slices, value within 12 bins) are sampled,
    /// so an edge of carpet or robot top inside the radius is left out. The
    /// shown slice moves to the one most of them fall in, so they appear on
    /// the plane at once.
    pub fn sample(&mut self, x_px: f64, y_px: f64, radius_px: f64) -> usize {
        let (w, h) = (i64::from(self.frame.width_px), i64::from(self.frame.height_px));
        let r = radius_px.max(0.0);
        let mut disc = Vec::new();
        for y in (y_px - r).floor() as i64..=(y_px + r).floor() as i64 {
            for x in (x_px - r).floor() as i64..=(x_px + r).floor() as i64 {
                if x < 0 || y < 0 || x >= w || y >= h {
                    continue;
                }
                let d = (x as f64 + 0.5 - x_px).hypot(y as f64 + 0.5 - y_px);
                if d <= r + 0.5 {
                    disc.push(((y * w + x) as usize, x as u32, y as u32, d));
                }
            }
        }
        let chroma = |i: usize| {
            let p = &self.frame.data[3 * i..3 * i + 3];
            p.iter().max().copied().unwrap_or(0) - p.iter().min().copied().unwrap_or(0)
        };
        let Some(reference) = disc
            .iter()
            .max_by(|a, b| chroma(a.0).cmp(&chroma(b.0)).then(b.3.total_cmp(&a.3)))
            .map(|d| self.cells_of_pixels[d.0])
        else {
            self.status = format!("({x_px:.0}, {y_px:.0}) is outside the image");
            return 0;
        };
        let near = |c: HsvCell| {
            let dh = (i32::from(c.hue) - i32::from(reference.hue)).rem_euclid(i32::from(HUE_BINS));
            dh.min(i32::from(HUE_BINS) - dh) <= 4
                && (i32::from(c.sat) - i32::from(reference.sat)).abs() <= 3
                && (i32::from(c.value) - i32::from(reference.value)).abs() <= 12
        };
        let mut added = Vec::new();
        for &(i, x, y, _) in &disc {
            let cell = self.cells_of_pixels[i];
            if !near(cell) {
                continue;
            }
            let rgb = [self.frame.data[3 * i], self.frame.data[3 * i + 1], self.frame.data[3 * i + 2]];
            let s = Sample { x_px: x, y_px: y, rgb, cell };
            if !self.samples.contains(&s) && !added.contains(&s) {
                added.push(s);
            }
        }
        if !added.is_empty() {
            let mut per_slice = [0usize; SAT_SLICES as usize];
            for s in &added {
                per_slice[usize::from(s.cell.sat)] += 1;
            }
            let most = (0..SAT_SLICES).max_by_key(|&s| (per_slice[usize::from(s)], s)).unwrap_or(0);
            self.slice = most;
        }
        self.samples.extend_from_slice(&added);
        self.status = format!("{} samples ({} new), slice {}", self.samples.len(), added.len(), self.slice);
        added.len()
    }

    /// Forgets every sample.
    pub fn clear_samples(&mut self) {
        self.samples.clear();
        self.status = "samples cleared".into();
    }

    // ---- edits ----

    fn checkpoint(&mut self) {
        if self.in_stroke {
            return;
        }
        self.undo.push(self.calibration.clone());
        if self.undo.len() > UNDO_DEPTH {
            self.undo.remove(0);
        }
        self.redo.clear();
    }

    fn edited(&mut self) -> Result<(), CalibrateError> {
        self.table = self.calibration.table().map_err(CalibrateError::BadEdit)?;
        self.unsaved = true;
        self.edits += 1;
        if !self.in_stroke {
            self.preview = None;
        }
        Ok(())
    }

    /// Starts a brush or eraser stroke: everything up to [`Session::end_stroke`]
    /// is one undo step, and vision's preview waits for the end.
    pub fn begin_stroke(&mut self) {
        self.checkpoint();
        self.in_stroke = true;
    }

    /// Ends a stroke; the preview is made again.
    pub fn end_stroke(&mut self) {
        if self.in_stroke {
            self.in_stroke = false;
            self.preview = None;
        }
    }

    /// Whether a stroke is open.
    pub fn in_stroke(&self) -> bool {
        self.in_stroke
    }

    /// Paints the cells within `radius` bins of (`hue`, `value`) in the shown
    /// slice with the active label (`erase`: clears them instead).
    pub fn brush(&mut self, hue: u8, value: u8, radius: u8, erase: bool) -> Result<(), CalibrateError> {
        let name = if erase { String::new() } else { self.calibration.labels[self.active_label].name.clone() };
        self.checkpoint();
        let r = i32::from(radius);
        for dv in -r..=r {
            for dh in -r..=r {
                if dh * dh + dv * dv > r * r + r {
                    continue;
                }
                let v = i32::from(value) + dv;
                if !(0..i32::from(VALUE_BINS)).contains(&v) {
                    continue;
                }
                let h = (i32::from(hue) + dh).rem_euclid(i32::from(HUE_BINS));
                let cell = HsvCell { hue: h as u8, sat: self.slice, value: v as u8 };
                // The latest stroke over a cell is the one that counts: drop older ones.
                self.calibration.cells.retain(|(c, _)| *c != cell);
                self.calibration.cells.push((cell, name.clone()));
            }
        }
        self.status =
            format!("{} at hue {hue}, value {value}, slice {}", if erase { "erased" } else { "painted" }, self.slice);
        self.edited()
    }

    /// Draws a box for the active label in the shown slice, between two
    /// corners (hue, value) as dragged; the hue runs from `from` to `to`
    /// the short way round. Returns the new region's index, now selected.
    pub fn draw_region(&mut self, from: (u8, u8), to: (u8, u8)) -> Result<usize, CalibrateError> {
        let (h0, h1) = (from.0.min(HUE_BINS - 1), to.0.min(HUE_BINS - 1));
        let (v0, v1) = (from.1.min(to.1).min(VALUE_BINS - 1), from.1.max(to.1).min(VALUE_BINS - 1));
        let hue = if h0 <= h1 { [h0, h1] } else { [h1, h0] };
        let region = HsvRegion {
            label: self.calibration.labels[self.active_label].name.clone(),
            sat: [self.slice, self.slice],
            hue,
            value: [v0, v1],
        };
        self.add_region(region)
    }

    /// Adds a region box as given; returns its index, now selected.
    pub fn add_region(&mut self, region: HsvRegion) -> Result<usize, CalibrateError> {
        let mut check = HsvTable::new(self.calibration.labels.clone());
        check.paint(&region).map_err(CalibrateError::BadEdit)?;
        self.checkpoint();
        self.calibration.regions.push(region);
        let i = self.calibration.regions.len() - 1;
        self.selected_region = Some(i);
        self.status = format!("region {i} for {}", self.calibration.regions[i].label);
        self.edited()?;
        Ok(i)
    }

    /// A box for the active label around every sample, `margin` bins wider
    /// each way in hue and value and one slice in saturation: the quick way
    /// to a first region from a few clicks on the image. Returns its index.
    pub fn region_from_samples(&mut self, margin: u8) -> Result<usize, CalibrateError> {
        if self.samples.is_empty() {
            return Err(CalibrateError::BadEdit(
                "no samples: click the colour in the image first, then make a region of them".into(),
            ));
        }
        let hues: Vec<u8> = self.samples.iter().map(|s| s.cell.hue).collect();
        let [h0, h1] = hue_arc(&hues);
        let m = i32::from(margin);
        let wrap = |h: i32| h.rem_euclid(i32::from(HUE_BINS)) as u8;
        let span = (i32::from(h1) - i32::from(h0)).rem_euclid(i32::from(HUE_BINS)) + 2 * m;
        let hue = if span >= i32::from(HUE_BINS) - 1 {
            [0, HUE_BINS - 1]
        } else {
            [wrap(i32::from(h0) - m), wrap(i32::from(h1) + m)]
        };
        let clamp = |x: i32, n: u8| x.clamp(0, i32::from(n) - 1) as u8;
        let sat_lo = self.samples.iter().map(|s| s.cell.sat).min().unwrap_or(0);
        let sat_hi = self.samples.iter().map(|s| s.cell.sat).max().unwrap_or(0);
        let v_lo = self.samples.iter().map(|s| s.cell.value).min().unwrap_or(0);
        let v_hi = self.samples.iter().map(|s| s.cell.value).max().unwrap_or(0);
        let region = HsvRegion {
            label: self.calibration.labels[self.active_label].name.clone(),
            sat: [clamp(i32::from(sat_lo) - 1, SAT_SLICES), clamp(i32::from(sat_hi) + 1, SAT_SLICES)],
            hue,
            value: [clamp(i32::from(v_lo) - m, VALUE_BINS), clamp(i32::from(v_hi) + m, VALUE_BINS)],
        };
        self.add_region(region)
    }

    /// Moves a region by whole bins (hue wraps round; value and saturation
    /// stop at the table's edge, keeping the box's size).
    pub fn move_region(&mut self, index: usize, d_hue: i32, d_value: i32, d_sat: i32) -> Result<(), CalibrateError> {
        let r = self.region(index)?.clone();
        let shift = |range: [u8; 2], d: i32, n: u8| {
            let d = d.clamp(-i32::from(range[0]), i32::from(n) - 1 - i32::from(range[1]));
            [(i32::from(range[0]) + d) as u8, (i32::from(range[1]) + d) as u8]
        };
        let wrap = |h: u8| (i32::from(h) + d_hue).rem_euclid(i32::from(HUE_BINS)) as u8;
        let moved = HsvRegion {
            hue: [wrap(r.hue[0]), wrap(r.hue[1])],
            value: shift(r.value, d_value, VALUE_BINS),
            sat: shift(r.sat, d_sat, SAT_SLICES),
            ..r
        };
        self.replace_region(index, moved, "moved")
    }

    /// Moves one side of a region by `delta` bins (positive: towards higher
    /// bins); a side never passes the other.
    pub fn resize_region(&mut self, index: usize, edge: RegionEdge, delta: i32) -> Result<(), CalibrateError> {
        let mut r = self.region(index)?.clone();
        let bounded = |x: u8, d: i32, lo: u8, hi: u8| (i32::from(x) + d).clamp(i32::from(lo), i32::from(hi)) as u8;
        match edge {
            RegionEdge::ValueLow => r.value[0] = bounded(r.value[0], delta, 0, r.value[1]),
            RegionEdge::ValueHigh => r.value[1] = bounded(r.value[1], delta, r.value[0], VALUE_BINS - 1),
            RegionEdge::SatLow => r.sat[0] = bounded(r.sat[0], delta, 0, r.sat[1]),
            RegionEdge::SatHigh => r.sat[1] = bounded(r.sat[1], delta, r.sat[0], SAT_SLICES - 1),
            RegionEdge::HueLow | RegionEdge::HueHigh => {
                // Hue wraps: keep the arc between 1 and 64 bins long.
                let len = (i32::from(r.hue[1]) - i32::from(r.hue[0])).rem_euclid(i32::from(HUE_BINS));
                let (grow, end) = match edge {
                    RegionEdge::HueLow => (-delta, 0),
                    _ => (delta, 1),
                };
                let new_len = (len + grow).clamp(0, i32::from(HUE_BINS) - 1);
                let moved = new_len - len;
                let step = if end == 0 { -moved } else { moved };
                r.hue[end] = (i32::from(r.hue[end]) + step).rem_euclid(i32::from(HUE_BINS)) as u8;
            }
        }
        self.replace_region(index, r, "resized")
    }

    /// Gives a region another label (the active one).
    pub fn relabel_region(&mut self, index: usize) -> Result<(), CalibrateError> {
        let mut r = self.region(index)?.clone();
        r.label = self.calibration.labels[self.active_label].name.clone();
        self.replace_region(index, r, "relabelled")
    }

    /// Deletes a region.
    pub fn delete_region(&mut self, index: usize) -> Result<(), CalibrateError> {
        self.region(index)?;
        self.checkpoint();
        let r = self.calibration.regions.remove(index);
        self.selected_region = None;
        self.status = format!("deleted region {index} ({})", r.label);
        self.edited()
    }

    /// Sets a label's display colour to the mean colour of the samples, so
    /// the segmented preview shows the colour as this camera sees it.
    pub fn label_colour_from_samples(&mut self) -> Result<(), CalibrateError> {
        if self.samples.is_empty() {
            return Err(CalibrateError::BadEdit("no samples to take the colour from".into()));
        }
        let n = self.samples.len() as u64;
        let mean = |c: usize| (self.samples.iter().map(|s| u64::from(s.rgb[c])).sum::<u64>() / n) as u8;
        let rgb = [mean(0), mean(1), mean(2)];
        self.checkpoint();
        self.calibration.labels[self.active_label].display_rgb = rgb;
        self.status = format!("{} is shown as {rgb:?}", self.calibration.labels[self.active_label].name);
        self.edited()
    }

    fn region(&self, index: usize) -> Result<&HsvRegion, CalibrateError> {
        self.calibration.regions.get(index).ok_or_else(|| {
            CalibrateError::BadEdit(format!("no region {index}: there are {}", self.calibration.regions.len()))
        })
    }

    fn replace_region(&mut self, index: usize, region: HsvRegion, what: &str) -> Result<(), CalibrateError> {
        if self.calibration.regions[index] == region {
            return Ok(());
        }
        self.checkpoint();
        self.status = format!(
            "{what} region {index} ({}): hue {:?}, sat {:?}, value {:?}",
            region.label, region.hue, region.sat, region.value
        );
        self.calibration.regions[index] = region;
        self.edited()
    }

    /// Takes back the last edit; false if there was none.
    pub fn undo(&mut self) -> bool {
        self.end_stroke();
        let Some(previous) = self.undo.pop() else { return false };
        self.redo.push(std::mem::replace(&mut self.calibration, previous));
        self.after_history("undone")
    }

    /// Does again what undo took back; false if there was nothing.
    pub fn redo(&mut self) -> bool {
        self.end_stroke();
        let Some(next) = self.redo.pop() else { return false };
        self.undo.push(std::mem::replace(&mut self.calibration, next));
        self.after_history("redone")
    }

    fn after_history(&mut self, what: &str) -> bool {
        // Every stored state was a valid calibration when it was kept.
        self.table = self.calibration.table().unwrap_or_else(|_| HsvTable::new(self.calibration.labels.clone()));
        self.selected_region = self.selected_region.filter(|&i| i < self.calibration.regions.len());
        self.unsaved = true;
        self.edits += 1;
        self.preview = None;
        self.status = format!(
            "{what}: {} regions, {} painted cells",
            self.calibration.regions.len(),
            self.calibration.cells.len()
        );
        true
    }

    // ---- files ----

    /// Saves to `path` (or the session's file) and rebuilds the RGB lookup
    /// table and the nearest-region table from it, timing each.
    pub fn save(&mut self, path: Option<&Path>) -> Result<TableTiming, CalibrateError> {
        let path = match path {
            Some(p) => p.to_path_buf(),
            None => self.path.clone().ok_or_else(|| {
                CalibrateError::BadEdit("no calibration file to save to: start with --calibration FILE".into())
            })?,
        };
        self.end_stroke();
        recorder::calibration::save(&self.calibration, &path)?;
        let timing = build_tables(&self.calibration)?;
        self.path = Some(path.clone());
        self.unsaved = false;
        self.last_save_timing = Some(timing);
        self.status = format!(
            "saved {}; tables rebuilt in {:.1} ms (HSV {:.1}, RGB lookup {:.1}, nearest region {:.1})",
            path.display(),
            timing.total_ms(),
            timing.hsv_ms,
            timing.rgb_lut_ms,
            timing.nearest_ms
        );
        Ok(timing)
    }

    /// Loads a calibration file in place of the one edited (undo brings the old one back).
    pub fn load(&mut self, path: &Path) -> Result<(), CalibrateError> {
        let loaded = recorder::calibration::load(path)?;
        no_labels_is_an_error(&loaded).map_err(|e| CalibrateError::BadEdit(format!("{}: {e}", path.display())))?;
        self.end_stroke();
        self.checkpoint();
        self.calibration = loaded;
        self.path = Some(path.to_path_buf());
        self.after_history("loaded");
        self.unsaved = false;
        self.active_label = self.active_label.min(self.calibration.labels.len().saturating_sub(1));
        self.status = format!("loaded {}: {} regions", path.display(), self.calibration.regions.len());
        Ok(())
    }

    // ---- what vision makes of it ----

    /// Whether the preview is out of date (an edit since it was made).
    pub fn preview_stale(&self) -> bool {
        self.preview.is_none()
    }

    /// The preview, made again first if an edit made it stale.
    pub fn preview(&mut self) -> &Preview {
        if self.preview.is_none() {
            self.preview = Some(self.make_preview());
        }
        self.preview.as_ref().expect("made above")
    }

    /// The segmented image only, from the table as it stands (cheap; for
    /// the middle of a stroke, when vision waits).
    pub fn segmented_now(&self) -> (Vec<u8>, Vec<u32>) {
        let display: Vec<[u8; 3]> = self.calibration.labels.iter().map(|l| l.display_rgb).collect();
        let mut counts = vec![0u32; display.len() + 1];
        let mut out = Vec::with_capacity(self.frame.data.len());
        for (p, cell) in self.frame.data.chunks_exact(3).zip(&self.cells_of_pixels) {
            let id = self.table.get(*cell);
            counts[usize::from(id)] += 1;
            match usize::from(id).checked_sub(1).and_then(|i| display.get(i)) {
                Some(c) => out.extend_from_slice(c),
                None => {
                    let grey = ((u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2])) / 6) as u8;
                    out.extend_from_slice(&[grey, grey, grey]);
                }
            }
        }
        (out, counts)
    }

    fn make_preview(&self) -> Preview {
        let (segmented_rgb, pixels_per_label) = self.segmented_now();
        let started = Instant::now();
        let preset = &self.source.preset;
        let camera: Option<CameraModel> =
            preset.cameras.iter().find(|c| c.camera_id == self.frame.camera_id).map(|c| c.model());
        let mut robots_px = Vec::new();
        let mut balls_px = Vec::new();
        let (detections, vision_error) = match recorder::play::match_vision(preset, &self.calibration) {
            Err(e) => (None, Some(e.to_string())),
            Ok(vision) => match vision.process(&self.frame) {
                Err(e) => (None, Some(e.to_string())),
                Ok(d) => {
                    if let Some(cam) = &camera {
                        for r in &d.robots {
                            if let Some((u, v)) = cam.project([r.x_mm, r.y_mm, preset.robot.height_mm]) {
                                let team = if r.team == pipeline::Team::Blue { 'B' } else { 'Y' };
                                robots_px.push((team, r.robot_id, u, v));
                            }
                        }
                        for b in &d.balls {
                            if let Some(p) = cam.project([b.x_mm, b.y_mm, preset.ball.radius_mm]) {
                                balls_px.push(p);
                            }
                        }
                    }
                    (Some(d), None)
                }
            },
        };
        Preview {
            segmented_rgb,
            pixels_per_label,
            detections,
            vision_error,
            robots_px,
            balls_px,
            vision_ms: started.elapsed().as_secs_f64() * 1e3,
        }
    }
}

impl std::fmt::Debug for Session {
    // A summary: the frame's pixels and the table's cells say nothing read as text.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("source", &self.source.description)
            .field("size_px", &(self.frame.width_px, self.frame.height_px))
            .field("path", &self.path)
            .field("regions", &self.calibration.regions.len())
            .field("cells", &self.calibration.cells.len())
            .field("samples", &self.samples.len())
            .field("slice", &self.slice)
            .field("unsaved", &self.unsaved)
            .finish_non_exhaustive()
    }
}

/// The brush, the eraser and new regions all paint a label: a file without one cannot be edited.
fn no_labels_is_an_error(calibration: &ColourCalibration) -> Result<(), CalibrateError> {
    if calibration.labels.is_empty() {
        return Err(CalibrateError::BadEdit(
            "the calibration has no labels; add [[labels]] entries (name, display_rgb) or start without the file"
                .into(),
        ));
    }
    Ok(())
}

/// Builds the HSV table, the RGB lookup table and the nearest-region table
/// of a calibration with vision's own code, timing each.
pub fn build_tables(calibration: &ColourCalibration) -> Result<TableTiming, CalibrateError> {
    let t0 = Instant::now();
    let table = calibration.table().map_err(CalibrateError::BadEdit)?;
    let t1 = Instant::now();
    let lut = RgbLut::build(&table);
    let t2 = Instant::now();
    let nearest = NearestRegionTable::build(&table);
    let t3 = Instant::now();
    std::hint::black_box((&lut, &nearest));
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    Ok(TableTiming { hsv_ms: ms(t0, t1), rgb_lut_ms: ms(t1, t2), nearest_ms: ms(t2, t3) })
}

/// Whether a region box holds a cell.
pub fn region_holds(r: &HsvRegion, c: HsvCell) -> bool {
    let hue_in = if r.hue[0] <= r.hue[1] {
        (r.hue[0]..=r.hue[1]).contains(&c.hue)
    } else {
        c.hue >= r.hue[0] || c.hue <= r.hue[1]
    };
    hue_in && (r.sat[0]..=r.sat[1]).contains(&c.sat) && (r.value[0]..=r.value[1]).contains(&c.value)
}

/// The shortest arc of hue bins (from, to; may wrap) that holds every hue.
fn hue_arc(hues: &[u8]) -> [u8; 2] {
    let mut present = [false; HUE_BINS as usize];
    for &h in hues {
        present[usize::from(h % HUE_BINS)] = true;
    }
    let bins: Vec<u8> = (0..HUE_BINS).filter(|&h| present[usize::from(h)]).collect();
    if bins.len() <= 1 {
        let h = bins.first().copied().unwrap_or(0);
        return [h, h];
    }
    // The arc is the circle less its widest gap between neighbouring hues.
    let n = bins.len();
    let mut best = (0i32, 0usize);
    for i in 0..n {
        let next = bins[(i + 1) % n];
        let gap = (i32::from(next) - i32::from(bins[i])).rem_euclid(i32::from(HUE_BINS));
        if gap > best.0 {
            best = (gap, i);
        }
    }
    [bins[(best.1 + 1) % n], bins[best.1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session() -> Session {
        let frame = CameraFrame {
            camera_id: 0,
            frame_seq: 0,
            capture_ns: pipeline::TimeNs(0),
            width_px: 2,
            height_px: 2,
            pixel_format: PixelFormat::Rgb8,
            data: [250u8, 70, 170].repeat(4).into(),
        };
        let source = FrameSource { description: "pink".into(), preset: Preset::load("small-2005").unwrap() };
        Session::new(frame, source, Session::empty_calibration(), None).unwrap()
    }

    #[test]
    fn regions_move_round_the_hue_circle_and_stop_at_the_value_edge() {
        let mut s = session();
        s.set_active_label_by_name("pink").unwrap();
        s.set_slice(10);
        let i = s.draw_region((60, 50), (63, 60)).unwrap();
        s.move_region(i, 3, 10, 9).unwrap();
        let r = &s.calibration().regions[i];
        assert_eq!((r.hue, r.value, r.sat), ([63, 2], [53, 63], [15, 15]), "size kept at the edges");
        s.resize_region(i, RegionEdge::HueHigh, 100).unwrap();
        let r = &s.calibration().regions[i];
        assert_eq!((i32::from(r.hue[1]) - i32::from(r.hue[0])).rem_euclid(64), 63, "at most the whole circle");
        s.resize_region(i, RegionEdge::ValueLow, 100).unwrap();
        assert_eq!(s.calibration().regions[i].value, [63, 63], "a side never passes the other");
        s.resize_region(i, RegionEdge::SatLow, -3).unwrap();
        assert_eq!(s.calibration().regions[i].sat, [12, 15]);
        for _ in 0..5 {
            assert!(s.undo());
        }
        assert!(s.calibration().regions.is_empty());
        assert!(!s.undo());
        assert!(s.redo());
        assert_eq!(s.calibration().regions[0].hue, [60, 63]);
    }

    #[test]
    fn a_stroke_is_one_undo_step_and_the_eraser_wins_over_a_region() {
        let mut s = session();
        s.set_active_label_by_name("pink").unwrap();
        let i = s.draw_region((50, 20), (60, 40)).unwrap();
        let pink = s.table().label_id("pink").unwrap();
        s.begin_stroke();
        for h in 52..56 {
            s.brush(h, 30, 0, true).unwrap();
        }
        s.end_stroke();
        assert_eq!(s.label_at(53, 30), 0);
        assert_eq!(s.label_at(57, 30), pink);
        // Moving the region keeps the erased cells erased.
        s.move_region(i, 1, 0, 0).unwrap();
        assert_eq!(s.label_at(53, 30), 0);
        s.undo();
        s.undo();
        assert_eq!(s.label_at(53, 30), pink, "the whole stroke came back at once");
    }

    #[test]
    fn saving_without_a_file_or_regions_from_no_samples_say_what_to_do() {
        let mut s = session();
        assert!(s.save(None).unwrap_err().to_string().contains("--calibration"));
        assert!(s.region_from_samples(1).unwrap_err().to_string().contains("click the colour"));
        assert!(s.set_active_label_by_name("mauve").unwrap_err().to_string().contains("pink"));
        assert!(s.move_region(3, 1, 0, 0).unwrap_err().to_string().contains("no region 3"));
        let dir = tempfile::tempdir().unwrap();
        let bare = dir.path().join("bare.toml");
        std::fs::write(&bare, "version = 1\nlabels = []\nregions = []\n").unwrap();
        let err = s.load(&bare).unwrap_err().to_string();
        assert!(err.contains("bare.toml") && err.contains("no labels"), "{err}");
        assert_eq!(s.calibration().labels.len(), 8, "the calibration edited is kept");
    }

    #[test]
    fn the_hue_arc_takes_the_short_way_round() {
        assert_eq!(hue_arc(&[5]), [5, 5]);
        assert_eq!(hue_arc(&[3, 7, 5]), [3, 7]);
        assert_eq!(hue_arc(&[62, 1, 63, 0]), [62, 1]);
    }

    #[test]
    fn regions_hold_cells_across_the_hue_wrap() {
        let r = HsvRegion { label: "pink".into(), sat: [3, 5], hue: [60, 2], value: [10, 20] };
        assert!(region_holds(&r, HsvCell { hue: 63, sat: 4, value: 15 }));
        assert!(region_holds(&r, HsvCell { hue: 1, sat: 3, value: 20 }));
        assert!(!region_holds(&r, HsvCell { hue: 30, sat: 4, value: 15 }));
        assert!(!region_holds(&r, HsvCell { hue: 1, sat: 6, value: 15 }));
    }
}
