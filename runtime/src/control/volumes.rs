//! The volume terms of eq. 35 from sensors a plant has: litres delivered to the demand
//! (`m`), unmet demand, and overflow (`p`), estimated scan by scan from the dosing scale,
//! the level sensors and switches, the feeder's speed and the commands the control program
//! applied. No simulator truth is read (the device's volume counters are evaluation only,
//! [`crate::process`]). No allocation, no clock, no panic.
//!
//! The commands that held over the step just ended are those applied at the previous scan
//! ([`VolumeEstimator::applied`]); the readings of this scan ([`VolumeEstimator::scan`])
//! show their effect.
//!
//! ## Delivered litres: loss in weight on dosing buffer 3
//!
//! While nothing feeds buffer 3, its scale's fall ÷ bulk density (`[plant]`
//! `bulk_density_kg_per_l`) is exactly what the rotary feeder took out; differences of
//! readings telescope, so a noisy or quantised scale errs by one reading per stretch, not per
//! scan. Over those scans the outflow rate is measured (the fall summed over at least
//! [`MIN_RATE_SPAN_S`] of them, restarted every [`MAX_RATE_SPAN_S`] and whenever the
//! feeder's speed changes), with the feeder's speed when mapped. While vacuum pump 2 may be
//! feeding buffer 3 — applied on (past the first [`EVACUATION_FREE`] of its evacuation time,
//! which conveys nothing with either kind of pump), or within the discharge time
//! (`discharge_s`) after it switched off — the scale shows inflow minus
//! outflow, and the outflow is taken as the rate last measured, scaled by the feeder's speed
//! now against its speed then (the feeder's volumetric flow is proportional to its speed).
//! This covers both kinds of vacuum pump without knowing which: a container pump discharges
//! at switch-off, a direct pump conveys while on.
//!
//! Assumes: constant bulk density; the feeder's flow proportional to its speed. Blind: to a
//! change of demand while pump 2 feeds when the feeder's speed is not mapped (the rate is
//! held as last measured); before the first rate is measured (a feeding window then counts
//! only what the scale fell: all of it behind a container pump's closed flap, nothing once a
//! direct pump's inflow exceeds the demand); while the scale is not good (a stretch without feeding is recovered
//! from the readings at its ends, one with feeding at the held rate).
//!
//! ## Unmet demand
//!
//! While the dosing buffer is empty (scale at or below [`EMPTY_KG`], and the empty switch, when
//! good, agreeing) and there is demand (the feeder turns, or, without its speed, the rate last
//! measured is above zero): the demand rate (as above) times the time, less what the scale
//! says left. Blind: to demand that the feeder does not show (a feeder stopped by its own
//! controls), and to demand before any rate was measured.
//!
//! ## Overflow
//!
//! - **Mini hoppers 1 and 2**: spilling while the level reads saturated (at or above
//!   [`SATURATED_PCT`]), the overflow switch (when good) on and the hopper's inflow applied
//!   (belt conveyor; vibration conveyor). Litres: the inflow rate, learned from the level's
//!   rise while the inflow runs and the hopper's outflow pump is off (belt: per rpm; from the
//!   `[plant]` constants until measured), less the outflow pump's average rate while it is on.
//! - **Buffers 2 and 3 (a pump's discharge)**: spilling when, during vacuum pump 1's (2's)
//!   feeding window, the buffer's level (buffer 2's continuous level; buffer 3's scale ÷
//!   density) reads saturated. Litres, at the window's end: the pump's nominal load for its
//!   on-time (`[plant]` average rate × conveying time, at most its container) less what the
//!   buffer was seen to take in (its rise plus its outflow over the window: the feeder's as
//!   above; the vibration conveyor's at the rate mini hopper 2 learned). A pump conveying
//!   slower than nominal is over-estimated, faster under-estimated.
//! - Without buffer 2's level, a discharge of pump 1 ending with buffer 2's full switch on is
//!   counted as an overflow risk ([`VolumeEstimates::overflow_risks`]), not as an event: the
//!   switch says the buffer is above 80 %, not that it overflowed.
//! - Buffer 1 (filled from upstream, not by the control program): blind.
//!
//! Every overflow the sensors can see is an event ([`VolumeEstimates::overflow_events`],
//! counted at its start), whatever its litres; no event is raised while no element reads
//! saturated.

