//! The run's accounting in plant time, from the device's own meters: the run's totals,
//! episodes, and the reward of eq. 35 ([`eq35`], the one place it is computed).
//!
//! The device counts energy per actuator (electrical, and instrument air as an electrical
//! equivalent, eq. 31–34) and volumes delivered, spilled, short and supplied, as unsigned
//! 32-bit counters that wrap like real energy meters. A difference of two readings is
//! `now.wrapping_sub(then)` in raw counts, times the io_map scale ([`Counter::since`]); it is
//! right as long as less than 2^32 counts pass between the readings (429 MJ at 0.1 J, 4295 m³
//! at 1 mL — far beyond one episode).
//!
//! An episode is `episode_s` of plant time (15 s in the paper, section 5.4). Its record
//! ([`EpisodeRecord`]) holds the energy per actuator and in total (kJ), the volume delivered,
//! spilled and short (L) and the reward of eq. 35 over the episode:
//!
//! `r = w_m · m − w_e · Σ e − w_p · p` (paper eq. 35), with `m` the volume delivered to the
//! dosing demand (L), `Σ e` the energy of the supply stations' actuators (kJ: belt, vibration
//! conveyor, vacuum pumps 1 and 2, electrical plus air as counted by the device), and `p` the
//! overflow (spilled volume, L). A shortfall weight (default 0) can be added.
//!
//! The run's totals ([`EpisodeAccount::run`]) add up the meters' increase scan by scan, from
//! each good reading to the next, so they span a comm loss and a device restart (a reset
//! counter counts from zero, see [`Counter::since`]) and include the unfinished episode.
//!
//! Guarantees: no allocation, no clock, no panic. An episode whose meters were not good at
//! both ends, or with a non-good input scan, is marked `good: false` (its numbers are what the
//! counters said, which may be incomplete).

use serde::{Deserialize, Serialize};

/// One wrapping device counter: raw counts and the io_map scale (engineering unit per count).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Counter {
    /// Raw counter value.
    pub raw: u32,
    /// Engineering units per count.
    pub scale: f64,
}

impl Counter {
    /// The increase since `earlier`, in engineering units. The counter wraps modulo 2^32
    /// like a real meter; a difference of 2^31 counts or more is not an increase but a reset
    /// (the device restarted, e.g. after a comm loss), and the increase is then counted from
    /// zero. (2^31 counts are 214 MJ at 0.1 J or 2147 m³ at 1 mL: no increase between two
    /// readings of this plant comes near.)
    pub fn since(&self, earlier: &Counter) -> f64 {
        let d = self.raw.wrapping_sub(earlier.raw);
        let d = if d >= 1 << 31 { self.raw } else { d };
        f64::from(d) * self.scale
    }
}

pub use crate::process::MeterCounters;

impl MeterCounters {
    /// The meters' increase since `earlier`.
    pub fn since(&self, earlier: &MeterCounters) -> Meters {
        let kj = |a: &Counter, b: &Counter| a.since(b) / 1000.0;
        let belt = kj(&self.energy_belt_conveyor, &earlier.energy_belt_conveyor);
        let rotary = kj(&self.energy_rotary_feeder, &earlier.energy_rotary_feeder);
        let total = kj(&self.energy_total, &earlier.energy_total);
        let vib_e = kj(
            &self.energy_vibration_conveyor,
            &earlier.energy_vibration_conveyor,
        );
        let p1_e = kj(&self.energy_vacuum_pump_1, &earlier.energy_vacuum_pump_1);
        let p2_e = kj(&self.energy_vacuum_pump_2, &earlier.energy_vacuum_pump_2);
        let vib_a = kj(
            &self.air_energy_vibration_conveyor,
            &earlier.air_energy_vibration_conveyor,
        );
        let p1_a = kj(
            &self.air_energy_vacuum_pump_1,
            &earlier.air_energy_vacuum_pump_1,
        );
        let p2_a = kj(
            &self.air_energy_vacuum_pump_2,
            &earlier.air_energy_vacuum_pump_2,
        );
        // Per actuator, air is included exactly when the device counts it in its total.
        let air_counted = self.air_counted;
        let with_air = |e: f64, a: f64| if air_counted { e + a } else { e };
        Meters {
            energy_kj: ActuatorEnergy {
                belt_conveyor: belt,
                vibration_conveyor: with_air(vib_e, vib_a),
                vacuum_pump_1: with_air(p1_e, p1_a),
                vacuum_pump_2: with_air(p2_e, p2_a),
                rotary_feeder: rotary,
            },
            energy_total_kj: total,
            air_counted,
            delivered_l: self.volume_delivered.since(&earlier.volume_delivered),
            spilled_l: self.volume_spilled.since(&earlier.volume_spilled),
            shortfall_l: self.volume_shortfall.since(&earlier.volume_shortfall),
            supplied_l: self.volume_supplied.since(&earlier.volume_supplied),
        }
    }
}

