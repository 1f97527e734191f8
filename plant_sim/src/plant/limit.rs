//! The plant's energy limit: the yardstick every controller is measured against.
//!
//! In steady state every stage must move the demanded volume (mass balances eq. 25–30 with
//! constant levels). The least energy a stage can spend per litre is its best specific
//! energy (J/L) over all its operating points; the sum over the stages (eq. 34) is a lower
//! bound no controller can beat, because the stages' energies add and each is bounded
//! separately. Per stage:
//!
//! * belt conveyor: `P(n)/(α·n)` with `P` linear in `n` is monotone in `n`, so the best is at
//!   one end of the speed range (nominally 1850 rpm: 50.5 W / 0.3083 L/s = 163.8 J/L);
//! * vibration conveyor: on/off, `P/q` (26.9 W / 0.40 L/s = 67.25 J/L, plus air);
//! * vacuum pumps: a cycle of on-time `T` moves `V(T − d)` for `P·T`; with a convex `V`
//!   (rising flow, [`super::PumpCurve`]) `V(τ)/(d + τ)` rises with τ, so the best cycle runs
//!   until the container is full (nominally pump 1: 305 W·4.575 s / 2.124 L = 656.9 J/L;
//!   pump 2: 456 W·9.5 s / 3.178 L = 1363.0 J/L, plus air at the same on-time);
//! * vacuum pumps of the direct model ([`super::PumpModel::Direct`], constant rate `r = f·q̄`
//!   after the evacuation `d`): a cycle of on-time `T` costs `P·T` and draws at most
//!   `r·(T − d)`, so the longer the cycle the less the evacuation weighs. What bounds a cycle
//!   is the plant around the pump, not a controller's switch: take any cut of the flow path
//!   between the pump and an element that moves at most `ρ` L/s, holding at most `S` litres
//!   in the storages between them (their capacities). During the cycle the mass balances
//!   (eq. 25–30) over those storages give: what the pump draws is at most what they held plus
//!   what flowed in, `S + ρ·T` (upstream cuts: mini hopper 1 with the belt at its top speed,
//!   buffer 1 with the supply; for pump 2 mini hopper 2 with the vibration conveyor, then
//!   buffer 2 with pump 1, ...), and what it draws and is not spilled below it is at most the
//!   room below plus what flowed out, `S + ρ·T` again (downstream cuts: buffer 2 with the
//!   vibration conveyor, mini hopper 2 with pump 2, dosing buffer 3 with the rotary feeder,
//!   which delivers at most the demand). So a cycle's useful litres are at most
//!   `U(T) = min(r·(T − d), min_k S_k + ρ_k·T)`, and its J/L at least `P·T/U(T)`. Below the
//!   first cut's on-time `T* = min_k (S_k + r·d)/(r − ρ_k)` (cuts with `ρ_k < r`; no other
//!   cut ever binds) `P·T/(r·(T − d))` falls; above it `P·T/(S_k + ρ_k·T)` rises, since
//!   `S_k > 0`. The best cycle is therefore `T*`, moving `V* = r·(T* − d)`, i.e.
//!   `V* = min_k r·(S_k + ρ_k·d)/(r − ρ_k)` and a best J/L of `P·(1/r + d/V*)` (air
//!   likewise, same on-time). No cut below the pump's rate (a downstream that drains as fast
//!   as the pump fills and a source that refills as fast) leaves `V*` and `T*` infinite and
//!   the best `P/r`. These are the plant's geometry and rates, not ecoscan's interlocks (a
//!   full switch is a sensor; the overflow is physical), so they bind every controller, in
//!   any state of the plant (no steady state needed: every content is within its capacity).
//!   A cut's bound is reached only by a cycle that starts with its storages full (upstream)
//!   or empty (downstream), and the stages' bests need not be reachable together: the sum
//!   stays a bound, not a figure a controller is sure to attain.
//!   Nominally (0.1 L/s): pump 1's mini hopper with the belt, 9.1 L + 0.3083 L/s, gives
//!   `T*` = 42.41 s, `V*` = 22.18 L: 575.5 + 7.80 = 583.3 J/L (air 207.5 + 2.81); pump 2's
//!   dosing buffer with the demand, 17.42 L + 0.1 L/s, gives `T*` = 65.15 s,
//!   `V*` = 23.93 L: 1222.5 + 18.65 = 1241.2 J/L (air 294.9 + 4.50); the whole limit with
//!   air 3928.3 J/L (3894.5 with the evacuation amortised over an endless cycle). Since the demand may
//!   change during a cycle, the downstream cuts drain at the highest demand that can have
//!   been in force during it ([`energy_limit_with_peak`]);
//! * rotary feeder: its speed follows the demand (`n = q/α_rot`), so it is not a control
//!   choice; below its minimum speed it runs intermittently at the minimum speed, which has
//!   the minimum speed's specific energy.
//!
//! Air (eq. 31–33 E_p terms) counts at `rate [Nm³/h] / 3600 · kWh/Nm³ · 3.6 MJ` per second on.
//! Guarantees: pure functions of the parameters, never panic; a stage that cannot move
//! material reports an infinite specific energy.