use super::{Commands, PlantConstants, ProcessInputs, PumpConstants};
use crate::episode::VolumeEstimates;

/// A dosing-scale reading at or below this counts as empty (kg): one gram, under two scans
/// of the lab plant's demand.
pub const EMPTY_KG: f64 = 0.001;
/// A level at or above this (% of the element's volume) reads saturated: at capacity.
pub const SATURATED_PCT: f64 = 99.9;
/// Shortest stretch of pure outflow the dosing buffer's outflow rate is measured over (s).
pub const MIN_RATE_SPAN_S: f64 = 2.0;
/// Shortest stretch the first outflow rate of a run is measured over (s), superseded once
/// [`MIN_RATE_SPAN_S`] is reached.
pub const FIRST_RATE_SPAN_S: f64 = 0.5;
/// Longest stretch an outflow rate is averaged over before its measurement restarts (s).
pub const MAX_RATE_SPAN_S: f64 = 10.0;
/// The part of a vacuum pump's data-sheet evacuation time (`[plant]` `evacuation_s`) taken
/// as surely conveying nothing: a margin for a pump that evacuates faster.
pub const EVACUATION_FREE: f64 = 0.8;
/// Shortest rise a mini hopper's inflow rate is learned from (s).
const MIN_RISE_S: f64 = 1.0;

/// The outflow of dosing buffer 3 through the rotary feeder, measured by loss in weight.
#[derive(Debug, Clone, Copy, Default)]
struct Dosing {
    /// The last good reading: plant time (s), weight (kg).
    last: Option<(f64, f64)>,
    /// Pump 2 may have fed buffer 3 since `last`.
    fed_since_last: bool,
    /// The pure outflow the rate is being measured over: the scale's fall (kg) and the time
    /// (s) summed over the scans nothing fed the buffer, at the feeder's speed (rpm; NaN
    /// unknown).
    span: Option<(f64, f64, f64)>,
    /// The outflow rate last measured (L/s), and the feeder's speed then (rpm; NaN unknown).
    rate: Option<(f64, f64)>,
}

impl Dosing {
    /// The demand rate now (L/s): the rate last measured, scaled by the feeder's speed.
    fn demand_l_per_s(&self, rpm: Option<f64>) -> f64 {
        match (self.rate, rpm) {
            (_, Some(now)) if now <= 0.0 => 0.0,
            (Some((q, then)), Some(now)) if then > 0.0 => q * now / then,
            (Some((q, _)), _) => q,
            (None, _) => 0.0,
        }
    }
}

/// One mini hopper's overflow: saturated level with its inflow running.
#[derive(Debug, Clone, Copy)]
struct Hopper {
    /// Inflow per unit of drive (belt: L/s per rpm; vibration conveyor: L/s per "on").
    inflow_per_unit: f64,
    /// The rise being measured: start (s), level (%), drive units.
    rise: Option<(f64, f64, f64)>,
    /// Spilling at the last scan.
    spilling: bool,
}

impl Hopper {
    fn new(inflow_per_unit: f64) -> Self {
        Hopper {
            inflow_per_unit,
            rise: None,
            spilling: false,
        }
    }