/// Energy per actuator (kJ).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ActuatorEnergy {
    /// Belt conveyor.
    pub belt_conveyor: f64,
    /// Vibration conveyor (with air when counted).
    pub vibration_conveyor: f64,
    /// Vacuum pump 1 (with air when counted).
    pub vacuum_pump_1: f64,
    /// Vacuum pump 2 (with air when counted).
    pub vacuum_pump_2: f64,
    /// Rotary feeder (the demand's own drive).
    pub rotary_feeder: f64,
}

impl ActuatorEnergy {
    /// The supply stations' actuators (what the control program decides): all but the
    /// rotary feeder.
    pub fn supply_kj(&self) -> f64 {
        self.belt_conveyor + self.vibration_conveyor + self.vacuum_pump_1 + self.vacuum_pump_2
    }

    fn add(&mut self, o: &ActuatorEnergy) {
        self.belt_conveyor += o.belt_conveyor;
        self.vibration_conveyor += o.vibration_conveyor;
        self.vacuum_pump_1 += o.vacuum_pump_1;
        self.vacuum_pump_2 += o.vacuum_pump_2;
        self.rotary_feeder += o.rotary_feeder;
    }
}

/// The meters' increase over an interval.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Meters {
    /// Energy per actuator (kJ).
    pub energy_kj: ActuatorEnergy,
    /// The device's total counted energy (kJ), rotary feeder included.
    pub energy_total_kj: f64,
    /// Whether the device counted instrument air in its total.
    pub air_counted: bool,
    /// Volume delivered to the demand (L).
    pub delivered_l: f64,
    /// Volume spilled (L).
    pub spilled_l: f64,
    /// Demand shortfall (L).
    pub shortfall_l: f64,
    /// Volume supplied into buffer 1 (L).
    pub supplied_l: f64,
}

impl Meters {
    /// Add the increase `d` of a later interval.
    fn add(&mut self, d: &Meters) {
        self.energy_kj.add(&d.energy_kj);
        self.energy_total_kj += d.energy_total_kj;
        self.air_counted = d.air_counted;
        self.delivered_l += d.delivered_l;
        self.spilled_l += d.spilled_l;
        self.shortfall_l += d.shortfall_l;
        self.supplied_l += d.supplied_l;
    }
}

/// Weights of the reward of eq. 35.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardWeights {
    /// Per litre delivered (mass flow term `m`).
    pub per_litre_delivered: f64,
    /// Per kJ of supply-station energy (energy term `Σ e`).
    pub per_kj: f64,
    /// Per litre spilled (overflow penalty `p`).
    pub per_litre_spilled: f64,
    /// Per litre of demand shortfall (0 in the paper's form).
    pub per_litre_short: f64,
}

