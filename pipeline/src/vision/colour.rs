//! Colour calibration: labels, the HSV table, the RGB lookup table and the
//! nearest-region table.
//!
//! Resolutions, and why: the HSV table has 64 hue bins (5.6° each), 16
//! saturation slices and 64 value bins, 65 536 cells, fine enough to follow
//! a colour's drift under shadow and small enough to draw by hand slice by
//! slice. The RGB table keeps 6 bits of each channel: 2^18 = 262 144 one-byte
//! entries, 256 KiB, which stays in a core's L2 cache while a frame is
//! segmented; the seed's full 256³ table is 16 MiB and misses the cache on
//! most pixels, and dropping two bits per channel is below the sensor noise
//! (SSL-Vision keeps 4/6/6 bits of YUV for the same reason).

use serde::{Deserialize, Serialize};

/// A colour label's index in the calibration's label list; 0 is "no label".
pub type LabelId = u8;

/// The label of colours nobody marked.
pub const NO_LABEL: LabelId = 0;

/// Hue bins of the HSV table.
pub const HUE_BINS: usize = 64;
/// Saturation slices of the HSV table.
pub const SAT_SLICES: usize = 16;
/// Value bins of the HSV table.
pub const VALUE_BINS: usize = 64;
const CELLS: usize = HUE_BINS * SAT_SLICES * VALUE_BINS;
const RGB_BITS: u32 = 6;

/// A named colour class.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ColourLabel {
    /// Name, for example `orange` or `pink`.
    pub name: String,
    /// How tools draw it, RGB.
    pub display_rgb: [u8; 3],
    /// A colour of the field itself (carpet, lines, robot tops), which never
    /// starts a blob and which a growing blob never takes in.
    #[serde(default)]
    pub background: bool,
}

/// A cell of the HSV table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, schemars::JsonSchema)]
pub struct HsvCell {
    /// Hue bin, 0..64.
    pub hue: u8,
    /// Saturation slice, 0..16.
    pub sat: u8,
    /// Value bin, 0..64.
    pub value: u8,
}

impl HsvCell {
    fn index(self) -> usize {
        (usize::from(self.sat) * VALUE_BINS + usize::from(self.value)) * HUE_BINS + usize::from(self.hue)
    }

    fn from_index(i: usize) -> HsvCell {
        HsvCell {
            hue: (i % HUE_BINS) as u8,
            value: ((i / HUE_BINS) % VALUE_BINS) as u8,
            sat: (i / (HUE_BINS * VALUE_BINS)) as u8,
        }
    }

    /// The cell holding hue `h_deg` in [0, 360), saturation and value in [0, 1].
    pub fn of(h_deg: f64, s: f64, v: f64) -> HsvCell {
        let bin = |x: f64, n: usize| ((x * n as f64) as usize).min(n - 1) as u8;
        HsvCell {
            hue: bin(h_deg.rem_euclid(360.0) / 360.0, HUE_BINS),
            sat: bin(s, SAT_SLICES),
            value: bin(v, VALUE_BINS),
        }
    }
}

/// A box of cells drawn for one label: saturation slices `sat[0]..=sat[1]`,
/// hue bins `hue[0]..=hue[1]` (wrapping past 63 when `hue[0] > hue[1]`),
/// value bins `value[0]..=value[1]`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct HsvRegion {
    /// The label's name.
    pub label: String,
    /// Saturation slices, inclusive.
    pub sat: [u8; 2],
    /// Hue bins, inclusive, may wrap.
    pub hue: [u8; 2],
    /// Value bins, inclusive.
    pub value: [u8; 2],
}