    /// One scan: `level` (% if good), `overflow` switch (if good), the inflow drive's units
    /// applied over the step (0 = off), the outflow pump applied on; returns the litres
    /// spilled over `dt` and whether a new event started.
    #[allow(clippy::too_many_arguments)]
    fn scan(
        &mut self,
        now_s: f64,
        dt: f64,
        level: Option<f64>,
        overflow: Option<bool>,
        units: f64,
        pump_on: bool,
        pump: &PumpConstants,
        volume_l: f64,
    ) -> (f64, bool) {
        let Some(level) = level.filter(|l| l.is_finite()) else {
            self.rise = None;
            return (0.0, false);
        };
        let saturated = level >= SATURATED_PCT && overflow != Some(false);
        let spilling = saturated && units > 0.0;
        // Learn the inflow from an unsaturated rise with the outflow pump off.
        if units > 0.0 && !pump_on && !saturated {
            match self.rise {
                Some((t0, l0, u0)) if u0 == units => {
                    if now_s - t0 >= MIN_RISE_S && level > l0 {
                        self.inflow_per_unit =
                            (level - l0) / 100.0 * volume_l / (now_s - t0) / units;
                    }
                }
                _ => self.rise = Some((now_s, level, units)),
            }
        } else {
            self.rise = None;
        }
        let started = spilling && !self.spilling;
        self.spilling = spilling;
        if !spilling {
            return (0.0, false);
        }
        let draw = if pump_on {
            pump.average_flow_l_per_s
        } else {
            0.0
        };
        (
            ((self.inflow_per_unit * units - draw) * dt).max(0.0),
            started,
        )
    }
}

/// A buffer fed by a vacuum pump's discharge: saturated during the pump's feeding window.
#[derive(Debug, Clone, Copy, Default)]
struct Discharge {
    /// The window open: its start (s), the buffer's content then (L) if known.
    open: Option<(f64, Option<f64>)>,
    /// The buffer's outflow over the open window (L).
    out_l: f64,
    /// Saturated at some scan of the open window.
    saturated: bool,
    /// The pump's applied on-time in the open window (s).
    on_s: f64,
}

impl Discharge {
    /// One scan: `fed` (the pump may feed the buffer over the step just ended), `on_dt` (its
    /// applied on-time in that step), `content_l` (if measured), the buffer's outflow over
    /// the step (L). Returns (litres spilled, new event).
    #[allow(clippy::too_many_arguments)]
    fn scan(
        &mut self,
        now_s: f64,
        fed: bool,
        on_dt: f64,
        content_l: Option<f64>,
        out_l: f64,
        capacity_l: f64,
        pump: &PumpConstants,
    ) -> (f64, bool) {
        let saturated = content_l.is_some_and(|v| v >= SATURATED_PCT / 100.0 * capacity_l) && fed;
        match &mut self.open {
            None if fed => {
                *self = Discharge {
                    open: Some((now_s, content_l)),
                    out_l,
                    saturated,
                    on_s: on_dt,
                };
                return (0.0, saturated);
            }
            None => return (0.0, false),
            Some(_) if fed => {
                let started = saturated && !self.saturated;
                self.out_l += out_l;
                self.on_s += on_dt;
                self.saturated |= saturated;
                return (0.0, started);
            }
            Some(_) => {}
        }
        let (_, start_l) = self.open.take().unwrap_or((now_s, None));
        if !self.saturated {
            return (0.0, false);
        }
        let conveying = (self.on_s - pump.evacuation_s).max(0.0);
        let load = (pump.average_flow_l_per_s * conveying).min(pump.capacity_l);
        let taken = match (start_l, content_l) {
            (Some(a), Some(b)) => b - a + self.out_l,
            _ => 0.0,
        };
        ((load - taken).max(0.0), false)
    }
}

/// The estimator of eq. 35's volume terms (see the module header).
#[derive(Debug, Clone, Copy)]
pub struct VolumeEstimator {
    plant: PlantConstants,
    /// Commands applied at the last scan, and its plant time.
    applied: Commands,
    applied_s: Option<f64>,
    /// Plant time pump 1 and 2 were last applied on.
    last_on_s: [Option<f64>; 2],
    /// Plant time pump 1 and 2 were switched on (while on).
    on_since_s: [Option<f64>; 2],
    dosing: Dosing,
    hoppers: [Hopper; 2],
    discharges: [Discharge; 2],
    totals: VolumeEstimates,
}

