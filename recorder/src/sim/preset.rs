//! Field presets: the field, the robots, the ball and the cameras of a
//! simulated match, as TOML. Two are built in; any file of the same shape
//! can be loaded, and a mistake is reported with file, line and key.

use crate::RecorderError;
use pipeline::{FieldGeometry, PatternLayout};
use serde::{Deserialize, Serialize};

/// The robots' build and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Radius of the round body, millimetres.
    pub radius_mm: f64,
    /// Distance from the centre to the flat front with the dribbler, millimetres.
    pub front_mm: f64,
    /// Height of the top (where the markers are), millimetres.
    pub height_mm: f64,
    /// Top speed, millimetres per second.
    pub max_speed_mm_per_s: f64,
    /// Acceleration limit, millimetres per second squared.
    pub max_accel_mm_per_s2: f64,
    /// Top turn rate, radians per second.
    pub max_omega_rad_per_s: f64,
    /// Angular acceleration limit, radians per second squared.
    pub max_alpha_rad_per_s2: f64,
    /// Strongest flat kick, millimetres per second.
    pub max_kick_mm_per_s: f64,
}

impl RobotSpec {
    /// Half the width of the flat front (the chord at `front_mm`).
    pub fn front_half_width_mm(&self) -> f64 {
        (self.radius_mm * self.radius_mm - self.front_mm * self.front_mm).max(0.0).sqrt()
    }
}

/// The ball.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallSpec {
    /// Radius, millimetres (a golf ball: 21.5).
    pub radius_mm: f64,
    /// Deceleration while sliding after a kick, millimetres per second squared.
    pub slide_decel_mm_per_s2: f64,
    /// Deceleration while rolling, millimetres per second squared.
    pub roll_decel_mm_per_s2: f64,
    /// Share of normal speed kept off a wall.
    pub wall_restitution: f64,
    /// Share of normal speed kept off a robot.
    pub robot_restitution: f64,
}

/// One overhead camera (pinhole with one radial distortion coefficient).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// Camera id.
    pub camera_id: u8,
    /// Optical centre in the field frame, millimetres (z up from the carpet).
    pub position_mm: [f64; 3],
    /// Turn of the image about the vertical, degrees (0: image x along field x).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Image width.
    pub width_px: u32,
    /// Image height.
    pub height_px: u32,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Radial distortion coefficient (per normalised radius squared).
    pub kappa1: f64,
}

impl CameraMount {
    /// The camera model this mount stands for.
    pub fn model(&self) -> pipeline::CameraModel {
        pipeline::CameraModel::looking_down(
            self.camera_id,
            self.position_mm,
            self.yaw_deg.to_radians(),
            (self.width_px, self.height_px),
            self.focal_px,
            self.kappa1,
        )
    }
}

/// A complete simulated setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Preset name.
    pub name: String,
    /// Robots per team.
    pub robots_per_team: u8,
    /// Length of each half, seconds.
    pub half_duration_s: f64,
    /// The field.
    pub field: FieldGeometry,
    /// The robots.
    pub robot: RobotSpec,
    /// The ball.
    pub ball: BallSpec,
    /// The cameras.
    pub cameras: Vec<CameraMount>,
    /// Robot top patterns (the SSL-style layout unless the file gives one).
    #[serde(default = "PatternLayout::standard")]
    pub pattern: PatternLayout,
}

/// The built-in presets, by name.
pub const BUILTIN_PRESETS: [(&str, &str); 2] = [
    ("small-2005", include_str!("../../presets/small-2005.toml")),
    ("div-b", include_str!("../../presets/div-b.toml")),
];