/// HSV of an RGB colour: hue in degrees [0, 360), saturation and value in [0, 1].
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> (f64, f64, f64) {
    let (r, g, b) = (f64::from(r) / 255.0, f64::from(g) / 255.0, f64::from(b) / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let s = if max <= 0.0 { 0.0 } else { d / max };
    (h, s, max)
}

/// The HSV calibration: which label each HSV cell has, as a person drew it.
#[derive(Debug, Clone, PartialEq)]
pub struct HsvTable {
    labels: Vec<ColourLabel>,
    cells: Vec<LabelId>,
}

impl HsvTable {
    /// An empty table over `labels` (at most 255).
    pub fn new(labels: Vec<ColourLabel>) -> HsvTable {
        HsvTable { labels, cells: vec![NO_LABEL; CELLS] }
    }

    /// The labels, in id order (id = position + 1).
    pub fn labels(&self) -> &[ColourLabel] {
        &self.labels
    }

    /// The id of a label name.
    pub fn label_id(&self, name: &str) -> Option<LabelId> {
        self.labels.iter().position(|l| l.name == name).and_then(|i| LabelId::try_from(i + 1).ok())
    }

    /// Whether a label id names a background colour.
    pub fn is_background(&self, id: LabelId) -> bool {
        usize::from(id).checked_sub(1).and_then(|i| self.labels.get(i)).is_some_and(|l| l.background)
    }

    /// The name of a label id.
    pub fn label_name(&self, id: LabelId) -> Option<&str> {
        usize::from(id).checked_sub(1).and_then(|i| self.labels.get(i)).map(|l| l.name.as_str())
    }

    /// The label of a cell.
    pub fn get(&self, cell: HsvCell) -> LabelId {
        self.cells[cell.index()]
    }

    /// Marks a cell (brush) or clears it (`NO_LABEL`, eraser).
    pub fn set(&mut self, cell: HsvCell, label: LabelId) {
        let i = cell.index();
        self.cells[i] = label;
    }

    /// Paints a region box with its label; an unknown label name is an error.
    pub fn paint(&mut self, region: &HsvRegion) -> Result<(), String> {
        let id = self
            .label_id(&region.label)
            .ok_or_else(|| format!("region names label {:?}, which is not in the label list", region.label))?;
        let check = |what: &str, r: [u8; 2], n: usize| {
            if usize::from(r[0]) >= n || usize::from(r[1]) >= n {
                return Err(format!("{what} {:?} of a region for {:?}: bins run 0..={}", r, region.label, n - 1));
            }
            Ok(())
        };
        check("sat", region.sat, SAT_SLICES)?;
        check("hue", region.hue, HUE_BINS)?;
        check("value", region.value, VALUE_BINS)?;
        let hues: Vec<u8> = if region.hue[0] <= region.hue[1] {
            (region.hue[0]..=region.hue[1]).collect()
        } else {
            (region.hue[0]..HUE_BINS as u8).chain(0..=region.hue[1]).collect()
        };
        for sat in region.sat[0]..=region.sat[1] {
            for value in region.value[0]..=region.value[1] {
                for &hue in &hues {
                    self.set(HsvCell { hue, sat, value }, id);
                }
            }
        }
        Ok(())
    }

    /// Cells with a label, sorted by cell.
    pub fn defined_cells(&self) -> Vec<(HsvCell, LabelId)> {
        let mut out: Vec<(HsvCell, LabelId)> = self
            .cells
            .iter()
            .enumerate()
            .filter(|(_, l)| **l != NO_LABEL)
            .map(|(i, l)| (HsvCell::from_index(i), *l))
            .collect();
        out.sort();
        out
    }

    /// The label of an RGB colour, as drawn (`NO_LABEL` where nothing was drawn).
    pub fn classify(&self, r: u8, g: u8, b: u8) -> LabelId {
        let (h, s, v) = rgb_to_hsv(r, g, b);
        self.get(HsvCell::of(h, s, v))
    }
}

/// The RGB lookup table: 6 bits per channel to a label, built once from the HSV table.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbLut {
    table: Vec<LabelId>,
}

