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
//!   after the evacuation `d`): a cycle of on-time `T` moves `r·(T − d)` for `P·T`, whose
//!   J/L `P·T/(r·(T − d))` falls towards `P/r` as `T` grows. The limit takes that infimum,
//!   i.e. it assumes the evacuation is amortised over an unbounded cycle: a bound no
//!   controller beats, though none reaches it, since every finite cycle conveying `V` pays
//!   `P·d/V` more (a cycle filling buffer 2's whole 17.42 L adds 305 W·0.567 s/17.42 L =
//!   9.9 J/L for pump 1). Nominally pump 1: 305 W / 0.53 L/s = 575.5 J/L; pump 2:
//!   456 W / 0.373 L/s = 1222.5 J/L, air likewise `air/r`; the best on-time is reported as
//!   infinite;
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
    /// Vacuum pump 1 running full cycles.
    pub vacuum_pump_1: StageLimit,
    /// Vibration conveyor.
    pub vibration_conveyor: StageLimit,
    /// Vacuum pump 2 running full cycles.
    pub vacuum_pump_2: StageLimit,
    /// Rotary feeder at the speed the demand sets.
    pub rotary_feeder: StageLimit,
    /// Belt conveyor speed (rpm) at which its best is reached.
    pub belt_conveyor_best_rpm: f64,
    /// Vacuum pump 1 on-time of the best cycle (s); infinite for the direct model.
    pub vacuum_pump_1_best_on_s: f64,
    /// Vacuum pump 2 on-time of the best cycle (s); infinite for the direct model.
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

/// The energy limit with its per-stage breakdown for a demand (L/s, after any demand
/// factor), with or without instrument air, for pumps of kind `pump_model`.
pub fn energy_limit_for(
    params: &Params,
    pump_model: PumpModel,
    demand_l_per_s: f64,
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

    let pump = |c: PumpCurve, power_w: f64, air_nm3_per_h: f64| match pump_model {
        PumpModel::Container => {
            let t = c.full_after_s();
            let stage = StageLimit {
                electrical_j_per_l: per_l(power_w * t, c.capacity_l),
                air_j_per_l: per_l(air(air_nm3_per_h) * t, c.capacity_l),
            };
            (t, stage)
        }
        PumpModel::Direct => {
            let rate = c.flow_factor * c.average_flow_l_per_s;
            let stage = StageLimit {
                electrical_j_per_l: per_l(power_w, rate),
                air_j_per_l: per_l(air(air_nm3_per_h), rate),
            };
            (f64::INFINITY, stage)
        }
    };
    let (t1, pump_1) = pump(
        PumpCurve::vacuum_pump_1(p),
        p.vacuum_pump_1_power_w,
        p.vacuum_pump_1_air_nm3_per_h,
    );
    let (t2, pump_2) = pump(
        PumpCurve::vacuum_pump_2(p),
        p.vacuum_pump_2_power_w,
        p.vacuum_pump_2_air_nm3_per_h,
    );

    let q_min = p.rotary_feeder_min_rpm * p.rotary_feeder_l_per_s_per_rpm;
    let q_max = p.rotary_feeder_max_rpm * p.rotary_feeder_l_per_s_per_rpm;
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
