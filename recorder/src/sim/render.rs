//! Rendered cameras: real RGB frames of the field as an overhead camera
//! sees it through its lens, under changing light.
//!
//! Per camera, the ground point of every pixel is computed once (the lens
//! does not move), and with it a lit-independent picture of the static
//! field: textured carpet, white lines, goals, walls. Per frame, robots and
//! the ball are painted where the camera sees their tops (a point at height
//! h on a pixel's ray lies a fraction (z_cam − h)/z_cam of the way from the
//! camera to the ground point), the lighting scenario scales the colours
//! through a coarse gain grid, and sensor noise is added.

use super::geom::V2;
use super::preset::Preset;
use pipeline::{CameraFrame, CameraModel, PatternLayout, PixelFormat, SeededRng, SimTruth, Team, TimeNs};

/// The named lighting scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LightScenario {
    /// Even light.
    Uniform,
    /// Brighter at one end of the field than the other.
    Gradient,
    /// Soft shadows moving across the field.
    Shadows,
    /// One of the lights switched off for a while, then on again.
    LightsOff,
    /// Everything at half brightness.
    Dim,
    /// Colour temperature drifting warm and back.
    Warm,
}

impl LightScenario {
    /// Every scenario, for evaluations.
    pub const ALL: [LightScenario; 6] = [
        LightScenario::Uniform,
        LightScenario::Gradient,
        LightScenario::Shadows,
        LightScenario::LightsOff,
        LightScenario::Dim,
        LightScenario::Warm,
    ];

    /// The scenario's name.
    pub fn name(self) -> &'static str {
        match self {
            LightScenario::Uniform => "uniform",
            LightScenario::Gradient => "gradient",
            LightScenario::Shadows => "shadows",
            LightScenario::LightsOff => "lights-off",
            LightScenario::Dim => "dim",
            LightScenario::Warm => "warm",
        }
    }
}

impl std::str::FromStr for LightScenario {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        LightScenario::ALL.into_iter().find(|l| l.name() == s).ok_or_else(|| {
            let names: Vec<&str> = LightScenario::ALL.iter().map(|l| l.name()).collect();
            format!("{s:?} is not a lighting scenario: {}", names.join(", "))
        })
    }
}

/// Colours (sRGB, 0–255 albedo under the reference light).
mod colour {
    pub const CARPET: [f32; 3] = [38.0, 112.0, 48.0];
    pub const LINE: [f32; 3] = [225.0, 228.0, 225.0];
    pub const OUTSIDE: [f32; 3] = [70.0, 72.0, 75.0];
    pub const WALL: [f32; 3] = [30.0, 30.0, 34.0];
    pub const GOAL_BLUE_SIDE: [f32; 3] = [200.0, 200.0, 205.0];
    pub const TOP: [f32; 3] = [22.0, 22.0, 24.0];
    pub const SIDE: [f32; 3] = [45.0, 45.0, 50.0];
    pub const BLUE: [f32; 3] = [25.0, 70.0, 230.0];
    pub const YELLOW: [f32; 3] = [245.0, 225.0, 25.0];
    pub const PINK: [f32; 3] = [245.0, 70.0, 170.0];
    pub const GREEN: [f32; 3] = [70.0, 225.0, 75.0];
    pub const BALL: [f32; 3] = [255.0, 115.0, 15.0];
}

/// Grid step of the lighting gains, pixels.
const GAIN_STEP: usize = 16;

struct CameraRender {
    model: CameraModel,
    /// Ground point (x, y) of each pixel, row-major.
    ground: Vec<[f32; 2]>,
    /// The static field under reference light.
    background: Vec<[u8; 3]>,
}

/// Renders every camera of a preset.
pub struct Renderer {
    cameras: Vec<CameraRender>,
    scenario: LightScenario,
    pattern: PatternLayout,
    robot_radius_mm: f64,
    robot_front_mm: f64,
    robot_height_mm: f64,
    ball_radius_mm: f64,
    field_half_length_mm: f64,
    field_half_width_mm: f64,
    noise_sigma: f32,
    seed: u64,
}

