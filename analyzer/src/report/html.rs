//! The report page: a summary table, then one section per log with its plots and tables.
//!
//! The page is static HTML with its SVG plots beside it (one folder per log),
//! so it opens from the disk without a server and can be copied as a folder.

use super::collect::LogData;
use super::plot::{Plot, PlotBody};
use super::stats::{mean, quantile, sorted};
use super::{BehaviourRow, behaviour_rows};
use std::fmt::Write;

/// One log's part of the page.
pub(crate) struct Section<'a> {
    /// Its folder name, also its anchor on the page.
    pub anchor: String,
    /// What was read.
    pub data: &'a LogData,
    /// Its plots.
    pub plots: &'a [Plot],
}

/// Text made safe to put in HTML.
fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A number with `digits` decimals, or a dash where there is none.
fn num(value: f64, digits: usize) -> String {
    if value.is_finite() { format!("{value:.digits$}") } else { "–".to_owned() }
}

fn file_name(path: &str) -> String {
    std::path::Path::new(path).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.to_owned())
}

fn damaged(data: &LogData) -> bool {
    !data.complete
}

const STYLE: &str = r#"
body { font-family: sans-serif; margin: 24px 32px; color: #222; max-width: 1400px; }
h1 { margin-bottom: 4px; }
h2 { border-top: 2px solid #ccc; padding-top: 16px; margin-top: 36px; }
h3 { margin: 8px 0 4px 0; font-size: 16px; }
table { border-collapse: collapse; margin: 6px 0 12px 0; font-size: 14px; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; }
td.n, th.n { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f0f0f0; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(620px, 1fr)); gap: 18px 24px; }
.wide { grid-column: 1 / -1; }
figure { margin: 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
.empty { border: 1px dashed #bbb; color: #666; padding: 24px; background: #fafafa; }
.damage { border: 2px solid #d28b00; background: #fff6e0; padding: 8px 14px; }
.muted { color: #666; font-size: 13px; }
code { background: #f3f3f3; padding: 0 3px; }
"#;

/// The whole page.
pub(crate) fn page(sections: &[Section<'_>]) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<title>wingers report</title>\n<style>");
    h.push_str(STYLE);
    h.push_str("</style>\n</head>\n<body>\n<h1>wingers report</h1>\n");
    let _ = writeln!(
        h,
        "<p class=\"muted\">{} log{}; times are log time (receive time) from each log's first message.</p>",
        sections.len(),
        if sections.len() == 1 { "" } else { "s" }
    );
    summary(&mut h, sections);
    for s in sections {
        section(&mut h, s);
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn summary(h: &mut String, sections: &[Section<'_>]) {
    h.push_str("<table class=\"summary\">\n<tr><th>log</th><th>match</th><th>score (blue : yellow)</th>");
    h.push_str("<th class=\"n\">duration (s)</th><th class=\"n\">messages</th><th>state</th></tr>\n");
    for s in sections {
        let d = s.data;
        let score = d.score().map(|(b, y)| format!("{b} : {y}")).unwrap_or_else(|| "no referee".to_owned());
        let state = if damaged(d) {
            "<b>damaged</b>: reported as far as it reads"
        } else if !d.warnings.is_empty() {
            "complete, with warnings"
        } else {
            "complete"
        };
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#{}\">{}</a></td><td>{}</td><td>{score}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{state}</td></tr>",
            s.anchor,
            esc(&file_name(&d.path)),
            esc(&d.match_name()),
            num(d.duration_s(), 1),
            d.messages
        );
    }
    h.push_str("</table>\n");
}

fn section(h: &mut String, s: &Section<'_>) {
    let d = s.data;
    let _ = writeln!(h, "<h2 id=\"{}\">{}</h2>", s.anchor, esc(&file_name(&d.path)));
    let _ = writeln!(h, "<p>{}</p>", esc(&d.match_name()));
    if damaged(d) {
        h.push_str("<div class=\"damage\"><b>This log is damaged.</b> The plots and tables show what could be read");
        let _ = write!(h, ": {} messages, to {} s.", d.messages, num(d.duration_s(), 1));
        h.push_str(" <code>wingers log recover IN OUT</code> rewrites it as a complete log.<ul>");
        if d.warnings.is_empty() {
            h.push_str("<li>the file does not end with its footer and summary (a run that died, a full disk)</li>");
        }
    } else if !d.warnings.is_empty() {
        h.push_str("<div class=\"damage\"><b>Some of this log was left out</b> of the plots and tables:<ul>");
    }
    if damaged(d) || !d.warnings.is_empty() {
        for w in &d.warnings {
            let _ = write!(h, "<li>{}</li>", esc(w));
        }
        h.push_str("</ul></div>\n");
    }
    let mut facts = vec![
        format!("file <code>{}</code> ({:.2} MiB)", esc(&d.path), d.file_bytes as f64 / f64::from(1 << 20)),
        format!("{} s", num(d.duration_s(), 3)),
        format!("{} messages", d.messages),
    ];
    if let Some(seed) = d.seed {
        facts.push(format!("seed {seed}"));
    }
    if let Some(c) = &d.command {
        facts.push(format!("made by <code>{}</code>", esc(c)));
    }
    let _ = writeln!(h, "<p class=\"muted\">{}</p>", facts.join(" · "));
    h.push_str("<div class=\"grid\">\n");
    for p in s.plots {
        h.push_str(if p.wide { "<figure class=\"wide\">\n" } else { "<figure>\n" });
        let _ = writeln!(h, "<h3>{}</h3>", esc(p.title));
        match &p.body {
            PlotBody::Svg(_) => {
                let _ = writeln!(h, "<img src=\"{}/{}.svg\" alt=\"{}\">", s.anchor, p.slug, esc(p.title));
            }
            PlotBody::Empty(reason) => {
                let _ = writeln!(h, "<p class=\"empty\">No data: {}.</p>", esc(reason));
            }
        }
        if matches!(p.body, PlotBody::Svg(_)) {
            table_for(h, p.slug, d);
        }
        h.push_str("</figure>\n");
    }
    h.push_str("</div>\n");
    topics(h, d);
}

fn table_for(h: &mut String, slug: &str, d: &LogData) {
    match slug {
        "score" => goals(h, d),
        "possession" => {}
        "behaviours" => behaviour_table(h, &behaviour_rows(d), d),
        "vision-latency" => {}
        "loop-latency" => stage_table(h, d),
        "detections" => camera_table(h, d),
        "tracking" => tracking_table(h, d),
        "radio" => radio_table(h, d),
        _ => {}
    }
}

fn goals(h: &mut String, d: &LogData) {
    let goals: Vec<_> = d.referee.iter().filter(|r| matches!(r.command, pipeline::RefereeCommand::Goal(_))).collect();
    if goals.is_empty() {
        let n = d.referee.len();
        let _ = writeln!(h, "<p class=\"muted\">No goal in {n} referee update{}.</p>", if n == 1 { "" } else { "s" });
        return;
    }
    h.push_str("<table><tr><th class=\"n\">time (s)</th><th>goal for</th><th>score (blue : yellow)</th></tr>\n");
    for g in goals {
        let team = match g.command {
            pipeline::RefereeCommand::Goal(team) => d.team_label(team),
            _ => String::new(),
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{} : {}</td></tr>",
            num(g.t_s, 2),
            esc(&team),
            g.blue,
            g.yellow
        );
    }
    h.push_str("</table>\n");
}

fn behaviour_table(h: &mut String, rows: &[BehaviourRow], d: &LogData) {
    let _ = writeln!(
        h,
        "<p class=\"muted\">{} decisions, a tick every {} ms. The success estimate is the AI's own, made when it chose the behaviour.</p>",
        d.decisions,
        num(d.tick_interval_s * 1e3, 1)
    );
    h.push_str("<table><tr><th>behaviour</th><th class=\"n\">depth</th><th class=\"n\">in the tree (% of ticks)</th>");
    h.push_str("<th class=\"n\">robot-seconds</th><th class=\"n\">robots when used</th>");
    h.push_str("<th class=\"n\">success estimate mean</th><th class=\"n\">p10</th><th class=\"n\">p90</th></tr>\n");
    for r in rows {
        let (m, p10, p90) = r.estimate.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            esc(&r.name),
            r.depth,
            num(100.0 * r.tick_share, 1),
            num(r.robot_s, 1),
            num(r.robots_mean, 2),
            num(m, 3),
            num(p10, 3),
            num(p90, 3)
        );
    }
    h.push_str("</table>\n");
}

fn camera_table(h: &mut String, d: &LogData) {
    h.push_str("<table><tr><th>camera</th><th class=\"n\">frames</th><th class=\"n\">frames/s</th>");
    h.push_str("<th class=\"n\">robots per frame</th><th class=\"n\">ball seen (% of frames)</th>");
    h.push_str("<th class=\"n\">latency median (ms)</th><th class=\"n\">p99 (ms)</th></tr>\n");
    for (id, c) in &d.cameras {
        let s = sorted(&c.latency_ms);
        let frames = c.frames.max(1) as f64;
        let _ = writeln!(
            h,
            "<tr><td>{id}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            c.frames,
            num(c.frames as f64 / d.duration_s().max(1e-9), 1),
            num(c.robots as f64 / frames, 2),
            num(100.0 * c.frames_with_ball as f64 / frames, 1),
            num(quantile(&s, 0.5), 2),
            num(quantile(&s, 0.99), 2)
        );
    }
    h.push_str("</table>\n");
}

fn stage_table(h: &mut String, d: &LogData) {
    h.push_str("<table><tr><th>stage</th><th class=\"n\">samples</th><th class=\"n\">median (ms)</th>");
    h.push_str("<th class=\"n\">p99 (ms)</th><th class=\"n\">max (ms)</th></tr>\n");
    for (stage, v) in &d.stages {
        let s = sorted(v);
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            esc(stage),
            s.len(),
            num(quantile(&s, 0.5), 3),
            num(quantile(&s, 0.99), 3),
            num(quantile(&s, 1.0), 3)
        );
    }
    h.push_str("</table>\n");
    if !d.drops.is_empty() {
        let drops: Vec<String> = d.drops.iter().map(|(k, v)| format!("{} {v}", esc(k))).collect();
        let _ = writeln!(h, "<p class=\"muted\">Drop counters at the end: {}.</p>", drops.join(", "));
    }
}

fn tracking_table(h: &mut String, d: &LogData) {
    let robots = sorted(&d.robot_errors_mm);
    let rmse = mean(&robots.iter().map(|e| e * e).collect::<Vec<_>>()).sqrt();
    let heading_deg: Vec<f64> = d.heading_errors_rad.iter().map(|r| r.to_degrees()).collect();
    let heading = sorted(&heading_deg);
    let balls = sorted(&d.tracking.iter().filter_map(|e| e.ball_mm).collect::<Vec<_>>());
    let untracked = 100.0 * d.robots_untracked as f64 / d.robots_true.max(1) as f64;
    h.push_str("<table><tr><th></th><th class=\"n\">samples</th><th class=\"n\">median</th>");
    h.push_str("<th class=\"n\">p95</th><th class=\"n\">RMSE</th></tr>\n");
    let _ = writeln!(
        h,
        "<tr><td>robot position (mm)</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
        robots.len(),
        num(quantile(&robots, 0.5), 1),
        num(quantile(&robots, 0.95), 1),
        num(rmse, 1)
    );
    for (team, errors) in [pipeline::Team::Blue, pipeline::Team::Yellow].into_iter().zip(&d.team_errors_mm) {
        let e = sorted(errors);
        let rmse = mean(&e.iter().map(|x| x * x).collect::<Vec<_>>()).sqrt();
        let _ = writeln!(
            h,
            "<tr><td>&nbsp;&nbsp;{} (mm)</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            esc(&d.team_label(team)),
            e.len(),
            num(quantile(&e, 0.5), 1),
            num(quantile(&e, 0.95), 1),
            num(rmse, 1)
        );
    }
    let _ = writeln!(
        h,
        "<tr><td>robot heading (°)</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">–</td></tr>",
        heading.len(),
        num(quantile(&heading, 0.5), 2),
        num(quantile(&heading, 0.95), 2)
    );
    let _ = writeln!(
        h,
        "<tr><td>ball position (mm)</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">–</td></tr>",
        balls.len(),
        num(quantile(&balls, 0.5), 1),
        num(quantile(&balls, 0.95), 1)
    );
    h.push_str("</table>\n");
    let _ = writeln!(
        h,
        "<p class=\"muted\">{} ticks compared; robots on the field but not tracked: {} % of robot-ticks.</p>",
        d.tracking.len(),
        num(untracked, 1)
    );
}

fn radio_table(h: &mut String, d: &LogData) {
    let gaps: u64 = d.radio.iter().map(|p| p.missing_before).sum();
    let bytes: Vec<f64> = d.radio.iter().map(|p| p.bytes as f64).collect();
    let rate =
        d.radio.len().saturating_sub(1) as f64 / d.radio.last().map_or(0.0, |p| p.t_s - d.radio[0].t_s).max(1e-9);
    h.push_str("<table><tr><th>packets</th><th class=\"n\">rate (Hz)</th><th class=\"n\">bytes per packet</th>");
    h.push_str("<th class=\"n\">missing from the sequence</th>");
    let counters = ["radio_lost", "radio_errors", "radio_queue"];
    for c in counters {
        let _ = write!(h, "<th class=\"n\">/timing {c}</th>");
    }
    h.push_str("</tr>\n");
    let _ = write!(
        h,
        "<tr><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{gaps}</td>",
        d.radio.len(),
        num(rate, 2),
        num(mean(&bytes), 1)
    );
    for c in counters {
        let value = d.drops.get(c).map(|v| v.to_string()).unwrap_or_else(|| "–".to_owned());
        let _ = write!(h, "<td class=\"n\">{value}</td>");
    }
    h.push_str("</tr></table>\n");
    h.push_str("<p class=\"muted\">Losses: gaps in the packets' sequence numbers, and with live play the link's own counters in /timing (a packet the port refused, or one dropped before the radio thread).</p>\n");
}

fn topics(h: &mut String, d: &LogData) {
    h.push_str("<details><summary>Messages per topic</summary><table><tr><th>topic</th><th class=\"n\">messages</th><th class=\"n\">rate (Hz)</th></tr>\n");
    for (topic, n) in &d.topics {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"n\">{n}</td><td class=\"n\">{}</td></tr>",
            esc(topic),
            num(*n as f64 / d.duration_s().max(1e-9), 2)
        );
    }
    h.push_str("</table></details>\n");
}
