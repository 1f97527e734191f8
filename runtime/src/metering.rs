//! How the plant's energy is metered, and the split of a module meter between the drives it
//! serves.
//!
//! Energy meters on a real plant are as often one per module as one per drive. The testbed's
//! modules (paper section 5.1): module 1 the belt conveyor; module 2 vacuum pump 1 and the
//! vibration conveyor; module 3 vacuum pump 2 and the rotary feeder. A map gives one complete
//! set ([`EnergyMetering`]): every per-drive counter (`energy_belt_conveyor`,
//! `energy_vibration_conveyor`, `energy_vacuum_pump_1`, `energy_vacuum_pump_2`,
//! `energy_rotary_feeder`), or every per-module counter (`energy_module_1..=3`); a map with
//! both uses the per-drive ones. Instrument air ([`AirMetering`], the electrical equivalent of
//! eq. 31–34) is metered when the three air counters are mapped, and then counted exactly
//! when the device's status says it counts it; otherwise it is not counted. A partial set of
//! either is refused ([`Metering::of`]), naming the missing signals and the ways to complete
//! it.
//!
//! **The split ([`ModuleSplit`]).** With per-module meters the supply energy `Σ e` of eq. 35
//! and each pump's cycle energy need the pump's share of its module's meter. Over each scan
//! interval, a pump that was commanded off draws nothing (assumed: a switched-off drive has
//! no standby draw of its own), so its module's rise is the co-metered drive's alone: that
//! teaches the co-metered drive's power, per state of it — the vibration conveyor off and on
//! (the control program commands it), the rotary feeder as one state (it runs at the
//! demand's rate, which the control program does not set). While the pump runs, its share
//! is the module's rise less that learned power times the interval, held within
//! `0..=rise`. The learned power is an exponentially weighted mean over the last
//! [`BASELINE_TAU_S`] of pump-off time, known once it rests on [`BASELINE_MIN_S`] of it.
//!
//! What it assumes: the co-metered drive draws the same power while the pump runs as it drew,
//! in the same state, while the pump was off in the last half minute or so. When it is blind: a
//! pump running while its co-metered drive's state has not yet been seen for
//! [`BASELINE_MIN_S`] with the pump off (at the start of a run; the vibration conveyor
//! switched on for the first time while pump 1 runs), a gap in the readings, or the
//! co-metered drive changing power while the pump runs (the demand's rate stepping during a
//! pump 2 cycle: the error then is that step's power times the part of the cycle after it).
//! A blind interval gives the pump the module's whole rise and is counted
//! ([`PumpShares::blind`]): every interval over it ([`crate::episode::Meters::split_blind`])
//! is flagged, and neither learned from nor credited.
//!
//! The rotary feeder's share of module 3 is therefore subtracted from `Σ e` (as with
//! per-drive meters, `Σ e` is the supply stations' energy): including it would add a term
//! the policy does not control except by starving the feeder, which a reward must not pay.
//! The device's total (`energy_total`, evaluation) and the run's kJ/L include the feeder
//! either way, so the reported energy per litre does not depend on the metering.
//!
//! Guarantees: [`ModuleSplit::scan`] allocates nothing and never panics.

use crate::control::Commands;
pub use crate::process::metering::{
    AIR, AirMetering, EnergyMetering, Metering, PER_DRIVE, PER_MODULE, PumpShares,
};
use crate::process::{MeterCounters, Signal};

/// Time constant of the co-metered drives' learned power (s of pump-off time).
pub const BASELINE_TAU_S: f64 = 3.0;

/// Pump-off time a learned power must rest on before it is used (s).
pub const BASELINE_MIN_S: f64 = 0.5;

/// The learned power of a co-metered drive in one state: decayed sums of its energy and of
/// the time it was observed alone.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Baseline {
    kj: f64,
    s: f64,
}