impl RgbLut {
    /// Classifies the centre colour of every 6-bit RGB cell through `hsv`.
    /// Background colours map to `NO_LABEL`: they are never segmented into blobs.
    pub fn build(hsv: &HsvTable) -> RgbLut {
        let n = 1usize << RGB_BITS;
        let centre = |q: usize| ((q << (8 - RGB_BITS)) + (1 << (7 - RGB_BITS))) as u8;
        let mut table = vec![NO_LABEL; n * n * n];
        for r in 0..n {
            for g in 0..n {
                for b in 0..n {
                    let label = hsv.classify(centre(r), centre(g), centre(b));
                    table[(r << (2 * RGB_BITS)) | (g << RGB_BITS) | b] =
                        if hsv.is_background(label) { NO_LABEL } else { label };
                }
            }
        }
        RgbLut { table }
    }

    /// The label of a pixel.
    #[inline]
    pub fn get(&self, r: u8, g: u8, b: u8) -> LabelId {
        let shift = 8 - RGB_BITS;
        let i = (usize::from(r >> shift) << (2 * RGB_BITS))
            | (usize::from(g >> shift) << RGB_BITS)
            | usize::from(b >> shift);
        self.table[i]
    }
}

/// Every HSV cell mapped to the label of the nearest drawn cell, 3-D
/// Euclidean in HSV with hue wrapping round (hue, saturation and value each
/// scaled to [0, 1)), for blobs whose average colour falls where nobody drew.
#[derive(Debug, Clone, PartialEq)]
pub struct NearestRegionTable {
    cells: Vec<LabelId>,
}

impl NearestRegionTable {
    /// Builds the table by an exact separable distance transform that carries
    /// the nearest drawn cell's label along (Felzenszwalb and Huttenlocher's
    /// lower envelope of parabolas, one axis at a time).
    pub fn build(hsv: &HsvTable) -> NearestRegionTable {
        let mut dist: Vec<f64> = hsv.cells.iter().map(|&l| if l == NO_LABEL { f64::INFINITY } else { 0.0 }).collect();
        let mut label = hsv.cells.clone();
        let hue_w = 1.0 / HUE_BINS as f64;
        let sat_w = 1.0 / SAT_SLICES as f64;
        let value_w = 1.0 / VALUE_BINS as f64;
        // Hue (wraps), then value, then saturation.
        transform_axis(&mut dist, &mut label, HUE_BINS, 1, VALUE_BINS * SAT_SLICES, HUE_BINS, hue_w, true);
        for s in 0..SAT_SLICES {
            // Lines along value inside one slice: stride HUE_BINS.
            let base = s * VALUE_BINS * HUE_BINS;
            transform_lines(&mut dist, &mut label, base, HUE_BINS, VALUE_BINS, 1, HUE_BINS, value_w);
        }
        transform_lines(&mut dist, &mut label, 0, VALUE_BINS * HUE_BINS, SAT_SLICES, 1, VALUE_BINS * HUE_BINS, sat_w);
        NearestRegionTable { cells: label }
    }

    /// The label of the nearest drawn cell (`NO_LABEL` only if nothing was drawn).
    pub fn get(&self, cell: HsvCell) -> LabelId {
        self.cells[cell.index()]
    }
}

/// Hue lines: `lines` lines of `n` cells, consecutive (stride 1), lines `n` apart.
#[allow(clippy::too_many_arguments)]
fn transform_axis(
    dist: &mut [f64],
    label: &mut [LabelId],
    n: usize,
    stride: usize,
    lines: usize,
    line_step: usize,
    w: f64,
    wrap: bool,
) {
    let mut f = Vec::new();
    let mut l = Vec::new();
    for line in 0..lines {
        let base = line * line_step;
        f.clear();
        l.clear();
        let copies = if wrap { 3 } else { 1 };
        for _ in 0..copies {
            for i in 0..n {
                f.push(dist[base + i * stride]);
                l.push(label[base + i * stride]);
            }
        }
        let (d, lab) = envelope(&f, &l, w);
        let offset = if wrap { n } else { 0 };
        for i in 0..n {
            dist[base + i * stride] = d[offset + i];
            label[base + i * stride] = lab[offset + i];
        }
    }
}

