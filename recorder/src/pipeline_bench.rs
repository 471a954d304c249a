//! `wingers bench pipeline`: the per-stage budget of the live control path, measured on a
//! simulated match with rendered cameras (by default small-2005: two cameras, 60 fps, 640×480).
//!
//! The match is played in lockstep; a second pipeline, built as live play builds it, is fed the
//! same inputs and timed stage by stage: vision on the frames of each capture time (one per
//! camera that captured then, in parallel as live play runs them; the simulated cameras are not
//! synchronised, so mostly one frame), tracking of the detections, and the tick's world
//! prediction, behaviours, planning and radio encoding ([`Pipeline::tick_staged`]). The budget
//! that live play spends between a frame's arrival and its radio packet is vision + tracking of
//! the newest frame set plus one tick; that sum is given per tick.

use crate::RecorderError;
use crate::play::{Match, MatchSetup, match_calibration, match_vision};
use crate::sim::{LightScenario, OpponentStyle, Preset};
use pipeline::vision::Vision;
use pipeline::{CameraFrame, Message, Pipeline, Team, TickStage, TimeNs};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct PipelineBenchSpec {
    /// The field and its cameras.
    pub preset: Preset,
    /// Match time played.
    pub duration: TimeNs,
    /// Lighting of the rendered frames.
    pub scenario: LightScenario,
    /// Seed of the match.
    pub seed: u64,
}

/// One stage's times.
#[derive(Debug, Clone, Serialize)]
pub struct StageFigures {
    /// The stage.
    pub stage: String,
    /// Times it ran.
    pub samples: usize,
    /// Median, microseconds.
    pub median_us: f64,
    /// 99th percentile, microseconds.
    pub p99_us: f64,
    /// Longest, microseconds.
    pub max_us: f64,
}

impl StageFigures {
    fn of(stage: &str, mut ns: Vec<u64>) -> StageFigures {
        ns.sort_unstable();
        let at = |q: f64| ns.get(((ns.len() as f64 - 1.0) * q).round() as usize).map_or(0.0, |&v| v as f64 / 1e3);
        StageFigures {
            stage: stage.to_owned(),
            samples: ns.len(),
            median_us: at(0.5),
            p99_us: at(0.99),
            max_us: ns.last().map_or(0.0, |&v| v as f64 / 1e3),
        }
    }
}

/// The figures of one run.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineBenchReport {
    /// The preset.
    pub preset: String,
    /// Cameras and their frame size.
    pub cameras: usize,
    /// Frame width, pixels.
    pub width_px: u32,
    /// Frame height, pixels.
    pub height_px: u32,
    /// Match seconds played.
    pub match_s: f64,
    /// Frames timed, all cameras.
    pub frames: u64,
    /// Ticks timed.
    pub ticks: u64,
    /// Threads vision had for a frame set.
    pub threads: usize,
    /// Per stage, in the order of the control path.
    pub stages: Vec<StageFigures>,
    /// Per tick: vision and tracking of the newest frame set plus the tick, the latency live play adds to
    /// a frame between its arrival and its radio packet.
    pub frame_to_radio: StageFigures,
}

impl fmt::Display for PipelineBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {} cameras at {}x{}, {:.1} s of match, {} frames, {} ticks, {} threads",
            self.preset,
            self.cameras,
            self.width_px,
            self.height_px,
            self.match_s,
            self.frames,
            self.ticks,
            self.threads
        )?;
        writeln!(f, "  {:<28} {:>8} {:>11} {:>11} {:>11}", "stage", "samples", "median µs", "p99 µs", "max µs")?;
        for s in self.stages.iter().chain([&self.frame_to_radio]) {
            writeln!(
                f,
                "  {:<28} {:>8} {:>11.1} {:>11.1} {:>11.1}",
                s.stage, s.samples, s.median_us, s.p99_us, s.max_us
            )?;
        }
        Ok(())
    }
}

