//! Stock valuation: the energy embodied in the material the plant holds.
//!
//! Material in a storage has been moved there by every stage upstream of it; each litre is
//! valued at the best specific energy (J/L, the energy limit's per-stage figures) of those
//! stages. The change of this value over a window is what a controller drew from (or left
//! in) the plant on top of its metered energy.
//!
//! A vacuum pump's cycle in progress is valued *at cost*: what it has conveyed so far carries
//! the stages upstream at their best plus the energy the pump has drawn since switch-on
//! ([`PumpCycle`]), not the pump's best J/L. Why: a cycle's energy per litre only reaches the
//! pump's best at the end of a full cycle (the evacuation is paid first, the rising flow
//! pays back later, [`plant_sim::plant::PumpCurve`]), so a window that opens in the middle
//! of a cycle would otherwise get the cheap end of that cycle without its evacuation, and a
//! fixed program could measure below the energy limit (by up to 0.5 kJ for pump 1 and
//! 1.3 kJ for pump 2 per window end, nominally). With the cycle at cost, each pump's
//! energy in any window is at least its best J/L times the litres it moved and kept (not
//! spilled below it) plus the change of `energy − best·kept` of its cycle in progress (that
//! term is ≥ 0 during a cycle and a switch-off only drops it to 0), which is what makes the
//! corrected figure a bound ([`super::ledger`] has the whole argument).
//!
//! Two views of the stock: the simulator's ground truth ([`Stock`] built from its
//! inventory; `ecoscan train`), and what the level sensors of the scan's image show
//! ([`SensedStock`]; the demo over Modbus TCP, which cannot see the vacuum pumps' own
//! containers: [`Stock::pump_containers_full`] bounds that blind spot).

use plant_sim::plant::{EnergyLimit, Inventory, Plant};
use runtime::control::PlantConstants;
use runtime::image::Image;
use runtime::io_map::{IoMap, SignalId};

/// The best specific energy of each stage that moves material into a storage (J/L).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageValues {
    /// Belt conveyor (buffer 1 -> mini hopper 1).
    pub belt_conveyor: f64,
    /// Vacuum pump 1 (mini hopper 1 -> buffer 2).
    pub vacuum_pump_1: f64,
    /// Vibration conveyor (buffer 2 -> mini hopper 2).
    pub vibration_conveyor: f64,
    /// Vacuum pump 2 (mini hopper 2 -> dosing buffer 3).
    pub vacuum_pump_2: f64,
}

impl StageValues {
    /// The stages' figures of an energy limit, air counted as the limit counts it.
    pub fn of(limit: &EnergyLimit) -> StageValues {
        let a = limit.count_air;
        StageValues {
            belt_conveyor: limit.belt_conveyor.total_j_per_l(a),
            vacuum_pump_1: limit.vacuum_pump_1.total_j_per_l(a),
            vibration_conveyor: limit.vibration_conveyor.total_j_per_l(a),
            vacuum_pump_2: limit.vacuum_pump_2.total_j_per_l(a),
        }
    }
}

/// A vacuum pump's cycle in progress (the simulator's ground truth; zero when the pump is
/// off or not seen).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PumpCycle {
    /// Energy the pump has drawn since switch-on, as the scenario counts it (kJ).
    pub energy_kj: f64,
    /// Litres it has drawn from its mini hopper since switch-on, less the litres spilled
    /// below it since then (L): what a bound on delivered litres may count of the cycle
    /// (`plant_sim::plant::Plant::pump_cycle_spilled_below_l`).
    pub conveyed_l: f64,
}

/// Litres held per storage stage, at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Stock {
    /// Mini hopper 1 (L).
    pub mini_hopper_1_l: f64,
    /// Vacuum pump 1's container plus buffer 2 (L).
    pub buffer_2_l: f64,
    /// Mini hopper 2 (L).
    pub mini_hopper_2_l: f64,
    /// Vacuum pump 2's container plus dosing buffer 3 (L).
    pub buffer_3_l: f64,
    /// Vacuum pump 1's cycle in progress.
    pub vacuum_pump_1_cycle: PumpCycle,
    /// Vacuum pump 2's cycle in progress.
    pub vacuum_pump_2_cycle: PumpCycle,
}

impl Stock {
    /// The simulator's ground truth: each pump's container counts with the storage it
    /// discharges into, and its cycles in progress at cost.
    pub fn of_inventory(i: &Inventory, cycles: [PumpCycle; 2]) -> Stock {
        Stock {
            mini_hopper_1_l: i.mini_hopper_1_l,
            buffer_2_l: i.buffer_2_l + i.vacuum_pump_1_l,
            mini_hopper_2_l: i.mini_hopper_2_l,
            buffer_3_l: i.buffer_3_l + i.vacuum_pump_2_l,
            vacuum_pump_1_cycle: cycles[0],
            vacuum_pump_2_cycle: cycles[1],
        }
    }