impl VolumeEstimator {
    /// An estimator for `plant`, knowing nothing measured yet.
    pub fn new(plant: &PlantConstants) -> Self {
        VolumeEstimator {
            plant: *plant,
            applied: Commands::OFF,
            applied_s: None,
            last_on_s: [None; 2],
            on_since_s: [None; 2],
            dosing: Dosing::default(),
            hoppers: [
                Hopper::new(plant.belt_conveyor.l_per_s_per_rpm()),
                Hopper::new(plant.vibration_conveyor_l_per_s),
            ],
            discharges: [Discharge::default(); 2],
            totals: VolumeEstimates::default(),
        }
    }

    /// The estimates so far (cumulative since the estimator was made).
    pub fn totals(&self) -> &VolumeEstimates {
        &self.totals
    }

    /// The commands applied at plant time `now_s` (they hold over the next step).
    pub fn applied(&mut self, now_s: f64, commands: &Commands) {
        self.applied = *commands;
        self.applied_s = Some(now_s);
        for ((last, since), on) in self
            .last_on_s
            .iter_mut()
            .zip(&mut self.on_since_s)
            .zip([commands.vacuum_pump_1_on, commands.vacuum_pump_2_on])
        {
            if on {
                *last = Some(now_s);
                since.get_or_insert(now_s);
            } else {
                *since = None;
            }
        }
    }

