//! The viewer: every log entry as rerun entities, by one mapping that live
//! play, lockstep matches and `wingers replay` share, so a stored match looks
//! exactly as it did live.
//!
//! ```text
//! LogEntry ──▶ Viz::log ──▶ rerun RecordingStream ──▶ spawned viewer | gRPC URL | .rrd file
//!                 ▲
//!  live: VizSink (own thread, bounded queue; a full queue is a counted drop)
//! ```
//!
//! Entities (field coordinates in mm, y flipped so that +y points up on screen):
//!
//! | entity | from | archetype |
//! |---|---|---|
//! | `field/lines` | the preset (static): lines, goals, defence areas, boundary | LineStrips2D |
//! | `field/robots`, `field/headings`, `field/velocities`, `field/ball` | `/world` | Points2D, Arrows2D |
//! | `field/paths` | `/commands` | LineStrips2D |
//! | `field/detections/{camera}` | `/camera/N/detections` | Points2D |
//! | `field/truth/robots`, `field/truth/ball` | `/sim/truth` | Points2D |
//! | `cameras/{camera}/image` | `/camera/N/image` | Image |
//! | `cameras/{camera}/blobs`, `…/robots`, `…/balls` | `/camera/N/detections` (image pixels) | Boxes2D, Points2D |
//! | `ai/decision` | `/ai/decision` | TextDocument (the tree) |
//! | `ai/behaviour/robot{id}` | `/ai/decision` | StateChange, when a robot's role changes |
//! | `referee`, `game/command` | `/referee` | TextLog, StateChange |
//! | `stats/score/{team}`, `stats/fps/camera{N}`, `stats/latency_ms/{stage}`, `stats/drops/{sink}`, `stats/radio/{…}` | the above and `/timing` | Scalars |
//!
//! Timelines: `match_time` (receive time), `capture_time` (capture time) and,
//! on camera entities, `frame` (the camera's frame number).

use crate::live::LiveSink;
use crate::sim::Preset;
use crate::{LogEntry, LogMeta, RecorderError};
use crossbeam_channel::{Receiver, Sender, bounded};
use pipeline::{
    CameraFrame, Decision, DecisionNode, Detections, FieldGeometry, Message, PixelFormat, RadioPacket, RefereeUpdate,
    RobotCommands, SimTruth, Team, TimeNs, Timing, WorldState,
};
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial2DView,
    StateTimelineView, Tabs, TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The rerun application id of every stream wingers writes.
pub const APPLICATION_ID: &str = "wingers";

/// Where the viewer stream goes (`--rerun`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Start a viewer (the `rerun` program on PATH, from `pip install rerun-sdk==0.36.3`).
    Spawn,
    /// A viewer that is already running, at its gRPC URL (`None`: the default local one).
    Connect(Option<String>),
    /// An .rrd file, for `rerun FILE.rrd` later.
    Save(PathBuf),
    /// No viewer.
    Off,
    /// Spawn when a viewer and a display are there, else save beside the log.
    Auto,
}

impl FromStr for RerunTarget {
    type Err = String;

    fn from_str(text: &str) -> Result<RerunTarget, String> {
        Ok(match text {
            "spawn" => RerunTarget::Spawn,
            "connect" => RerunTarget::Connect(None),
            "off" => RerunTarget::Off,
            "auto" => RerunTarget::Auto,
            _ => {
                if let Some(url) = text.strip_prefix("connect=") {
                    RerunTarget::Connect(Some(url.to_owned()))
                } else if let Some(file) = text.strip_prefix("save=").filter(|f| !f.is_empty()) {
                    RerunTarget::Save(PathBuf::from(file))
                } else {
                    return Err(format!(
                        "{text:?} is not a viewer target: give spawn, connect, connect=URL, save=FILE.rrd, off or auto"
                    ));
                }
            }
        })
    }
}

impl fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RerunTarget::Spawn => write!(f, "spawn"),
            RerunTarget::Connect(None) => write!(f, "connect"),
            RerunTarget::Connect(Some(url)) => write!(f, "connect={url}"),
            RerunTarget::Save(path) => write!(f, "save={}", path.display()),
            RerunTarget::Off => write!(f, "off"),
            RerunTarget::Auto => write!(f, "auto"),
        }
    }
}