/// Non-wrapping lines: `count` lines starting at `base + k * line_step` for k in 0..`lines_per`,
/// each `n` cells `stride` apart.
#[allow(clippy::too_many_arguments)]
fn transform_lines(
    dist: &mut [f64],
    label: &mut [LabelId],
    base: usize,
    stride: usize,
    n: usize,
    line_step: usize,
    lines_per: usize,
    w: f64,
) {
    let mut f = Vec::with_capacity(n);
    let mut l = Vec::with_capacity(n);
    for k in 0..lines_per {
        let start = base + k * line_step;
        f.clear();
        l.clear();
        for i in 0..n {
            f.push(dist[start + i * stride]);
            l.push(label[start + i * stride]);
        }
        let (d, lab) = envelope(&f, &l, w);
        for i in 0..n {
            dist[start + i * stride] = d[i];
            label[start + i * stride] = lab[i];
        }
    }
}

/// 1-D squared distance transform with cell spacing `w`: for each i,
/// min over j of f[j] + (w (i − j))², and the label at the minimising j.
fn envelope(f: &[f64], labels: &[LabelId], w: f64) -> (Vec<f64>, Vec<LabelId>) {
    let n = f.len();
    let w2 = w * w;
    let mut v: Vec<usize> = Vec::with_capacity(n);
    let mut z: Vec<f64> = Vec::with_capacity(n + 1);
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            let Some(&p) = v.last() else {
                v.push(q);
                z.clear();
                z.push(f64::NEG_INFINITY);
                break;
            };
            let s = ((f[q] + w2 * (q * q) as f64) - (f[p] + w2 * (p * p) as f64)) / (2.0 * w2 * (q as f64 - p as f64));
            if s <= *z.last().unwrap_or(&f64::NEG_INFINITY) {
                v.pop();
                z.pop();
                continue;
            }
            v.push(q);
            z.push(s);
            break;
        }
    }
    let mut d = vec![f64::INFINITY; n];
    let mut lab = vec![NO_LABEL; n];
    if v.is_empty() {
        return (d, lab);
    }
    z.push(f64::INFINITY);
    let mut k = 0;
    for i in 0..n {
        while z[k + 1] < i as f64 {
            k += 1;
        }
        let j = v[k];
        let di = i as f64 - j as f64;
        d[i] = f[j] + w2 * di * di;
        lab[i] = labels[j];
    }
    (d, lab)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn labels() -> Vec<ColourLabel> {
        ["orange", "blue", "pink"]
            .iter()
            .map(|n| ColourLabel { name: (*n).into(), display_rgb: [0, 0, 0], background: false })
            .collect()
    }

    fn table() -> HsvTable {
        let mut t = HsvTable::new(labels());
        t.paint(&HsvRegion { label: "orange".into(), sat: [8, 15], hue: [60, 5], value: [30, 63] }).unwrap();
        t.paint(&HsvRegion { label: "blue".into(), sat: [8, 15], hue: [36, 42], value: [20, 63] }).unwrap();
        t
    }

    #[test]
    fn hsv_of_primaries() {
        assert_eq!(rgb_to_hsv(255, 0, 0), (0.0, 1.0, 1.0));
        let (h, s, v) = rgb_to_hsv(0, 0, 255);
        assert!((h - 240.0).abs() < 1e-9 && s == 1.0 && v == 1.0);
        assert_eq!(rgb_to_hsv(40, 40, 40).1, 0.0);
    }

    #[test]
    fn regions_wrap_round_red_and_reject_bad_names_and_bins() {
        let t = table();
        let orange = t.label_id("orange").unwrap();
        assert_eq!(t.classify(255, 60, 0), orange, "hue 14° is bin 2");
        assert_eq!(t.classify(255, 0, 40), orange, "hue 350° is bin 62, past the wrap");
        assert_eq!(t.classify(30, 70, 230), t.label_id("blue").unwrap());
        assert_eq!(t.classify(40, 120, 50), NO_LABEL, "carpet green was not drawn");
        let mut t = table();
        assert!(
            t.paint(&HsvRegion { label: "mauve".into(), sat: [0, 1], hue: [0, 1], value: [0, 1] })
                .unwrap_err()
                .contains("mauve")
        );
        assert!(
            t.paint(&HsvRegion { label: "pink".into(), sat: [0, 16], hue: [0, 1], value: [0, 1] })
                .unwrap_err()
                .contains("0..=15")
        );
    }

    #[test]
    fn the_rgb_table_agrees_with_the_hsv_table_at_cell_centres() {
        let t = table();
        let lut = RgbLut::build(&t);
        for (r, g, b) in [(252u8, 58u8, 2u8), (30, 70, 230), (40, 120, 50), (250, 250, 250)] {
            let c = |x: u8| (x & 0b1111_1100) + 2;
            assert_eq!(lut.get(r, g, b), t.classify(c(r), c(g), c(b)), "{r} {g} {b}");
        }
    }

    #[test]
    fn nearest_region_fills_every_cell_and_keeps_drawn_ones() {
        let t = table();
        let near = NearestRegionTable::build(&t);
        let orange = t.label_id("orange").unwrap();
        let blue = t.label_id("blue").unwrap();
        for (cell, label) in t.defined_cells() {
            assert_eq!(near.get(cell), label);
        }
        // Hue bin 10 is nearer orange (5) than blue (36); bin 30 nearer blue.
        assert_eq!(near.get(HsvCell { hue: 10, sat: 12, value: 40 }), orange);
        assert_eq!(near.get(HsvCell { hue: 30, sat: 12, value: 40 }), blue);
        // Across the wrap: bin 55 is 5 bins from orange's 60 and 13 from blue's 42.
        assert_eq!(near.get(HsvCell { hue: 55, sat: 12, value: 40 }), orange);
        assert!((0..CELLS).all(|i| near.cells[i] != NO_LABEL));
        assert_eq!(
            NearestRegionTable::build(&HsvTable::new(labels())).get(HsvCell { hue: 0, sat: 0, value: 0 }),
            NO_LABEL
        );
    }

    #[test]
    fn calibration_files_name_what_is_wrong() {
        let mut cal = ColourCalibration {
            version: 1,
            labels: labels(),
            regions: vec![HsvRegion { label: "pink".into(), sat: [5, 15], hue: [52, 58], value: [20, 63] }],
            cells: vec![(HsvCell { hue: 53, sat: 6, value: 30 }, String::new())],
        };
        let t = cal.table().unwrap();
        assert_eq!(t.get(HsvCell { hue: 53, sat: 6, value: 30 }), NO_LABEL, "the eraser wins");
        assert_eq!(t.get(HsvCell { hue: 53, sat: 7, value: 30 }), t.label_id("pink").unwrap());
        cal.regions[0].label = "mauve".into();
        assert!(cal.table().unwrap_err().starts_with("regions[0]: region names label \"mauve\""));
        cal.version = 2;
        assert!(cal.table().unwrap_err().contains("version 2"));
    }

    fn brute_nearest(t: &HsvTable, cell: HsvCell) -> f64 {
        t.defined_cells()
            .iter()
            .map(|(c, _)| {
                let dh = (i32::from(c.hue) - i32::from(cell.hue)).rem_euclid(HUE_BINS as i32);
                let dh = dh.min(HUE_BINS as i32 - dh) as f64 / HUE_BINS as f64;
                let ds = (f64::from(c.sat) - f64::from(cell.sat)) / SAT_SLICES as f64;
                let dv = (f64::from(c.value) - f64::from(cell.value)) / VALUE_BINS as f64;
                dh * dh + ds * ds + dv * dv
            })
            .fold(f64::INFINITY, f64::min)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The transform's label is one at the smallest distance, as brute force finds it.
        #[test]
        fn nearest_label_is_at_the_smallest_distance(
            seeds in proptest::collection::vec((0u8..64, 0u8..16, 0u8..64, 1u8..4), 1..6),
            probe in (0u8..64, 0u8..16, 0u8..64),
        ) {
            let mut t = HsvTable::new(labels());
            for (hue, sat, value, label) in seeds {
                t.set(HsvCell { hue, sat, value }, label);
            }
            let near = NearestRegionTable::build(&t);
            let cell = HsvCell { hue: probe.0, sat: probe.1, value: probe.2 };
            let best = brute_nearest(&t, cell);
            let chosen = near.get(cell);
            // Some cell of the chosen label lies at the best distance.
            let mut only = HsvTable::new(labels());
            for (c, l) in t.defined_cells() {
                if l == chosen {
                    only.set(c, l);
                }
            }
            prop_assert!((brute_nearest(&only, cell) - best).abs() < 1e-12);
        }
    }
}

