//! The report's plots, drawn as SVG with plotters.
//!
//! plotters is built without system fonts: it estimates text widths itself and
//! writes text as SVG `<text>` elements, which the browser sets in its own
//! sans-serif. A plot whose data the log lacks is not drawn; it carries the
//! reason instead, which the page shows in its place.

use super::collect::{Holder, LogData};
use super::stats::{quantile, sorted};
use crate::AnalyzerError;
use pipeline::Team;
use plotters::coord::Shift;
use plotters::prelude::*;

/// One plot of a log's section.
pub(crate) struct Plot {
    /// File name stem, e.g. `score`.
    pub slug: &'static str,
    /// Heading on the page.
    pub title: &'static str,
    /// The drawing, or why there is none.
    pub body: PlotBody,
    /// Whether it takes the whole width of the page.
    pub wide: bool,
}

/// A plot's content.
pub(crate) enum PlotBody {
    /// The SVG text.
    Svg(String),
    /// Why the log has nothing to draw.
    Empty(String),
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;
type TimeChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

const FONT: &str = "sans-serif";
/// Font sizes as plotters takes them; its SVG writes 1/1.24 of this as the CSS size.
const CAPTION: u32 = 19;
const LABEL: u32 = 16;
const SIZE: (u32, u32) = (660, 320);
const BLUE_TEAM: RGBColor = RGBColor(31, 104, 190);
const YELLOW_TEAM: RGBColor = RGBColor(222, 170, 0);
const CONTESTED: RGBColor = RGBColor(150, 80, 170);
const FREE: RGBColor = RGBColor(205, 205, 205);
const LOSS: RGBColor = RGBColor(210, 40, 40);
const GREY: RGBColor = RGBColor(110, 110, 110);
/// Series colours where there is no meaning to a colour (cameras, stages).
const SERIES: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn team_colour(team: Team) -> RGBColor {
    match team {
        Team::Blue => BLUE_TEAM,
        Team::Yellow => YELLOW_TEAM,
    }
}

/// Draws an SVG of `size` with `draw`, naming the plot in any error.
fn svg(
    data: &LogData,
    plot: &str,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult,
) -> Result<String, AnalyzerError> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        let result = root.fill(&WHITE).and_then(|_| draw(&root)).and_then(|_| root.present());
        result.map_err(|e| AnalyzerError::Plot {
            path: data.path.clone(),
            plot: plot.to_owned(),
            reason: e.to_string(),
        })?;
    }
    Ok(text)
}

/// Coloured keys across the top of `area`, in as many rows as they need; returns the area below.
fn legend<'a>(area: &Area<'a>, items: &[(String, RGBColor)]) -> Result<Area<'a>, DrawingAreaErrorKind<std::io::Error>> {
    const ROW_PX: i32 = 22;
    let width = area.dim_in_pixel().0 as i32;
    // Text is set by the browser, so its width is estimated: about 0.55 em a character.
    let key_px = |label: &str| 34 + label.chars().count() as i32 * 7;
    let mut placed = Vec::new();
    let (mut x, mut row) = (60, 0);
    for (label, colour) in items {
        if x + key_px(label) > width && x > 60 {
            (x, row) = (60, row + 1);
        }
        placed.push((x, row, label, colour));
        x += key_px(label);
    }
    let (top, rest) = area.split_vertically(8 + ROW_PX * (row + 1));
    for (x, row, label, colour) in placed {
        let y = 8 + ROW_PX * row;
        top.draw(&Rectangle::new([(x, y + 1), (x + 14, y + 14)], colour.filled()))?;
        top.draw(&Text::new(label.clone(), (x + 19, y), (FONT, LABEL).into_font().color(&BLACK)))?;
    }
    Ok(rest)
}

