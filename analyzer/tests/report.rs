//! `report` on the golden corpus in `logs/`: the page and every plot are
//! written, each plot holds the log's own data (the goals and the score, the
//! behaviours the AI chose, the packet count), a plot the log has no data for
//! says so on the page instead of being drawn empty, several logs give one
//! section each in the order given, a damaged log is reported as far as it
//! reads, and a path that is no log fails with an error naming it.

use analyzer::{AnalyzerError, ReportSummary, report};
use pipeline::{Message, RefereeCommand};
use recorder::{LogReader, ReadOptions};
use std::path::{Path, PathBuf};

/// Division B, 33 s, with a goal.
const DIV_B: &str = "div-b-33s.mcap";
/// The Small Size 2005 field, our team yellow.
const SMALL: &str = "small-2005-yellow-12s.mcap";
/// The synthetic stream, the one stored log with /timing.
const SAMPLE: &str = "sample-2cam-160x120.mcap";

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../logs").join(name)
}

fn quiet(_: u64) {}

fn run(logs: &[PathBuf], out: &Path) -> ReportSummary {
    report(logs, out, &quiet).unwrap_or_else(|e| panic!("report failed: {e}"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The most points of any one `<polyline>`: a plotted series, not an axis or a tick.
fn longest_polyline(svg: &str) -> usize {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|p| p.split("points=\"").nth(1)?.split('"').next())
        .map(|points| points.split_whitespace().count())
        .max()
        .unwrap_or(0)
}

fn messages(path: &Path) -> Vec<Message> {
    LogReader::open(path, ReadOptions::default()).unwrap().map(|m| m.unwrap().message).collect()
}

#[test]
fn every_plot_of_a_match_holds_its_data() {
    let dir = tempfile::tempdir().unwrap();
    let log = golden(DIV_B);
    let summary = run(std::slice::from_ref(&log), dir.path());
    let all = messages(&log);

    let index = read(&summary.index_html);
    assert_eq!(summary.index_html, dir.path().join("index.html"));
    let reported = &summary.logs[0];
    assert!(reported.complete, "{:?}", reported.warnings);

    // The summary table: match, score, duration, messages.
    let referee: Vec<_> = all.iter().filter_map(|m| if let Message::Referee(r) = m { Some(r) } else { None }).collect();
    let last = referee.last().expect("the match has referee updates");
    let score = format!("{} : {}", last.score_blue, last.score_yellow);
    assert_eq!(reported.score, Some((last.score_blue, last.score_yellow)));
    assert_eq!(reported.messages, all.len() as u64);
    assert!(index.contains("div-b: wingers (blue) v balanced (yellow)"), "{index}");
    assert!(index.contains(&format!("<td>{score}</td>")), "the summary gives the score {score}");
    assert!(index.contains(&format!("<td class=\"n\">{}</td>", all.len())), "the summary gives the message count");
    assert!(index.contains("<td class=\"n\">33.0</td>"), "the summary gives the duration");

    // Every plot the page shows is a file beside it, with axis titles as SVG text.
    let expected = ["score", "possession", "behaviours", "vision-latency", "detections", "tracking", "radio"];
    assert_eq!(reported.plots.len(), expected.len(), "{:?}", reported.plots);
    for (file, slug) in reported.plots.iter().zip(expected) {
        assert!(file.ends_with(&format!("/{slug}.svg")), "{file}");
        assert!(index.contains(&format!("<img src=\"{file}\"")), "the page shows {file}");
        let svg = read(&dir.path().join(file));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{file} is a whole SVG");
        assert!(svg.contains("<text") && svg.contains("sans-serif"), "{file} has its labels as text");
    }
    let svg = |slug: &str| {
        read(&dir.path().join(reported.plots.iter().find(|p| p.ends_with(&format!("/{slug}.svg"))).unwrap()))
    };

    // Score: one marker and one label per goal, the score after it.
    let score_svg = svg("score");
    let goals: Vec<_> = referee.iter().filter(|r| matches!(r.command, RefereeCommand::Goal(_))).collect();
    assert!(!goals.is_empty(), "the golden match has a goal");
    assert_eq!(score_svg.matches("<circle").count(), goals.len());
    for g in &goals {
        assert!(
            score_svg.contains(&format!("{}:{}", g.score_blue, g.score_yellow)),
            "goal to {}:{}",
            g.score_blue,
            g.score_yellow
        );
    }
    assert!(score_svg.contains(&format!("{score} (blue : yellow)")));
    assert!(score_svg.contains("log time (s)") && score_svg.contains("goals"), "axis titles");

    // Possession: stacked bars in the team colours, per second of the 33 s.
    let possession = svg("possession");
    assert!(possession.matches("<rect").count() > 33, "a bar for every second");
    assert!(possession.contains("share of ticks (%)"));

    // Behaviours: every behaviour of the first decision is named, with its success marker.
    let decision = all.iter().find_map(|m| if let Message::Decision(d) = m { Some(d) } else { None }).unwrap();
    let behaviours = svg("behaviours");
    assert!(behaviours.contains(&format!("\n{}\n", decision.root.behaviour)), "the root behaviour is a label");
    for child in &decision.root.children {
        assert!(behaviours.contains(&format!("\n{}\n", child.behaviour)), "{} is a label", child.behaviour);
        assert!(index.contains(&format!("<td>{}</td>", child.behaviour)), "{} is in the table", child.behaviour);
    }
    assert!(behaviours.matches("<circle").count() > decision.root.children.len());

    // Vision latency: the simulated 35 ms delay, from capture and receive times.
    assert!(svg("vision-latency").contains("median 35.00 ms"));

    // Detections and tracking: a series with a point per second.
    for slug in ["detections", "tracking"] {
        assert!(longest_polyline(&svg(slug)) >= 30, "{slug} plots a series");
    }
    assert!(index.contains("robot position (mm)"));

    // Radio: every packet counted, none missing from the sequence.
    let packets = all.iter().filter(|m| matches!(m, Message::Radio(_))).count();
    let radio = svg("radio");
    assert!(radio.contains(&format!("packets sent ({packets})")) && radio.contains("packets lost (0)"));
    assert!(longest_polyline(&radio) >= 30);

    // No /timing in a lockstep match: the page says so where the plot would be.
    assert!(!dir.path().join("1-div-b-33s/loop-latency.svg").exists());
    assert!(index.contains("No data: no /timing in this log"), "the page says why there is no loop latency");
    assert!(reported.empty_plots.iter().any(|p| p.contains("/timing")));
}

#[test]
fn several_logs_give_one_section_each_in_the_order_given() {
    let dir = tempfile::tempdir().unwrap();
    let logs = [golden(SMALL), golden(SAMPLE), golden(DIV_B)];
    let summary = run(&logs, dir.path());
    let index = read(&summary.index_html);
    let names: Vec<_> = summary.logs.iter().map(|l| l.path.clone()).collect();
    assert_eq!(names, logs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>());
    let at = |anchor: &str| index.find(&format!("<h2 id=\"{anchor}\"")).unwrap_or_else(|| panic!("section {anchor}"));
    assert!(at("1-small-2005-yellow-12s") < at("2-sample-2cam-160x120"));
    assert!(at("2-sample-2cam-160x120") < at("3-div-b-33s"));
    assert!(index.contains("small-2005: balanced (blue) v wingers (yellow)"));

    // The sample carries /timing: its stages are plotted and tabled.
    let loop_latency = read(&dir.path().join("2-sample-2cam-160x120/loop-latency.svg"));
    assert!(loop_latency.contains("capture_to_radio") && loop_latency.contains("vision/0"));
    assert!(loop_latency.contains("latency (ms, log scale)"));
    assert!(index.contains("<td>capture_to_radio</td>"));
}

#[test]
fn a_log_with_a_damaged_tail_is_reported_as_far_as_it_reads() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden(DIV_B)).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let summary = run(std::slice::from_ref(&cut), &dir.path().join("out"));
    let reported = &summary.logs[0];
    assert!(!reported.complete);
    assert!(reported.warnings.iter().any(|w| w.contains("truncated")), "{:?}", reported.warnings);
    assert!(reported.duration_s > 10.0 && reported.duration_s < 30.0, "{}", reported.duration_s);
    assert!(reported.plots.len() >= 7, "what was read is still plotted: {:?}", reported.plots);
    let index = read(&summary.index_html);
    assert!(index.contains("This log is damaged.") && index.contains("wingers log recover"), "{index}");
    assert!(index.contains("<b>damaged</b>"), "the summary table says so too");
}

