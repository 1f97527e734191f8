//! Pump-cycle measurement: each vacuum pump cycle's on-time, energy and litres, measured by
//! the control program from its own inputs (the pump's energy meter and the continuous
//! level of the mini hopper it draws from), scan by scan.
//!
//! The litres of a cycle are what left the source, whatever the pump does with them: a
//! container pump holds them until its flap discharges at switch-off, a direct pump conveys
//! them straight into the buffer below while on; either way, once it is off nothing more is
//! drawn from the source. So a cycle's litres are the source's drop from the scan the pump
//! started to the end of its discharge time, plus what the source's own feeder (the belt
//! conveyor into mini hopper 1, the vibration conveyor into mini hopper 2) put in meanwhile.
//! That inflow is the feeder's applied drive (belt speed × its flow per rpm; the vibration
//! conveyor on × its flow) times a factor learned from the source's rise while its pump is
//! idle and the feeder runs (nothing else moves the source then), starting at 1 (the data
//! sheet's flow). Neither the pump's kind nor any downstream level is needed.
//!
//! What it assumes, and when it is blind: the feeder's flow is proportional to its drive,
//! with a factor that changes slowly (a feeder whose own source runs dry mid-cycle reads as
//! a larger cycle); a noisy level reading enters each cycle's litres twice (start and end).
//!
//! No allocation, no clock, no panic.

use serde::Serialize;

use crate::episode::MeterCounters;

/// One finished vacuum pump cycle, measured by the control program from its own inputs: the
/// pump's energy meter and the level of the mini hopper it draws from. This is what a
/// control engineer would log per cycle, and what a priming time is judged by (J/L).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PumpCycle {
    /// On-time the cycle got (s).
    pub on_s: f64,
    /// The pump's energy over the cycle (kJ; instrument air included when the device counts
    /// it, as in the reward).
    pub energy_kj: f64,
    /// Litres it drew from its source mini hopper (the module header): the hopper's drop
    /// from the start to the end of the discharge time, plus the feeder's inflow meanwhile.
    /// Can read slightly negative on a noisy level.
    pub volume_l: f64,
    /// Plant time the discharge was complete (s).
    pub at_s: f64,
    /// Every input the measurement used was good.
    pub good: bool,
    /// An interlock switched the pump off before its priming time was up: the cycle says
    /// what the interlock did, not what the priming time would have given.
    pub cut_short: bool,
}

/// One pump's cycles over a run, as the control program measured them ([`PumpCycle`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PumpCycleTotals {
    /// Cycles measured to the end of their discharge.
    pub cycles: u64,
    /// Of which an interlock cut short.
    pub cut_short: u64,
    /// Of which a reading was not good (not in the sums below).
    pub not_good: u64,
    /// Sum of the good cycles' on-times (s).
    pub on_s: f64,
    /// Sum of the good cycles' energy (kJ).
    pub energy_kj: f64,
    /// Sum of the litres the good cycles discharged.
    pub volume_l: f64,
}

impl PumpCycleTotals {
    pub(super) fn add(&mut self, c: &PumpCycle) {
        self.cycles += 1;
        self.cut_short += u64::from(c.cut_short);
        if c.good {
            self.on_s += c.on_s;
            self.energy_kj += c.energy_kj;
            self.volume_l += c.volume_l;
        } else {
            self.not_good += 1;
        }
    }

    /// Mean on-time of the good cycles (s).
    pub fn mean_on_s(&self) -> Option<f64> {
        let n = self.cycles - self.not_good;
        (n > 0).then(|| self.on_s / n as f64)
    }

    /// Energy per litre over the good cycles (J/L).
    pub fn j_per_l(&self) -> Option<f64> {
        (self.volume_l > 1e-3).then(|| 1000.0 * self.energy_kj / self.volume_l)
    }
}