impl Renderer {
    /// Prepares the static pictures of every camera.
    pub fn new(preset: &Preset, cameras: &[CameraModel], scenario: LightScenario, seed: u64) -> Renderer {
        let cameras = cameras.iter().map(|m| prepare(preset, m)).collect();
        Renderer {
            cameras,
            scenario,
            pattern: preset.pattern.clone(),
            robot_radius_mm: preset.robot.radius_mm,
            robot_front_mm: preset.robot.front_mm,
            robot_height_mm: preset.robot.height_mm,
            ball_radius_mm: preset.ball.radius_mm,
            field_half_length_mm: preset.field.half_length_mm(),
            field_half_width_mm: preset.field.half_width_mm(),
            noise_sigma: 2.5,
            seed,
        }
    }

    /// The lighting scenario.
    pub fn scenario(&self) -> LightScenario {
        self.scenario
    }

    /// Light gain (r, g, b multipliers) at field point `p` at time `t_s`.
    fn gain(&self, p: V2, t_s: f64) -> [f32; 3] {
        let (hl, hw) = (self.field_half_length_mm, self.field_half_width_mm);
        let g = match self.scenario {
            LightScenario::Uniform => 1.0,
            LightScenario::Dim => 0.5,
            LightScenario::Gradient => 0.6 + 0.5 * ((p.x / hl + 1.0) / 2.0).clamp(0.0, 1.0),
            LightScenario::Shadows => {
                // Two soft shadows, the size of a person, crossing the field.
                let mut g = 1.0;
                for (k, speed) in [(0.0, 450.0), (1.7, -320.0)] {
                    // Each walks the length of the field and comes round again.
                    let travelled = (f64::abs(speed) * t_s + k * 1000.0).rem_euclid(2.0 * hl);
                    let cx = if speed > 0.0 { -hl + travelled } else { hl - travelled };
                    let cy = hw * 0.5 * libm::sin(0.3 * t_s + k);
                    let d2 = (p.x - cx).powi(2) + (p.y - cy).powi(2);
                    g -= 0.45 * libm::exp(-d2 / (2.0 * 450.0 * 450.0));
                }
                g
            }
            LightScenario::LightsOff => {
                // The light over the negative-x, positive-y quarter goes off from 2 s to 6 s
                // of every 10, fading over half a second.
                let phase = t_s.rem_euclid(10.0);
                let off = ((phase - 2.0) / 0.5).clamp(0.0, 1.0) * ((6.0 - phase) / 0.5).clamp(0.0, 1.0);
                let reach = 1.0 / (1.0 + libm::exp(-((-p.x).min(p.y) / 400.0)));
                1.0 - 0.55 * off * reach
            }
            LightScenario::Warm => 1.0,
        };
        let g = g as f32;
        if self.scenario == LightScenario::Warm {
            let s = (0.5 - 0.5 * libm::cos(t_s * std::f64::consts::TAU / 20.0)) as f32;
            [g * (1.0 + 0.18 * s), g * (1.0 + 0.02 * s), g * (1.0 - 0.30 * s)]
        } else {
            [g, g, g]
        }
    }

