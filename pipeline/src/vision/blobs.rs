//! Blobs: connected regions of one colour, found two ways on the same frame.
//!
//! - [`lut_blobs`]: the plain CMVision way — every pixel labelled through the
//!   RGB lookup table, runs of equal labels joined across rows. Fast, and
//!   blind to a colour that the light has pushed out of its drawn region.
//! - [`adaptive_blobs`]: the seed's optimistically expanding blobs — seeds
//!   from the lookup table, then a flood fill in which a neighbouring pixel
//!   joins if it is saturated enough and either has the blob's first label in
//!   the table or lies within set limits of the blob's running average hue
//!   and value. The averages follow the blob as it grows, so a blob crossing
//!   a shadow keeps growing into its darker part; its final label comes from
//!   its average colour through the calibration table, or the nearest-region
//!   table where nobody drew.

use super::colour::{HsvCell, HsvTable, LabelId, NO_LABEL, NearestRegionTable, RgbLut, rgb_to_hsv};

/// What is known of a blob while and after it grows.
#[derive(Debug, Clone, PartialEq)]
pub struct BlobStats {
    /// Its label.
    pub label: LabelId,
    /// Pixel count.
    pub area_px: u32,
    /// Sum of pixel x (for the centroid).
    pub sum_x: f64,
    /// Sum of pixel y.
    pub sum_y: f64,
    /// Inclusive bounding box: left, top, right, bottom.
    pub bbox_px: [u32; 4],
}

impl BlobStats {
    fn new(label: LabelId, x: u32, y: u32) -> BlobStats {
        BlobStats { label, area_px: 0, sum_x: 0.0, sum_y: 0.0, bbox_px: [x, y, x, y] }
    }

    fn add(&mut self, x: u32, y: u32) {
        self.area_px += 1;
        // Pixel centres, so a one-pixel blob at (0, 0) has its centroid at (0.5, 0.5).
        self.sum_x += f64::from(x) + 0.5;
        self.sum_y += f64::from(y) + 0.5;
        self.bbox_px = [self.bbox_px[0].min(x), self.bbox_px[1].min(y), self.bbox_px[2].max(x), self.bbox_px[3].max(y)];
    }

    /// Sub-pixel centroid.
    pub fn centroid_px(&self) -> (f64, f64) {
        let n = f64::from(self.area_px.max(1));
        (self.sum_x / n, self.sum_y / n)
    }

    /// Area over bounding-box area, in (0, 1].
    pub fn fill(&self) -> f64 {
        let w = f64::from(self.bbox_px[2] - self.bbox_px[0] + 1);
        let h = f64::from(self.bbox_px[3] - self.bbox_px[1] + 1);
        f64::from(self.area_px) / (w * h)
    }
}

fn sort_blobs(blobs: &mut [BlobStats]) {
    // By label, then area (largest first), then position, so the order never depends on scan details.
    blobs.sort_by(|a, b| {
        a.label
            .cmp(&b.label)
            .then(b.area_px.cmp(&a.area_px))
            .then(a.bbox_px[1].cmp(&b.bbox_px[1]))
            .then(a.bbox_px[0].cmp(&b.bbox_px[0]))
    });
}