/// Sources' inflow windows shorter than this (nominal litres) are not learned from: the
/// level's resolution and noise would dominate.
const MIN_WINDOW_L: f64 = 0.2;

/// Weight of the past in the inflow factor per learned window (exponential forgetting: the
/// factor follows a feeder whose flow drifts within some tens of windows).
const FORGET: f64 = 0.9;

/// The source feeder's flow as a factor on its nominal flow, learned from idle windows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct InflowFactor {
    /// Forgetting sums of the measured rise and the nominal inflow over the windows (L).
    rise_l: f64,
    nominal_l: f64,
}

impl InflowFactor {
    /// The factor: measured over nominal, 1 (the data sheet) until a window was learned.
    fn get(&self) -> f64 {
        if self.nominal_l >= MIN_WINDOW_L {
            (self.rise_l / self.nominal_l).max(0.0)
        } else {
            1.0
        }
    }

    fn learn(&mut self, rise_l: f64, nominal_l: f64) {
        if nominal_l >= MIN_WINDOW_L && rise_l.is_finite() {
            self.rise_l = FORGET * self.rise_l + rise_l;
            self.nominal_l = FORGET * self.nominal_l + nominal_l;
        }
    }
}

/// Where a pump's cycle is. (The cycle's meter reading makes it the larger variant; boxing
/// it would allocate in the scan.)
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
enum Phase {
    /// No cycle: an inflow window since the source read `level_l`.
    Idle {
        level_l: Option<f64>,
        /// The feeder's nominal inflow since then (L).
        inflow_l: f64,
    },
    /// A cycle from its start to the end of its discharge time.
    Cycle {
        since_s: f64,
        /// Switched off at (s).
        off_s: Option<f64>,
        meters: Option<MeterCounters>,
        energy_kj: Option<f64>,
        level_l: Option<f64>,
        /// The feeder's nominal inflow since the start (L).
        inflow_l: f64,
        cut_short: bool,
    },
}

/// Measures one pump's cycles, scan by scan (see the module header).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct CycleMeter {
    phase: Phase,
    last_s: Option<f64>,
    factor: InflowFactor,
}

impl Default for CycleMeter {
    fn default() -> Self {
        CycleMeter {
            phase: Phase::Idle {
                level_l: None,
                inflow_l: 0.0,
            },
            last_s: None,
            factor: InflowFactor::default(),
        }
    }
}

