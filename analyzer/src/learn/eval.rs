//! `wingers eval match --policy`: learned against unlearned over the same
//! held-out seeds, per opponent style, in parallel, with a paired test; and
//! the learning curve as SVG.

use super::stats::{PairedTest, paired_t_test};
use crate::AnalyzerError;
use pipeline::Team;
use pipeline::TimeNs;
use pipeline::ai::Policy;
use rayon::prelude::*;
use recorder::play::{MatchResult, MatchSetup, TournamentSummary, play_unrecorded, summarise};
use recorder::sim::{OpponentStyle, Preset};
use std::collections::BTreeSet;
use std::path::Path;

/// A way of playing: a name and, per opponent style, the policy (`None`: none).
#[derive(Debug, Clone)]
pub struct Variant {
    /// For reports, e.g. `learned` or `baseline`.
    pub name: String,
    /// The policy against each style, in the order of the styles played.
    pub policies: Vec<Option<Policy>>,
}

/// What every match of a grid shares.
#[derive(Debug, Clone)]
pub struct Grid {
    /// The field.
    pub preset: Preset,
    /// Opponent styles.
    pub styles: Vec<OpponentStyle>,
    /// Seeds, the same for every variant and style.
    pub seeds: Vec<u64>,
    /// Match length (`None`: the preset's two halves).
    pub duration: Option<TimeNs>,
    /// Behaviours switched off.
    pub disabled: BTreeSet<String>,
}

/// Plays every variant against every style on every seed, in parallel (each match depends on its seed
/// alone, so the thread count changes nothing); results `[variant][style][seed]`.
/// `progress(done, total)` after each match.
pub fn play_grid(
    grid: &Grid,
    variants: &[Variant],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Vec<Vec<MatchResult>>>, AnalyzerError> {
    let mut jobs = Vec::new();
    for v in 0..variants.len() {
        for s in 0..grid.styles.len() {
            for &seed in &grid.seeds {
                jobs.push((v, s, seed));
            }
        }
    }
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let flat: Vec<MatchResult> = jobs
        .par_iter()
        .map(|&(v, s, seed)| {
            let mut setup = MatchSetup::new(grid.preset.clone(), seed, Team::Blue, grid.styles[s]);
            setup.pipeline.ai.disabled = grid.disabled.clone();
            if let Some(p) = variants[v].policies.get(s).cloned().flatten() {
                setup.pipeline.ai.policy = p;
            }
            let r = play_unrecorded(setup, grid.duration);
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
            r
        })
        .collect::<Result<_, _>>()?;
    let mut it = flat.into_iter();
    Ok(variants
        .iter()
        .map(|_| grid.styles.iter().map(|_| it.by_ref().take(grid.seeds.len()).collect()).collect())
        .collect())
}

/// One style: the learned and the baseline tournaments and their paired comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StyleComparison {
    /// The opponent's style.
    pub opponent: String,
    /// The learned side.
    pub learned: TournamentSummary,
    /// The baseline.
    pub baseline: TournamentSummary,
    /// Goal difference, learned minus baseline, paired by seed.
    pub goal_difference: PairedTest,
    /// Wins (1 a win, 0 otherwise), learned minus baseline, paired by seed.
    pub wins: PairedTest,
    /// Each match's seed and goal difference on either side, so that runs over the same seeds (two
    /// policies against the same baseline) can be paired with each other afterwards.
    pub per_seed: Vec<SeedResult>,
}

/// One seed's goal difference on either side of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SeedResult {
    /// The match seed.
    pub seed: u64,
    /// Our goals minus theirs, learned side.
    pub learned: i64,
    /// The same, baseline.
    pub baseline: i64,
}

/// The comparison of `learned` with `baseline`, played on `seeds` in that order.
pub fn compare(
    opponent: OpponentStyle,
    seeds: &[u64],
    learned: &[MatchResult],
    baseline: &[MatchResult],
) -> StyleComparison {
    let gd_of = |r: &MatchResult| i64::from(r.goals_for) - i64::from(r.goals_against);
    let gd = |rs: &[MatchResult]| rs.iter().map(|r| gd_of(r) as f64).collect::<Vec<_>>();
    let won =
        |rs: &[MatchResult]| rs.iter().map(|r| f64::from(u8::from(r.goals_for > r.goals_against))).collect::<Vec<_>>();
    let per_seed = seeds
        .iter()
        .zip(learned.iter().zip(baseline))
        .map(|(&seed, (l, b))| SeedResult { seed, learned: gd_of(l), baseline: gd_of(b) })
        .collect();
    StyleComparison {
        opponent: format!("{opponent:?}").to_lowercase(),
        learned: summarise(learned),
        baseline: summarise(baseline),
        goal_difference: paired_t_test(&gd(learned), &gd(baseline)),
        wins: paired_t_test(&won(learned), &won(baseline)),
        per_seed,
    }
}

