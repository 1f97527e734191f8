//! The demo's picture, `learning_curves.svg`: energy per litre over the episodes of every
//! lockstep run across the plant's change, one colour per controller, episodes numbered from
//! the change (0 = the last nominal one), so runs of different lengths line up where the
//! plant drifts (a vertical line) — each episode as a thin line, the trailing mean over the
//! comparison window in bold, and each phase's window mean (inventory-corrected, the table's
//! J/L) dashed across its side of the change, the plant's energy limit dotted in black. A legend beside the plot names each controller
//! with its two window means. Drawn with [`ecoscan::plot`] like `ecoscan train`'s figures.

use ecoscan::eval::{j_per_l, trailing_means};
use ecoscan::plot::{DrawError, FONT, PALETTE, Picture, drawing, finite_runs, frame, padded_range};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::ControllerRun;

const TITLE: &str =
    "Energy per litre, nominal then drifted plant: 15 s episodes (thin), trailing mean (bold)";
/// Width of the legend beside the plot (px).
const LEGEND_W: u32 = 190;

/// One controller's curve.
struct Curve<'a> {
    name: &'a str,
    /// Metered energy per litre of each episode (J/L; NaN without volume).
    episodes: Vec<f64>,
    /// Trailing mean of `episodes` over the comparison window.
    trailing: Vec<Option<f64>>,
    /// Episodes before the change.
    before: usize,
    /// Episodes of the comparison window.
    window: usize,
    /// The windows' inventory-corrected means (J/L): before the change, after it.
    window_mean: [f64; 2],
}

/// The learning curves of the demo's lockstep runs.
pub struct LearningCurves<'a> {
    curves: Vec<Curve<'a>>,
    /// The plant's energy limit before and after the change (J/L).
    limits: [f64; 2],
}

impl<'a> LearningCurves<'a> {
    /// The curves of `runs`, in their order, with the plant's energy `limits` before and
    /// after the change (J/L).
    pub fn of(runs: &'a [ControllerRun], limits: [f64; 2]) -> LearningCurves<'a> {
        let curves = runs
            .iter()
            .map(|r| {
                let episodes: Vec<f64> = r
                    .report
                    .episode_records
                    .iter()
                    .map(|e| j_per_l(e.energy_total_kj, e.volume_l))
                    .collect();
                let window = r.nominal.episodes.max(1);
                Curve {
                    name: r.report.controller,
                    trailing: trailing_means(&episodes, window),
                    episodes,
                    before: r.change_after_episodes as usize,
                    window: r.nominal.episodes,
                    window_mean: [r.nominal.energy_j_per_l, r.drift.energy_j_per_l],
                }
            })
            .collect();
        LearningCurves { curves, limits }
    }
}

impl Picture for LearningCurves<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 450)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        let body = root.titled(TITLE, (FONT, 20)).map_err(drawing)?;
        let (plot, legend) = body.split_horizontally(self.size().0 - LEGEND_W);
        // Episodes numbered from the change: the first nominal one of the longest run to the
        // last drifted one of the longest.
        let x_start = 1.0 - self.curves.iter().map(|c| c.before).max().unwrap_or(1) as f64;
        let x_end = self
            .curves
            .iter()
            .map(|c| c.episodes.len().saturating_sub(c.before))
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let y = padded_range(
            self.curves
                .iter()
                .flat_map(|c| c.episodes.iter().copied().chain(c.window_mean)),
            1.0,
        );
        // Up to twice the higher limit: the first episodes' start-up would squash the rest.
        let y = y.start.max(0.0)..y.end.min(2.0 * self.limits[0].max(self.limits[1]));
        let mut chart = frame(
            &plot,
            None,
            (x_start..x_end, "episode after the change"),
            (y.clone(), "J/L"),
        )?;
        chart
            .draw_series(LineSeries::new(
                [(0.5, y.start), (0.5, y.end)],
                BLACK.stroke_width(2),
            ))
            .map_err(drawing)?;
        for (from, to, limit) in [(x_start, 0.5, self.limits[0]), (0.5, x_end, self.limits[1])] {
            chart
                .draw_series(DashedLineSeries::new(
                    [(from, limit), (to, limit)],
                    2,
                    3,
                    BLACK.stroke_width(2),
                ))
                .map_err(drawing)?;
        }
        chart
            .draw_series([Text::new(
                "energy limit (dotted)",
                (x_start + 2.0, self.limits[0]),
                (FONT, 12).into_font().color(&BLACK),
            )])
            .map_err(drawing)?;
        chart
            .draw_series([Text::new(
                "plant drifts",
                (0.5, y.end),
                (FONT, 14).into_font().color(&BLACK),
            )])
            .map_err(drawing)?;
        for (k, c) in self.curves.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let numbered = |i: usize| (i + 1) as f64 - c.before as f64;
            let thin = c
                .episodes
                .iter()
                .enumerate()
                .map(|(i, &v)| (numbered(i), v));
            for run in finite_runs(thin) {
                chart
                    .draw_series(LineSeries::new(run, colour.mix(0.35).stroke_width(1)))
                    .map_err(drawing)?;
            }
            let bold = c
                .trailing
                .iter()
                .enumerate()
                .map(|(i, m)| (numbered(i), m.unwrap_or(f64::NAN)));
            for run in finite_runs(bold) {
                chart
                    .draw_series(LineSeries::new(run, colour.stroke_width(3)))
                    .map_err(drawing)?;
            }
            let sides = [
                (1.0 - c.before as f64, 0.5, c.window_mean[0]),
                (
                    0.5,
                    c.episodes.len().saturating_sub(c.before) as f64,
                    c.window_mean[1],
                ),
            ];
            for (from, to, mean) in sides {
                if mean.is_finite() {
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(from, mean), (to, mean)],
                            6,
                            4,
                            colour.stroke_width(2),
                        ))
                        .map_err(drawing)?;
                }
            }
            let ly = 30 + 40 * k as i32;
            legend
                .draw(&PathElement::new(
                    vec![(10, ly), (36, ly)],
                    colour.stroke_width(3),
                ))
                .map_err(drawing)?;
            legend
                .draw(&Text::new(c.name, (44, ly - 9), (FONT, 15)))
                .map_err(drawing)?;
            legend
                .draw(&Text::new(
                    format!(
                        "last {}: {:.0} / {:.0} J/L",
                        c.window, c.window_mean[0], c.window_mean[1]
                    ),
                    (44, ly + 8),
                    (FONT, 12),
                ))
                .map_err(drawing)?;
        }
        Ok(())
    }
}