    /// The frame camera `index` captures at `capture_ns` of the world in `truth`.
    pub fn render(&self, index: usize, frame_seq: u32, capture_ns: TimeNs, truth: &SimTruth) -> CameraFrame {
        let cam = &self.cameras[index];
        let (w, h) = (cam.model.width_px as usize, cam.model.height_px as usize);

        // Light: gains on a coarse grid over the image.
        let t_s = capture_ns.as_secs_f64();
        let gw = w.div_ceil(GAIN_STEP) + 1;
        let gh = h.div_ceil(GAIN_STEP) + 1;
        let mut grid = vec![[1.0f32; 3]; gw * gh];
        for gy in 0..gh {
            for gx in 0..gw {
                let (px, py) = ((gx * GAIN_STEP).min(w - 1), (gy * GAIN_STEP).min(h - 1));
                let g = cam.ground[py * w + px];
                grid[gy * gw + gx] = self.gain(V2::new(f64::from(g[0]), f64::from(g[1])), t_s);
            }
        }
        let gain_at = |x: usize, y: usize| -> [f32; 3] {
            let (gx, fx) = (x / GAIN_STEP, (x % GAIN_STEP) as f32 / GAIN_STEP as f32);
            let (gy, fy) = (y / GAIN_STEP, (y % GAIN_STEP) as f32 / GAIN_STEP as f32);
            let (g00, g01) = (grid[gy * gw + gx], grid[gy * gw + gx + 1]);
            let (g10, g11) = (grid[(gy + 1) * gw + gx], grid[(gy + 1) * gw + gx + 1]);
            std::array::from_fn(|c| {
                let top = g00[c] + (g01[c] - g00[c]) * fx;
                let bottom = g10[c] + (g11[c] - g10[c]) * fx;
                top + (bottom - top) * fy
            })
        };
        let mut noise =
            NoiseSource::new(self.seed ^ u64::from(frame_seq).rotate_left(24), index as u64, self.noise_sigma);

        // The static field, lit: gains interpolated down the grid once per row,
        // then stepped along each 16-pixel run.
        let mut data = vec![0u8; w * h * 3];
        let mut row_gain = vec![[0.0f32; 3]; gw];
        for y in 0..h {
            let (gy, fy) = (y / GAIN_STEP, (y % GAIN_STEP) as f32 / GAIN_STEP as f32);
            for (gx, rg) in row_gain.iter_mut().enumerate() {
                let (a, b) = (grid[gy * gw + gx], grid[(gy + 1) * gw + gx]);
                *rg = std::array::from_fn(|c| a[c] + (b[c] - a[c]) * fy);
            }
            let bg_row = &cam.background[y * w..(y + 1) * w];
            let out_row = &mut data[y * w * 3..(y + 1) * w * 3];
            for (run, (bg_run, out_run)) in bg_row.chunks(GAIN_STEP).zip(out_row.chunks_mut(GAIN_STEP * 3)).enumerate()
            {
                let (g0, g1) = (row_gain[run], row_gain[run + 1]);
                let step: [f32; 3] = std::array::from_fn(|c| (g1[c] - g0[c]) / GAIN_STEP as f32);
                let mut g = g0;
                for (bg, out) in bg_run.iter().zip(out_run.chunks_exact_mut(3)) {
                    for c in 0..3 {
                        out[c] = (f32::from(bg[c]) * g[c] + noise.next()).clamp(0.0, 255.0) as u8;
                        g[c] += step[c];
                    }
                }
            }
        }
        let mut paint = |x: usize, y: usize, colour: [f32; 3], noise: &mut NoiseSource| {
            let g = gain_at(x, y);
            let i = (y * w + x) * 3;
            for c in 0..3 {
                data[i + c] = (colour[c] * g[c] + noise.next()).clamp(0.0, 255.0) as u8;
            }
        };
        let c = cam.model.position_mm;
        let (cx, cy, cz) = (c[0] as f32, c[1] as f32, c[2] as f32);

        // The ball, smeared along its motion over a 4 ms exposure.
        let ball = |paint: &mut Painter<'_>, noise: &mut NoiseSource| {
            let b = &truth.ball;
            let ball_at = V2::new(b.x_mm, b.y_mm);
            let blur = V2::new(b.vx_mm_per_s, b.vy_mm_per_s) * 0.004;
            if let Some(bbox) = self.bbox(cam, ball_at, self.ball_radius_mm + blur.norm(), 0.0, self.ball_radius_mm) {
                let k = ((cz - self.ball_radius_mm as f32) / cz).max(0.0);
                let r2 = (self.ball_radius_mm * self.ball_radius_mm) as f32;
                let (bx, by) = (b.x_mm as f32, b.y_mm as f32);
                let (dx, dy) = (blur.x as f32, blur.y as f32);
                let len2 = dx * dx + dy * dy;
                let diameter = 2.0 * self.ball_radius_mm as f32;
                // A moving ball covers each pixel for part of the exposure only.
                let coverage = if len2 > 0.0 { (diameter / (diameter + len2.sqrt())).max(0.35) } else { 1.0 };
                for y in bbox.1..bbox.3 {
                    for x in bbox.0..bbox.2 {
                        let i = y * w + x;
                        let [gx, gy] = cam.ground[i];
                        let (px, py) = (cx + (gx - cx) * k - bx, cy + (gy - cy) * k - by);
                        // Distance to the blur segment through the ball's centre.
                        let t = if len2 > 0.0 { ((px * dx + py * dy) / len2).clamp(-0.5, 0.5) } else { 0.0 };
                        let (ex, ey) = (px - t * dx, py - t * dy);
                        let d2 = ex * ex + ey * ey;
                        if d2 <= r2 {
                            // A little shading towards the rim.
                            let shade = 1.0 - 0.35 * d2 / r2;
                            let under = cam.background[i];
                            let col = std::array::from_fn(|ch| {
                                f32::from(under[ch]) * (1.0 - coverage) + colour::BALL[ch] * shade * coverage
                            });
                            paint(x, y, col, noise);
                        }
                    }
                }
            }
        };
        // Robots' sides first, then the ball, then the tops (highest last), so
        // nothing lower is painted over something higher.
        for tops in [false, true] {
            if tops {
                ball(&mut paint, &mut noise);
            }
            for r in &truth.robots {
                let centre = V2::new(r.x_mm, r.y_mm);
                let Some(bbox) = self.bbox(cam, centre, self.robot_radius_mm, 0.0, self.robot_height_mm) else {
                    continue;
                };
                let k = ((cz - self.robot_height_mm as f32) / cz).max(0.0);
                let (cos_h, sin_h) = (libm::cos(r.heading_rad) as f32, libm::sin(r.heading_rad) as f32);
                let team = if r.team == Team::Blue { colour::BLUE } else { colour::YELLOW };
                let pink = self.pattern.pink.get(usize::from(r.robot_id)).copied().unwrap_or([false; 4]);
                let markers: Vec<([f32; 2], [f32; 3])> = self
                    .pattern
                    .markers
                    .iter()
                    .zip(pink)
                    .map(|(m, is_pink)| {
                        let a = r.heading_rad + m.angle_rad;
                        let at = [(m.distance_mm * libm::cos(a)) as f32, (m.distance_mm * libm::sin(a)) as f32];
                        (at, if is_pink { colour::PINK } else { colour::GREEN })
                    })
                    .collect();
                let radius2 = (self.robot_radius_mm * self.robot_radius_mm) as f32;
                let front = self.robot_front_mm as f32;
                let dot2 = (self.pattern.team_dot_radius_mm.powi(2)) as f32;
                let marker2 = (self.pattern.marker_radius_mm.powi(2)) as f32;
                let (rx, ry) = (r.x_mm as f32, r.y_mm as f32);
                for y in bbox.1..bbox.3 {
                    for x in bbox.0..bbox.2 {
                        let [gx, gy] = cam.ground[y * w + x];
                        // The pixel's ray at robot-top height.
                        let (tx, ty) = (cx + (gx - cx) * k - rx, cy + (gy - cy) * k - ry);
                        let forward = tx * cos_h + ty * sin_h;
                        if tops && tx * tx + ty * ty <= radius2 && forward <= front {
                            let mut col = colour::TOP;
                            if tx * tx + ty * ty <= dot2 {
                                col = team;
                            } else {
                                for (at, mc) in &markers {
                                    if (tx - at[0]).powi(2) + (ty - at[1]).powi(2) <= marker2 {
                                        col = *mc;
                                    }
                                }
                            }
                            paint(x, y, col, &mut noise);
                        } else if !tops {
                            let (bx, by) = (gx - rx, gy - ry);
                            if bx * bx + by * by <= radius2 {
                                paint(x, y, colour::SIDE, &mut noise);
                            }
                        }
                    }
                }
            }
        }
        CameraFrame {
            camera_id: cam.model.camera_id,
            frame_seq,
            capture_ns,
            width_px: cam.model.width_px,
            height_px: cam.model.height_px,
            pixel_format: PixelFormat::Rgb8,
            data: data.into(),
        }
    }

    /// The pixel box (x0, y0, x1, y1) holding a disc of `radius` at heights from `z0` to `z1`.
    fn bbox(
        &self,
        cam: &CameraRender,
        centre: V2,
        radius: f64,
        z0: f64,
        z1: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (cam.model.width_px as f64, cam.model.height_px as f64);
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for z in [z0, z1] {
            for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                let (u, v) = cam.model.project([centre.x + dx * radius, centre.y + dy * radius, z])?;
                lo = (lo.0.min(u), lo.1.min(v));
                hi = (hi.0.max(u), hi.1.max(v));
            }
        }
        // Distortion bends edges; a few pixels of margin cover it.
        let x0 = (lo.0 - 3.0).floor().max(0.0);
        let y0 = (lo.1 - 3.0).floor().max(0.0);
        let x1 = (hi.0 + 4.0).ceil().min(w);
        let y1 = (hi.1 + 4.0).ceil().min(h);
        if x0 >= x1 || y0 >= y1 {
            return None;
        }
        Some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
    }
}