/// Axis numbers without trailing zeros (`0.25`, `1.5`, `10`, `0.004`).
fn tidy(v: &f64) -> String {
    // Below 1, enough decimals for the first two significant digits (a log axis reaches 0.001).
    let decimals = if v.abs() >= 1.0 || *v == 0.0 { 2 } else { (-v.abs().log10()).ceil() as usize + 1 };
    let text = format!("{v:.decimals$}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" { "0".to_owned() } else { text.to_owned() }
}

/// Width of time bins for a log of `duration_s`: one second; finer for a log of a few
/// seconds (30 bins at least), coarser for a long one (300 at most).
fn bin_s(duration_s: f64) -> f64 {
    let raw = (duration_s / 300.0).max((duration_s / 30.0).min(1.0)).max(1e-3);
    // Rounded up to 1, 2 or 5 times a power of ten, so the caption reads 50 ms, not 49.8 ms.
    let decade = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * decade).find(|b| *b >= raw * (1.0 - 1e-9)).unwrap_or(raw)
}

/// A bin width in words: `1 s`, `2.5 s`, `50 ms`.
fn bin_text(bin_s: f64) -> String {
    if bin_s >= 1.0 { format!("{} s", tidy(&bin_s)) } else { format!("{:.0} ms", bin_s * 1e3) }
}

/// Every plot of a log's section, in page order.
pub(crate) fn plots(data: &LogData) -> Result<Vec<Plot>, AnalyzerError> {
    Ok(vec![
        Plot { slug: "score", title: "Score timeline", body: score(data)?, wide: false },
        Plot { slug: "possession", title: "Possession", body: possession(data)?, wide: false },
        Plot { slug: "behaviours", title: "Behaviour usage and success", body: behaviours(data)?, wide: true },
        Plot { slug: "vision-latency", title: "Vision latency", body: vision_latency(data)?, wide: false },
        Plot { slug: "loop-latency", title: "Live loop latency (/timing)", body: loop_latency(data)?, wide: false },
        Plot { slug: "detections", title: "Detections per camera", body: detections(data)?, wide: false },
        Plot { slug: "tracking", title: "Tracking error against truth", body: tracking(data)?, wide: false },
        Plot { slug: "radio", title: "Radio rate and losses", body: radio(data)?, wide: false },
    ])
}

/// A chart over the log's time from 0 to `y_top`, its axes drawn: the frame the time plots share.
fn time_chart<'a, 'b>(
    area: &'a Area<'b>,
    data: &LogData,
    caption: String,
    y_top: f64,
    y_desc: &str,
) -> Result<TimeChart<'a, 'b>, DrawingAreaErrorKind<std::io::Error>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, CAPTION))
        .margin(10)
        .x_label_area_size(38)
        .y_label_area_size(50)
        .build_cartesian_2d(time_range(data), 0.0..y_top)?;
    chart
        .configure_mesh()
        .label_style((FONT, LABEL))
        .axis_desc_style((FONT, LABEL))
        .x_label_formatter(&tidy)
        .y_label_formatter(&tidy)
        .x_desc("log time (s)")
        .y_desc(y_desc)
        .light_line_style(TRANSPARENT)
        .draw()?;
    Ok(chart)
}

/// The width of a time bin for this log, seconds, and how many bins cover it.
fn time_bins(data: &LogData) -> (f64, usize) {
    let bin = bin_s(data.duration_s());
    (bin, (data.duration_s() / bin).floor() as usize + 1)
}

fn time_range(data: &LogData) -> std::ops::Range<f64> {
    0.0..data.duration_s().max(1.0)
}