use super::{PumpCurve, PumpModel};
use crate::params::Params;

/// Best specific energy of one stage (J/L), per energy form.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageLimit {
    /// Electrical energy per litre (J/L).
    pub electrical_j_per_l: f64,
    /// Instrument air per litre, electrical equivalent (J/L).
    pub air_j_per_l: f64,
}

impl StageLimit {
    /// Electrical plus (if `count_air`) air.
    pub fn total_j_per_l(&self, count_air: bool) -> f64 {
        self.electrical_j_per_l + if count_air { self.air_j_per_l } else { 0.0 }
    }
}

/// The per-stage breakdown of the energy limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyLimit {
    /// Belt conveyor at its best speed.
    pub belt_conveyor: StageLimit,
    /// Vacuum pump 1 running its best cycles (full containers, or the direct model's `T*`).
    pub vacuum_pump_1: StageLimit,
    /// Vibration conveyor.
    pub vibration_conveyor: StageLimit,
    /// Vacuum pump 2 running its best cycles.
    pub vacuum_pump_2: StageLimit,
    /// Rotary feeder at the speed the demand sets.
    pub rotary_feeder: StageLimit,
    /// Belt conveyor speed (rpm) at which its best is reached.
    pub belt_conveyor_best_rpm: f64,
    /// Vacuum pump 1 on-time of the best cycle (s): the container's full time, or the direct
    /// model's `T*` (infinite when no cut of the plant bounds its cycle).
    pub vacuum_pump_1_best_on_s: f64,
    /// Vacuum pump 2 on-time of the best cycle (s), as for pump 1.
    pub vacuum_pump_2_best_on_s: f64,
    /// Whether the totals count air.
    pub count_air: bool,
}

impl EnergyLimit {
    /// The stages in flow order with their names.
    pub fn stages(&self) -> [(&'static str, StageLimit); 5] {
        [
            ("belt_conveyor", self.belt_conveyor),
            ("vacuum_pump_1", self.vacuum_pump_1),
            ("vibration_conveyor", self.vibration_conveyor),
            ("vacuum_pump_2", self.vacuum_pump_2),
            ("rotary_feeder", self.rotary_feeder),
        ]
    }

    /// The limit (J/L): sum of the stages (eq. 34).
    pub fn total_j_per_l(&self) -> f64 {
        self.stages()
            .iter()
            .map(|(_, s)| s.total_j_per_l(self.count_air))
            .sum()
    }
}

/// The energy limit with its per-stage breakdown for a demand (L/s, after any demand
/// factor), with or without instrument air, for the container pumps (the nominal plant):
/// [`energy_limit_for`] with [`PumpModel::Container`].
pub fn energy_limit(params: &Params, demand_l_per_s: f64, count_air: bool) -> EnergyLimit {
    energy_limit_for(params, PumpModel::Container, demand_l_per_s, count_air)
}

/// The energy limit with its per-stage breakdown for a constant demand (L/s, after any
/// demand factor), with or without instrument air, for pumps of kind `pump_model`:
/// [`energy_limit_with_peak`] with the demand as its own peak.
pub fn energy_limit_for(
    params: &Params,
    pump_model: PumpModel,
    demand_l_per_s: f64,
    count_air: bool,
) -> EnergyLimit {
    energy_limit_with_peak(
        params,
        pump_model,
        demand_l_per_s,
        demand_l_per_s,
        count_air,
    )
}

/// A cut of the flow path next to a direct pump (the module header): at most `litres` held
/// in the storages between the pump and an element moving at most `rate_l_per_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cut {
    /// Capacity of the storages between the pump and the element (L).
    pub litres: f64,
    /// The element's highest rate (L/s).
    pub rate_l_per_s: f64,
}