impl RerunTarget {
    /// `Auto` made concrete for a run whose log is `log`: spawn when a `rerun` viewer is on PATH and
    /// there is a display to show it on, else save `LOG.rrd` beside the log.
    pub fn resolve(&self, log: &Path) -> RerunTarget {
        if *self != RerunTarget::Auto {
            return self.clone();
        }
        let display = ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()));
        if display && viewer_on_path() { RerunTarget::Spawn } else { RerunTarget::Save(log.with_extension("rrd")) }
    }
}

fn viewer_on_path() -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join("rerun").is_file()))
}

/// What the viewer needs to know about a run beyond its messages.
#[derive(Debug, Clone, Default)]
pub struct VizSetup {
    /// The field, for the static lines.
    pub field: Option<FieldGeometry>,
    /// The cameras, for a view each.
    pub camera_ids: Vec<u8>,
    /// Our team, whose commands and paths are drawn in its colour.
    pub our_team: Option<Team>,
    /// Robot and ball radii for drawing.
    pub robot_radius_mm: f64,
    /// The ball's radius.
    pub ball_radius_mm: f64,
}

impl VizSetup {
    /// What a log's metadata says: the preset in `config_toml`, our team in `our_team`.
    pub fn from_meta(meta: &LogMeta) -> VizSetup {
        let preset = Preset::from_toml(&meta.config_toml, "log metadata").ok();
        let our_team = match meta.extra.get("our_team").map(String::as_str) {
            Some("blue") => Some(Team::Blue),
            Some("yellow") => Some(Team::Yellow),
            _ => None,
        };
        let mut setup = preset.as_ref().map(VizSetup::from_preset).unwrap_or_default();
        setup.our_team = our_team;
        setup
    }

    /// The field, cameras and sizes of a preset.
    pub fn from_preset(preset: &Preset) -> VizSetup {
        VizSetup {
            field: Some(preset.field.clone()),
            camera_ids: preset.cameras.iter().map(|c| c.camera_id).collect(),
            our_team: None,
            robot_radius_mm: preset.robot.radius_mm,
            ball_radius_mm: preset.ball.radius_mm,
        }
    }
}

/// One rerun stream of one run (or of one log beside another, under an entity prefix).
pub struct Viz {
    rec: RecordingStream,
    target: String,
    setup: VizSetup,
    prefix: String,
    /// Each robot's current role, from the latest decision, for labels and state changes.
    roles: BTreeMap<u8, String>,
    last_capture_by_camera: BTreeMap<u8, TimeNs>,
    /// Cameras whose frames are in the stream: their rate comes from the frames, not the detections.
    cameras_with_frames: std::collections::BTreeSet<u8>,
    last_radio_ns: Option<TimeNs>,
    entries: u64,
    /// The prefixes of logs shown beside this one, each with its own field view.
    beside: Vec<String>,
    /// The layout goes out with the first entry, once every log beside is known.
    blueprint_sent: bool,
}

impl Viz {
    /// A stream to `target` (which must not be `Auto`: see [`RerunTarget::resolve`]); `None` for `Off`.
    /// The blueprint (a view per camera, the field, the time series, the decision log) is sent first.
    pub fn open(target: &RerunTarget, recording_name: &str, setup: VizSetup) -> Result<Option<Viz>, RecorderError> {
        let label = target.to_string();
        let fail = |action: &str, reason: String, hint: &str| RecorderError::Viewer {
            target: label.clone(),
            action: action.into(),
            reason,
            hint: hint.into(),
        };
        let builder = RecordingStreamBuilder::new(APPLICATION_ID).recording_name(recording_name);
        let rec = match target {
            RerunTarget::Off => return Ok(None),
            RerunTarget::Auto => {
                return Err(fail(
                    "choose a viewer",
                    "auto was not resolved".into(),
                    "resolve it against the log first",
                ));
            }
            RerunTarget::Spawn => {
                if !viewer_on_path() {
                    return Err(fail(
                        "start the viewer",
                        "no `rerun` program on PATH".into(),
                        "install it with `pip install rerun-sdk==0.36.3`, or use --rerun save=FILE.rrd",
                    ));
                }
                builder.spawn().map_err(|e| fail("start the viewer", e.to_string(), "try --rerun save=FILE.rrd"))?
            }
            RerunTarget::Connect(url) => {
                let connected = match url {
                    Some(url) => builder.connect_grpc_opts(url.clone()),
                    None => builder.connect_grpc(),
                };
                connected.map_err(|e| {
                    fail(
                        "connect",
                        e.to_string(),
                        "start `rerun` first, or give its URL, e.g. connect=rerun+http://127.0.0.1:9876/proxy",
                    )
                })?
            }
            RerunTarget::Save(path) => builder
                .save(path)
                .map_err(|e| fail("create the file", e.to_string(), "check that its folder exists and is writable"))?,
        };
        Viz::with_stream(rec, label, setup, "")
    }

