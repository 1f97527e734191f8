//! The pictures of paper fig. 4–6: energy, volume output and reward over episodes, the
//! learned controller (mean over seeds with a ±1 sd band) against `paper-baseline` and
//! `rule` (means), as PNG and SVG (drawn with [`crate::plot`]).
//!
//! Curves are 10-episode trailing means (one episode is 15 s, shorter than a full pump-2
//! cycle pattern, so single episodes alternate between cycles).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::jobs::by_episode;
use super::{EpisodeLine, JobResult, ScenarioSummary};
use crate::eval::{Stat, trailing_means};
use crate::plot::{DrawError, FONT, PALETTE, Picture, PlotError, drawing, frame, padded_range};

const SMOOTH: usize = 10;

/// (episode, mean, sd) per episode of one controller: each seed's trailing mean, then mean
/// and sample deviation over seeds.
fn band(
    results: &[JobResult],
    controller: &str,
    f: fn(&EpisodeLine) -> f64,
) -> Vec<(f64, f64, f64)> {
    let smoothed = results
        .iter()
        .filter(|j| j.controller == controller)
        .flat_map(|j| {
            let xs: Vec<f64> = j.lines.iter().map(f).collect();
            j.lines
                .iter()
                .zip(trailing_means(&xs, SMOOTH))
                .filter_map(|(l, m)| Some((l.episode, m?)))
                .collect::<Vec<_>>()
        });
    by_episode(smoothed)
        .into_iter()
        .map(|(e, xs)| {
            let s = Stat::of(&xs);
            (f64::from(e), s.mean, s.sd)
        })
        .collect()
}

struct Figure<'a> {
    file: String,
    title: String,
    y_label: &'a str,
    f: fn(&EpisodeLine) -> f64,
    /// Horizontal reference lines: (from episode, to episode, value, label).
    limits: Vec<(f64, f64, f64, &'static str)>,
    results: &'a [JobResult],
}

impl Picture for Figure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 540)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        let learned = band(self.results, "learner", self.f);
        let base = band(self.results, "paper-baseline", self.f);
        let rule = band(self.results, "rule", self.f);
        let y = padded_range(
            learned
                .iter()
                .flat_map(|p| [p.1 - p.2, p.1 + p.2])
                .chain(base.iter().map(|p| p.1))
                .chain(rule.iter().map(|p| p.1))
                .chain(self.limits.iter().map(|l| l.2)),
            0.0,
        );
        let x_max = learned.last().map_or(1.0, |p| p.0).max(1.0);
        let mut chart = frame(
            root,
            Some(&self.title),
            (0.0..x_max, "episode (15 s)"),
            (y, self.y_label),
        )?;
        let [blue, red, green, ..] = PALETTE;
        let mut poly: Vec<(f64, f64)> = learned.iter().map(|p| (p.0, p.1 + p.2)).collect();
        poly.extend(learned.iter().rev().map(|p| (p.0, p.1 - p.2)));
        chart
            .draw_series(std::iter::once(Polygon::new(poly, blue.mix(0.2).filled())))
            .map_err(drawing)?;
        let series = [
            ("learner (mean ± sd over seeds)", &learned, blue),
            ("paper-baseline", &base, red),
            ("rule", &rule, green),
        ];
        for (name, pts, color) in series {
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(drawing)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        let mut labelled: Vec<&str> = Vec::new();
        for &(from, to, value, label) in &self.limits {
            let color = if label == "energy limit" {
                BLACK
            } else {
                RGBColor(128, 128, 128)
            };
            let to = to.min(x_max);
            let series = chart
                .draw_series(LineSeries::new(
                    [(from, value), (to, value)],
                    color.stroke_width(1),
                ))
                .map_err(drawing)?;
            if !labelled.contains(&label) {
                labelled.push(label);
                series
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(drawing)
    }
}

/// Write `fig4_energy`, `fig5_volume` and `fig6_reward` (`.png` and `.svg`) into `out`,
/// each name prefixed with `prefix`.
///
/// # Errors
/// [`PlotError`] naming the picture that could not be drawn or written.
pub fn figures(
    out: &Path,
    prefix: &str,
    results: &[JobResult],
    summary: &ScenarioSummary,
) -> Result<(), PlotError> {
    let change = summary.change_episode.map_or(f64::INFINITY, f64::from);
    let mut limits = vec![(
        0.0,
        change,
        summary.initial_energy_limit_kj_per_episode,
        "energy limit",
    )];
    if change.is_finite() {
        limits.push((
            change,
            f64::INFINITY,
            summary.energy_limit_kj_per_episode,
            "energy limit",
        ));
    }
    if (summary.attainable_limit_kj_per_episode - summary.energy_limit_kj_per_episode).abs() > 1e-6
    {
        limits.push((
            if change.is_finite() { change } else { 0.0 },
            f64::INFINITY,
            summary.attainable_limit_kj_per_episode,
            "attainable limit (priming ranges)",
        ));
    }
    let figs = [
        Figure {
            file: format!("{prefix}fig4_energy"),
            title: format!("Energy per episode ({})", summary.scenario),
            y_label: "energy, all actuators (kJ)",
            f: |l| l.energy_kj,
            limits,
            results,
        },
        Figure {
            file: format!("{prefix}fig5_volume"),
            title: format!("Volume output per episode ({})", summary.scenario),
            y_label: "volume delivered (L)",
            f: |l| l.volume_l,
            limits: Vec::new(),
            results,
        },
        Figure {
            file: format!("{prefix}fig6_reward"),
            title: format!("Reward (eq. 35) per episode ({})", summary.scenario),
            y_label: "reward",
            f: |l| l.reward,
            limits: Vec::new(),
            results,
        },
    ];
    for fig in &figs {
        crate::plot::write_png(&out.join(format!("{}.png", fig.file)), fig)?;
        crate::plot::write_svg(&out.join(format!("{}.svg", fig.file)), fig)?;
    }
    Ok(())
}