    /// Account the step that ended at plant time `now_s`, from this scan's `inputs`.
    pub fn scan(&mut self, now_s: f64, inputs: &ProcessInputs) {
        let Some(at) = self.applied_s else {
            // No step has run under commands this estimator saw: only take the references.
            self.dosing_scan(now_s, inputs, false);
            return;
        };
        let dt = (now_s - at).max(0.0);
        let held = self.applied;
        let discharge_s = self.plant.discharge_s + 1e-9;
        let on = [held.vacuum_pump_1_on, held.vacuum_pump_2_on];
        let evacuation_s = [
            self.plant.vacuum_pump_1.evacuation_s,
            self.plant.vacuum_pump_2.evacuation_s,
        ];
        let fed = |k: usize| {
            // The first part of a pump's evacuation conveys nothing, whichever its kind.
            let evacuating = on[k]
                && self.on_since_s[k]
                    .is_some_and(|t| now_s - t <= EVACUATION_FREE * evacuation_s[k]);
            !evacuating && self.last_on_s[k].is_some_and(|t| at - t <= discharge_s)
        };
        let fed = [fed(0), fed(1)];
        let delivered_before = self.totals.delivered_l;
        self.dosing_scan(now_s, inputs, fed[1]);
        let feeder_out_l = self.totals.delivered_l - delivered_before;
        let p = self.plant;
        let mut spilled = 0.0;
        let mut events = 0;
        for (k, (level, overflow, units, pump_on, pump)) in [
            (
                inputs.mini_hopper_1_level_pct.get(),
                inputs.mini_hopper_1_overflow.get(),
                held.belt_conveyor_rpm.max(0.0),
                held.vacuum_pump_1_on,
                &p.vacuum_pump_1,
            ),
            (
                inputs.mini_hopper_2_level_pct.get(),
                inputs.mini_hopper_2_overflow.get(),
                f64::from(u8::from(held.vibration_conveyor_on)),
                held.vacuum_pump_2_on,
                &p.vacuum_pump_2,
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let (l, e) = self.hoppers[k].scan(
                now_s,
                dt,
                level,
                overflow,
                units,
                pump_on,
                pump,
                p.mini_hopper_volume_l,
            );
            spilled += l;
            events += u64::from(e);
        }
        let buffer_2_l = p.buffer_2_l(inputs);
        let buffer_3_l = p.buffer_3_l(inputs);
        let vibration_out_l = if held.vibration_conveyor_on {
            self.hoppers[1].inflow_per_unit * dt
        } else {
            0.0
        };
        let on_dt = |on: bool| if on { dt } else { 0.0 };
        let buffer_2_was_open = self.discharges[0].open.is_some();
        let (l2, e2) = self.discharges[0].scan(
            now_s,
            fed[0],
            on_dt(held.vacuum_pump_1_on),
            buffer_2_l,
            vibration_out_l,
            p.buffer_volume_l,
            &p.vacuum_pump_1,
        );
        let (l3, e3) = self.discharges[1].scan(
            now_s,
            fed[1],
            on_dt(held.vacuum_pump_2_on),
            buffer_3_l,
            feeder_out_l,
            p.buffer_volume_l,
            &p.vacuum_pump_2,
        );
        // Without buffer 2's level, a discharge ending on its full switch is a risk.
        if buffer_2_l.is_none()
            && buffer_2_was_open
            && !fed[0]
            && inputs.buffer_2_full.get() == Some(true)
        {
            self.totals.overflow_risks += 1;
        }
        self.totals.spilled_l += spilled + l2 + l3;
        self.totals.overflow_events += events + u64::from(e2) + u64::from(e3);
    }

    /// Loss in weight on dosing buffer 3 over the step (`fed`: pump 2 may have fed it).
    fn dosing_scan(&mut self, now_s: f64, inputs: &ProcessInputs, fed: bool) {
        let d = &mut self.dosing;
        d.fed_since_last |= fed;
        let density = self.plant.bulk_density_kg_per_l;
        let Some(w) = inputs
            .buffer_3_weight_kg
            .get()
            .filter(|w| w.is_finite() && density > 0.0)
        else {
            d.span = None;
            return;
        };
        let rpm = inputs
            .rotary_feeder_speed_rpm
            .get()
            .filter(|r| r.is_finite());
        let empty = w <= EMPTY_KG && inputs.buffer_3_empty.get() != Some(false);
        if let Some((t0, w0)) = d.last.filter(|(t0, _)| now_s > *t0) {
            let dt = now_s - t0;
            let demand_l = d.demand_l_per_s(rpm) * dt;
            if d.fed_since_last {
                if empty {
                    self.totals.shortfall_l += demand_l;
                } else if d.rate.is_some() {
                    self.totals.delivered_l += demand_l;
                } else {
                    // No rate measured yet: what the scale fell is surely gone out.
                    self.totals.delivered_l += ((w0 - w) / density).max(0.0);
                }
            } else {
                let out_l = (w0 - w) / density;
                self.totals.delivered_l += out_l;
                if empty {
                    self.totals.shortfall_l += (demand_l - out_l).max(0.0);
                }
                if empty || w0 <= EMPTY_KG {
                    d.span = None;
                } else {
                    // A change of the feeder's speed starts a new measurement: a rate
                    // averaged over two speeds would be credited to the second.
                    let speed = rpm.unwrap_or(f64::NAN);
                    let same_speed = |then: f64| match rpm {
                        Some(now) => (now - then).abs() <= 1e-3 * now.abs().max(1.0),
                        None => then.is_nan(),
                    };
                    let (fall, time) = match d.span {
                        Some((fall, time, then)) if same_speed(then) => (fall, time),
                        _ => (0.0, 0.0),
                    };
                    let (fall, time) = (fall + (w0 - w), time + dt);
                    // A first, provisional rate from a shorter stretch: better than none.
                    if time >= MIN_RATE_SPAN_S || (d.rate.is_none() && time >= FIRST_RATE_SPAN_S) {
                        d.rate = Some(((fall / density / time).max(0.0), speed));
                    }
                    d.span = (time < MAX_RATE_SPAN_S).then_some((fall, time, speed));
                }
            }
        }
        d.last = Some((now_s, w));
        d.fed_since_last = false;
    }
}