/// Plays the match and times the stages; `progress` is told the match time about once a match second.
pub fn bench_pipeline(
    spec: &PipelineBenchSpec,
    progress: &mut dyn FnMut(TimeNs),
) -> Result<PipelineBenchReport, RecorderError> {
    let mut game = MatchSetup::new(spec.preset.clone(), spec.seed, Team::Blue, OpponentStyle::Balanced);
    game.sim.vision = None;
    game.sim.frames = Some(spec.scenario);
    let calibration = match_calibration(&spec.preset, spec.seed);
    // Vision is timed apart from the pipeline it feeds, so tracking has a figure of its own.
    let vision: Vision = match_vision(&spec.preset, &calibration)?;
    let mut timed = Pipeline::new(game.pipeline.clone());
    let mut game = Match::new(game)?;

    let mut times: BTreeMap<&'static str, Vec<u64>> = BTreeMap::new();
    let mut frame_to_radio = Vec::new();
    let (mut frames, mut ticks) = (0u64, 0u64);
    let mut size = (0, 0);
    let mut pending: Vec<CameraFrame> = Vec::new();
    // Vision and tracking of the newest frame set, for the frame-to-radio sum.
    let mut newest_set_ns = 0u64;
    let ns = |since: Instant| since.elapsed().as_nanos() as u64;

    let run_set =
        |pending: &mut Vec<CameraFrame>, timed: &mut Pipeline, times: &mut BTreeMap<&'static str, Vec<u64>>| -> u64 {
            if pending.is_empty() {
                return 0;
            }
            let refs: Vec<&CameraFrame> = pending.iter().collect();
            let start = Instant::now();
            let made = vision.process_all(&refs);
            let vision_ns = ns(start);
            let start = Instant::now();
            for d in made.iter().flatten() {
                timed.on_detections(d);
            }
            let tracking_ns = ns(start);
            times.entry("vision").or_default().push(vision_ns);
            times.entry("tracking").or_default().push(tracking_ns);
            pending.clear();
            vision_ns + tracking_ns
        };

    let until = spec.duration;
    while game.now() < until && !game.finished() {
        let next = (game.now() + TimeNs::from_secs(1)).min(until);
        let mut sink = |entry: crate::LogEntry| -> Result<(), RecorderError> {
            match entry.message {
                Message::CameraFrame(f) => {
                    frames += 1;
                    size = (f.width_px, f.height_px);
                    // A new capture time closes the set before it.
                    if pending.first().is_some_and(|p| p.capture_ns != f.capture_ns) {
                        newest_set_ns = run_set(&mut pending, &mut timed, &mut times);
                    }
                    pending.push(f);
                }
                Message::Referee(u) => timed.on_referee(&u),
                Message::Tick(t) => {
                    if !pending.is_empty() {
                        newest_set_ns = run_set(&mut pending, &mut timed, &mut times);
                    }
                    ticks += 1;
                    let mut last = Instant::now();
                    let start = last;
                    let mut stage_ns = Vec::with_capacity(4);
                    timed.tick_staged(&t, &mut |stage: TickStage| {
                        let now = Instant::now();
                        stage_ns.push((stage.name(), (now - last).as_nanos() as u64));
                        last = now;
                    });
                    let tick_ns = ns(start);
                    for (stage, d) in stage_ns {
                        times.entry(stage).or_default().push(d);
                    }
                    times.entry("tick").or_default().push(tick_ns);
                    frame_to_radio.push(newest_set_ns + tick_ns);
                }
                _ => {}
            }
            Ok(())
        };
        game.run_until(next, &mut sink)?;
        progress(game.now());
    }
    let order = ["vision", "tracking", "world", "ai", "planning", "radio", "tick"];
    let stages = order.iter().map(|&stage| StageFigures::of(stage, times.remove(stage).unwrap_or_default())).collect();
    Ok(PipelineBenchReport {
        preset: spec.preset.name.clone(),
        cameras: spec.preset.cameras.len(),
        width_px: size.0,
        height_px: size.1,
        match_s: game.now().as_secs_f64(),
        frames,
        ticks,
        threads: rayon_threads(),
        stages,
        frame_to_radio: StageFigures::of("newest frames + tick", frame_to_radio),
    })
}

/// The threads the machine offers vision's frame set.
fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_figures_take_the_median_and_the_tail() {
        let f = StageFigures::of("x", (1..=100).map(|i| i * 1000).collect());
        assert_eq!((f.samples, f.median_us, f.p99_us, f.max_us), (100, 51.0, 99.0, 100.0));
        assert_eq!(StageFigures::of("x", vec![]).samples, 0);
    }
}