impl CycleMeter {
    /// Advance by one scan. `started` / `ended` are this scan's sequence events (`forced`:
    /// the end was an interlock's); `source_l` (the source mini hopper's litres) and
    /// `meters` are as read this scan; `inflow_l_per_s` is the source feeder's nominal flow
    /// over the previous scan (its applied drive times its data-sheet flow); `energy_kj`
    /// gives the pump's energy between two readings (None: not measurable). Returns a cycle
    /// whose discharge time ended this scan.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn scan(
        &mut self,
        now_s: f64,
        started: bool,
        ended: Option<f64>,
        forced: bool,
        discharge_s: f64,
        meters: Option<MeterCounters>,
        source_l: Option<f64>,
        inflow_l_per_s: f64,
        energy_kj: impl Fn(&MeterCounters, &MeterCounters) -> Option<f64>,
    ) -> Option<PumpCycle> {
        let dt = self.last_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_s = Some(now_s);
        let inflow = if inflow_l_per_s.is_finite() {
            inflow_l_per_s.max(0.0) * dt
        } else {
            0.0
        };
        let mut done = None;
        match &mut self.phase {
            Phase::Idle { level_l, inflow_l } => {
                *inflow_l += inflow;
                if level_l.is_none() {
                    // A window starts at a good reading.
                    *level_l = source_l;
                    *inflow_l = 0.0;
                }
            }
            Phase::Cycle { inflow_l, .. } => *inflow_l += inflow,
        }
        if let Phase::Cycle {
            since_s,
            off_s: Some(off_s),
            energy_kj: e,
            level_l: l0,
            inflow_l,
            cut_short,
            ..
        } = self.phase
            && now_s + 1e-9 >= off_s + discharge_s
        {
            let inflow_l = self.factor.get() * inflow_l;
            let volume = match (l0, source_l) {
                (Some(l0), Some(l1)) => Some(l0 - l1 + inflow_l),
                _ => None,
            };
            done = Some(PumpCycle {
                on_s: off_s - since_s,
                energy_kj: e.unwrap_or(0.0),
                volume_l: volume.unwrap_or(0.0),
                at_s: now_s,
                good: e.is_some() && volume.is_some(),
                cut_short,
            });
            self.phase = Phase::Idle {
                level_l: source_l,
                inflow_l: 0.0,
            };
        }
        if let (
            Some(_),
            Phase::Cycle {
                off_s: off @ None,
                meters: m0,
                energy_kj: e,
                cut_short,
                ..
            },
        ) = (ended, &mut self.phase)
        {
            *e = match (meters, *m0) {
                (Some(m1), Some(m0)) => energy_kj(&m1, &m0),
                _ => None,
            };
            *off = Some(now_s);
            *cut_short = forced;
        }
        if started {
            // The idle window that ends here: the source rose only by its feeder.
            if let Phase::Idle {
                level_l: Some(l0),
                inflow_l,
            } = self.phase
                && let Some(l1) = source_l
            {
                self.factor.learn(l1 - l0, inflow_l);
            }
            self.phase = Phase::Cycle {
                since_s: now_s,
                off_s: None,
                meters,
                energy_kj: None,
                level_l: source_l,
                inflow_l: 0.0,
                cut_short: false,
            };
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source fed at `real` L/s while its feeder is said to give `nominal`, idle for
    /// `idle_scans`, then a cycle drawing 0.5 L/s for 40 scans of 0.1 s (2 L, the feeder
    /// running throughout) and its 0.5 s discharge time; returns the cycle's litres.
    fn cycle_litres(nominal: f64, real: f64, idle_scans: u32) -> f64 {
        let dt = 0.1;
        let mut meter = CycleMeter::default();
        let mut level = 5.0;
        let start = idle_scans;
        for k in 0..=start + 45 {
            let now = f64::from(k) * dt;
            let started = k == start;
            let ended = (k == start + 40).then_some(4.0);
            let done = meter.scan(
                now,
                started,
                ended,
                false,
                0.5,
                Some(MeterCounters::default()),
                Some(level),
                nominal,
                |_, _| Some(0.0),
            );
            if let Some(c) = done {
                assert!(c.good && (c.on_s - 4.0).abs() < 1e-9);
                return c.volume_l;
            }
            let pumping = (start..start + 40).contains(&k);
            level += real * dt - if pumping { 0.5 * dt } else { 0.0 };
        }
        f64::NAN
    }

    #[test]
    fn the_feeder_inflow_factor_is_learned_while_idle() {
        // (nominal L/s, real L/s, idle scans, litres expected): the inflow over the cycle
        // (4.5 s) is corrected by the factor learned in the idle window before it; a window
        // below 0.2 nominal litres is not learned from (the data sheet's factor 1 stays).
        let table = [
            (0.3, 0.3, 100, 2.0),
            (0.3, 0.27, 100, 2.0),
            (0.3, 0.33, 100, 2.0),
            (0.0, 0.0, 100, 2.0),
            // 0.3 L/s × 0.5 s = 0.15 L window: factor 1, the cycle reads 0.3 × 0.1 × 4.5 =
            // 0.135 L high.
            (0.3, 0.27, 5, 2.135),
        ];
        for (nominal, real, idle, want) in table {
            let got = cycle_litres(nominal, real, idle);
            assert!(
                (got - want).abs() < 1e-9,
                "nominal {nominal}, real {real}, idle {idle}: {got} L, want {want}"
            );
        }
    }
}
