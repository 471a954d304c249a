//! `wingers report`: one HTML page of plots and tables over one or more logs.
//!
//! Each log is read once (in parallel with rayon when there are several) into
//! a few numbers per tick and frame ([`collect`]); the plots are drawn from
//! those as SVG files ([`plot`]) beside `index.html` ([`html`]), one folder per
//! log. A log that cannot be opened stops the report with an error naming it;
//! a log with a damaged tail is reported as far as it reads, and its section
//! says so.

mod collect;
mod html;
mod plot;
mod stats;

use crate::AnalyzerError;
use collect::LogData;
use plot::{Plot, PlotBody};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What the report says about one log.
#[derive(Debug, Clone, Serialize)]
pub struct ReportedLog {
    /// The log, as given.
    pub path: String,
    /// The match in one line: preset, who played blue and yellow.
    pub match_name: String,
    /// Final blue and yellow goals, if the log has referee updates.
    pub score: Option<(u32, u32)>,
    /// First to last message, seconds.
    pub duration_s: f64,
    /// Messages read.
    pub messages: u64,
    /// Whether the whole file could be read; a damaged one is reported as far as it reads.
    pub complete: bool,
    /// Damage and anything left out, in words.
    pub warnings: Vec<String>,
    /// The SVG files written for it, relative to the output folder.
    pub plots: Vec<String>,
    /// Plots with nothing to draw, and why.
    pub empty_plots: Vec<String>,
}

/// What `wingers report` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct ReportSummary {
    /// The page.
    pub index_html: PathBuf,
    /// One per log, in the order given.
    pub logs: Vec<ReportedLog>,
}

impl std::fmt::Display for ReportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "report: {}", self.index_html.display())?;
        for log in &self.logs {
            let score = log.score.map(|(b, y)| format!("{b} : {y}")).unwrap_or_else(|| "no score".to_owned());
            writeln!(
                f,
                "  {}: {}, {score}, {:.1} s, {} messages, {} plots{}",
                log.path,
                log.match_name,
                log.duration_s,
                log.messages,
                log.plots.len(),
                if log.complete { "" } else { " (damaged: reported as far as it reads)" }
            )?;
            for empty in &log.empty_plots {
                writeln!(f, "    no plot: {empty}")?;
            }
        }
        Ok(())
    }
}

/// Writes `out_dir/index.html` and its plots for `logs`. `progress(bytes)` is called
/// with increments of the log bytes read, from several threads.
pub fn report(
    logs: &[PathBuf],
    out_dir: &Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ReportSummary, AnalyzerError> {
    if logs.is_empty() {
        return Err(AnalyzerError::ReportInput {
            path: "(none)".to_owned(),
            reason: "no log given".to_owned(),
            hint: "name one or more .mcap logs",
        });
    }
    let results: Vec<Result<(LogData, Vec<Plot>), AnalyzerError>> = logs
        .par_iter()
        .map(|path| {
            let data = collect::collect(path, progress)?;
            let plots = plot::plots(&data)?;
            Ok((data, plots))
        })
        .collect();
    // The first failure in the order given, whichever thread met it first.
    let sections: Vec<(LogData, Vec<Plot>)> = results.into_iter().collect::<Result<_, _>>()?;

    let write_error = |path: &Path, e: std::io::Error| AnalyzerError::Write {
        path: path.display().to_string(),
        reason: format!("{e}; give --out a folder you can write to"),
    };
    std::fs::create_dir_all(out_dir).map_err(|e| write_error(out_dir, e))?;
    let mut reported = Vec::new();
    let mut pages = Vec::new();
    for (i, (data, plots)) in sections.iter().enumerate() {
        let folder = section_folder(i, &data.path);
        let dir = out_dir.join(&folder);
        std::fs::create_dir_all(&dir).map_err(|e| write_error(&dir, e))?;
        let mut written = Vec::new();
        let mut empty = Vec::new();
        for p in plots {
            match &p.body {
                PlotBody::Svg(svg) => {
                    let file = dir.join(format!("{}.svg", p.slug));
                    std::fs::write(&file, svg).map_err(|e| write_error(&file, e))?;
                    written.push(format!("{folder}/{}.svg", p.slug));
                }
                PlotBody::Empty(reason) => empty.push(format!("{}: {reason}", p.title)),
            }
        }
        reported.push(ReportedLog {
            path: data.path.clone(),
            match_name: data.match_name(),
            score: data.score(),
            duration_s: data.duration_s(),
            messages: data.messages,
            complete: data.complete,
            warnings: data.warnings.clone(),
            plots: written,
            empty_plots: empty,
        });
        pages.push(html::Section { anchor: folder, data, plots });
    }
    let index = out_dir.join("index.html");
    std::fs::write(&index, html::page(&pages)).map_err(|e| write_error(&index, e))?;
    Ok(ReportSummary { index_html: index, logs: reported })
}

/// `1-div-b-33s`: the position keeps two logs of the same name apart.
fn section_folder(i: usize, path: &str) -> String {
    let stem = Path::new(path).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let clean: String =
        stem.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '-' }).collect();
    format!("{}-{clean}", i + 1)
}

/// A behaviour as the page shows it.
pub(crate) struct BehaviourRow {
    /// Its name.
    pub name: String,
    /// Smallest depth in the tree it was seen at.
    pub depth: usize,
    /// Share of decisions whose tree held it.
    pub tick_share: f64,
    /// Robots held times tick interval, summed.
    pub robot_s: f64,
    /// Robots it held on average when in the tree.
    pub robots_mean: f64,
    /// Success estimate when chosen: mean, 10th and 90th percentile.
    pub estimate: Option<(f64, f64, f64)>,
}

/// Behaviours by robot-seconds held, most first (then by name, so ties read the same every time).
pub(crate) fn behaviour_rows(data: &LogData) -> Vec<BehaviourRow> {
    let mut rows: Vec<BehaviourRow> = data
        .behaviours
        .iter()
        .map(|(name, b)| {
            let s = stats::sorted(&b.estimates);
            BehaviourRow {
                name: name.clone(),
                depth: b.depth,
                tick_share: b.ticks as f64 / data.decisions.max(1) as f64,
                robot_s: b.robot_ticks as f64 * data.tick_interval_s,
                robots_mean: b.robot_ticks as f64 / b.ticks.max(1) as f64,
                estimate: (!s.is_empty())
                    .then(|| (stats::mean(&s), stats::quantile(&s, 0.1), stats::quantile(&s, 0.9))),
            }
        })
        .collect();
    rows.sort_by(|a, b| b.robot_s.total_cmp(&a.robot_s).then_with(|| a.name.cmp(&b.name)));
    rows
}
