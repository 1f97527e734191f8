//! The energy account of a run against the simulator's ground truth: per episode, the
//! correction for the stock drawn or left, and the energy limit of the litres delivered,
//! both right across changes of the plant and of the demand.
//!
//! # Why the corrected energy of any window is at least its limit
//! Take a stretch of plant time in one [`Segment`] (constant parameters and demand). Each
//! stage `k` spends at least its best specific energy `L_k` (eq. 34's per-stage figures)
//! times the litres `V_k` it moved there: the belt, the vibration conveyor and the rotary
//! feeder at any operating point (the feeder's figure is fixed by the demand; a feeder
//! turning over an empty buffer spends without delivering), and a vacuum pump up to the
//! change of `h = E_cycle − L_p·V_cycle` of its cycle in progress ([`super::PumpCycle`];
//! `V_cycle` the litres the cycle drew less those spilled below it since it began): `h`
//! rises at `P − L_p·q(τ)` while the pump is on, is ≥ 0 all through a cycle (a convex
//! conveyed volume makes `V(τ)/(d + τ)` rise until the container is full, where it equals
//! the best `1/L_p` per watt; a constant-rate pump's cycle keeps at most
//! `U(T) = min(r·(T − d), S_k + ρ_k·T)` litres after `T` s on, and `L_p` is the least
//! `P·T/U(T)`, `plant_sim::plant::limit`), and a switch-off only drops it to 0. The litres
//! each stage moved and kept are at least the delivered litres `D` plus the growth of the
//! stock below it (the rest spilled), so summing over the stages gives
//! `E ≥ L·D + W(end) − W(start)`, `L` the segment's limit and `W` the stock's embodied energy
//! with the cycles in progress at cost ([`super::Stock::embodied_kj`]). Hence the corrected
//! energy `E + W(start) − W(end)` is at least `L·D`, and over a window of several segments,
//! each valued with its own stage figures, at least `Σ L_seg·D_seg`: the limit of the
//! litres as they were delivered ([`EpisodeAccount::limit_kj`]). What this corrects that a
//! single valuation misses: stock carried across a change is revalued at the new plant's
//! figures at the change (it was valued at the old ones before), and a window that opens or
//! closes in the middle of a pump cycle is charged that cycle's energy so far.
//!
//! Exact when every segment boundary falls on a sample (the co-simulation samples after
//! every scan; boundaries are applied at integration steps, so with the default 100 ms scans
//! and steps they do); otherwise the litres of the scan in which a boundary falls are
//! counted in the segment before it. The remaining error is the runtime's counter
//! resolution (the episode energy is a difference of `energy_total` counts, 0.1 J each).

use super::limit::Segment;
use super::stock::{StageValues, Stock};

/// The ground truth at one instant, as the account needs it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Plant time (s).
    pub time_s: f64,
    /// The plant's stock, cycles in progress included.
    pub stock: Stock,
    /// Litres delivered to the demand since time 0 (the simulator's meter).
    pub delivered_l: f64,
}

/// One episode's account.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeAccount {
    /// Stock embodied at the episode's start minus at its end (kJ), each stretch valued at
    /// its own segment's stage figures: add it to the metered energy.
    pub correction_kj: f64,
    /// The energy limit of the litres delivered in the episode (kJ): each segment's limit
    /// times the litres delivered in it.
    pub limit_kj: f64,
}

/// The running account of one run.
#[derive(Debug, Clone)]
pub struct Ledger {
    /// Per segment: start, stage figures, limit (J/L).
    segments: Vec<(f64, StageValues, f64)>,
    current: usize,
    last: Sample,
    open: EpisodeAccount,
}

impl Ledger {
    /// An account over `segments` ([`Segment::of`]), energy counted with or without air,
    /// starting at `start`.
    pub fn new(segments: &[Segment], count_air: bool, start: Sample) -> Ledger {
        let segments: Vec<(f64, StageValues, f64)> = segments
            .iter()
            .map(|s| {
                let limit = s.point.limit(count_air);
                (s.from_s, StageValues::of(&limit), limit.total_j_per_l())
            })
            .collect();
        let mut ledger = Ledger {
            segments,
            current: 0,
            last: start,
            open: EpisodeAccount::default(),
        };
        ledger.advance(start.time_s);
        ledger
    }