fn score(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.referee.is_empty() {
        return Ok(PlotBody::Empty("no /referee messages in this log, so no score".to_owned()));
    }
    let end_s = data.duration_s();
    let (blue, yellow) = data.score().unwrap_or((0, 0));
    let top = f64::from(blue.max(yellow)) + 1.0;
    let svg = svg(data, "score", SIZE, |root| {
        let area = legend(
            root,
            &[
                (data.team_label(Team::Blue), BLUE_TEAM),
                (data.team_label(Team::Yellow), YELLOW_TEAM),
                ("play stopped".to_owned(), FREE),
            ],
        )?;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("score at {} s: {blue} : {yellow} (blue : yellow)", tidy(&end_s)), (FONT, CAPTION))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(44)
            .build_cartesian_2d(time_range(data), 0.0..top)?;
        chart
            .configure_mesh()
            .label_style((FONT, LABEL))
            .axis_desc_style((FONT, LABEL))
            .x_label_formatter(&tidy)
            .x_desc("log time (s)")
            .y_desc("goals")
            .y_labels(top as usize + 1)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .light_line_style(TRANSPARENT)
            .draw()?;
        // Grey where play stands (stop, halt, kick-off and penalty preparation, goal).
        let bands = data.referee.iter().enumerate().filter(|(_, r)| !r.play_runs()).map(|(i, r)| {
            let until = data.referee.get(i + 1).map_or(end_s, |n| n.t_s);
            Rectangle::new([(r.t_s, 0.0), (until, top)], FREE.mix(0.45).filled())
        });
        chart.draw_series(bands)?;
        for (team, width) in [(Team::Blue, 4), (Team::Yellow, 2)] {
            let goals =
                |r: &super::collect::RefereePoint| f64::from(if team == Team::Blue { r.blue } else { r.yellow });
            let mut points = vec![(0.0, 0.0)];
            for r in &data.referee {
                let last = points.last().map_or(0.0, |p| p.1);
                points.push((r.t_s, last));
                points.push((r.t_s, goals(r)));
            }
            points.push((end_s, points.last().map_or(0.0, |p| p.1)));
            chart.draw_series(LineSeries::new(points, team_colour(team).stroke_width(width)))?;
        }
        // A line where the phase changes (half time, second half, the end); the second half named.
        let changes = data.referee.windows(2).filter(|w| w[0].stage != w[1].stage).map(|w| &w[1]);
        for r in changes {
            chart.draw_series(DashedLineSeries::new([(r.t_s, 0.0), (r.t_s, top)], 6, 4, GREY.stroke_width(1)))?;
            if r.stage == pipeline::GameState::SecondHalf {
                chart.draw_series([Text::new(
                    " second half",
                    (r.t_s, top),
                    (FONT, LABEL).into_font().color(&GREY).pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Left,
                        plotters::style::text_anchor::VPos::Top,
                    )),
                )])?;
            }
        }
        let goals = data.referee.iter().filter_map(|r| match r.command {
            pipeline::RefereeCommand::Goal(team) => Some((r, team)),
            _ => None,
        });
        for (r, team) in goals {
            let y = f64::from(if team == Team::Blue { r.blue } else { r.yellow });
            chart.draw_series([Circle::new((r.t_s, y), 5, team_colour(team).filled())])?;
            chart.draw_series([Text::new(
                format!("{}:{}", r.blue, r.yellow),
                (r.t_s, y),
                (FONT, 14).into_font().color(&BLACK).pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Bottom,
                )),
            )])?;
        }
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