/// The readable calibration file: the labels and the regions drawn for them.
/// `wingers calibrate` writes it; vision builds its tables from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ColourCalibration {
    /// File format version (1).
    pub version: u32,
    /// The labels, in id order.
    pub labels: Vec<ColourLabel>,
    /// Regions, painted in order (a later region overwrites an earlier one).
    pub regions: Vec<HsvRegion>,
    /// Single cells painted or erased by hand after the regions: (cell, label name or "" to erase).
    #[serde(default)]
    pub cells: Vec<(HsvCell, String)>,
}

impl ColourCalibration {
    /// The calibration file version this build writes and reads.
    pub const VERSION: u32 = 1;

    /// A first calibration for the SSL colours under even light: the ball's
    /// orange, the team blue and yellow, the marker pink and green, drawn as
    /// generous boxes. A person refines it with `wingers calibrate`.
    pub fn ssl_default() -> ColourCalibration {
        let label = |name: &str, rgb: [u8; 3]| ColourLabel { name: name.into(), display_rgb: rgb, background: false };
        let ground = |name: &str, rgb: [u8; 3]| ColourLabel { name: name.into(), display_rgb: rgb, background: true };
        let region =
            |name: &str, sat: [u8; 2], hue: [u8; 2], value: [u8; 2]| HsvRegion { label: name.into(), sat, hue, value };
        ColourCalibration {
            version: Self::VERSION,
            labels: vec![
                label("orange", [255, 128, 0]),
                label("blue", [0, 80, 255]),
                label("yellow", [255, 230, 0]),
                label("pink", [255, 60, 170]),
                label("green", [60, 230, 60]),
                ground("field_green", [40, 110, 50]),
                ground("white", [235, 235, 235]),
                ground("black", [20, 20, 20]),
            ],
            regions: vec![
                region("orange", [9, 15], [1, 6], [38, 63]),
                region("yellow", [9, 15], [8, 11], [38, 63]),
                region("green", [9, 15], [19, 25], [40, 63]),
                region("blue", [9, 15], [37, 43], [30, 63]),
                region("pink", [8, 15], [55, 60], [38, 63]),
            ],
            cells: Vec::new(),
        }
    }

    /// The HSV table it describes.
    pub fn table(&self) -> Result<HsvTable, String> {
        if self.version != Self::VERSION {
            return Err(format!(
                "calibration version {} is not {} (the one this wingers reads)",
                self.version,
                Self::VERSION
            ));
        }
        if self.labels.len() > 255 {
            return Err(format!("{} labels, at most 255 fit", self.labels.len()));
        }
        let mut t = HsvTable::new(self.labels.clone());
        for (i, region) in self.regions.iter().enumerate() {
            t.paint(region).map_err(|e| format!("regions[{i}]: {e}"))?;
        }
        for (i, (cell, name)) in self.cells.iter().enumerate() {
            if usize::from(cell.hue) >= HUE_BINS
                || usize::from(cell.sat) >= SAT_SLICES
                || usize::from(cell.value) >= VALUE_BINS
            {
                return Err(format!("cells[{i}]: {cell:?} is outside the table"));
            }
            let id = if name.is_empty() {
                NO_LABEL
            } else {
                t.label_id(name)
                    .ok_or_else(|| format!("cells[{i}] names label {name:?}, which is not in the label list"))?
            };
            t.set(*cell, id);
        }
        Ok(t)
    }
}