/// CMVision-style blobs of an RGB frame (`width_px` × rows, 3 bytes a pixel):
/// lookup-table labels, runs, 4-connected components. Blobs under `min_area_px` are dropped.
pub fn lut_blobs(rgb: &[u8], width_px: usize, lut: &RgbLut, min_area_px: u32) -> Vec<BlobStats> {
    if width_px == 0 {
        return Vec::new();
    }
    let height = rgb.len() / (3 * width_px);
    // Runs: (label, row, x0, x1 exclusive), and the union-find parent of each.
    let mut runs: Vec<(LabelId, u32, u32, u32)> = Vec::new();
    let mut row_start: Vec<usize> = Vec::with_capacity(height + 1);
    for y in 0..height {
        row_start.push(runs.len());
        let row = &rgb[y * width_px * 3..(y + 1) * width_px * 3];
        let mut x = 0;
        while x < width_px {
            let l = lut.get(row[x * 3], row[x * 3 + 1], row[x * 3 + 2]);
            let start = x;
            x += 1;
            while x < width_px && lut.get(row[x * 3], row[x * 3 + 1], row[x * 3 + 2]) == l {
                x += 1;
            }
            if l != NO_LABEL {
                runs.push((l, y as u32, start as u32, x as u32));
            }
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for y in 1..height {
        let (prev, cur) = (row_start[y - 1]..row_start[y], row_start[y]..row_start[y + 1]);
        let mut p = prev.start;
        for c in cur {
            let (l, _, x0, x1) = runs[c];
            while p < prev.end && runs[p].3 <= x0 {
                p += 1;
            }
            let mut q = p;
            while q < prev.end && runs[q].2 < x1 {
                if runs[q].0 == l {
                    let (a, b) = (find(&mut parent, q), find(&mut parent, c));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                }
                q += 1;
            }
        }
    }
    let mut stats: Vec<Option<BlobStats>> = vec![None; runs.len()];
    for (i, &(l, y, x0, x1)) in runs.iter().enumerate() {
        let root = find(&mut parent, i);
        let s = stats[root].get_or_insert_with(|| BlobStats::new(l, x0, y));
        for x in x0..x1 {
            s.add(x, y);
        }
    }
    let mut blobs: Vec<BlobStats> = stats.into_iter().flatten().filter(|b| b.area_px >= min_area_px).collect();
    sort_blobs(&mut blobs);
    blobs
}

/// Limits of the optimistic expansion.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct GrowLimits {
    /// Least saturation (0–1) a pixel needs to join any blob.
    pub min_saturation: f64,
    /// Largest hue difference from the blob's running average, degrees.
    pub max_hue_diff_deg: f64,
    /// Largest value difference from the blob's running average (0–1).
    pub max_value_diff: f64,
    /// Blobs smaller than this are dropped.
    pub min_area_px: u32,
    /// A blob growing past this has run into the background (a seed on the
    /// carpet); it stops there and is dropped, its pixels kept from reuse.
    pub max_area_px: u32,
}

impl Default for GrowLimits {
    fn default() -> Self {
        GrowLimits {
            min_saturation: 0.35,
            max_hue_diff_deg: 14.0,
            max_value_diff: 0.22,
            min_area_px: 4,
            max_area_px: 5000,
        }
    }
}

/// Bit `b` alone, for `b` in 0..64: the seed scan masks with a table rather than shifting by the blue
/// bits, since a variable shift costs x86 three micro-operations.
const BLUE_BIT: [u64; 64] = {
    let mut m = [0u64; 64];
    let mut b = 0;
    while b < 64 {
        m[b] = 1 << b;
        b += 1;
    }
    m
};

/// How many rows ahead of the seed scan its pixels are fetched into the cache: the next scanned row
/// but one. A frame of a camera is in memory, not in cache, and the scan reads every other row, so
/// each scanned row starts on a new 4 KiB page, where the hardware prefetcher has to learn the
/// stream again; fetching ahead by hand took the scan of a 640×480 frame from 0.19 ms to 0.15 ms.
const PREFETCH_ROWS_AHEAD: usize = 4;

/// Asks the cache for the line at `p`: a hint, with no effect on any result.
#[allow(unsafe_code)]
#[inline(always)]
fn prefetch(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `prefetcht0` never faults and reads nothing the program sees, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Per-pixel colour facts, looked up at 6 bits per channel.
pub struct HsvLut {
    /// (label, hue byte 0–255 for 0–360°, saturation byte, value byte) per 6-bit RGB cell.
    table: Vec<[u8; 4]>,
    /// cos and sin of each hue byte, for circular means.
    hue_vec: [[f32; 2]; 256],
    /// One bit per 6-bit RGB cell: whether its label may start a blob (a
    /// label that is not background). Word `r << 6 | g` holds the 64 blue
    /// cells, so the seed scan over every pixel reads 32 KiB, which stays in
    /// the L1 cache, instead of a byte table eight times the size.
    seeds: Box<[u64; 4096]>,
    /// Per label id: whether it is a background colour.
    background: [bool; 256],
}

impl HsvLut {
    /// Builds the table from the calibration, at the lookup table's 6 bits a channel.
    pub fn build(table: &HsvTable) -> HsvLut {
        let labels_table = table;
        let mut table = vec![[0u8; 4]; 1 << 18];
        for r in 0..64usize {
            for g in 0..64usize {
                for b in 0..64usize {
                    let c = |q: usize| ((q << 2) + 2) as u8;
                    let (h, s, v) = rgb_to_hsv(c(r), c(g), c(b));
                    table[(r << 12) | (g << 6) | b] = [
                        labels_table.classify(c(r), c(g), c(b)),
                        (h / 360.0 * 256.0).min(255.0) as u8,
                        (s * 255.0) as u8,
                        (v * 255.0) as u8,
                    ];
                }
            }
        }
        let lut_table = table;
        let hue_vec = std::array::from_fn(|k| {
            let a = k as f64 / 256.0 * std::f64::consts::TAU;
            let (s, c) = libm::sincos(a);
            [c as f32, s as f32]
        });
        let background: [bool; 256] = std::array::from_fn(|i| labels_table.is_background(i as LabelId));
        let mut seeds = Box::new([0u64; 4096]);
        for (i, e) in lut_table.iter().enumerate() {
            if e[0] != NO_LABEL && !background[usize::from(e[0])] {
                seeds[i >> 6] |= 1 << (i & 63);
            }
        }
        HsvLut { table: lut_table, hue_vec, seeds, background }
    }

    /// Not zero if a pixel's label may start a blob.
    #[inline(always)]
    fn seed_bit(&self, px: &[u8]) -> u64 {
        let word = self.seeds[(usize::from(px[0] >> 2) << 6) | usize::from(px[1] >> 2)];
        word & BLUE_BIT[usize::from(px[2] >> 2)]
    }

    /// The first of the pixels `from`, `from + 2`, … before `end` whose label may start a blob, or
    /// `end`. Four pixels a step with one branch: nearly every pixel of a frame is carpet. Each step
    /// also asks for the bytes `ahead` further on to be fetched.
    #[inline(never)]
    fn next_seed(&self, rgb: &[u8], from: usize, end: usize, ahead: usize) -> usize {
        let mut i = from;
        while i + 7 < end {
            prefetch(rgb.as_ptr().wrapping_add(3 * i + ahead));
            let p = &rgb[3 * i..3 * i + 21];
            let any = self.seed_bit(&p[0..3])
                | self.seed_bit(&p[6..9])
                | self.seed_bit(&p[12..15])
                | self.seed_bit(&p[18..21]);
            if any != 0 {
                break;
            }
            i += 8;
        }
        while i < end {
            if self.seed_bit(&rgb[3 * i..3 * i + 3]) != 0 {
                return i;
            }
            i += 2;
        }
        end
    }

    #[inline]
    fn get(&self, px: &[u8]) -> [u8; 4] {
        self.table[(usize::from(px[0] >> 2) << 12) | (usize::from(px[1] >> 2) << 6) | usize::from(px[2] >> 2)]
    }
}

/// The growth limits in the units of the per-pixel table, and the test of closeness to a blob's
/// running average that both finders grow by.
struct Closeness {
    min_sat: u8,
    max_dv: i32,
    /// Hue closeness as a dot product with the running mean vector, squared, so no angle is ever taken.
    cos_max2: f32,
}

impl Closeness {
    fn of(limits: &GrowLimits) -> Closeness {
        let cos_max = libm::cos(limits.max_hue_diff_deg.to_radians()) as f32;
        Closeness {
            min_sat: (limits.min_saturation * 255.0) as u8,
            max_dv: (limits.max_value_diff * 255.0) as i32,
            cos_max2: cos_max * cos_max,
        }
    }

    /// Whether pixel facts `q` lie within the limits of a blob's running average `mean`.
    #[inline(always)]
    fn near(&self, lut: &HsvLut, q: [u8; 4], mean: &Mean) -> bool {
        let [qc, qs] = lut.hue_vec[usize::from(q[1])];
        let along = qc * mean.hue_sum.0 + qs * mean.hue_sum.1;
        along > 0.0 && along * along >= self.cos_max2 * mean.len2 && (i32::from(q[3]) - mean.value).abs() <= self.max_dv
    }
}

/// A growing blob's colour sums: hue as a vector, saturation and value as numbers (both finders).
#[derive(Debug, Clone, Copy, Default)]
struct RunningColour {
    hue_x: f32,
    hue_y: f32,
    value_sum: f32,
    sat_sum: f32,
}

/// What a neighbour is tested against: the hue vector sum, its squared length, the average value.
struct Mean {
    hue_sum: (f32, f32),
    len2: f32,
    value: i32,
}

impl RunningColour {
    fn add(&mut self, lut: &HsvLut, px: [u8; 4]) {
        let [c, s] = lut.hue_vec[usize::from(px[1])];
        self.hue_x += c;
        self.hue_y += s;
        self.value_sum += f32::from(px[3]);
        self.sat_sum += f32::from(px[2]);
    }

    /// The running average over `count` pixels, for the closeness test.
    fn mean(&self, count: u32) -> Mean {
        Mean {
            hue_sum: (self.hue_x, self.hue_y),
            len2: self.hue_x * self.hue_x + self.hue_y * self.hue_y,
            value: (self.value_sum / count as f32) as i32,
        }
    }

    /// Average hue in degrees, saturation and value (0–1) over `count` pixels.
    fn hsv(&self, count: u32) -> (f64, f64, f64) {
        let n = count as f32;
        let hue_deg = f64::from((libm::atan2f(self.hue_y, self.hue_x).to_degrees()).rem_euclid(360.0));
        (hue_deg, f64::from(self.sat_sum / n) / 255.0, f64::from(self.value_sum / n) / 255.0)
    }
}

/// The seed's optimistically expanding blobs of an RGB frame (see the module text).
pub fn adaptive_blobs(
    rgb: &[u8],
    width_px: usize,
    hsv_lut: &HsvLut,
    table: &HsvTable,
    nearest: &NearestRegionTable,
    limits: &GrowLimits,
) -> Vec<BlobStats> {
    if width_px == 0 {
        return Vec::new();
    }
    let height = rgb.len() / (3 * width_px);
    let n = width_px * height;
    // One bit a pixel: 38 KiB for 640×480, cleared per frame in a microsecond.
    let mut taken = vec![0u64; n.div_ceil(64)];
    let is_taken = |taken: &[u64], i: usize| (taken[i >> 6] >> (i & 63)) & 1 != 0;
    let take = |taken: &mut [u64], i: usize| taken[i >> 6] |= 1 << (i & 63);
    let mut stack: Vec<u32> = Vec::new();
    let mut blobs = Vec::new();
    let closeness = Closeness::of(limits);
    let min_sat = closeness.min_sat;
    // Seeds are looked for at every other pixel of every other row: any 2×2 square holds one such
    // pixel, so every blob with a seed square of two by two pixels is still found, and the scan,
    // which is most of the time of a frame, reads a quarter of it. Its test comes first and is the cheapest: one
    // bit of a table in L1; the taken bit and the saturation only for the few pixels that pass it.
    for row in (0..height).step_by(2) {
        let end = (row + 1) * width_px;
        let mut next = row * width_px;
        loop {
            let seed = hsv_lut.next_seed(rgb, next, end, PREFETCH_ROWS_AHEAD * width_px * 3);
            if seed >= end {
                break;
            }
            next = seed + 2;
            if is_taken(&taken, seed) {
                continue;
            }
            let first = hsv_lut.get(&rgb[seed * 3..seed * 3 + 3]);
            if first[2] < min_sat {
                continue;
            }
            let first_label = first[0];
            let (x0, y0) = ((seed % width_px) as u32, (seed / width_px) as u32);
            let mut blob = BlobStats::new(first_label, x0, y0);
            let mut colour = RunningColour::default();
            take(&mut taken, seed);
            stack.clear();
            stack.push(seed as u32);
            while let Some(i) = stack.pop() {
                if blob.area_px >= limits.max_area_px {
                    // Leave the rest taken (so nothing refloods it) and give the blob up below.
                    stack.clear();
                    break;
                }
                let i = i as usize;
                let px = hsv_lut.get(&rgb[i * 3..i * 3 + 3]);
                let (x, y) = ((i % width_px) as u32, (i / width_px) as u32);
                blob.add(x, y);
                colour.add(hsv_lut, px);
                let mean = colour.mean(blob.area_px);
                let try_join = |j: usize, taken: &mut [u64], stack: &mut Vec<u32>| {
                    if is_taken(taken, j) {
                        return;
                    }
                    let q = hsv_lut.get(&rgb[j * 3..j * 3 + 3]);
                    if q[2] < min_sat || hsv_lut.background[usize::from(q[0])] {
                        return;
                    }
                    if q[0] == first_label || closeness.near(hsv_lut, q, &mean) {
                        take(taken, j);
                        stack.push(j as u32);
                    }
                };
                if x > 0 {
                    try_join(i - 1, &mut taken, &mut stack);
                }
                if (x as usize) + 1 < width_px {
                    try_join(i + 1, &mut taken, &mut stack);
                }
                if y > 0 {
                    try_join(i - width_px, &mut taken, &mut stack);
                }
                if (y as usize) + 1 < height {
                    try_join(i + width_px, &mut taken, &mut stack);
                }
            }
            if blob.area_px < limits.min_area_px || blob.area_px >= limits.max_area_px {
                continue;
            }
            // The blob's label from its average colour; the nearest region where nobody drew.
            let (hue_deg, saturation, value) = colour.hsv(blob.area_px);
            let cell = HsvCell::of(hue_deg, saturation, value);
            let drawn = table.get(cell);
            let label = if drawn != NO_LABEL { drawn } else { nearest.get(cell) };
            // Background colours never start a blob, so an average that lands on one (a blob half in
            // shadow, a cell the field shares) keeps the label the blob started from.
            blob.label = if label == NO_LABEL || hsv_lut.background[usize::from(label)] { first_label } else { label };
            blobs.push(blob);
        }
    }
    sort_blobs(&mut blobs);
    blobs
}

/// A blob grown in a ring, with its average colour.
#[derive(Debug, Clone, PartialEq)]
pub struct RingBlob {
    /// Its pixels; the label is left for the caller to choose.
    pub stats: BlobStats,
    /// Average hue in degrees, saturation and value (0–1).
    pub hsv: (f64, f64, f64),
}

/// Blobs grown inside the ring `inner_px..outer_px` around `centre_px`, from any saturated pixel and
/// joined by closeness to the running average alone, whatever the table says of the pixels.
///
/// This is the second look at a robot top whose team dot was found but whose markers were not: in
/// deep shadow a green marker takes the colour of lit carpet, so the table calls it background and
/// the main finder neither seeds it nor grows through it. On the top, though, the markers are the
/// only saturated colour, and the ring keeps the growth off the carpet around the robot.
pub fn ring_blobs(
    rgb: &[u8],
    width_px: usize,
    hsv_lut: &HsvLut,
    centre_px: (f64, f64),
    inner_px: f64,
    outer_px: f64,
    limits: &GrowLimits,
) -> Vec<RingBlob> {
    let ring_ok = outer_px > inner_px && centre_px.0.is_finite() && centre_px.1.is_finite();
    if width_px == 0 || !ring_ok {
        return Vec::new();
    }
    let height = rgb.len() / (3 * width_px);
    let x0 = (centre_px.0 - outer_px).floor().max(0.0) as usize;
    let y0 = (centre_px.1 - outer_px).floor().max(0.0) as usize;
    let x1 = ((centre_px.0 + outer_px).ceil().max(0.0) as usize).min(width_px);
    let y1 = ((centre_px.1 + outer_px).ceil().max(0.0) as usize).min(height);
    if x0 >= x1 || y0 >= y1 {
        return Vec::new();
    }
    let bw = x1 - x0;
    // Squared distances: the ring test runs for every pixel of its box.
    let (inner2, outer2) = (inner_px * inner_px, outer_px * outer_px);
    let in_ring = |x: usize, y: usize| {
        let (dx, dy) = (x as f64 + 0.5 - centre_px.0, y as f64 + 0.5 - centre_px.1);
        let d2 = dx * dx + dy * dy;
        d2 >= inner2 && d2 <= outer2
    };
    let closeness = Closeness::of(limits);
    let min_sat = closeness.min_sat;
    let mut taken = vec![false; bw * (y1 - y0)];
    let mut stack: Vec<(usize, usize)> = Vec::new();
    let mut out = Vec::new();
    for sy in y0..y1 {
        for sx in x0..x1 {
            let k = (sy - y0) * bw + (sx - x0);
            if taken[k] || !in_ring(sx, sy) {
                continue;
            }
            let i = sy * width_px + sx;
            if hsv_lut.get(&rgb[i * 3..i * 3 + 3])[2] < min_sat {
                continue;
            }
            taken[k] = true;
            let mut blob = BlobStats::new(NO_LABEL, sx as u32, sy as u32);
            let mut colour = RunningColour::default();
            stack.clear();
            stack.push((sx, sy));
            while let Some((x, y)) = stack.pop() {
                let px = hsv_lut.get(&rgb[(y * width_px + x) * 3..(y * width_px + x) * 3 + 3]);
                blob.add(x as u32, y as u32);
                colour.add(hsv_lut, px);
                let mean = colour.mean(blob.area_px);
                let neighbours = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
                for (nx, ny) in neighbours {
                    if nx < x0 || nx >= x1 || ny < y0 || ny >= y1 {
                        continue;
                    }
                    let nk = (ny - y0) * bw + (nx - x0);
                    if taken[nk] || !in_ring(nx, ny) {
                        continue;
                    }
                    let j = ny * width_px + nx;
                    let q = hsv_lut.get(&rgb[j * 3..j * 3 + 3]);
                    if q[2] < min_sat {
                        continue;
                    }
                    if closeness.near(hsv_lut, q, &mean) {
                        taken[nk] = true;
                        stack.push((nx, ny));
                    }
                }
            }
            if blob.area_px < limits.min_area_px {
                continue;
            }
            out.push(RingBlob { hsv: colour.hsv(blob.area_px), stats: blob });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::ColourCalibration;

    struct Tables {
        table: HsvTable,
        lut: RgbLut,
        nearest: NearestRegionTable,
        hsv: HsvLut,
    }

    fn tables() -> Tables {
        let table = ColourCalibration::ssl_default().table().unwrap();
        let lut = RgbLut::build(&table);
        let nearest = NearestRegionTable::build(&table);
        let hsv = HsvLut::build(&table);
        Tables { table, lut, nearest, hsv }
    }

    /// A carpet-green image with rectangles painted in.
    fn image(w: usize, h: usize, rects: &[([usize; 4], [u8; 3])]) -> Vec<u8> {
        let mut px = vec![0u8; w * h * 3];
        for p in px.chunks_exact_mut(3) {
            p.copy_from_slice(&[38, 112, 48]);
        }
        for ([x0, y0, x1, y1], c) in rects {
            for y in *y0..*y1 {
                for x in *x0..*x1 {
                    px[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(c);
                }
            }
        }
        px
    }

    #[test]
    fn lut_blobs_join_across_rows_and_keep_apart_what_is_apart() {
        let t = tables();
        let orange = [255, 115, 15];
        // An L shape (two touching rectangles) and a separate square.
        let px = image(40, 30, &[([2, 2, 12, 5], orange), ([2, 5, 5, 15], orange), ([20, 20, 26, 26], orange)]);
        let blobs = lut_blobs(&px, 40, &t.lut, 1);
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        assert_eq!(blobs[0].area_px, 10 * 3 + 3 * 10);
        assert_eq!(blobs[0].bbox_px, [2, 2, 11, 14]);
        assert_eq!(blobs[1].area_px, 36);
        let (cx, cy) = blobs[1].centroid_px();
        assert!((cx - 23.0).abs() < 1e-9 && (cy - 23.0).abs() < 1e-9);
        assert!((blobs[1].fill() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn adaptive_blobs_grow_into_the_shadow_the_table_misses() {
        let t = tables();
        // A ball-orange patch under a soft shadow edge: the light falls from full
        // to 45 % across its 30 columns, past the darkest value that was drawn.
        let (w, h) = (40, 20);
        let mut px = image(w, h, &[]);
        for y in 5..15 {
            for x in 5..35 {
                let light = 1.0 - 0.55 * (x - 5) as f64 / 29.0;
                let c = [255.0 * light, 115.0 * light, 15.0 * light].map(|v| v as u8);
                px[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
            }
        }
        let orange = t.table.label_id("orange").unwrap();
        let plain: u32 =
            lut_blobs(&px, w, &t.lut, 1).iter().filter(|b| b.label == orange).map(|b| b.area_px).max().unwrap();
        assert!(plain < 250, "the table sees the lit part only: {plain} of 300 pixels");
        let limits = GrowLimits { max_value_diff: 0.35, ..GrowLimits::default() };
        let grown = adaptive_blobs(&px, w, &t.hsv, &t.table, &t.nearest, &limits);
        let ball: Vec<&BlobStats> = grown.iter().filter(|b| b.label == orange).collect();
        assert_eq!(ball.len(), 1, "{grown:?}");
        assert_eq!(ball[0].area_px, 300, "the running average carries the blob into the shadow");
        assert_eq!(ball[0].bbox_px, [5, 5, 34, 14]);
    }

    #[test]
    fn ring_blobs_find_a_marker_the_table_does_not_seed_and_stay_off_the_carpet() {
        let t = tables();
        // A black robot top (a 30-pixel square) on carpet, a deep-shadow green marker on it (the
        // colour of lit carpet, which no drawn region holds), and carpet just outside the ring.
        let (w, h) = (60, 60);
        let top = [22, 22, 24];
        let dark_green = [35, 112, 37];
        let px = image(w, h, &[([15, 15, 45, 45], top), ([36, 28, 40, 32], dark_green)]);
        let adaptive = adaptive_blobs(&px, w, &t.hsv, &t.table, &t.nearest, &GrowLimits::default());
        assert!(adaptive.is_empty(), "the table seeds nothing here: {adaptive:?}");
        let found = ring_blobs(&px, w, &t.hsv, (30.0, 30.0), 4.0, 13.0, &GrowLimits::default());
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].stats.area_px, 16);
        assert_eq!(found[0].stats.centroid_px(), (38.0, 30.0));
        let (hue, _, value) = found[0].hsv;
        assert!((hue - 121.6).abs() < 3.0 && (value - 0.44).abs() < 0.02, "{:?}", found[0].hsv);
        // A ring reaching past the top takes in carpet too: the ring is what keeps it off.
        let wide = ring_blobs(&px, w, &t.hsv, (30.0, 30.0), 4.0, 25.0, &GrowLimits::default());
        assert!(wide.iter().any(|b| b.stats.area_px > 100), "{wide:?}");
        assert!(ring_blobs(&px, w, &t.hsv, (f64::NAN, 30.0), 4.0, 13.0, &GrowLimits::default()).is_empty());
    }

    #[test]
    fn empty_and_odd_frames_give_no_blobs_not_panics() {
        let t = tables();
        assert!(lut_blobs(&[], 0, &t.lut, 1).is_empty());
        assert!(lut_blobs(&[1, 2], 5, &t.lut, 1).is_empty());
        assert!(adaptive_blobs(&[], 0, &t.hsv, &t.table, &t.nearest, &GrowLimits::default()).is_empty());
    }
}