fn possession(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.possession.is_empty() {
        return Ok(PlotBody::Empty("no /world messages in this log, so no possession".to_owned()));
    }
    let (bin, bins) = time_bins(data);
    let mut counts = vec![[0u32; 4]; bins];
    for (t_s, holder) in &data.possession {
        let i = ((t_s / bin) as usize).min(bins - 1);
        counts[i][holder.index()] += 1;
    }
    let mut totals = [0u64; 4];
    for (_, h) in &data.possession {
        totals[h.index()] += 1;
    }
    let share = |h: Holder| 100.0 * totals[h.index()] as f64 / data.possession.len() as f64;
    let colours = [BLUE_TEAM, YELLOW_TEAM, CONTESTED, FREE];
    let end_s = time_range(data).end;
    let svg = svg(data, "possession", SIZE, |root| {
        let labels = [
            format!("{} {:.0} %", data.team_label(Team::Blue), share(Holder::Blue)),
            format!("{} {:.0} %", data.team_label(Team::Yellow), share(Holder::Yellow)),
            format!("contested {:.0} %", share(Holder::Contested)),
            format!("free {:.0} %", share(Holder::Free)),
        ];
        let items: Vec<_> = labels.into_iter().zip(colours).collect();
        let area = legend(root, &items)?;
        let mut chart = time_chart(
            &area,
            data,
            format!("who has the ball (world model), share of ticks per {}", bin_text(bin)),
            100.0,
            "share of ticks (%)",
        )?;
        let mut rects = Vec::new();
        for (i, c) in counts.iter().enumerate() {
            let total: u32 = c.iter().sum();
            if total == 0 {
                continue;
            }
            let mut bottom = 0.0;
            for (k, colour) in colours.iter().enumerate() {
                let height = 100.0 * f64::from(c[k]) / f64::from(total);
                if height > 0.0 {
                    let x0 = i as f64 * bin;
                    let x1 = (x0 + bin).min(end_s);
                    rects.push(Rectangle::new([(x0, bottom), (x1, bottom + height)], colour.filled()));
                }
                bottom += height;
            }
        }
        chart.draw_series(rects)?;
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

/// The behaviours shown: most used first, at most this many.
const BEHAVIOURS_SHOWN: usize = 20;

fn behaviours(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.behaviours.is_empty() {
        return Ok(PlotBody::Empty(
            "no /ai/decision messages in this log (our pipeline did not play), so no behaviours".to_owned(),
        ));
    }
    let rows = super::behaviour_rows(data);
    let shown: Vec<_> = rows.iter().take(BEHAVIOURS_SHOWN).collect();
    let n = shown.len() as i32;
    // An integer range is inclusive in plotters: 0..n - 1 gives n rows.
    let names: Vec<String> = shown.iter().map(|r| r.name.clone()).collect();
    let longest = names.iter().map(|s| s.chars().count()).max().unwrap_or(4) as u32;
    let label_px = 16 + longest * 7;
    let height = 110 + 24 * n as u32;
    let most = shown.iter().map(|r| r.robot_s).fold(0.0, f64::max).max(1e-9) * 1.08;
    let svg = svg(data, "behaviours", (1340, height), |root| {
        let (left, right) = root.split_horizontally(760);
        let name_of = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => names.get((n - 1 - *i) as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        let mut usage = ChartBuilder::on(&left)
            .caption("usage: robot-seconds held (robots assigned x time in the tree)", (FONT, CAPTION))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(label_px)
            .build_cartesian_2d(0.0..most, (0..n - 1).into_segmented())?;
        usage
            .configure_mesh()
            .label_style((FONT, LABEL))
            .axis_desc_style((FONT, LABEL))
            .x_label_formatter(&tidy)
            .x_desc("robot-seconds")
            .y_labels(n as usize)
            .y_label_formatter(&name_of)
            .disable_y_mesh()
            .light_line_style(TRANSPARENT)
            .draw()?;
        usage.draw_series(
            Histogram::horizontal(&usage)
                .style(SERIES[0].filled())
                .margin(4)
                .data(shown.iter().enumerate().map(|(i, r)| (n - 1 - i as i32, r.robot_s))),
        )?;
        let mut success = ChartBuilder::on(&right)
            .caption("success estimate when chosen: mean, 10th to 90th percentile", (FONT, CAPTION))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(label_px)
            .build_cartesian_2d(0.0..1.0, (0..n - 1).into_segmented())?;
        success
            .configure_mesh()
            .label_style((FONT, LABEL))
            .axis_desc_style((FONT, LABEL))
            .x_label_formatter(&tidy)
            .x_desc("success estimate")
            .y_labels(n as usize)
            .y_label_formatter(&name_of)
            .disable_y_mesh()
            .light_line_style(TRANSPARENT)
            .draw()?;
        for (i, r) in shown.iter().enumerate() {
            let y = SegmentValue::CenterOf(n - 1 - i as i32);
            if let Some((mean, p10, p90)) = r.estimate {
                success
                    .draw_series([PathElement::new(vec![(p10, y.clone()), (p90, y.clone())], GREY.stroke_width(2))])?;
                success.draw_series([Circle::new((mean, y), 5, SERIES[1].filled())])?;
            }
        }
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

/// A histogram of `values` in `bins` equal bins over their range.
fn linear_histogram(values: &[f64], bins: usize) -> (f64, f64, Vec<u64>) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // One value only (a simulated delay is constant): a bin either side of it.
    let (lo, hi) = if hi - lo < 1e-6 { (lo - 1.0, hi + 1.0) } else { (lo, hi) };
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for v in values {
        let i = (((v - lo) / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    (lo, hi, counts)
}

fn vision_latency(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    let all: Vec<f64> = data.cameras.values().flat_map(|c| c.latency_ms.iter().copied()).collect();
    if all.is_empty() {
        return Ok(PlotBody::Empty("no /camera/N/detections messages in this log, so no vision latency".to_owned()));
    }
    let (lo, hi, counts) = linear_histogram(&all, 40);
    let s = sorted(&all);
    let (median, p99) = (quantile(&s, 0.5), quantile(&s, 0.99));
    let top = counts.iter().copied().max().unwrap_or(1) as f64 * 1.1;
    let width = (hi - lo) / counts.len() as f64;
    let svg = svg(data, "vision-latency", SIZE, |root| {
        let area = legend(root, &[("detection frames, every camera".to_owned(), SERIES[0])])?;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("receive - capture: median {median:.2} ms, p99 {p99:.2} ms"), (FONT, CAPTION))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(54)
            .build_cartesian_2d(lo..hi, 0.0..top)?;
        chart
            .configure_mesh()
            .label_style((FONT, LABEL))
            .axis_desc_style((FONT, LABEL))
            .x_label_formatter(&tidy)
            .y_label_formatter(&tidy)
            .x_desc("latency (ms)")
            .y_desc("frames")
            .light_line_style(TRANSPARENT)
            .draw()?;
        chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(i, c)| {
            let x0 = lo + i as f64 * width;
            Rectangle::new([(x0, 0.0), (x0 + width * 0.92, *c as f64)], SERIES[0].filled())
        }))?;
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

fn loop_latency(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    let stages: Vec<(&String, &Vec<f64>)> = data.stages.iter().filter(|(_, v)| !v.is_empty()).collect();
    if stages.is_empty() {
        return Ok(PlotBody::Empty(
            "no /timing in this log: only live play (`wingers play`) records wall-clock stage latencies".to_owned(),
        ));
    }
    // Stages range from microseconds (the radio write) to a tick's wait: a log axis shows them all.
    let positive = stages.iter().flat_map(|(_, v)| v.iter().copied()).filter(|v| *v > 0.0);
    let lo = positive.clone().fold(f64::INFINITY, f64::min).max(1e-4) / 1.2;
    let hi = positive.fold(0.0, f64::max).max(lo * 10.0) * 1.2;
    const BINS: usize = 36;
    let edge = |i: usize| lo * (hi / lo).powf(i as f64 / BINS as f64);
    let mut series = Vec::new();
    let mut top: f64 = 1.0;
    for (name, values) in &stages {
        let mut counts = [0u64; BINS];
        for v in values.iter().filter(|v| **v > 0.0) {
            let i = ((v / lo).ln() / (hi / lo).ln() * BINS as f64) as usize;
            counts[i.min(BINS - 1)] += 1;
        }
        let mut points = vec![(lo, 0.0)];
        for (i, c) in counts.iter().enumerate() {
            let share = 100.0 * *c as f64 / values.len() as f64;
            top = top.max(share);
            points.push((edge(i), share));
            points.push((edge(i + 1), share));
        }
        points.push((hi, 0.0));
        series.push((name.to_string(), points));
    }
    let svg = svg(data, "loop-latency", SIZE, |root| {
        let items: Vec<_> =
            series.iter().enumerate().map(|(i, (n, _))| (n.clone(), SERIES[i % SERIES.len()])).collect();
        let area = legend(root, &items)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("wall-clock stages of {} ticks", data.timing_messages), (FONT, CAPTION))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(44)
            .build_cartesian_2d((lo..hi).log_scale(), 0.0..top * 1.1)?;
        chart
            .configure_mesh()
            .label_style((FONT, LABEL))
            .axis_desc_style((FONT, LABEL))
            .x_label_formatter(&tidy)
            .y_label_formatter(&tidy)
            .x_desc("latency (ms, log scale)")
            .y_desc("share of ticks (%)")
            .light_line_style(TRANSPARENT)
            .draw()?;
        for (i, (_, points)) in series.iter().enumerate() {
            chart.draw_series(LineSeries::new(points.clone(), SERIES[i % SERIES.len()].stroke_width(2)))?;
        }
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

fn detections(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.cameras.is_empty() {
        return Ok(PlotBody::Empty("no /camera/N/detections messages in this log".to_owned()));
    }
    let (bin, bins) = time_bins(data);
    let per_bin = |robots_at: &[(f64, u32)]| -> Vec<(f64, f64)> {
        let mut sums = vec![(0u64, 0u64); bins];
        for (t_s, robots) in robots_at {
            let i = ((t_s / bin) as usize).min(bins - 1);
            sums[i].0 += 1;
            sums[i].1 += u64::from(*robots);
        }
        sums.iter()
            .enumerate()
            .filter(|(_, (frames, _))| *frames > 0)
            .map(|(i, (frames, robots))| ((i as f64 + 0.5) * bin, *robots as f64 / *frames as f64))
            .collect()
    };
    let series: Vec<(u8, Vec<(f64, f64)>)> = data.cameras.iter().map(|(id, c)| (*id, per_bin(&c.robots_at))).collect();
    let top = series.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)).fold(1.0, f64::max) * 1.15;
    let svg = svg(data, "detections", SIZE, |root| {
        let items: Vec<_> = data
            .cameras
            .iter()
            .enumerate()
            .map(|(i, (id, _))| (format!("camera {id}"), SERIES[i % SERIES.len()]))
            .collect();
        let area = legend(root, &items)?;
        let mut chart = time_chart(
            &area,
            data,
            format!("robots detected per frame, mean per {}", bin_text(bin)),
            top,
            "robots per frame",
        )?;
        for (i, (_, points)) in series.iter().enumerate() {
            let colour = SERIES[i % SERIES.len()];
            chart.draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?;
        }
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

fn tracking(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.truth_messages == 0 {
        return Ok(PlotBody::Empty(
            "no /sim/truth in this log: only simulated runs record the ground truth to compare with".to_owned(),
        ));
    }
    if data.tracking.is_empty() {
        return Ok(PlotBody::Empty("no /world message at the time of a /sim/truth message to compare".to_owned()));
    }
    let (bin, bins) = time_bins(data);
    let mut robot_bins = vec![Vec::new(); bins];
    let mut ball_bins = vec![Vec::new(); bins];
    for e in &data.tracking {
        let i = ((e.t_s / bin) as usize).min(bins - 1);
        if let Some(r) = e.robot_mean_mm {
            robot_bins[i].push(r);
        }
        if let Some(b) = e.ball_mm {
            ball_bins[i].push(b);
        }
    }
    let medians = |bins_of: &[Vec<f64>]| -> Vec<(f64, f64)> {
        bins_of
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(i, v)| ((i as f64 + 0.5) * bin, quantile(&sorted(v), 0.5)))
            .collect()
    };
    let (robots, balls) = (medians(&robot_bins), medians(&ball_bins));
    let robot_all = sorted(&data.robot_errors_mm);
    let ball_all = sorted(&data.tracking.iter().filter_map(|e| e.ball_mm).collect::<Vec<_>>());
    // A lost ball sits metres away for a while; scale to the bulk and say where it is cut.
    let mut shown: Vec<f64> = robots.iter().chain(balls.iter()).map(|p| p.1).collect();
    shown.sort_by(f64::total_cmp);
    let top = (quantile(&shown, 0.97) * 1.3).max(1.0);
    let svg = svg(data, "tracking", SIZE, |root| {
        let area = legend(
            root,
            &[
                (format!("robots (median {:.1} mm)", quantile(&robot_all, 0.5)), SERIES[0]),
                (format!("ball (median {:.1} mm)", quantile(&ball_all, 0.5)), SERIES[1]),
            ],
        )?;
        let mut chart = time_chart(
            &area,
            data,
            format!("world model - truth at the tick, median per {} (axis cut at {} mm)", bin_text(bin), tidy(&top)),
            top,
            "position error (mm)",
        )?;
        let clip = |p: &(f64, f64)| (p.0, p.1.min(top));
        chart.draw_series(LineSeries::new(robots.iter().map(clip), SERIES[0].stroke_width(2)))?;
        chart.draw_series(LineSeries::new(balls.iter().map(clip), SERIES[1].stroke_width(2)))?;
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

fn radio(data: &LogData) -> Result<PlotBody, AnalyzerError> {
    if data.radio.is_empty() {
        return Ok(PlotBody::Empty("no /radio/tx messages in this log (our pipeline sent nothing)".to_owned()));
    }
    let (bin, bins) = time_bins(data);
    let mut sent = vec![0u64; bins];
    let mut lost = vec![0u64; bins];
    for p in &data.radio {
        let i = ((p.t_s / bin) as usize).min(bins - 1);
        sent[i] += 1;
        lost[i] += p.missing_before;
    }
    for (t_s, n) in &data.radio_lost_at {
        lost[((t_s / bin) as usize).min(bins - 1)] += n;
    }
    // The last bin is cut by the end of the log; its rate is over the time it covers.
    let end_s = data.duration_s();
    let cover = |i: usize| (end_s - i as f64 * bin).min(bin);
    let rate = |i: usize, c: u64| c as f64 / cover(i).max(1e-9);
    let kept = |i: usize| cover(i) >= 0.25 * bin;
    let total_lost: u64 = lost.iter().sum();
    let top = sent
        .iter()
        .chain(lost.iter())
        .enumerate()
        .filter(|(i, _)| kept(i % bins))
        .map(|(i, c)| rate(i % bins, *c))
        .fold(1.0, f64::max)
        * 1.15;
    let svg = svg(data, "radio", SIZE, |root| {
        let area = legend(
            root,
            &[
                (format!("packets sent ({})", data.radio.len()), SERIES[0]),
                (format!("packets lost ({total_lost})"), LOSS),
            ],
        )?;
        let mut chart =
            time_chart(&area, data, format!("packets per second, per {}", bin_text(bin)), top, "packets per second")?;
        chart.draw_series(lost.iter().enumerate().filter(|(i, c)| **c > 0 && kept(*i)).map(|(i, c)| {
            let x0 = i as f64 * bin;
            Rectangle::new([(x0, 0.0), (x0 + cover(i), rate(i, *c))], LOSS.filled())
        }))?;
        let points = sent
            .iter()
            .enumerate()
            .filter(|(i, _)| kept(*i))
            .map(|(i, c)| (i as f64 * bin + cover(i) / 2.0, rate(i, *c)));
        chart.draw_series(LineSeries::new(points, SERIES[0].stroke_width(2)))?;
        Ok(())
    })?;
    Ok(PlotBody::Svg(svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_round_and_fit_the_log() {
        assert_eq!(bin_s(33.0), 1.0);
        assert_eq!(bin_s(605.0), 5.0, "at most 300 bins, rounded up to 5 s");
        assert_eq!(bin_s(12.0), 0.5, "at least 30 bins for a short log");
        assert_eq!(bin_s(1.5), 0.05);
        assert_eq!(bin_text(0.05), "50 ms");
        assert_eq!(bin_text(5.0), "5 s");
    }

    #[test]
    fn axis_numbers_drop_trailing_zeros() {
        assert_eq!(tidy(&10.0), "10");
        assert_eq!(tidy(&0.25), "0.25");
        assert_eq!(tidy(&34.2), "34.2");
        assert_eq!(tidy(&0.004), "0.004");
        assert_eq!(tidy(&-0.0), "0");
        assert_eq!(tidy(&0.0), "0");
    }
}