impl Baseline {
    fn learn(&mut self, kj: f64, dt_s: f64) {
        let k = (-dt_s / BASELINE_TAU_S).exp();
        self.kj = self.kj * k + kj;
        self.s = self.s * k + dt_s;
    }

    /// The learned power (kW), once it rests on enough time.
    fn kw(&self) -> Option<f64> {
        (self.s >= BASELINE_MIN_S).then(|| self.kj / self.s)
    }
}

/// One module meter shared by a vacuum pump and another drive: the pump's share, interval by
/// interval.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Shared {
    /// The co-metered drive's power, per state (index 0: off or the only state; 1: on).
    baseline: [Baseline; 2],
}

impl Shared {
    /// The pump's share of a module rise of `kj` over `dt_s`, the pump on or off, the other
    /// drive in `state`; None when blind (the whole rise is then the pump's).
    fn share(&mut self, kj: f64, dt_s: f64, pump_on: bool, state: usize) -> Option<f64> {
        let b = &mut self.baseline[state];
        if !pump_on {
            b.learn(kj, dt_s);
            return Some(0.0);
        }
        b.kw().map(|kw| (kj - kw * dt_s).clamp(0.0, kj.max(0.0)))
    }
}

/// The split of the module meters between the drives they serve (see the module header).
/// Owned by the scan, which hands it every reading ([`ModuleSplit::scan`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModuleSplit {
    /// Metered per module (otherwise the split does nothing).
    per_module: bool,
    /// The last good reading: plant time and module 2 and 3 counters.
    last: Option<(f64, MeterCounters)>,
    module_2: Shared,
    module_3: Shared,
    shares: PumpShares,
}

impl ModuleSplit {
    /// A split with nothing learned, for a map metered as `metering` says.
    pub fn new(metering: EnergyMetering) -> Self {
        ModuleSplit {
            per_module: metering == EnergyMetering::PerModule,
            ..ModuleSplit::default()
        }
    }

    /// The pumps' shares so far.
    pub fn shares(&self) -> &PumpShares {
        &self.shares
    }