    /// A viewer over an existing stream (a memory sink in tests, or a second log beside a first under
    /// `prefix`, e.g. `beside`).
    pub fn with_stream(
        rec: RecordingStream,
        target: String,
        setup: VizSetup,
        prefix: &str,
    ) -> Result<Option<Viz>, RecorderError> {
        let viz = Viz {
            rec,
            target,
            setup,
            prefix: prefix.trim_matches('/').to_owned(),
            roles: BTreeMap::new(),
            last_capture_by_camera: BTreeMap::new(),
            cameras_with_frames: Default::default(),
            last_radio_ns: None,
            entries: 0,
            beside: Vec::new(),
            // Only the main stream sends a layout.
            blueprint_sent: !prefix.trim_matches('/').is_empty(),
        };
        viz.log_field()?;
        Ok(Some(viz))
    }

    /// A second log's viewer on this one's stream, its entities under `prefix` (old and new side by side).
    pub fn beside(&mut self, prefix: &str, setup: VizSetup) -> Result<Viz, RecorderError> {
        let viz = Viz::with_stream(self.rec.clone(), self.target.clone(), setup, prefix)?;
        self.beside.push(prefix.trim_matches('/').to_owned());
        viz.ok_or_else(|| self.err("the log beside", "no stream"))
    }

    /// How many entries have been logged.
    pub fn entries(&self) -> u64 {
        self.entries
    }

    fn path(&self, entity: &str) -> String {
        if self.prefix.is_empty() { entity.to_owned() } else { format!("{}/{entity}", self.prefix) }
    }

    fn err(&self, what: &str, e: impl fmt::Display) -> RecorderError {
        RecorderError::Viewer {
            target: self.target.clone(),
            action: format!("log {what}"),
            reason: e.to_string(),
            hint: "the viewer may have closed; play goes on without it".into(),
        }
    }

    fn send<A: rerun::AsComponents + ?Sized>(&self, entity: &str, what: &A) -> Result<(), RecorderError> {
        let path = self.path(entity);
        self.rec.log(path.as_str(), what).map_err(|e| self.err(&path, e))
    }

    fn send_static<A: rerun::AsComponents + ?Sized>(&self, entity: &str, what: &A) -> Result<(), RecorderError> {
        let path = self.path(entity);
        self.rec.log_static(path.as_str(), what).map_err(|e| self.err(&path, e))
    }

    fn scalar(&self, entity: &str, value: f64) -> Result<(), RecorderError> {
        self.send(entity, &rerun::Scalars::single(value))
    }

    fn send_blueprint(&mut self) -> Result<(), RecorderError> {
        if self.blueprint_sent {
            return Ok(());
        }
        self.blueprint_sent = true;
        let cameras: Vec<ContainerLike> = self
            .setup
            .camera_ids
            .iter()
            .map(|id| Spatial2DView::new(format!("camera {id}")).with_origin(format!("/cameras/{id}")).into())
            .collect();
        let mut fields: Vec<ContainerLike> = vec![Spatial2DView::new("field").with_origin("/field").into()];
        fields.extend(
            self.beside
                .iter()
                .map(|p| Spatial2DView::new(format!("field ({p})")).with_origin(format!("/{p}/field")).into()),
        );
        let series =
            |name: &str, origin: &str| -> ContainerLike { TimeSeriesView::new(name).with_origin(origin).into() };
        let mut left: Vec<ContainerLike> = vec![Horizontal::new(fields).into()];
        left.push(
            Tabs::new([
                series("latency (ms)", "/stats/latency_ms"),
                series("frames per second", "/stats/fps"),
                series("radio", "/stats/radio"),
                series("drops", "/stats/drops"),
                series("score", "/stats/score"),
            ])
            .into(),
        );
        let mut right: Vec<ContainerLike> = Vec::new();
        if !cameras.is_empty() {
            right.push(Grid::new(cameras).with_name("cameras").into());
        }
        right.push(
            Tabs::new([
                ContainerLike::from(TextDocumentView::new("decision").with_origin("/ai/decision")),
                StateTimelineView::new("behaviours").with_origin("/ai/behaviour").into(),
                StateTimelineView::new("referee state").with_origin("/game").into(),
                TextLogView::new("referee").with_origin("/referee").into(),
            ])
            .into(),
        );
        let root = Horizontal::new([
            ContainerLike::from(Vertical::new(left).with_row_shares([3.0, 2.0])),
            Vertical::new(right).into(),
        ])
        .with_column_shares([3.0, 2.0]);
        // The match gets the room: the blueprint and selection panels start collapsed.
        Blueprint::new(root)
            .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
            .with_time_panel(TimePanel::new().with_timeline("match_time"))
            .send(&self.rec, BlueprintActivation { make_active: true, make_default: true })
            .map_err(|e| self.err("the blueprint", e))
    }