fn prepare(preset: &Preset, model: &CameraModel) -> CameraRender {
    let (w, h) = (model.width_px as usize, model.height_px as usize);
    let mut ground = Vec::with_capacity(w * h);
    let mut background = Vec::with_capacity(w * h);
    let f = &preset.field;
    for y in 0..h {
        for x in 0..w {
            let g = model.unproject((x as f64 + 0.5, y as f64 + 0.5), 0.0).unwrap_or([1e6, 1e6]);
            ground.push([g[0] as f32, g[1] as f32]);
            background.push(field_colour(f, V2::new(g[0], g[1])).map(|c| c.clamp(0.0, 255.0) as u8));
        }
    }
    CameraRender { model: model.clone(), ground, background }
}

/// The colour of the carpet, lines, goals and surroundings at a ground point.
fn field_colour(f: &pipeline::FieldGeometry, p: V2) -> [f32; 3] {
    let (hl, hw) = (f.half_length_mm(), f.half_width_mm());
    let lw = f.line_width_mm.max(10.0);
    let (ax, ay) = (p.x.abs(), p.y.abs());
    // Goals: walls behind and beside the mouth.
    let in_goal_box = ax > hl && ax <= hl + f.goal_depth_mm + 20.0 && ay <= f.goal_width_mm / 2.0 + 20.0;
    if in_goal_box {
        let wall = ax > hl + f.goal_depth_mm || ay > f.goal_width_mm / 2.0;
        return if wall { colour::GOAL_BLUE_SIDE } else { texture(colour::CARPET, p) };
    }
    if ax > hl + f.boundary_mm || ay > hw + f.boundary_mm {
        return if ax > hl + f.boundary_mm + 50.0 || ay > hw + f.boundary_mm + 50.0 {
            colour::OUTSIDE
        } else {
            colour::WALL
        };
    }
    let on = |d: f64| d.abs() <= lw / 2.0;
    let inside = ax <= hl + lw / 2.0 && ay <= hw + lw / 2.0;
    let mut line = inside && (on(ax - hl) || on(ay - hw) || on(p.x));
    line |= on(p.norm() - f.centre_circle_radius_mm);
    // Defence areas: a rectangle in front of each goal.
    let depth = hl - ax;
    line |= ax <= hl && on(depth - f.defence_depth_mm) && ay <= f.defence_width_mm / 2.0 + lw / 2.0;
    line |= ax <= hl && depth <= f.defence_depth_mm + lw / 2.0 && on(ay - f.defence_width_mm / 2.0);
    if line { colour::LINE } else { texture(colour::CARPET, p) }
}

