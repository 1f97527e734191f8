//! The plant's energy limit at a time of a scenario, and the part of it a controller can
//! reach within its priming setpoint ranges.
//!
//! The limit itself is the simulator's ([`plant_sim::plant::energy_limit_for`]: each stage at
//! its best specific energy, summed as eq. 34 sums the stages' energies, for the scenario's
//! kind of vacuum pump); here it is only evaluated at the right plant, pump model and demand.
//! Evaluation only: no controller is told it.
//!
//! A scenario whose plant or demand changes (a `[[change]]`, a demand schedule) is a sequence
//! of [`Segment`]s, each with constant parameters and demand; the limit of a window over
//! several of them is the demand-weighted, time-integrated bound
//! `∫ L(t)·q(t) dt / ∫ q(t) dt` ([`window_limit_j_per_l`]), since each litre must be moved at
//! the best specific energy of the plant in force when it is delivered (the rotary feeder's
//! J/L depends on the demand; a change moves every stage's). A direct pump's best cycle
//! depends on the demand too (the dosing buffer drains at it while the pump fills,
//! `plant_sim::plant::limit`), and a cycle may run on across a demand change: each point
//! carries the highest demand in force since the run began ([`OperatingPoint::peak_demand_l_per_s`]),
//! at which a cycle ending there may have been drained. How stock carried across a boundary
//! is valued is [`super::ledger`]'s part.

use plant_sim::params::Params;
use plant_sim::plant::{
    EnergyLimit, PumpCurve, PumpModel, energy_limit_for, energy_limit_with_peak,
};
use plant_sim::scenario::{Demand, Scenario};

/// A plant and its demand at one time of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// The plant's parameters in force.
    pub params: Params,
    /// The demand on the rotary feeder then, demand factor applied (L/s).
    pub demand_l_per_s: f64,
    /// The highest demand (L/s, demand factor applied) in force from plant time 0 until then:
    /// what a pump cycle in progress may have been drained at.
    pub peak_demand_l_per_s: f64,
    /// The scenario's kind of vacuum pump (fixed for a run).
    pub pump_model: PumpModel,
}

impl OperatingPoint {
    /// At plant time 0.
    pub fn initial(s: &Scenario) -> OperatingPoint {
        let demand_l_per_s = s.demand.at(0.0) * s.params.demand_factor;
        OperatingPoint {
            params: s.params,
            demand_l_per_s,
            peak_demand_l_per_s: demand_l_per_s,
            pump_model: s.pump_model,
        }
    }

    /// After every change of the scenario (1 s after the last one; at time 0 when there is
    /// none).
    pub fn after_changes(s: &Scenario) -> OperatingPoint {
        let mut params = s.params;
        for c in &s.changes {
            c.params.apply(&mut params);
        }
        let t = s.changes.last().map_or(0.0, |c| c.at_s + 1.0);
        let demand_l_per_s = s.demand.at(t) * params.demand_factor;
        let peak_demand_l_per_s = Segment::of(s)
            .iter()
            .filter(|g| g.from_s <= t)
            .map(|g| g.point.peak_demand_l_per_s)
            .fold(demand_l_per_s, f64::max);
        OperatingPoint {
            params,
            demand_l_per_s,
            peak_demand_l_per_s,
            pump_model: s.pump_model,
        }
    }

    /// The energy limit here, with or without instrument air.
    pub fn limit(&self, count_air: bool) -> EnergyLimit {
        energy_limit_with_peak(
            &self.params,
            self.pump_model,
            self.demand_l_per_s,
            self.peak_demand_l_per_s,
            count_air,
        )
    }

    /// [`attainable_limit_j_per_l`] here. For constant-rate ([`PumpModel::Direct`]) pumps the
    /// limit already takes the longest cycle, which no priming range reaches: it is returned
    /// as it is (a bound no controller attains, not a figure one can).
    pub fn attainable_j_per_l(&self, count_air: bool, max_on_s: [f64; 2]) -> f64 {
        match self.pump_model {
            PumpModel::Container => {
                attainable_limit_j_per_l(&self.params, self.demand_l_per_s, count_air, max_on_s)
            }
            PumpModel::Direct => self.limit(count_air).total_j_per_l(),
        }
    }
}

/// A stretch of plant time with constant parameters and demand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Plant time (s) at which it begins: the start of the first integration step at or after
    /// its change or schedule point, as the simulator applies them.
    pub from_s: f64,
    /// The plant and demand throughout.
    pub point: OperatingPoint,
}