    /// The field's lines, static.
    fn log_field(&self) -> Result<(), RecorderError> {
        let Some(f) = &self.setup.field else { return Ok(()) };
        let (hl, hw) = (f.half_length_mm(), f.half_width_mm());
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| vec![p(x0, y0), p(x1, y0), p(x1, y1), p(x0, y1), p(x0, y0)];
        let mut strips = vec![rect(-hl, -hw, hl, hw), vec![p(0.0, -hw), p(0.0, hw)]];
        let r = f.centre_circle_radius_mm;
        strips.push(
            (0..=48)
                .map(|i| (f64::from(i) / 48.0) * std::f64::consts::TAU)
                .map(|a| p(r * a.cos(), r * a.sin()))
                .collect(),
        );
        for s in [-1.0, 1.0] {
            let (dd, dw) = (f.defence_depth_mm, f.defence_width_mm / 2.0);
            strips.push(vec![p(s * hl, -dw), p(s * (hl - dd), -dw), p(s * (hl - dd), dw), p(s * hl, dw)]);
            let (gd, gw) = (f.goal_depth_mm, f.goal_width_mm / 2.0);
            strips.push(vec![p(s * hl, -gw), p(s * (hl + gd), -gw), p(s * (hl + gd), gw), p(s * hl, gw)]);
        }
        let b = f.boundary_mm;
        strips.push(rect(-hl - b, -hw - b, hl + b, hw + b));
        self.send_static(
            "field/lines",
            &rerun::LineStrips2D::new(strips)
                .with_colors([rerun::Color::from_rgb(230, 230, 230)])
                .with_radii([f.line_width_mm as f32 / 2.0]),
        )
    }

    /// Logs one entry at its times.
    pub fn log(&mut self, entry: &LogEntry) -> Result<(), RecorderError> {
        self.send_blueprint()?;
        self.entries += 1;
        self.rec.set_duration_secs("match_time", entry.receive_ns.as_secs_f64());
        self.rec.set_duration_secs("capture_time", entry.capture_ns.as_secs_f64());
        match &entry.message {
            Message::CameraFrame(f) => {
                self.rec.set_time_sequence("frame", i64::from(f.frame_seq));
                self.log_frame(f)
            }
            Message::Detections(d) => {
                self.rec.set_time_sequence("frame", i64::from(d.frame_seq));
                self.log_detections(d, entry)
            }
            other => {
                self.rec.disable_timeline("frame");
                match other {
                    Message::World(w) => self.log_world(w),
                    Message::Decision(d) => self.log_decision(d),
                    Message::Commands(c) => self.log_commands(c),
                    Message::Radio(r) => self.log_radio(r),
                    Message::Referee(u) => self.log_referee(u),
                    Message::SimTruth(t) => self.log_truth(t),
                    Message::Timing(t) => self.log_timing(t),
                    Message::Tick(_) | Message::CameraFrame(_) | Message::Detections(_) => Ok(()),
                }
            }
        }
    }

    /// Waits until everything logged has reached the viewer or the file.
    pub fn finish(mut self) -> Result<u64, RecorderError> {
        self.send_blueprint()?;
        self.rec.flush_blocking().map_err(|e| self.err("the last messages", e))?;
        Ok(self.entries)
    }