impl Default for RewardWeights {
    /// Assumed: a litre delivered is worth 10 kJ (about 3–4× the supply chain's best energy
    /// per litre, so delivering pays), a litre spilled costs 100.
    fn default() -> Self {
        RewardWeights {
            per_litre_delivered: 10.0,
            per_kj: 1.0,
            per_litre_spilled: 100.0,
            per_litre_short: 0.0,
        }
    }
}

impl RewardWeights {
    /// Reward of eq. 35 over the interval `m` ([`eq35`] with `m` the litres delivered), less
    /// the shortfall term.
    pub fn reward(&self, m: &Meters) -> f64 {
        let w = Eq35Weights {
            w_m: self.per_litre_delivered,
            w_e: self.per_kj,
            w_p: self.per_litre_spilled,
        };
        eq35(w, m.delivered_l, m.energy_kj.supply_kj(), m.spilled_l)
            - self.per_litre_short * m.shortfall_l
    }
}

/// The weights of eq. 35's three terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eq35Weights {
    /// `w_m`: per litre of mass flow `m`.
    pub w_m: f64,
    /// `w_e`: per kJ of supply-station energy `Σ e`.
    pub w_e: f64,
    /// `w_p`: per litre of overflow `p`.
    pub w_p: f64,
}

/// The reward of eq. 35, `r = w_m · m − w_e · Σ e − w_p · p`, for `m_litres` of mass flow,
/// `e_kj` of supply-station energy and `p_litres` of overflow (evaluated in that order, so
/// every caller gets the same bits).
pub fn eq35(weights: Eq35Weights, m_litres: f64, e_kj: f64, p_litres: f64) -> f64 {
    weights.w_m * m_litres - weights.w_e * e_kj - weights.w_p * p_litres
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EpisodeRecord {
    /// Episode number, from 0.
    pub index: u64,
    /// Plant time at its start (s).
    pub start_s: f64,
    /// Its length in plant time (s).
    pub length_s: f64,
    /// Energy per actuator (kJ).
    pub energy_by_actuator_kj: ActuatorEnergy,
    /// Supply-station energy (kJ): belt, vibration conveyor, vacuum pumps.
    pub energy_kj: f64,
    /// The device's total counted energy (kJ), rotary feeder included.
    pub energy_total_kj: f64,
    /// Volume delivered (L).
    pub volume_l: f64,
    /// Volume spilled (L).
    pub spill_l: f64,
    /// Demand shortfall (L).
    pub shortfall_l: f64,
    /// Reward of eq. 35 over the episode.
    pub reward: f64,
    /// Meters good at both ends and every input good in every scan.
    pub good: bool,
}

/// Counts over the finished episodes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EpisodeTotals {
    /// Finished episodes.
    pub episodes: u64,
    /// Of which good.
    pub good_episodes: u64,
    /// Sum of episode rewards.
    pub reward: f64,
}

/// The run's account: its totals from the meters, and plant time cut into episodes, each
/// accounted from the meters at its ends.
#[derive(Debug, Clone)]
pub struct EpisodeAccount {
    episode_s: f64,
    weights: RewardWeights,
    index: u64,
    start_s: Option<f64>,
    start_meters: Option<MeterCounters>,
    all_good: bool,
    totals: EpisodeTotals,
    last_meters: Option<MeterCounters>,
    run: Meters,
}

impl EpisodeAccount {
    /// Episodes of `episode_s` plant seconds (non-positive or non-finite: 15 s).
    pub fn new(episode_s: f64, weights: RewardWeights) -> Self {
        EpisodeAccount {
            episode_s: if episode_s.is_finite() && episode_s > 0.0 {
                episode_s
            } else {
                15.0
            },
            weights,
            index: 0,
            start_s: None,
            start_meters: None,
            all_good: true,
            totals: EpisodeTotals::default(),
            last_meters: None,
            run: Meters::default(),
        }
    }