    /// The simulator's ground truth of `plant` now.
    pub fn of_plant(plant: &Plant) -> Stock {
        let (p1, p2) = plant.pumps();
        let j = plant.pump_cycle_energy_j();
        let spilled = plant.pump_cycle_spilled_below_l();
        let cycle = |energy_j: f64, conveyed_l: f64| PumpCycle {
            energy_kj: energy_j / 1000.0,
            conveyed_l,
        };
        Stock::of_inventory(
            &plant.inventory(),
            [
                cycle(j[0], p1.cycle_conveyed_l - spilled[0]),
                cycle(j[1], p2.cycle_conveyed_l - spilled[1]),
            ],
        )
    }

    /// Both vacuum pumps' containers full and nothing else: the most stock the level sensors
    /// cannot see (at most one load per pump).
    pub fn pump_containers_full(plant: &PlantConstants) -> Stock {
        Stock {
            buffer_2_l: plant.vacuum_pump_1.capacity_l,
            buffer_3_l: plant.vacuum_pump_2.capacity_l,
            ..Stock::default()
        }
    }

    /// The energy embodied in this stock (kJ): each storage's litres at the summed values of
    /// the stages upstream of it, and each pump's cycle in progress at cost (its litres
    /// counted in the storage below at the pump's best, that best replaced by the energy
    /// drawn).
    pub fn embodied_kj(&self, v: &StageValues) -> f64 {
        let (belt, p1, vib, p2) = (
            v.belt_conveyor,
            v.vacuum_pump_1,
            v.vibration_conveyor,
            v.vacuum_pump_2,
        );
        let at_cost = |c: &PumpCycle, best: f64| c.energy_kj - c.conveyed_l * best / 1000.0;
        (self.mini_hopper_1_l * belt
            + self.buffer_2_l * (belt + p1)
            + self.mini_hopper_2_l * (belt + p1 + vib)
            + self.buffer_3_l * (belt + p1 + vib + p2))
            / 1000.0
            + at_cost(&self.vacuum_pump_1_cycle, p1)
            + at_cost(&self.vacuum_pump_2_cycle, p2)
    }
}

/// A signal [`SensedStock::resolve`] needs is not in the map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MissingSignal {
    /// The map's file.
    pub file: String,
    /// The signal.
    pub name: &'static str,
}

impl std::fmt::Display for MissingSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: signal \"{}\" is missing", self.file, self.name)
    }
}

impl std::error::Error for MissingSignal {}

/// The level signals that show the plant's stock, read from the scan's image.
#[derive(Debug, Clone, Copy)]
pub struct SensedStock {
    mini_hopper_1: SignalId,
    /// Optional in a map: without it buffer 2's stock is not shown (counts as empty).
    buffer_2: Option<SignalId>,
    mini_hopper_2: SignalId,
    buffer_3_weight: SignalId,
    plant: PlantConstants,
}