    fn log_frame(&mut self, f: &CameraFrame) -> Result<(), RecorderError> {
        let size = [f.width_px, f.height_px];
        let data = f.data.to_vec();
        let image = match f.pixel_format {
            PixelFormat::Rgb8 => rerun::Image::from_rgb24(data, size),
            PixelFormat::Mono8 => rerun::Image::from_l8(data, size),
            PixelFormat::Bgr8 => {
                rerun::Image::from_color_model_and_bytes(data, size, rerun::ColorModel::BGR, rerun::ChannelDatatype::U8)
            }
            PixelFormat::Yuyv => rerun::Image::from_pixel_format(size, rerun::PixelFormat::YUY2, data),
        };
        self.send(&format!("cameras/{}/image", f.camera_id), &image.with_draw_order(-10.0))?;
        self.cameras_with_frames.insert(f.camera_id);
        self.camera_rate(f.camera_id, f.capture_ns)
    }

    fn camera_rate(&mut self, camera_id: u8, capture_ns: TimeNs) -> Result<(), RecorderError> {
        let last = self.last_capture_by_camera.insert(camera_id, capture_ns);
        match last {
            Some(last) if capture_ns > last => {
                self.scalar(&format!("stats/fps/camera{camera_id}"), 1.0 / (capture_ns - last).as_secs_f64())
            }
            _ => Ok(()),
        }
    }

    fn log_detections(&mut self, d: &Detections, entry: &LogEntry) -> Result<(), RecorderError> {
        let cam = format!("cameras/{}", d.camera_id);
        let mins = d.blobs.iter().map(|b| [b.bbox_px[0] as f32 - 0.5, b.bbox_px[1] as f32 - 0.5]);
        let sizes = d.blobs.iter().map(|b| {
            [
                (b.bbox_px[2].saturating_sub(b.bbox_px[0]) + 1) as f32,
                (b.bbox_px[3].saturating_sub(b.bbox_px[1]) + 1) as f32,
            ]
        });
        self.send(
            &format!("{cam}/blobs"),
            &rerun::Boxes2D::from_mins_and_sizes(mins, sizes)
                .with_colors(d.blobs.iter().map(|b| label_colour(&b.label)))
                .with_labels(d.blobs.iter().map(|b| b.label.clone()))
                .with_show_labels(false),
        )?;
        self.send(
            &format!("{cam}/robots"),
            &rerun::Points2D::new(d.robots.iter().map(|r| [r.image_x_px as f32, r.image_y_px as f32]))
                .with_colors(d.robots.iter().map(|r| team_colour(r.team)))
                .with_labels(d.robots.iter().map(|r| robot_label(r.team, r.robot_id)))
                .with_radii([-4.0]),
        )?;
        self.send(
            &format!("{cam}/balls"),
            &rerun::Points2D::new(d.balls.iter().map(|b| [b.image_x_px as f32, b.image_y_px as f32]))
                .with_colors([BALL])
                .with_radii([-4.0]),
        )?;
        let positions: Vec<_> =
            d.robots.iter().map(|r| p(r.x_mm, r.y_mm)).chain(d.balls.iter().map(|b| p(b.x_mm, b.y_mm))).collect();
        self.send(
            &format!("field/detections/{}", d.camera_id),
            &rerun::Points2D::new(positions)
                .with_colors([camera_colour(d.camera_id)])
                .with_radii([15.0])
                .with_draw_order(20.0),
        )?;
        self.scalar(
            &format!("stats/latency_ms/vision_camera{}", d.camera_id),
            (entry.receive_ns - entry.capture_ns).as_secs_f64() * 1e3,
        )?;
        // A detection-level run has no frames: its rate is the detections'.
        if !self.cameras_with_frames.contains(&d.camera_id) {
            self.camera_rate(d.camera_id, d.capture_ns)?;
        }
        Ok(())
    }