    /// Account one scan at plant time `now_s` (`meters`: the scan's readings if good);
    /// returns the record of an episode that ended.
    ///
    /// An episode ends at the first scan at or after its start + `episode_s` (1 µs rounding
    /// allowance); that scan's meters close it and open the next.
    pub fn scan(
        &mut self,
        now_s: f64,
        meters: Option<&MeterCounters>,
        inputs_good: bool,
    ) -> Option<EpisodeRecord> {
        if let Some(now) = meters {
            if let Some(last) = &self.last_meters {
                self.run.add(&now.since(last));
            }
            self.last_meters = Some(*now);
        }
        let Some(start_s) = self.start_s else {
            self.open(now_s, meters);
            self.all_good &= inputs_good;
            return None;
        };
        if now_s + 1e-6 < start_s + self.episode_s {
            self.all_good &= inputs_good;
            return None;
        }
        let m = match (meters, self.start_meters.as_ref()) {
            (Some(end), Some(start)) => Some(end.since(start)),
            _ => None,
        };
        let good = self.all_good && m.is_some();
        let m = m.unwrap_or_default();
        let record = EpisodeRecord {
            index: self.index,
            start_s,
            length_s: now_s - start_s,
            energy_by_actuator_kj: m.energy_kj,
            energy_kj: m.energy_kj.supply_kj(),
            energy_total_kj: m.energy_total_kj,
            volume_l: m.delivered_l,
            spill_l: m.spilled_l,
            shortfall_l: m.shortfall_l,
            reward: self.weights.reward(&m),
            good,
        };
        let t = &mut self.totals;
        t.episodes += 1;
        t.good_episodes += u64::from(good);
        t.reward += record.reward;
        self.index += 1;
        self.open(now_s, meters);
        self.all_good &= inputs_good;
        Some(record)
    }

    fn open(&mut self, now_s: f64, meters: Option<&MeterCounters>) {
        self.start_s = Some(now_s);
        self.start_meters = meters.copied();
        self.all_good = true;
    }

    /// Counts over the finished episodes.
    pub fn totals(&self) -> &EpisodeTotals {
        &self.totals
    }

    /// The meters' increase over the run so far, scan by scan from each good reading to the
    /// next (`air_counted`: as last read).
    pub fn run(&self) -> &Meters {
        &self.run
    }