/// The largest useful volume (L) of one cycle of a pump conveying at `rate_l_per_s` after an
/// evacuation of `evacuation_s`, bounded by `cuts`: `min_k r·(S_k + ρ_k·d)/(r − ρ_k)` over the
/// cuts slower than the pump (the module header); infinite when none is, or when the pump
/// cannot convey. Never panics; a cut whose figures are not non-negative numbers is ignored
/// (which only loosens the bound).
pub fn direct_cycle_max_l(rate_l_per_s: f64, evacuation_s: f64, cuts: &[Cut]) -> f64 {
    let (r, d) = (rate_l_per_s, evacuation_s.max(0.0));
    if !(r > 0.0 && r.is_finite()) {
        return f64::INFINITY;
    }
    cuts.iter()
        .filter(|c| c.litres >= 0.0 && c.rate_l_per_s >= 0.0 && c.rate_l_per_s < r)
        .map(|c| r * (c.litres + c.rate_l_per_s * d) / (r - c.rate_l_per_s))
        .fold(f64::INFINITY, f64::min)
}

/// The cuts around vacuum pump 1 and 2 of the direct model (the module header), downstream
/// cuts draining at `drain_l_per_s` out of dosing buffer 3.
fn direct_cuts(p: &Params, rates: [f64; 2], drain_l_per_s: f64) -> [[Cut; 5]; 2] {
    let cut = |litres: f64, rate_l_per_s: f64| Cut {
        litres,
        rate_l_per_s,
    };
    let belt = p.belt_conveyor_flow_l_per_s(p.belt_conveyor_max_rpm);
    let (b1, h1, b2, h2, b3) = (
        p.buffer_1_capacity_l,
        p.mini_hopper_1_capacity_l,
        p.buffer_2_capacity_l,
        p.mini_hopper_2_capacity_l,
        p.buffer_3_capacity_l,
    );
    let vib = p.vibration_conveyor_l_per_s;
    [
        [
            // Source: mini hopper 1 refilled by the belt, then buffer 1 by the supply.
            cut(h1, belt),
            cut(h1 + b1, p.supply_l_per_s),
            // Below: buffer 2 drained by the vibration conveyor, then mini hopper 2 by pump 2,
            // then dosing buffer 3 by the rotary feeder.
            cut(b2, vib),
            cut(b2 + h2, rates[1]),
            cut(b2 + h2 + b3, drain_l_per_s),
        ],
        [
            // Source: mini hopper 2 refilled by the vibration conveyor, then buffer 2 by
            // pump 1, mini hopper 1 by the belt, buffer 1 by the supply.
            cut(h2, vib),
            cut(h2 + b2, rates[0]),
            cut(h2 + b2 + h1, belt),
            cut(h2 + b2 + h1 + b1, p.supply_l_per_s),
            // Below: dosing buffer 3 drained by the rotary feeder.
            cut(b3, drain_l_per_s),
        ],
    ]
}