    /// Account the interval that ends with this scan's `meters` at `now_s`, over which the
    /// actuators were commanded `applied` (the last scan's commands), and write the pumps'
    /// shares so far into `meters` ([`MeterCounters::pump_shares`]). Does nothing for a map
    /// metered per drive. A reading that is not good is skipped; the interval from the last
    /// good one to the next spans the gap and is blind.
    pub fn scan(&mut self, now_s: f64, meters: &mut Signal<MeterCounters>, applied: &Commands) {
        let m = &mut meters.value;
        let (true, Some(m2), Some(m3)) = (self.per_module, m.energy_module_2, m.energy_module_3)
        else {
            return;
        };
        if !meters.good {
            if self.last.take().is_some() {
                self.shares.blind[0] += 1;
                self.shares.blind[1] += 1;
            }
            m.pump_shares = self.shares;
            return;
        }
        if let Some((then_s, then)) = self.last
            && let (Some(p2), Some(p3)) = (then.energy_module_2, then.energy_module_3)
        {
            let dt = (now_s - then_s).max(0.0);
            let vib = usize::from(applied.vibration_conveyor_on);
            let parts = [
                (
                    &mut self.module_2,
                    m2.since(&p2) / 1000.0,
                    applied.vacuum_pump_1_on,
                    vib,
                    &mut self.shares.vacuum_pump_1_kj,
                ),
                (
                    &mut self.module_3,
                    m3.since(&p3) / 1000.0,
                    applied.vacuum_pump_2_on,
                    0,
                    &mut self.shares.vacuum_pump_2_kj,
                ),
            ];
            for (k, (shared, kj, on, state, total)) in parts.into_iter().enumerate() {
                match shared.share(kj, dt, on, state) {
                    Some(share) => *total += share,
                    None => {
                        *total += kj;
                        self.shares.blind[k] += 1;
                    }
                }
            }
        }
        self.last = Some((now_s, *m));
        m.pump_shares = self.shares;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::process::Counter;

    /// Module 2: vibration conveyor 100 W when on, 5 W standby when off; pump 1 300 W.
    /// Module 3: rotary feeder 120 W; pump 2 400 W. 100 ms intervals, 0.1 J counts.
    #[test]
    fn shares_follow_the_learned_baselines_and_say_when_blind() {
        let mut split = ModuleSplit::new(EnergyMetering::PerModule);
        let (mut e2, mut e3) = (0.0f64, 0.0f64);
        let reading = |e2: f64, e3: f64, good: bool| Signal {
            value: MeterCounters {
                energy_module_1: Some(Counter::counts(0, 0.1)),
                energy_module_2: Some(Counter::counts((e2 * 10.0).round() as u32, 0.1)),
                energy_module_3: Some(Counter::counts((e3 * 10.0).round() as u32, 0.1)),
                ..MeterCounters::default()
            },
            good,
        };
        // (scans, pump 1, vibration, pump 2, reading good) -> pump 1 kJ, pump 2 kJ added,
        // blind intervals added
        let phases = [
            // Pumps on from the start (the first reading only starts the intervals): nothing
            // learned yet, the whole rise of the 4 intervals is the pumps'.
            (5, true, true, true, true, 0.16, 0.208, [4, 4]),
            // Pumps off: the co-metered drives' power is learned (vibration on).
            (10, false, true, false, true, 0.0, 0.0, [0, 0]),
            // Pumps on again, vibration on: exact shares.
            (20, true, true, true, true, 0.6, 0.8, [0, 0]),
            // Vibration off with pump 1 on: that state is not known yet.
            (3, true, false, false, true, 0.0915, 0.0, [3, 0]),
            // Learn it, then use it.
            (10, false, false, false, true, 0.0, 0.0, [0, 0]),
            (10, true, false, false, true, 0.3, 0.0, [0, 0]),
            // A gap: blind once per pump.
            (2, true, true, true, false, 0.0, 0.0, [1, 1]),
            // The first good reading after it accounts nothing (it restarts the intervals).
            (1, true, true, true, true, 0.0, 0.0, [0, 0]),
            (10, true, true, true, true, 0.3, 0.4, [0, 0]),
        ];
        let mut last = (0.0, 0.0, [0, 0]);
        let mut t = 0.0;
        for (n, (scans, p1, vib, p2, good, want_1, want_2, want_blind)) in
            phases.into_iter().enumerate()
        {
            let applied = Commands {
                vacuum_pump_1_on: p1,
                vibration_conveyor_on: vib,
                vacuum_pump_2_on: p2,
                ..Commands::OFF
            };
            for _ in 0..scans {
                t += 0.1;
                let vib_w = if vib { 100.0 } else { 5.0 };
                e2 += 0.1 * (vib_w + if p1 { 300.0 } else { 0.0 });
                e3 += 0.1 * (120.0 + if p2 { 400.0 } else { 0.0 });
                let mut m = reading(e2, e3, good);
                split.scan(t, &mut m, &applied);
            }
            let s = split.shares();
            let got = (
                s.vacuum_pump_1_kj - last.0,
                s.vacuum_pump_2_kj - last.1,
                [s.blind[0] - last.2[0], s.blind[1] - last.2[1]],
            );
            assert!(
                (got.0 - want_1).abs() < 1e-3
                    && (got.1 - want_2).abs() < 1e-3
                    && got.2 == want_blind,
                "phase {n}: {got:?}"
            );
            last = (s.vacuum_pump_1_kj, s.vacuum_pump_2_kj, s.blind);
        }
        // Metered per drive, the split does nothing.
        let mut per_drive = ModuleSplit::new(EnergyMetering::PerDrive);
        let mut m = reading(1.0, 1.0, true);
        per_drive.scan(0.1, &mut m, &Commands::OFF);
        per_drive.scan(0.2, &mut m, &Commands::OFF);
        assert_eq!(m.value.pump_shares, PumpShares::default());
    }
}