    /// Episode length (s).
    pub fn episode_s(&self) -> f64 {
        self.episode_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(raw: u32, scale: f64) -> Counter {
        Counter { raw, scale }
    }

    fn meters(e: u32, air: u32, total: u32, ml: [u32; 3], air_counted: bool) -> MeterCounters {
        MeterCounters {
            energy_belt_conveyor: c(e, 0.1),
            energy_vibration_conveyor: c(e, 0.1),
            energy_vacuum_pump_1: c(e, 0.1),
            energy_vacuum_pump_2: c(e, 0.1),
            energy_rotary_feeder: c(e, 0.1),
            air_energy_vibration_conveyor: c(air, 0.1),
            air_energy_vacuum_pump_1: c(air, 0.1),
            air_energy_vacuum_pump_2: c(air, 0.1),
            energy_total: c(total, 0.1),
            volume_delivered: c(ml[0], 0.001),
            volume_spilled: c(ml[1], 0.001),
            volume_shortfall: c(ml[2], 0.001),
            volume_supplied: c(0, 0.001),
            air_counted,
        }
    }

    #[test]
    fn counter_differences_wrap() {
        // (then, now, scale) -> increase
        for (then, now, scale, want) in [
            (100u32, 350u32, 0.1, 25.0),
            (u32::MAX - 9, 10, 0.1, 2.0), // 20 counts across the wrap
            (u32::MAX, 0, 0.001, 0.001),
            (7, 7, 1.0, 0.0),
        ] {
            let d = c(now, scale).since(&c(then, scale));
            assert!((d - want).abs() < 1e-12, "{then} -> {now}: {d}");
        }
    }

    #[test]
    fn meters_add_air_only_when_the_device_counts_it() {
        // Each actuator +10 000 counts = 1 kJ electrical; each air counter +5 000 = 0.5 kJ.
        for (air_counted, vib, supply) in [(true, 1.5, 5.5), (false, 1.0, 4.0)] {
            let a = meters(u32::MAX - 4_999, 0, 0, [0, 0, 0], air_counted);
            let b = meters(5_000, 5_000, 65_000, [1_500, 20, 0], air_counted);
            let m = b.since(&a);
            assert!((m.energy_kj.vibration_conveyor - vib).abs() < 1e-9);
            assert!((m.energy_kj.belt_conveyor - 1.0).abs() < 1e-9);
            assert!((m.energy_kj.rotary_feeder - 1.0).abs() < 1e-9);
            assert!(
                (m.energy_kj.supply_kj() - supply).abs() < 1e-9,
                "{air_counted}"
            );
            assert!((m.energy_total_kj - 6.5).abs() < 1e-9);
            assert!((m.delivered_l - 1.5).abs() < 1e-12 && (m.spilled_l - 0.02).abs() < 1e-12);
        }
    }

    #[test]
    fn reward_of_eq_35_with_configurable_weights() {
        let m = Meters {
            energy_kj: ActuatorEnergy {
                belt_conveyor: 1.0,
                vibration_conveyor: 0.5,
                vacuum_pump_1: 4.0,
                vacuum_pump_2: 6.5,
                rotary_feeder: 3.0, // not the supply stations': not in the reward
            },
            delivered_l: 1.5,
            spilled_l: 0.1,
            shortfall_l: 0.2,
            ..Meters::default()
        };
        // (weights) -> reward: m·w_m − Σe·w_e − p·w_p − short·w_s
        let cases = [
            (RewardWeights::default(), 15.0 - 12.0 - 10.0),
            (
                RewardWeights {
                    per_litre_delivered: 1.0,
                    per_kj: 0.5,
                    per_litre_spilled: 0.0,
                    per_litre_short: 10.0,
                },
                1.5 - 6.0 - 2.0,
            ),
        ];
        for (w, want) in cases {
            assert!((w.reward(&m) - want).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn episodes_are_cut_every_15_s_of_plant_time() {
        let mut acc = EpisodeAccount::new(15.0, RewardWeights::default());
        let mut records = Vec::new();
        // 10 ms scans for 46 s; delivered 1 mL per scan; one bad scan at 20 s.
        for k in 0..=4600u32 {
            let now = f64::from(k) * 0.01;
            let m = meters(0, 0, 0, [k, 0, 0], false);
            let good = k != 2000;
            if let Some(r) = acc.scan(now, Some(&m), good) {
                records.push(r);
            }
        }
        let starts: Vec<f64> = records.iter().map(|r| r.start_s).collect();
        assert_eq!(records.len(), 3);
        for (got, want) in starts.iter().zip([0.0, 15.0, 30.0]) {
            assert!((got - want).abs() < 1e-9);
        }
        for r in &records {
            assert!((r.length_s - 15.0).abs() < 1e-9);
            assert!((r.volume_l - 1.5).abs() < 1e-9, "{}", r.volume_l);
            assert!((r.reward - 15.0).abs() < 1e-9);
        }
        assert_eq!(
            records.iter().map(|r| r.good).collect::<Vec<_>>(),
            [true, false, true]
        );
        assert_eq!(acc.totals().episodes, 3);
        assert_eq!(acc.totals().good_episodes, 2);
        assert!((acc.totals().reward - 45.0).abs() < 1e-9);
        // The run's total counts every scan, the unfinished episode's too: 4600 mL.
        assert!((acc.run().delivered_l - 4.6).abs() < 1e-9);
        // Missing meters at the end of an episode: not good.
        let mut acc = EpisodeAccount::new(1.0, RewardWeights::default());
        let m = meters(0, 0, 0, [0, 0, 0], false);
        assert!(acc.scan(0.0, Some(&m), true).is_none());
        let r = acc.scan(1.0, None, true).expect("episode end");
        assert!(!r.good);
    }
}