    fn log_world(&mut self, w: &WorldState) -> Result<(), RecorderError> {
        let radius = if self.setup.robot_radius_mm > 0.0 { self.setup.robot_radius_mm } else { 90.0 } as f32;
        let robots = &w.robots;
        let labels: Vec<String> = robots
            .iter()
            .map(|r| match self.roles.get(&r.robot_id).filter(|_| Some(r.team) == self.setup.our_team) {
                Some(role) => format!("{} {role}", robot_label(r.team, r.robot_id)),
                None => robot_label(r.team, r.robot_id),
            })
            .collect();
        self.send(
            "field/robots",
            &rerun::Points2D::new(robots.iter().map(|r| p(r.x_mm, r.y_mm)))
                .with_radii([radius])
                .with_colors(robots.iter().map(|r| team_colour(r.team)))
                .with_labels(labels)
                .with_draw_order(10.0),
        )?;
        self.send(
            "field/headings",
            &rerun::Arrows2D::from_vectors(
                robots
                    .iter()
                    .map(|r| v(f64::from(radius) * r.heading_rad.cos(), f64::from(radius) * r.heading_rad.sin())),
            )
            .with_origins(robots.iter().map(|r| p(r.x_mm, r.y_mm)))
            .with_colors([rerun::Color::from_rgb(20, 20, 20)])
            .with_radii([12.0])
            .with_draw_order(11.0),
        )?;
        // Velocities drawn as the way covered in 0.25 s.
        let mut origins: Vec<_> = robots.iter().map(|r| p(r.x_mm, r.y_mm)).collect();
        let mut vectors: Vec<_> = robots.iter().map(|r| v(0.25 * r.vx_mm_per_s, 0.25 * r.vy_mm_per_s)).collect();
        let ball_radius = if self.setup.ball_radius_mm > 0.0 { self.setup.ball_radius_mm } else { 21.5 } as f32;
        match &w.ball {
            Some(b) => {
                origins.push(p(b.x_mm, b.y_mm));
                vectors.push(v(0.25 * b.vx_mm_per_s, 0.25 * b.vy_mm_per_s));
                self.send(
                    "field/ball",
                    &rerun::Points2D::new([p(b.x_mm, b.y_mm)])
                        .with_radii([ball_radius * 1.5])
                        .with_colors([BALL])
                        .with_draw_order(12.0),
                )?;
            }
            None => self.send("field/ball", &rerun::Points2D::new(std::iter::empty::<[f32; 2]>()))?,
        }
        self.send(
            "field/velocities",
            &rerun::Arrows2D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([rerun::Color::from_rgb(240, 240, 120)])
                .with_radii([6.0])
                .with_draw_order(13.0),
        )?;
        self.scalar("stats/stale_cameras", w.stale_camera_ids.len() as f64)
    }

    fn log_decision(&mut self, d: &Decision) -> Result<(), RecorderError> {
        let mut text = String::new();
        tree_text(&d.root, 0, &mut text);
        self.send("ai/decision", &rerun::TextDocument::from_markdown(text))?;
        let mut roles = BTreeMap::new();
        leaf_roles(&d.root, &mut roles);
        for (&robot_id, role) in &roles {
            if self.roles.get(&robot_id) != Some(role) {
                self.send(&format!("ai/behaviour/robot{robot_id}"), &rerun::StateChange::single(role.as_str()))?;
            }
        }
        self.roles = roles;
        Ok(())
    }

    fn log_commands(&mut self, c: &RobotCommands) -> Result<(), RecorderError> {
        let colour = self.setup.our_team.map_or(rerun::Color::from_rgb(200, 200, 200), team_colour);
        let with_path: Vec<_> = c.commands.iter().filter(|c| c.path.len() >= 2).collect();
        self.send(
            "field/paths",
            &rerun::LineStrips2D::new(
                with_path.iter().map(|c| c.path.iter().map(|q| p(q.x_mm, q.y_mm)).collect::<Vec<_>>()),
            )
            .with_colors([colour])
            .with_radii([8.0])
            .with_labels(with_path.iter().map(|c| format!("{}", c.robot_id)))
            .with_show_labels(false)
            .with_draw_order(5.0),
        )
    }

    fn log_radio(&mut self, r: &RadioPacket) -> Result<(), RecorderError> {
        self.scalar("stats/radio/packet_bytes", r.bytes.len() as f64)?;
        if let Some(last) = self.last_radio_ns.replace(r.now_ns)
            && r.now_ns > last
        {
            self.scalar("stats/radio/rate_hz", 1.0 / (r.now_ns - last).as_secs_f64())?;
        }
        Ok(())
    }