/// The plant time at which the simulator applies something due at `at_s`: the start of the
/// first step beginning at or after it (`plant_sim::plant::Plant` rounds the same way).
fn applied_at(at_s: f64, step_s: f64) -> f64 {
    (at_s / step_s - 1e-9).ceil().max(0.0) * step_s
}

impl Segment {
    /// The segments of a scenario in time order, the first from time 0: a new one at every
    /// `[[change]]` and every demand schedule point (before the first point the demand is 0),
    /// each with the highest demand of the segments up to it as its peak.
    pub fn of(s: &Scenario) -> Vec<Segment> {
        let step = s.params.step_s;
        let changes: Vec<f64> = s.changes.iter().map(|c| applied_at(c.at_s, step)).collect();
        let points: Vec<f64> = match &s.demand {
            Demand::Constant(_) => Vec::new(),
            Demand::Schedule(p) => p.iter().map(|p| applied_at(p.from_s, step)).collect(),
        };
        let mut starts: Vec<f64> = std::iter::once(0.0)
            .chain(changes.iter().copied())
            .chain(points.iter().copied())
            .collect();
        starts.sort_by(f64::total_cmp);
        starts.dedup();
        starts
            .into_iter()
            .map(|from_s| {
                let mut params = s.params;
                for (c, &at) in s.changes.iter().zip(&changes) {
                    if at <= from_s {
                        c.params.apply(&mut params);
                    }
                }
                params.step_s = step;
                let demand = match &s.demand {
                    Demand::Constant(q) => *q,
                    Demand::Schedule(p) => p
                        .iter()
                        .zip(&points)
                        .take_while(|(_, at)| **at <= from_s)
                        .last()
                        .map_or(0.0, |(p, _)| p.l_per_s),
                };
                Segment {
                    from_s,
                    point: OperatingPoint {
                        params,
                        demand_l_per_s: demand * params.demand_factor,
                        peak_demand_l_per_s: demand * params.demand_factor,
                        pump_model: s.pump_model,
                    },
                }
            })
            .scan(0.0_f64, |peak, mut seg| {
                *peak = peak.max(seg.point.demand_l_per_s);
                seg.point.peak_demand_l_per_s = *peak;
                Some(seg)
            })
            .collect()
    }
}

/// Each segment of `segments` overlapping the plant time `from_s..to_s`, with the litres it
/// demands there (the demand capped at what the rotary feeder can deliver).
fn demanded(segments: &[Segment], from_s: f64, to_s: f64) -> impl Iterator<Item = (&Segment, f64)> {
    segments.iter().enumerate().filter_map(move |(i, seg)| {
        let end = segments.get(i + 1).map_or(f64::INFINITY, |n| n.from_s);
        let overlap = end.min(to_s) - seg.from_s.max(from_s);
        let p = &seg.point.params;
        let q_max = p.rotary_feeder_max_rpm * p.rotary_feeder_l_per_s_per_rpm;
        let litres = seg.point.demand_l_per_s.clamp(0.0, q_max) * overlap;
        (overlap > 0.0 && litres > 0.0).then_some((seg, litres))
    })
}

/// The litres demanded over the plant time `from_s..to_s` of `segments`.
pub fn demanded_l(segments: &[Segment], from_s: f64, to_s: f64) -> f64 {
    demanded(segments, from_s, to_s).map(|(_, l)| l).sum()
}

/// The energy limit (J/L) of the plant time `from_s..to_s` of `segments`
/// ([`Segment::of`]): each segment's limit weighted by the litres it demands there
/// (`∫ L·q dt / ∫ q dt`). `NaN` when nothing is demanded.
pub fn window_limit_j_per_l(segments: &[Segment], from_s: f64, to_s: f64, count_air: bool) -> f64 {
    let (energy, litres) = demanded(segments, from_s, to_s).fold((0.0, 0.0), |(e, v), (seg, l)| {
        (e + seg.point.limit(count_air).total_j_per_l() * l, v + l)
    });
    if litres > 0.0 {
        energy / litres
    } else {
        f64::NAN
    }
}