impl SensedStock {
    /// The signals of `map`; volumes and density from `plant`.
    ///
    /// # Errors
    /// [`MissingSignal`] for the first required level signal the map lacks (buffer 2's
    /// continuous level is optional: without it buffer 2 counts as empty).
    pub fn resolve(map: &IoMap, plant: PlantConstants) -> Result<SensedStock, MissingSignal> {
        let id = |name: &'static str| {
            map.signal(name).ok_or_else(|| MissingSignal {
                file: map.file().to_owned(),
                name,
            })
        };
        Ok(SensedStock {
            mini_hopper_1: id("mini_hopper_1_level")?,
            buffer_2: map.signal("buffer_2_level"),
            mini_hopper_2: id("mini_hopper_2_level")?,
            buffer_3_weight: id("buffer_3_weight")?,
            plant,
        })
    }

    /// The stock the sensors show now (a signal without a value counts as empty). The
    /// vacuum pumps' own containers are not measured: their load shows up in the next
    /// storage once discharged.
    pub fn stock(&self, image: &Image) -> Stock {
        let p = &self.plant;
        let level = |id, full_l: f64| image.value(id).unwrap_or(0.0) / 100.0 * full_l;
        Stock {
            mini_hopper_1_l: level(self.mini_hopper_1, p.mini_hopper_volume_l),
            buffer_2_l: self.buffer_2.map_or(0.0, |id| level(id, p.buffer_volume_l)),
            mini_hopper_2_l: level(self.mini_hopper_2, p.mini_hopper_volume_l),
            buffer_3_l: image.value(self.buffer_3_weight).unwrap_or(0.0) / p.bulk_density_kg_per_l,
            ..Stock::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Absolute tolerance of the kJ figures below (exact decimal arithmetic would give 0).
    const TOL_KJ: f64 = 1e-12;

    const VALUES: StageValues = StageValues {
        belt_conveyor: 100.0,
        vacuum_pump_1: 1000.0,
        vibration_conveyor: 10.0,
        vacuum_pump_2: 2000.0,
    };

    #[test]
    fn embodied_energy_table() {
        // (stock, kJ): a litre in a storage carries every stage upstream of it.
        let cases = [
            (Stock::default(), 0.0),
            (
                Stock {
                    mini_hopper_1_l: 1.0,
                    ..Stock::default()
                },
                0.1,
            ),
            (
                Stock {
                    buffer_2_l: 1.0,
                    ..Stock::default()
                },
                1.1,
            ),
            (
                Stock {
                    mini_hopper_2_l: 1.0,
                    ..Stock::default()
                },
                1.11,
            ),
            (
                Stock {
                    buffer_3_l: 1.0,
                    ..Stock::default()
                },
                3.11,
            ),
            (
                Stock {
                    mini_hopper_1_l: 2.0,
                    buffer_2_l: 3.0,
                    mini_hopper_2_l: 0.5,
                    buffer_3_l: 10.0,
                    ..Stock::default()
                },
                0.2 + 3.3 + 0.555 + 31.1,
            ),
            // A cycle in progress at cost: 0.5 L conveyed by pump 1 for 0.8 kJ carries the
            // belt (0.05 kJ) and 0.8 kJ, not pump 1's best (0.5 kJ): 1.1·0.5 − 0.5 + 0.8.
            (
                Stock {
                    buffer_2_l: 0.5,
                    vacuum_pump_1_cycle: PumpCycle {
                        energy_kj: 0.8,
                        conveyed_l: 0.5,
                    },
                    ..Stock::default()
                },
                0.85,
            ),
            // Pump 2 evacuating: energy drawn, nothing conveyed yet.
            (
                Stock {
                    vacuum_pump_2_cycle: PumpCycle {
                        energy_kj: 0.25,
                        conveyed_l: 0.0,
                    },
                    ..Stock::default()
                },
                0.25,
            ),
        ];
        for (stock, kj) in cases {
            let got = stock.embodied_kj(&VALUES);
            assert!((got - kj).abs() <= TOL_KJ, "{stock:?}: {got} vs {kj}");
        }
    }

    #[test]
    fn pump_containers_count_with_the_storage_they_discharge_into() {
        let inventory = Inventory {
            mini_hopper_1_l: 1.0,
            buffer_2_l: 2.0,
            vacuum_pump_1_l: 0.25,
            mini_hopper_2_l: 3.0,
            buffer_3_l: 4.0,
            vacuum_pump_2_l: 0.5,
            ..Inventory::default()
        };
        let s = Stock::of_inventory(&inventory, [PumpCycle::default(); 2]);
        assert_eq!(
            s,
            Stock {
                mini_hopper_1_l: 1.0,
                buffer_2_l: 2.25,
                mini_hopper_2_l: 3.0,
                buffer_3_l: 4.5,
                ..Stock::default()
            }
        );
        let plant = PlantConstants::default();
        let blind = Stock::pump_containers_full(&plant).embodied_kj(&VALUES);
        let expected = (plant.vacuum_pump_1.capacity_l * 1100.0
            + plant.vacuum_pump_2.capacity_l * 3110.0)
            / 1000.0;
        assert!((blind - expected).abs() <= TOL_KJ, "{blind} vs {expected}");
    }

    #[test]
    fn stage_values_follow_the_limit_and_its_air_choice() {
        let s = plant_sim::scenario::Scenario::nominal();
        let demand = s.demand.at(0.0);
        for count_air in [false, true] {
            let limit = plant_sim::plant::energy_limit(&s.params, demand, count_air);
            let v = StageValues::of(&limit);
            assert_eq!(
                v.belt_conveyor,
                limit.belt_conveyor.total_j_per_l(count_air)
            );
            assert_eq!(
                v.vacuum_pump_1,
                limit.vacuum_pump_1.total_j_per_l(count_air)
            );
            assert_eq!(
                v.vibration_conveyor,
                limit.vibration_conveyor.total_j_per_l(count_air)
            );
            assert_eq!(
                v.vacuum_pump_2,
                limit.vacuum_pump_2.total_j_per_l(count_air)
            );
        }
    }
}