/// The energy limit with its per-stage breakdown for a demand (L/s, after any demand
/// factor), with or without instrument air, for pumps of kind `pump_model`, when the demand
/// may have been as high as `peak_demand_l_per_s` during a pump cycle in progress (the
/// highest demand since the run began: a direct pump's downstream cuts drain at it; the
/// larger of the two counts). The rotary feeder's figure is the demand's.
pub fn energy_limit_with_peak(
    params: &Params,
    pump_model: PumpModel,
    demand_l_per_s: f64,
    peak_demand_l_per_s: f64,
    count_air: bool,
) -> EnergyLimit {
    let p = params;
    let air = |nm3_per_h: f64| nm3_per_h / 3600.0 * p.air_j_per_nm3();
    let per_l = |j: f64, l: f64| if l > 0.0 { j / l } else { f64::INFINITY };

    let belt_at = |n: f64| per_l(p.belt_conveyor_power_w(n), p.belt_conveyor_flow_l_per_s(n));
    let (belt_rpm, belt) = [p.belt_conveyor_min_rpm, p.belt_conveyor_max_rpm]
        .into_iter()
        .map(|n| (n, belt_at(n)))
        .fold((p.belt_conveyor_max_rpm, f64::INFINITY), |a, b| {
            if b.1 < a.1 { b } else { a }
        });

    let q_min = p.rotary_feeder_min_rpm * p.rotary_feeder_l_per_s_per_rpm;
    let q_max = p.rotary_feeder_max_rpm * p.rotary_feeder_l_per_s_per_rpm;
    // The feeder delivers at most the demand, and never more than at its top speed.
    let drain = demand_l_per_s.max(peak_demand_l_per_s).clamp(0.0, q_max);
    let curves = [PumpCurve::vacuum_pump_1(p), PumpCurve::vacuum_pump_2(p)];
    let rates = curves.map(|c| c.flow_factor * c.average_flow_l_per_s);
    let cuts = direct_cuts(p, rates, drain);

    let pump = |k: usize, power_w: f64, air_nm3_per_h: f64| {
        let c = curves[k];
        // The best cycle's on-time, and the (seconds, litres) its J/L is taken over: an
        // unbounded direct cycle amortises its evacuation away, leaving `P/r` per second.
        let (t, (s, litres)) = match pump_model {
            PumpModel::Container => {
                let t = c.full_after_s();
                (t, (t, c.capacity_l))
            }
            PumpModel::Direct => {
                let v = direct_cycle_max_l(rates[k], c.evacuation_s, &cuts[k]);
                if v.is_finite() {
                    let t = c.evacuation_s + v / rates[k];
                    (t, (t, v))
                } else {
                    (f64::INFINITY, (1.0, rates[k]))
                }
            }
        };
        let stage = StageLimit {
            electrical_j_per_l: per_l(power_w * s, litres),
            air_j_per_l: per_l(air(air_nm3_per_h) * s, litres),
        };
        (t, stage)
    };
    let (t1, pump_1) = pump(0, p.vacuum_pump_1_power_w, p.vacuum_pump_1_air_nm3_per_h);
    let (t2, pump_2) = pump(1, p.vacuum_pump_2_power_w, p.vacuum_pump_2_air_nm3_per_h);

    let q = demand_l_per_s.clamp(q_min, q_max);
    let rpm = q / p.rotary_feeder_l_per_s_per_rpm;

    EnergyLimit {
        belt_conveyor: StageLimit {
            electrical_j_per_l: belt,
            air_j_per_l: 0.0,
        },
        vacuum_pump_1: pump_1,
        vibration_conveyor: StageLimit {
            electrical_j_per_l: per_l(p.vibration_conveyor_power_w, p.vibration_conveyor_l_per_s),
            air_j_per_l: per_l(
                air(p.vibration_conveyor_air_nm3_per_h),
                p.vibration_conveyor_l_per_s,
            ),
        },
        vacuum_pump_2: pump_2,
        rotary_feeder: StageLimit {
            electrical_j_per_l: per_l(p.rotary_feeder_power_w(rpm), q),
            air_j_per_l: 0.0,
        },
        belt_conveyor_best_rpm: belt_rpm,
        vacuum_pump_1_best_on_s: t1,
        vacuum_pump_2_best_on_s: t2,
        count_air,
    }
}

/// The energy limit (J/L) for a demand: [`energy_limit`]'s total.
pub fn energy_limit_j_per_l(params: &Params, demand_l_per_s: f64, count_air: bool) -> f64 {
    energy_limit(params, demand_l_per_s, count_air).total_j_per_l()
}