/// One point of the learning curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// Training matches per opponent style the policy was fitted on (0: no policy).
    pub training_matches: usize,
    /// The opponent's style.
    pub opponent: String,
    /// Mean goal difference over the held-out seeds.
    pub goal_difference_mean: f64,
    /// Its 95 % interval.
    pub goal_difference_ci95: (f64, f64),
    /// Win rate.
    pub win_rate: f64,
}

/// Writes the learning curve (goal difference against training matches, one line per style, 95 %
/// intervals as bars) as SVG.
pub fn curve_svg(points: &[CurvePoint], path: &Path) -> Result<(), AnalyzerError> {
    use plotters::prelude::*;
    let bad = |reason: String| AnalyzerError::Write { path: path.display().to_string(), reason };
    let mut styles: Vec<&str> = points.iter().map(|p| p.opponent.as_str()).collect();
    styles.dedup();
    let styles: Vec<&str> = styles.into_iter().collect::<BTreeSet<_>>().into_iter().collect();
    let x_max = points.iter().map(|p| p.training_matches).max().unwrap_or(1).max(1) as f64;
    let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        y_lo = y_lo.min(p.goal_difference_ci95.0);
        y_hi = y_hi.max(p.goal_difference_ci95.1);
    }
    if !(y_lo.is_finite() && y_hi.is_finite()) {
        (y_lo, y_hi) = (-1.0, 1.0);
    }
    let pad = ((y_hi - y_lo) * 0.1).max(0.25);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        let draw = |e: String| bad(format!("cannot draw the curve: {e}"));
        root.fill(&WHITE).map_err(|e| draw(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Learning curve: goal difference on held-out seeds", ("sans-serif", 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.03 * x_max..x_max * 1.05, (y_lo - pad)..(y_hi + pad))
            .map_err(|e| draw(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("training matches per opponent style")
            .y_desc("goal difference per match (95 % CI)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            // Rounding keeps a tick at zero from reading -0.0.
            .y_label_formatter(&|y| format!("{:+.1}", (y * 10.0).round() / 10.0 + 0.0))
            .draw()
            .map_err(|e| draw(e.to_string()))?;
        chart
            .draw_series(LineSeries::new(vec![(-0.03 * x_max, 0.0), (x_max * 1.05, 0.0)], BLACK.mix(0.3)))
            .map_err(|e| draw(e.to_string()))?;
        let colours = [BLUE, RED, GREEN, MAGENTA, CYAN];
        for (i, style) in styles.iter().enumerate() {
            let colour = colours[i % colours.len()];
            let mut series: Vec<&CurvePoint> = points.iter().filter(|p| p.opponent == *style).collect();
            series.sort_by_key(|p| p.training_matches);
            // Bars a little apart per style, so overlapping intervals stay readable.
            let dx = (i as f64 - (styles.len() as f64 - 1.0) / 2.0) * 0.006 * x_max;
            let line: Vec<(f64, f64)> =
                series.iter().map(|p| (p.training_matches as f64 + dx, p.goal_difference_mean)).collect();
            chart
                .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
                .map_err(|e| draw(e.to_string()))?
                .label(format!("vs {style}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            chart
                .draw_series(line.iter().map(|&(x, y)| Circle::new((x, y), 4, colour.filled())))
                .map_err(|e| draw(e.to_string()))?;
            chart
                .draw_series(series.iter().map(|p| {
                    let x = p.training_matches as f64 + dx;
                    PathElement::new(vec![(x, p.goal_difference_ci95.0), (x, p.goal_difference_ci95.1)], colour)
                }))
                .map_err(|e| draw(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| draw(e.to_string()))?;
        root.present().map_err(|e| draw(e.to_string()))?;
    }
    std::fs::write(path, svg).map_err(|e| bad(format!("cannot write it: {e}")))
}

/// Plays `learned` against `baseline` over the grid and compares them per style.
pub fn evaluate(
    grid: &Grid,
    learned: &Variant,
    baseline: &Variant,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<StyleComparison>, AnalyzerError> {
    let results = play_grid(grid, &[learned.clone(), baseline.clone()], progress)?;
    Ok(grid
        .styles
        .iter()
        .enumerate()
        .map(|(s, style)| compare(*style, &grid.seeds, &results[0][s], &results[1][s]))
        .collect())
}

/// The learning curve: for each count in `points`, a policy fitted on the first that many training logs
/// of each opponent (0: no policy) played over the grid; `online` turns on updates during the matches.
pub fn learning_curve(
    grid: &Grid,
    experience: &[super::LogExperience],
    options: &super::LearnOptions,
    points: &[usize],
    online: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<CurvePoint>, AnalyzerError> {
    let variants: Vec<Variant> = points
        .iter()
        .map(|&n| {
            let policies = grid
                .styles
                .iter()
                .map(|style| {
                    if n == 0 && !online {
                        return None;
                    }
                    let mut p = if n == 0 {
                        Policy::default()
                    } else {
                        let file = super::fit(&super::first_per_opponent(experience, n), options, "", "");
                        file.policy_for(Some(&style_name(*style)))
                    };
                    p.online = online;
                    Some(p)
                })
                .collect();
            Variant { name: format!("{n} training matches"), policies }
        })
        .collect();
    let results = play_grid(grid, &variants, progress)?;
    let mut out = Vec::new();
    for (v, &n) in points.iter().enumerate() {
        for (s, style) in grid.styles.iter().enumerate() {
            let summary = summarise(&results[v][s]);
            out.push(CurvePoint {
                training_matches: n,
                opponent: style_name(*style),
                goal_difference_mean: summary.goal_difference_mean,
                goal_difference_ci95: summary.goal_difference_ci95,
                win_rate: summary.win_rate,
            });
        }
    }
    Ok(out)
}

/// A style's name as the command line and the logs' metadata write it.
pub fn style_name(style: OpponentStyle) -> String {
    format!("{style:?}").to_lowercase()
}

impl std::fmt::Display for StyleComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let side = |f: &mut std::fmt::Formatter<'_>, name: &str, s: &TournamentSummary| {
            writeln!(
                f,
                "  {name:<9} won {:>3} drawn {:>3} lost {:>3}: win rate {:5.1} % (95 % CI {:.1}–{:.1} %), goal difference {:+.2} (95 % CI {:+.2} to {:+.2})",
                s.wins,
                s.draws,
                s.losses,
                100.0 * s.win_rate,
                100.0 * s.win_rate_ci95.0,
                100.0 * s.win_rate_ci95.1,
                s.goal_difference_mean,
                s.goal_difference_ci95.0,
                s.goal_difference_ci95.1
            )
        };
        writeln!(f, "against {} ({} seeds each side):", self.opponent, self.learned.matches)?;
        side(f, "learned", &self.learned)?;
        side(f, "baseline", &self.baseline)?;
        let g = &self.goal_difference;
        writeln!(
            f,
            "  paired by seed: goal difference {:+.2} per match (95 % CI {:+.2} to {:+.2}), t = {:.2}, one-sided p = {:.4}{}",
            g.mean_difference,
            g.mean_difference_ci95.0,
            g.mean_difference_ci95.1,
            g.t,
            g.p_one_sided,
            if g.p_one_sided < 0.05 { " (learned better at p < 0.05)" } else { "" }
        )?;
        let w = &self.wins;
        writeln!(
            f,
            "                  win rate {:+.1} points (95 % CI {:+.1} to {:+.1}), one-sided p = {:.4}",
            100.0 * w.mean_difference,
            100.0 * w.mean_difference_ci95.0,
            100.0 * w.mean_difference_ci95.1,
            w.p_one_sided
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each seed's goal difference is kept on both sides, in the order played, beside the paired test.
    #[test]
    fn a_comparison_keeps_each_seed() {
        let result = |goals_for, goals_against| MatchResult { goals_for, goals_against, ..MatchResult::default() };
        let learned = [result(2, 0), result(1, 1), result(0, 3)];
        let baseline = [result(1, 0), result(1, 2), result(0, 3)];
        let c = compare(OpponentStyle::Balanced, &[7, 8, 9], &learned, &baseline);
        let seeds: Vec<(u64, i64, i64)> = c.per_seed.iter().map(|s| (s.seed, s.learned, s.baseline)).collect();
        assert_eq!(seeds, vec![(7, 2, 1), (8, 0, -1), (9, -3, -3)]);
        assert!((c.goal_difference.mean_difference - 2.0 / 3.0).abs() < 1e-12);
        let json = serde_json::to_value(&c).unwrap();
        assert_eq!(json["per_seed"][1]["baseline"], -1);
    }

    /// The curve is an SVG with one legend entry per style.
    #[test]
    fn curve_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.svg");
        let mut points = Vec::new();
        for (opponent, base) in [("aggressive", 1.0), ("defensive", -2.0)] {
            for (n, gain) in [(0, 0.0), (10, 0.3), (50, 0.5)] {
                points.push(CurvePoint {
                    training_matches: n,
                    opponent: opponent.into(),
                    goal_difference_mean: base + gain,
                    goal_difference_ci95: (base + gain - 0.4, base + gain + 0.4),
                    win_rate: 0.5,
                });
            }
        }
        curve_svg(&points, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("vs aggressive") && svg.contains("vs defensive"));
    }
}