/// Carpet texture: a fixed pattern of fibre tufts, the same in every frame.
fn texture(base: [f32; 3], p: V2) -> [f32; 3] {
    let (ix, iy) = ((p.x / 6.0).floor() as i64, (p.y / 6.0).floor() as i64);
    let mut hsh = (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    hsh ^= hsh >> 29;
    hsh = hsh.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let v = ((hsh >> 40) & 0xFF) as f32 / 255.0 - 0.5;
    [base[0] * (1.0 + 0.12 * v), base[1] * (1.0 + 0.10 * v), base[2] * (1.0 + 0.12 * v)]
}

/// Writes a frame as an 8-bit RGB PNG.
pub fn write_png(frame: &CameraFrame, path: &std::path::Path) -> Result<(), crate::RecorderError> {
    let name = path.display().to_string();
    let file = std::fs::File::create(path).map_err(|e| crate::RecorderError::io(&name, "create", e))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), frame.width_px, frame.height_px);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let fail = |e: png::EncodingError| crate::RecorderError::io(&name, "write PNG", std::io::Error::other(e));
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(&frame.data).map_err(fail)?;
    writer.finish().map_err(fail)
}

/// Paints one pixel a colour, under the frame's light, with noise.
type Painter<'a> = dyn FnMut(usize, usize, [f32; 3], &mut NoiseSource) + 'a;