    /// Start the account afresh at `now`: what happened before it is no episode's. For the
    /// sample at which the runtime's first episode opens (its first reading of the meters,
    /// one scan after the run began), so that energy and stock cover the same plant time.
    pub fn restart(&mut self, now: Sample) {
        self.last = now;
        self.open = EpisodeAccount::default();
        self.advance(now.time_s);
    }

    /// Plant time (s) of the next segment boundary (infinite after the last).
    pub fn next_boundary_s(&self) -> f64 {
        self.segments
            .get(self.current + 1)
            .map_or(f64::INFINITY, |s| s.0)
    }

    /// Whether plant time `time_s` has reached the next segment boundary (then
    /// [`Ledger::observe`] wants a sample).
    pub fn due(&self, time_s: f64) -> bool {
        time_s >= self.next_boundary_s() - 1e-9
    }

    /// Take a sample; it closes a stretch only when a segment boundary has been reached.
    pub fn observe(&mut self, now: Sample) {
        if self.due(now.time_s) {
            self.close(now);
        }
    }

    /// End an episode at `now` and return its account.
    pub fn episode_end(&mut self, now: Sample) -> EpisodeAccount {
        self.close(now);
        std::mem::take(&mut self.open)
    }

    fn close(&mut self, now: Sample) {
        if let Some(&(_, values, limit)) = self.segments.get(self.current) {
            self.open.correction_kj +=
                self.last.stock.embodied_kj(&values) - now.stock.embodied_kj(&values);
            self.open.limit_kj += limit * (now.delivered_l - self.last.delivered_l) / 1000.0;
        }
        self.last = now;
        self.advance(now.time_s);
    }

    fn advance(&mut self, time_s: f64) {
        while self.due(time_s) {
            self.current += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::OperatingPoint;
    use plant_sim::scenario::Scenario;

    /// Relative tolerance of the figures below (a few roundings of sums of kJ).
    const REL: f64 = 1e-12;

    fn sample(time_s: f64, buffer_3_l: f64, delivered_l: f64) -> Sample {
        Sample {
            time_s,
            stock: Stock {
                buffer_3_l,
                ..Stock::default()
            },
            delivered_l,
        }
    }

    #[test]
    fn stock_across_a_change_is_revalued_at_the_new_plant() {
        let s = Scenario::drift_at(10.0);
        let segs = Segment::of(&s);
        assert_eq!(segs.len(), 2);
        let before = StageValues::of(&OperatingPoint::initial(&s).limit(true));
        let after = StageValues::of(&OperatingPoint::after_changes(&s).limit(true));
        let litre = |v: &StageValues| {
            Stock {
                buffer_3_l: 1.0,
                ..Stock::default()
            }
            .embodied_kj(v)
        };
        let mut l = Ledger::new(&segs, true, sample(0.0, 5.0, 0.0));
        l.observe(sample(5.0, 4.0, 1.0));
        l.observe(sample(10.0, 3.0, 2.0));
        let a = l.episode_end(sample(15.0, 2.0, 3.0));
        // 3 L drawn: 2 valued before the change, 1 after it; 2 L delivered before, 1 after.
        let want_corr = 2.0 * litre(&before) + litre(&after);
        let lim = |p: OperatingPoint| p.limit(true).total_j_per_l() / 1000.0;
        let want_lim =
            2.0 * lim(OperatingPoint::initial(&s)) + lim(OperatingPoint::after_changes(&s));
        assert!(
            (a.correction_kj - want_corr).abs() <= REL * want_corr,
            "{a:?}"
        );
        assert!((a.limit_kj - want_lim).abs() <= REL * want_lim, "{a:?}");
        // The next episode starts afresh.
        let b = l.episode_end(sample(30.0, 2.0, 3.0));
        assert_eq!(b, EpisodeAccount::default());
    }
}