/// The energy limit (J/L) when each vacuum pump's on-time is confined to its priming
/// setpoint's range (`max_on_s`: pump 1, pump 2): when a pump conveys slower than nominal its
/// container is full only after the longest priming time a controller may set, and the
/// plant's limit (full cycles) cannot be reached by any controller. Equal to the limit when
/// every full cycle fits in its range. Container pumps ([`PumpModel::Container`]) only.
pub fn attainable_limit_j_per_l(
    p: &Params,
    demand_l_per_s: f64,
    count_air: bool,
    max_on_s: [f64; 2],
) -> f64 {
    let limit = energy_limit_for(p, PumpModel::Container, demand_l_per_s, count_air);
    let curves = [PumpCurve::vacuum_pump_1(p), PumpCurve::vacuum_pump_2(p)];
    let stages = [limit.vacuum_pump_1, limit.vacuum_pump_2];
    let mut total = limit.total_j_per_l();
    for ((curve, stage), max_on) in curves.iter().zip(stages).zip(max_on_s) {
        let full = curve.full_after_s();
        if !(full.is_finite() && full > max_on) {
            continue;
        }
        // Power (W) from the full-cycle figure, then the best cycle within the range.
        let per_s = stage.total_j_per_l(count_air) * curve.capacity_l / full;
        let moved = curve.conveyed_l(max_on).min(curve.capacity_l);
        let capped = if moved > 0.0 {
            per_s * max_on / moved
        } else {
            f64::INFINITY
        };
        total += capped - stage.total_j_per_l(count_air);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative tolerance of the regression figures (they are printed to 6 significant
    /// digits below).
    const REL: f64 = 1e-6;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= REL * b.abs().max(1.0)
    }

    #[test]
    fn initial_and_final_points_of_a_scenario_without_changes_agree() {
        let s = Scenario::nominal();
        let a = OperatingPoint::initial(&s);
        assert_eq!(a, OperatingPoint::after_changes(&s));
        assert_eq!(a.demand_l_per_s, s.demand.at(0.0) * s.params.demand_factor);
        assert_eq!(
            a.limit(s.count_air).total_j_per_l(),
            plant_sim::plant::energy_limit_j_per_l(&s.params, a.demand_l_per_s, s.count_air)
        );
    }

    #[test]
    fn the_final_point_applies_every_change() {
        let s = Scenario::drift_at(150.0);
        let (start, end) = (
            OperatingPoint::initial(&s),
            OperatingPoint::after_changes(&s),
        );
        assert_ne!(start.params, end.params);
        let mut expected = s.params;
        for c in &s.changes {
            c.params.apply(&mut expected);
        }
        assert_eq!(end.params, expected);
        let t = s.changes.last().expect("a change").at_s + 1.0;
        assert_eq!(end.demand_l_per_s, s.demand.at(t) * expected.demand_factor);
    }

    #[test]
    fn a_window_limit_is_demand_weighted_over_its_segments() {
        // A feeder whose J/L depends on its speed, a schedule from 10 s and a change at 100 s.
        let s = Scenario::from_toml_str(
            "[params]\nstep_s = 0.1\nrotary_feeder_min_power_w = 60.0\n\
             [demand]\nschedule = [{ from_s = 10.0, l_per_s = 0.06 }, { from_s = 50.05, l_per_s = 0.13 }]\n\
             [[change]]\nat_s = 100.0\n[change.params]\nvacuum_pump_1_flow_factor = 1.3\n",
            "test",
        )
        .expect("valid");
        let segs = Segment::of(&s);
        let starts: Vec<f64> = segs.iter().map(|g| g.from_s).collect();
        // 50.05 s is applied at the next 0.1 s step.
        let want = [0.0, 10.0, 50.1, 100.0];
        assert_eq!(starts.len(), want.len());
        for (a, b) in starts.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{starts:?}");
        }
        let l = |i: usize| segs[i].point.limit(true).total_j_per_l();
        assert_eq!(segs[1].point.demand_l_per_s, 0.06);
        assert_ne!(l(1), l(2), "the feeder's J/L moves with the demand");
        // (from, to, expected J/L)
        let cases = [
            (0.0, 5.0, f64::NAN),
            (10.0, 50.0, l(1)),
            (0.0, 50.0, l(1)),
            (
                30.0,
                70.1,
                (l(1) * 0.06 * 20.1 + l(2) * 0.13 * 20.0) / (0.06 * 20.1 + 0.13 * 20.0),
            ),
            (90.0, 110.0, (l(2) * 10.0 + l(3) * 10.0) / 20.0),
        ];
        for (from, to, expected) in cases {
            let got = window_limit_j_per_l(&segs, from, to, true);
            assert!(
                (got.is_nan() && expected.is_nan()) || close(got, expected),
                "{from}..{to}: {got} vs {expected}"
            );
        }
        assert!(close(demanded_l(&segs, 0.0, 50.0), 0.06 * 40.0));
    }

    #[test]
    fn the_attainable_limit_is_the_limit_when_full_cycles_fit_and_rises_as_ranges_shrink() {
        let s = Scenario::nominal();
        let p = OperatingPoint::initial(&s);
        let limit = p.limit(s.count_air);
        let full = [limit.vacuum_pump_1_best_on_s, limit.vacuum_pump_2_best_on_s];
        assert_eq!(
            p.attainable_j_per_l(s.count_air, [full[0] + 1.0, full[1] + 1.0]),
            limit.total_j_per_l()
        );
        assert_eq!(
            p.attainable_j_per_l(s.count_air, full),
            limit.total_j_per_l()
        );
        let mut last = limit.total_j_per_l();
        for fraction in [0.9, 0.7, 0.5, 0.3] {
            let capped = p.attainable_j_per_l(s.count_air, [full[0] * fraction, full[1]]);
            assert!(capped > last, "{fraction}: {capped} <= {last}");
            last = capped;
        }
        assert_eq!(
            p.attainable_j_per_l(s.count_air, [0.0, full[1]]),
            f64::INFINITY,
            "a range that conveys nothing"
        );
    }

    #[test]
    fn a_direct_pump_scenario_is_valued_at_its_own_limit() {
        let mut s = Scenario::nominal();
        s.pump_model = PumpModel::Direct;
        let p = OperatingPoint::initial(&s);
        let direct = plant_sim::plant::energy_limit_for(
            &s.params,
            PumpModel::Direct,
            p.demand_l_per_s,
            s.count_air,
        );
        let container =
            plant_sim::plant::energy_limit_j_per_l(&s.params, p.demand_l_per_s, s.count_air);
        assert_eq!(p.limit(s.count_air).total_j_per_l(), direct.total_j_per_l());
        // 3928.3 J/L against 4179.6 J/L for container pumps (README, the simulator).
        assert!(
            (direct.total_j_per_l() - 3928.3).abs() < 0.1,
            "{}",
            direct.total_j_per_l()
        );
        assert!(direct.total_j_per_l() < container);
        assert_eq!(
            p.attainable_j_per_l(s.count_air, [15.0, 15.0]),
            direct.total_j_per_l()
        );
    }

    #[test]
    fn each_segment_carries_the_highest_demand_so_far() {
        // 0.06 -> 0.13 -> 0.09 L/s, and a demand factor of 1.2 from 100 s.
        let s = Scenario::from_toml_str(
            "pump_model = \"direct\"\n[demand]\nschedule = [{ from_s = 0.0, l_per_s = 0.06 }, \
             { from_s = 50.0, l_per_s = 0.13 }, { from_s = 80.0, l_per_s = 0.09 }]\n\
             [[change]]\nat_s = 100.0\n[change.params]\ndemand_factor = 1.2\n",
            "test",
        )
        .expect("valid");
        let segs = Segment::of(&s);
        // (from, demand, peak)
        let want = [
            (0.0, 0.06, 0.06),
            (50.0, 0.13, 0.13),
            (80.0, 0.09, 0.13),
            (100.0, 0.09 * 1.2, 0.13),
        ];
        assert_eq!(segs.len(), want.len());
        for (g, (from, demand, peak)) in segs.iter().zip(want) {
            assert!((g.from_s - from).abs() < 1e-9, "{g:?}");
            assert!(close(g.point.demand_l_per_s, demand), "{g:?}");
            assert!(close(g.point.peak_demand_l_per_s, peak), "{g:?}");
        }
        // After the drop a direct pump 2 is valued at the peak's drain, the feeder at the
        // demand's J/L.
        let after = segs[2].point;
        let plain = OperatingPoint {
            peak_demand_l_per_s: after.demand_l_per_s,
            ..after
        };
        let (a, b) = (after.limit(true), plain.limit(true));
        assert!(a.vacuum_pump_2.electrical_j_per_l < b.vacuum_pump_2.electrical_j_per_l);
        assert_eq!(a.rotary_feeder, b.rotary_feeder);
        let end = OperatingPoint::after_changes(&s);
        assert!(close(end.peak_demand_l_per_s, 0.13), "{end:?}");
        assert!(close(end.demand_l_per_s, 0.108), "{end:?}");
    }
}