/// Sensor noise: one random byte per channel through a table of normal
/// quantiles, so each value costs a shift, not a logarithm.
struct NoiseSource {
    rng: SeededRng,
    bits: u64,
    left: u32,
    table: [f32; 256],
}

impl NoiseSource {
    fn new(seed: u64, stream: u64, sigma: f32) -> NoiseSource {
        // Quantiles of the standard normal at (k + 0.5) / 256, by a rational
        // approximation of the inverse error function (Winitzki).
        let table = std::array::from_fn(|k| {
            let p = (k as f64 + 0.5) / 256.0;
            let x = 2.0 * p - 1.0;
            let a = 0.147;
            let ln = libm::log(1.0 - x * x);
            let t = 2.0 / (std::f64::consts::PI * a) + ln / 2.0;
            let erfinv = x.signum() * libm::sqrt(libm::sqrt(t * t - ln / a) - t);
            (std::f64::consts::SQRT_2 * erfinv) as f32 * sigma
        });
        NoiseSource { rng: SeededRng::new(seed, 0x9E00 + stream), bits: 0, left: 0, table }
    }

    fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.bits = self.rng.next_u64();
            self.left = 8;
        }
        let b = (self.bits & 0xFF) as usize;
        self.bits >>= 8;
        self.left -= 1;
        self.table[b]
    }
}

/// Side of the black square under each calibration dot, millimetres.
pub const CALIBRATION_SQUARE_MM: f64 = 140.0;
/// Radius of each white calibration dot, millimetres.
pub const CALIBRATION_DOT_RADIUS_MM: f64 = 40.0;

/// A calibration frame: the field as `model` sees it, with black squares
/// bearing white dots at `dots_mm` (x, y and the height of the square: 0 on
/// the carpet, or the top of a box); 2×2 samples a pixel so the dot edges
/// are anti-aliased as a real lens blurs them, and sensor noise. Box sides
/// are not drawn.
pub fn render_calibration(preset: &Preset, model: &CameraModel, dots_mm: &[[f64; 3]], seed: u64) -> CameraFrame {
    let (w, h) = (model.width_px as usize, model.height_px as usize);
    let mut data = vec![0u8; w * h * 3];
    let mut noise = NoiseSource::new(seed, u64::from(model.camera_id), 2.0);
    let half = CALIBRATION_SQUARE_MM / 2.0;
    let r2 = CALIBRATION_DOT_RADIUS_MM * CALIBRATION_DOT_RADIUS_MM;
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0.0f32; 3];
            for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                let px = (x as f64 + sx, y as f64 + sy);
                let g = model.unproject(px, 0.0).unwrap_or([1e6, 1e6]);
                let mut col = field_colour(&preset.field, V2::new(g[0], g[1]));
                let mut top = f64::NEG_INFINITY;
                for d in dots_mm {
                    // The ray at the square's height; the highest square on the ray is seen.
                    let Some(p) = model.unproject(px, d[2]) else { continue };
                    let (dx, dy) = (p[0] - d[0], p[1] - d[1]);
                    if dx.abs() <= half && dy.abs() <= half && d[2] > top {
                        top = d[2];
                        col = if dx * dx + dy * dy <= r2 { [240.0, 240.0, 240.0] } else { colour::TOP };
                    }
                }
                for c in 0..3 {
                    sum[c] += col[c] / 4.0;
                }
            }
            let i = (y * w + x) * 3;
            for c in 0..3 {
                data[i + c] = (sum[c] + noise.next()).clamp(0.0, 255.0) as u8;
            }
        }
    }
    CameraFrame {
        camera_id: model.camera_id,
        frame_seq: 0,
        capture_ns: TimeNs::ZERO,
        width_px: model.width_px,
        height_px: model.height_px,
        pixel_format: PixelFormat::Rgb8,
        data: data.into(),
    }
}