    fn log_referee(&mut self, u: &RefereeUpdate) -> Result<(), RecorderError> {
        let command = serde_json::to_value(u.command).ok();
        let name = match &command {
            Some(serde_json::Value::Object(o)) => match (o.get("command"), o.get("team")) {
                (Some(c), Some(t)) => format!("{} {}", c.as_str().unwrap_or("?"), t.as_str().unwrap_or("?")),
                (Some(c), None) => c.as_str().unwrap_or("?").to_owned(),
                _ => format!("{:?}", u.command),
            },
            _ => format!("{:?}", u.command),
        };
        let text = format!(
            "{name} ({:?}, {:.0} s left) blue {} : {} yellow",
            u.stage,
            u.stage_remaining_ns.as_secs_f64(),
            u.score_blue,
            u.score_yellow
        );
        self.send("referee", &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::INFO))?;
        self.send("game/command", &rerun::StateChange::single(name))?;
        self.scalar("stats/score/blue", f64::from(u.score_blue))?;
        self.scalar("stats/score/yellow", f64::from(u.score_yellow))
    }

    fn log_truth(&mut self, t: &SimTruth) -> Result<(), RecorderError> {
        self.send(
            "field/truth/robots",
            &rerun::Points2D::new(t.robots.iter().map(|r| p(r.x_mm, r.y_mm)))
                .with_radii([20.0])
                .with_colors([rerun::Color::from_rgb(255, 255, 255)])
                .with_labels(t.robots.iter().map(|r| robot_label(r.team, r.robot_id)))
                .with_show_labels(false)
                .with_draw_order(30.0),
        )?;
        self.send(
            "field/truth/ball",
            &rerun::Points2D::new([p(t.ball.x_mm, t.ball.y_mm)])
                .with_radii([8.0])
                .with_colors([rerun::Color::from_rgb(255, 255, 255)])
                .with_draw_order(31.0),
        )
    }

    fn log_timing(&mut self, t: &Timing) -> Result<(), RecorderError> {
        for s in &t.stages {
            self.scalar(&format!("stats/latency_ms/{}", s.stage), s.duration_ns.as_secs_f64() * 1e3)?;
        }
        for d in &t.drops {
            self.scalar(&format!("stats/drops/{}", d.sink), d.dropped as f64)?;
        }
        Ok(())
    }
}

/// A point in field millimetres, as drawn: y up on screen.
fn p(x_mm: f64, y_mm: f64) -> [f32; 2] {
    [x_mm as f32, -y_mm as f32]
}

/// A vector in field millimetres, as drawn (flipped as points are).
fn v(x_mm: f64, y_mm: f64) -> [f32; 2] {
    p(x_mm, y_mm)
}

const BALL: rerun::Color = rerun::Color(rerun::datatypes::Rgba32(0xff8c00ff));

fn team_colour(team: Team) -> rerun::Color {
    match team {
        Team::Blue => rerun::Color::from_rgb(40, 110, 255),
        Team::Yellow => rerun::Color::from_rgb(250, 220, 40),
    }
}

fn camera_colour(camera_id: u8) -> rerun::Color {
    const COLOURS: [[u8; 3]; 4] = [[255, 90, 90], [90, 255, 160], [200, 120, 255], [90, 220, 255]];
    let [r, g, b] = COLOURS[usize::from(camera_id) % COLOURS.len()];
    rerun::Color::from_rgb(r, g, b)
}

/// The colour a vision label stands for, so blob boxes look like what they found.
fn label_colour(label: &str) -> rerun::Color {
    let [r, g, b] = match label {
        "orange" | "ball" => [255, 140, 0],
        "blue" => [40, 110, 255],
        "yellow" => [250, 220, 40],
        "pink" => [255, 105, 180],
        "green" => [60, 220, 60],
        "field" | "field_green" => [24, 92, 40],
        "white" => [245, 245, 245],
        "black" => [30, 30, 30],
        _ => [200, 200, 200],
    };
    rerun::Color::from_rgb(r, g, b)
}

fn robot_label(team: Team, robot_id: u8) -> String {
    match team {
        Team::Blue => format!("B{robot_id}"),
        Team::Yellow => format!("Y{robot_id}"),
    }
}

/// The decision tree as an indented markdown list: behaviour, robots, estimate, reason, alternatives.
fn tree_text(node: &DecisionNode, depth: usize, out: &mut String) {
    use std::fmt::Write as _;
    let robots = node.robot_ids.iter().map(u8::to_string).collect::<Vec<_>>().join(",");
    let _ = write!(out, "{}- **{}** [{robots}] {:.2}", "  ".repeat(depth), node.behaviour, node.success_estimate);
    if !node.reason.is_empty() {
        let _ = write!(out, ": {}", node.reason);
    }
    out.push('\n');
    for a in &node.alternatives {
        let robots = a.robot_ids.iter().map(u8::to_string).collect::<Vec<_>>().join(",");
        let _ = writeln!(out, "{}  - _not {}_ [{robots}] {:.2}", "  ".repeat(depth), a.behaviour, a.success_estimate);
    }
    for child in &node.children {
        tree_text(child, depth + 1, out);
    }
}