impl Preset {
    /// Parses a preset; `source` names the file in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Preset, RecorderError> {
        let preset: Preset = toml::from_str(text)
            .map_err(|e| RecorderError::Config { path: source.to_owned(), reason: e.to_string() })?;
        preset.check(source)?;
        Ok(preset)
    }

    /// A built-in preset, or a preset file if `name` is a path to one.
    pub fn load(name: &str) -> Result<Preset, RecorderError> {
        if let Some((_, text)) = BUILTIN_PRESETS.iter().find(|(n, _)| *n == name) {
            return Preset::from_toml(text, &format!("built-in preset {name}"));
        }
        let path = std::path::Path::new(name);
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(path).map_err(|e| RecorderError::io(name, "read", e))?;
            return Preset::from_toml(&text, name);
        }
        let known: Vec<&str> = BUILTIN_PRESETS.iter().map(|(n, _)| *n).collect();
        Err(RecorderError::Config {
            path: name.to_owned(),
            reason: format!("no such preset; built in: {}, or give a .toml file", known.join(", ")),
        })
    }

    fn check(&self, source: &str) -> Result<(), RecorderError> {
        let bad = |reason: String| Err(RecorderError::Config { path: source.to_owned(), reason });
        if !(1..=16).contains(&self.robots_per_team) {
            return bad(format!(
                "robots_per_team = {}: give 1 to 16 (the patterns tell 16 ids apart)",
                self.robots_per_team
            ));
        }
        let f = &self.field;
        let r = &self.robot;
        let b = &self.ball;
        // Every number must be a number (TOML accepts nan and inf), and the sizes positive.
        for (key, v) in [
            ("field.length_mm", f.length_mm),
            ("field.width_mm", f.width_mm),
            ("field.line_width_mm", f.line_width_mm),
            ("field.boundary_mm", f.boundary_mm),
            ("field.goal_width_mm", f.goal_width_mm),
            ("field.goal_depth_mm", f.goal_depth_mm),
            ("field.centre_circle_radius_mm", f.centre_circle_radius_mm),
            ("field.defence_depth_mm", f.defence_depth_mm),
            ("field.defence_width_mm", f.defence_width_mm),
            ("field.penalty_mark_mm", f.penalty_mark_mm),
            ("robot.radius_mm", r.radius_mm),
            ("robot.front_mm", r.front_mm),
            ("robot.height_mm", r.height_mm),
            ("robot.max_speed_mm_per_s", r.max_speed_mm_per_s),
            ("robot.max_accel_mm_per_s2", r.max_accel_mm_per_s2),
            ("robot.max_omega_rad_per_s", r.max_omega_rad_per_s),
            ("robot.max_alpha_rad_per_s2", r.max_alpha_rad_per_s2),
            ("robot.max_kick_mm_per_s", r.max_kick_mm_per_s),
            ("ball.radius_mm", b.radius_mm),
            ("ball.slide_decel_mm_per_s2", b.slide_decel_mm_per_s2),
            ("ball.roll_decel_mm_per_s2", b.roll_decel_mm_per_s2),
            ("half_duration_s", self.half_duration_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{key} = {v}: must be a positive number"));
            }
        }
        for (key, v) in [("ball.wall_restitution", b.wall_restitution), ("ball.robot_restitution", b.robot_restitution)]
        {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{key} = {v}: must lie between 0 and 1"));
            }
        }
        if f.length_mm < 1000.0 || f.width_mm < 1000.0 || f.goal_width_mm < 4.0 * b.radius_mm {
            return bad(format!(
                "a {} x {} mm field with a {} mm goal is too small to play on (at least 1 m a side, a goal wider than two balls)",
                f.length_mm, f.width_mm, f.goal_width_mm
            ));
        }
        if self.cameras.is_empty() {
            return bad("no [[cameras]]: give at least one".into());
        }
        if self.robot.front_mm >= self.robot.radius_mm || self.robot.front_mm <= 0.0 {
            return bad(format!(
                "robot.front_mm = {} must lie between 0 and robot.radius_mm = {}",
                self.robot.front_mm, self.robot.radius_mm
            ));
        }
        if f.goal_depth_mm >= f.boundary_mm {
            return bad(format!(
                "field.goal_depth_mm = {} must be less than field.boundary_mm = {}",
                f.goal_depth_mm, f.boundary_mm
            ));
        }
        if self.pattern.pink.len() < usize::from(self.robots_per_team) {
            return bad(format!(
                "pattern.pink lists {} ids, fewer than robots_per_team = {}",
                self.pattern.pink.len(),
                self.robots_per_team
            ));
        }
        let mut ids: Vec<u8> = self.cameras.iter().map(|c| c.camera_id).collect();
        ids.sort_unstable();
        ids.dedup();
        if ids.len() != self.cameras.len() {
            return bad("two cameras share a camera_id".into());
        }
        for c in &self.cameras {
            if c.position_mm[2] <= self.robot.height_mm || c.width_px == 0 || c.height_px == 0 || c.focal_px <= 0.0 {
                return bad(format!(
                    "camera {}: needs position z above the robots and a positive size and focal length",
                    c.camera_id
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_presets_load_and_match_the_rule_book() {
        let small = Preset::load("small-2005").unwrap();
        assert_eq!((small.robots_per_team, small.cameras.len()), (5, 2));
        assert_eq!(small.field, FieldGeometry::small_2005());
        let div_b = Preset::load("div-b").unwrap();
        assert_eq!((div_b.robots_per_team, div_b.cameras.len()), (6, 4));
        assert_eq!((div_b.field.length_mm, div_b.field.width_mm), (9000.0, 6000.0));
    }

    #[test]
    fn mistakes_name_file_line_and_key() {
        let text = include_str!("../../presets/small-2005.toml").replace("width_mm = 3400.0", "width_mm = \"wide\"");
        let err = Preset::from_toml(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("mine.toml") && err.contains("line") && err.contains("width_mm"), "{err}");
        let text = include_str!("../../presets/small-2005.toml").replace("robots_per_team = 5", "robots_per_team = 0");
        let err = Preset::from_toml(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("robots_per_team = 0"), "{err}");
        let err = Preset::load("div-c").unwrap_err().to_string();
        assert!(err.contains("small-2005, div-b"), "{err}");
    }
}
