//! Pump-cycle measurement: each vacuum pump cycle's on-time, energy and litres, measured by
//! the control program from its own inputs (the pump's energy meter and the level of the
//! buffer it discharges into), scan by scan. No allocation, no clock, no panic.

use serde::Serialize;

use crate::episode::MeterCounters;

/// One finished vacuum pump cycle, measured by the control program from its own inputs: the
/// pump's energy meter and the level of the buffer it discharges into. This is what a
/// control engineer would log per cycle, and what a priming time is judged by (J/L).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PumpCycle {
    /// On-time the cycle got (s).
    pub on_s: f64,
    /// The pump's energy over the cycle (kJ; instrument air included when the device counts
    /// it, as in the reward).
    pub energy_kj: f64,
    /// Litres it discharged: the rise of the downstream buffer (pump 1: buffer 2 level;
    /// pump 2: dosing buffer 3 weight ÷ bulk density) over the discharge, plus that buffer's
    /// outflow over the same time: the time its outflow ran (vibration conveyor applied on;
    /// the rotary feeder always) at the rate the buffer fell per second of outflow while the
    /// pump was on (nothing else feeds it then). Can read slightly negative on a noisy level.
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

/// Measures the pump cycles, scan by scan (see [`PumpCycle`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
// The meters at a cycle's start are held inline (the scan allocates nothing): two of these
// per control program.
#[allow(clippy::large_enum_variant)]
pub(super) enum CycleMeter {
    #[default]
    Idle,
    On {
        since_s: f64,
        last_s: f64,
        meters: Option<MeterCounters>,
        level_l: Option<f64>,
        /// Time the downstream buffer's outflow ran while the pump was on (s).
        drain_s: f64,
    },
    Discharging {
        since_s: f64,
        off_s: f64,
        last_s: f64,
        until_s: f64,
        energy_kj: Option<f64>,
        level_off_l: Option<f64>,
        outflow_l_per_s: Option<f64>,
        /// Time the outflow ran during the discharge (s).
        drain_s: f64,
        cut_short: bool,
    },
}

impl CycleMeter {
    /// Advance by one scan. `started` / `ended` are this scan's sequence events (`forced`: the
    /// end was an interlock's); `level_l`
    /// (the downstream buffer's litres) and `meters` are as read this scan; `drain_on` says
    /// whether the downstream buffer's outflow ran over the previous scan (vibration conveyor
    /// applied on for buffer 2; the demand's rotary feeder, always, for buffer 3); `energy_kj`
    /// gives the pump's energy between two readings (None: not measurable). Returns a cycle
    /// whose discharge completed this scan.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn scan(
        &mut self,
        now_s: f64,
        started: bool,
        ended: Option<f64>,
        forced: bool,
        discharge_s: f64,
        meters: Option<MeterCounters>,
        level_l: Option<f64>,
        drain_on: bool,
        energy_kj: impl Fn(&MeterCounters, &MeterCounters) -> Option<f64>,
    ) -> Option<PumpCycle> {
        let mut done = None;
        match self {
            CycleMeter::On {
                last_s, drain_s, ..
            }
            | CycleMeter::Discharging {
                last_s, drain_s, ..
            } => {
                if drain_on {
                    *drain_s += (now_s - *last_s).max(0.0);
                }
                *last_s = now_s;
            }
            CycleMeter::Idle => {}
        }
        if let CycleMeter::Discharging {
            since_s,
            off_s,
            until_s,
            energy_kj: e,
            level_off_l,
            outflow_l_per_s,
            drain_s,
            cut_short,
            ..
        } = *self
            && now_s + 1e-9 >= until_s
        {
            let volume = match (level_l, level_off_l, outflow_l_per_s) {
                (Some(after), Some(off), Some(rate)) => Some(after - off + rate * drain_s),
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
            *self = CycleMeter::Idle;
        }
        if let (
            Some(_),
            CycleMeter::On {
                since_s,
                meters: m0,
                level_l: l0,
                drain_s,
                ..
            },
        ) = (ended, *self)
        {
            let energy = match (meters, m0) {
                (Some(m1), Some(m0)) => energy_kj(&m1, &m0),
                _ => None,
            };
            // Nothing feeds the downstream buffer while its pump holds its load, so its fall
            // over the on-time is its outflow, at this rate while the outflow runs.
            let rate = match (level_l, l0) {
                (Some(l1), Some(l0)) if drain_s > 0.0 => Some(((l0 - l1) / drain_s).max(0.0)),
                (Some(_), Some(_)) => Some(0.0),
                _ => None,
            };
            *self = CycleMeter::Discharging {
                since_s,
                off_s: now_s,
                last_s: now_s,
                until_s: now_s + discharge_s,
                energy_kj: energy,
                level_off_l: level_l,
                outflow_l_per_s: rate,
                drain_s: 0.0,
                cut_short: forced,
            };
        }
        if started {
            *self = CycleMeter::On {
                since_s: now_s,
                last_s: now_s,
                meters,
                level_l,
                drain_s: 0.0,
            };
        }
        done
    }
}