/// Each robot's role: the deepest behaviour that names it.
fn leaf_roles(node: &DecisionNode, roles: &mut BTreeMap<u8, String>) {
    for &robot_id in &node.robot_ids {
        roles.insert(robot_id, node.behaviour.clone());
    }
    for child in &node.children {
        leaf_roles(child, roles);
    }
}

/// The viewer on its own thread for live play: entries are offered without waiting, and dropped
/// (counted by the live loop) when the viewer has fallen behind.
pub struct VizSink {
    tx: Option<Sender<LogEntry>>,
    thread: Option<std::thread::JoinHandle<Result<u64, RecorderError>>>,
}

impl VizSink {
    /// Starts the thread; `queue` entries may wait for it.
    pub fn start(viz: Viz, queue: usize) -> Result<VizSink, RecorderError> {
        let (tx, rx) = bounded::<LogEntry>(queue.max(1));
        let thread = std::thread::Builder::new()
            .name("viewer".into())
            .spawn(move || run_viz(viz, rx))
            .map_err(|e| RecorderError::io("viewer", "start the viewer thread for", e))?;
        Ok(VizSink { tx: Some(tx), thread: Some(thread) })
    }
}

fn run_viz(mut viz: Viz, rx: Receiver<LogEntry>) -> Result<u64, RecorderError> {
    let mut first_error = None;
    for entry in rx {
        if first_error.is_none()
            && let Err(e) = viz.log(&entry)
        {
            // A closed viewer: the rest is taken and let go, so the control path never waits.
            first_error = Some(e);
        }
    }
    let logged = viz.finish();
    match first_error {
        Some(e) => Err(e),
        None => logged,
    }
}

impl LiveSink for VizSink {
    fn name(&self) -> &str {
        "viewer"
    }

    fn offer(&mut self, entry: &LogEntry) -> bool {
        self.tx.as_ref().is_some_and(|tx| tx.try_send(entry.clone()).is_ok())
    }

    fn finish(&mut self) -> Option<String> {
        self.tx = None;
        match self.thread.take()?.join() {
            Ok(Ok(_)) => None,
            Ok(Err(e)) => Some(e.to_string()),
            Err(_) => Some("the viewer thread panicked".into()),
        }
    }
}

impl Drop for VizSink {
    fn drop(&mut self) {
        let _ = LiveSink::finish(self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_and_print_back() {
        for text in ["spawn", "connect", "connect=rerun+http://127.0.0.1:9876/proxy", "save=a/b.rrd", "off", "auto"] {
            assert_eq!(text.parse::<RerunTarget>().unwrap().to_string(), text);
        }
        let e = "save=".parse::<RerunTarget>().unwrap_err();
        assert!(e.contains("save=FILE.rrd"), "{e}");
        assert!("viewer".parse::<RerunTarget>().is_err());
    }

    #[test]
    fn auto_saves_beside_the_log_without_a_display() {
        // With no display there is nothing to show a viewer on, whatever PATH holds.
        if std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some() {
            return;
        }
        assert_eq!(RerunTarget::Auto.resolve(Path::new("logs/m.mcap")), RerunTarget::Save("logs/m.rrd".into()));
        assert_eq!(RerunTarget::Off.resolve(Path::new("logs/m.mcap")), RerunTarget::Off);
    }

    #[test]
    fn roles_are_the_deepest_behaviour_naming_each_robot() {
        let leaf = |b: &str, ids: Vec<u8>| DecisionNode {
            behaviour: b.into(),
            robot_ids: ids,
            success_estimate: 0.5,
            reason: String::new(),
            alternatives: vec![],
            children: vec![],
        };
        let mut root = leaf("match", vec![0, 1, 2]);
        let mut attack = leaf("attack", vec![1, 2]);
        attack.children = vec![leaf("shoot", vec![1])];
        root.children = vec![leaf("goalie", vec![0]), attack];
        let mut roles = BTreeMap::new();
        leaf_roles(&root, &mut roles);
        assert_eq!(
            roles.into_iter().collect::<Vec<_>>(),
            [(0, "goalie".to_owned()), (1, "shoot".to_owned()), (2, "attack".to_owned())]
        );
        let mut text = String::new();
        tree_text(&root, 0, &mut text);
        assert!(text.contains("  - **attack** [1,2] 0.50\n    - **shoot** [1]"), "{text}");
    }
}