#[test]
fn a_path_that_is_no_log_fails_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-match.mcap");
    let err = report(&[golden(SMALL), missing.clone()], &dir.path().join("out"), &quiet).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, AnalyzerError::ReportInput { .. }), "{text}");
    assert!(text.contains(&missing.display().to_string()) && text.contains("no such file"), "{text}");
    assert!(text.contains("wingers sim match --out"), "says where logs come from: {text}");
    assert!(!dir.path().join("out/index.html").exists(), "no page for a run that failed");

    let not_a_log = dir.path().join("notes.mcap");
    std::fs::write(&not_a_log, "hello").unwrap();
    let text = report(std::slice::from_ref(&not_a_log), dir.path(), &quiet).unwrap_err().to_string();
    assert!(text.contains(&not_a_log.display().to_string()) && text.contains("not an MCAP file"), "{text}");
    assert!(text.contains("wingers log info"), "{text}");

    let text = report(&[dir.path().to_path_buf()], dir.path(), &quiet).unwrap_err().to_string();
    assert!(text.contains("is a folder"), "{text}");
    assert!(report(&[], dir.path(), &quiet).unwrap_err().to_string().contains("no log given"));
}

#[test]
fn a_log_with_no_match_in_it_says_so_for_every_plot() {
    use pipeline::{Tick, TimeNs};
    use recorder::{LogEntry, LogMeta, LogWriter, WriterOptions};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("ticks.mcap");
    let writer = LogWriter::create(&log, &LogMeta::new("0.1.0", "test", 1), WriterOptions::default()).unwrap();
    for tick_seq in 0..31 {
        let now_ns = TimeNs::from_millis(100 * tick_seq as i64);
        writer.write(LogEntry::at(now_ns, Message::Tick(Tick { tick_seq, now_ns }))).unwrap();
    }
    writer.finish().unwrap();

    let summary = run(std::slice::from_ref(&log), &dir.path().join("out"));
    let reported = &summary.logs[0];
    assert!(reported.plots.is_empty(), "{:?}", reported.plots);
    assert_eq!(reported.empty_plots.len(), 8, "{:?}", reported.empty_plots);
    assert_eq!(reported.score, None);
    let index = read(&summary.index_html);
    assert_eq!(index.matches("<p class=\"empty\">No data: ").count(), 8, "{index}");
    assert!(index.contains("no referee") && index.contains("<td class=\"n\">31</td>"), "{index}");
    assert!(!index.contains("<img"));
}
