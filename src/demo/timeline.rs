//! The demo's picture `actuator_timelines.svg`: one episode of each controller, scan by
//! scan — the belt conveyor's speed, when vacuum pump 1, the vibration conveyor and vacuum
//! pump 2 are on, and the dosing buffer's content — one column per controller, so the
//! fixed programs' cycles and the learner's can be compared at a glance.
//!
//! The samples come from the scan loop's outcomes (the commands written, post-interlock)
//! and the scan's image (the dosing buffer's weight), recorded into a buffer allocated
//! before the run ([`Recorder::new`]): recording never allocates.

use ecoscan::eval::SensedStock;
use ecoscan::plot::{DrawError, FONT, PALETTE, Picture, drawing, frame, frame_with_y_labels};
use plotters::coord::Shift;
use plotters::prelude::*;
use runtime::image::Image;
use runtime::scan::ScanOutcome;
use serde::Serialize;

/// One scan's actuators and the dosing buffer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Plant time since the episode began (s).
    pub t_s: f64,
    /// Belt conveyor speed written (rpm).
    pub belt_conveyor_rpm: f64,
    /// Vacuum pump 1 on.
    pub vacuum_pump_1_on: bool,
    /// Vibration conveyor on.
    pub vibration_conveyor_on: bool,
    /// Vacuum pump 2 on.
    pub vacuum_pump_2_on: bool,
    /// Dosing buffer 3's content as its weighing cell shows it (L).
    pub buffer_3_l: f64,
}

/// The samples of one episode, in a buffer of fixed capacity.
#[derive(Debug, Clone, Serialize)]
pub struct Recorder {
    /// Plant time of the episode's start (s).
    #[serde(skip)]
    start_s: f64,
    /// The samples, at most the capacity given to [`Recorder::new`].
    pub samples: Vec<Sample>,
}

impl Recorder {
    /// A recorder for up to `scans` samples (the buffer is allocated here, once).
    pub fn new(scans: usize) -> Recorder {
        Recorder {
            start_s: f64::NAN,
            samples: Vec::with_capacity(scans),
        }
    }

    /// Record one scan; beyond the capacity the scan is dropped (never a reallocation).
    pub fn record(&mut self, outcome: &ScanOutcome, image: &Image, stock: &SensedStock) {
        if self.samples.len() == self.samples.capacity() {
            return;
        }
        if self.samples.is_empty() {
            self.start_s = outcome.plant_time_s;
        }
        let c = &outcome.commands;
        self.samples.push(Sample {
            t_s: outcome.plant_time_s - self.start_s,
            belt_conveyor_rpm: c.belt_conveyor_rpm,
            vacuum_pump_1_on: c.vacuum_pump_1_on,
            vibration_conveyor_on: c.vibration_conveyor_on,
            vacuum_pump_2_on: c.vacuum_pump_2_on,
            buffer_3_l: stock.stock(image).buffer_3_l,
        });
    }
}

/// One column of the picture.
pub struct Column<'a> {
    /// Controller.
    pub name: &'a str,
    /// Which episode (for the column's caption).
    pub episode: usize,
    /// Its samples.
    pub samples: &'a [Sample],
}

/// The actuator timelines of one episode per controller.
pub struct ActuatorTimelines<'a> {
    /// One column per controller.
    pub columns: Vec<Column<'a>>,
    /// The scan cycle (s): the width of an "on" bar.
    pub cycle_s: f64,
    /// The belt conveyor's top speed (rpm): the speed axis.
    pub belt_max_rpm: f64,
    /// The dosing buffer's capacity (L): the content axis.
    pub buffer_3_max_l: f64,
}

/// The on/off lanes, bottom to top.
const LANES: [&str; 3] = ["vacuum pump 2", "vibration conveyor", "vacuum pump 1"];

impl Picture for ActuatorTimelines<'_> {
    fn size(&self) -> (u32, u32) {
        (420 * self.columns.len().max(1) as u32, 760)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        let body = root
            .titled(
                "One 15 s episode of each controller, scan by scan (commands after the interlocks)",
                (FONT, 20),
            )
            .map_err(drawing)?;
        let columns = body.split_evenly((1, self.columns.len().max(1)));
        for (k, (area, col)) in columns.iter().zip(&self.columns).enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let area = area
                .titled(
                    &format!("{}, episode {}", col.name, col.episode),
                    (FONT, 16),
                )
                .map_err(drawing)?;
            let rows = area.split_evenly((3, 1));
            let t_end = col
                .samples
                .last()
                .map_or(1.0, |s| s.t_s + self.cycle_s)
                .max(1.0);
            // Belt speed.
            let mut belt = frame(
                &rows[0],
                None,
                (0.0..t_end, "s"),
                (0.0..self.belt_max_rpm * 1.05, "belt conveyor rpm"),
            )?;
            belt.draw_series(LineSeries::new(
                col.samples.iter().map(|s| (s.t_s, s.belt_conveyor_rpm)),
                colour.stroke_width(2),
            ))
            .map_err(drawing)?;
            // On times: one lane per on/off actuator.
            // The lanes are named on the chart; no numbers on their axis.
            let mut lanes = frame_with_y_labels(
                &rows[1],
                None,
                (0.0..t_end, "s"),
                (-0.5..LANES.len() as f64 - 0.5, "on"),
                Some(&|_| String::new()),
            )?;
            for (lane, name) in LANES.iter().enumerate() {
                let y = lane as f64;
                let on = |s: &Sample| match lane {
                    0 => s.vacuum_pump_2_on,
                    1 => s.vibration_conveyor_on,
                    _ => s.vacuum_pump_1_on,
                };
                lanes
                    .draw_series(col.samples.iter().filter(|s| on(s)).map(|s| {
                        Rectangle::new(
                            [(s.t_s, y - 0.3), (s.t_s + self.cycle_s, y + 0.3)],
                            colour.mix(0.8).filled(),
                        )
                    }))
                    .map_err(drawing)?;
                lanes
                    .draw_series([Text::new(
                        *name,
                        (0.2, y + 0.45),
                        (FONT, 12).into_font().color(&BLACK),
                    )])
                    .map_err(drawing)?;
            }
            // The dosing buffer.
            let mut buffer = frame(
                &rows[2],
                None,
                (0.0..t_end, "s of the episode"),
                (0.0..self.buffer_3_max_l * 1.05, "dosing buffer L"),
            )?;
            buffer
                .draw_series(LineSeries::new(
                    col.samples.iter().map(|s| (s.t_s, s.buffer_3_l)),
                    colour.stroke_width(2),
                ))
                .map_err(drawing)?;
        }
        Ok(())
    }
}
