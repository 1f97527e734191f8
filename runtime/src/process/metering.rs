//! Which energy and air meters a map has ([`Metering::of`]): one complete set, every
//! per-drive counter or every per-module one, and the three air counters or none; a partial
//! set is refused, naming the missing signals and the ways to complete it. Also the pumps'
//! estimated shares of their module meters ([`PumpShares`]), a derived field of the counter
//! group, which `crate::metering::ModuleSplit` writes. Declared here, below the binding that
//! checks them, so the process image imports nothing above it.

use core::fmt;

use serde::{Deserialize, Serialize};

use super::BindError;
use crate::io_map::IoMap;

/// The per-drive energy counters, in the order of [`crate::episode::ActuatorEnergy`].
pub const PER_DRIVE: [&str; 5] = [
    "energy_belt_conveyor",
    "energy_vibration_conveyor",
    "energy_vacuum_pump_1",
    "energy_vacuum_pump_2",
    "energy_rotary_feeder",
];

/// The per-module energy counters, modules 1 to 3.
pub const PER_MODULE: [&str; 3] = ["energy_module_1", "energy_module_2", "energy_module_3"];

/// The instrument-air counters (electrical equivalent).
pub const AIR: [&str; 3] = [
    "air_energy_vibration_conveyor",
    "air_energy_vacuum_pump_1",
    "air_energy_vacuum_pump_2",
];

/// Which electrical energy meters a map has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyMetering {
    /// One meter per drive: every drive's energy is read.
    PerDrive,
    /// One meter per module: the pumps' shares are estimated ([`crate::metering::ModuleSplit`]).
    PerModule,
}

/// Whether instrument air is taken into account.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AirMetering {
    /// The air counters are mapped: air is counted, with each actuator's own counter (a
    /// device with a `status` word says whether it counts air, bit 2, and is followed).
    Metered,
    /// No air counters: air is not counted (`Σ e` is electrical only).
    NotCounted,
}

/// A map's metering: its electrical energy meters and its air.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Metering {
    /// The electrical energy meters.
    pub energy: EnergyMetering,
    /// The instrument air.
    pub air: AirMetering,
}

impl Metering {
    /// The metering of `map`: a complete set of energy counters (all per drive, or all per
    /// module) and all air counters or none; otherwise the missing signals and the ways to
    /// complete the set.
    pub fn of(map: &IoMap) -> Result<Metering, BindError> {
        let has = |name: &str| map.signal(name).is_some();
        let missing = |names: &[&'static str]| -> Vec<&'static str> {
            names.iter().copied().filter(|n| !has(n)).collect()
        };
        let (drive_missing, module_missing) = (missing(&PER_DRIVE), missing(&PER_MODULE));
        let energy = if drive_missing.is_empty() {
            EnergyMetering::PerDrive
        } else if module_missing.is_empty() && drive_missing.len() == PER_DRIVE.len() {
            EnergyMetering::PerModule
        } else {
            return Err(BindError::Metering {
                file: map.file().to_owned(),
                what: "energy",
                missing: if module_missing.is_empty() {
                    drive_missing.clone()
                } else {
                    drive_missing
                        .iter()
                        .chain(&module_missing)
                        .copied()
                        .collect()
                },
                fix: if module_missing.is_empty() {
                    format!(
                        "the per-module counters are complete but some per-drive ones are mapped: \
                         map the rest per drive ({}) or remove the per-drive ones",
                        drive_missing.join(", ")
                    )
                } else {
                    format!(
                        "map every per-drive counter (missing: {}) or every per-module counter \
                         (missing: {})",
                        drive_missing.join(", "),
                        module_missing.join(", ")
                    )
                },
            });
        };
        let air_missing = missing(&AIR);
        let air = match air_missing.len() {
            0 => AirMetering::Metered,
            n if n == AIR.len() => AirMetering::NotCounted,
            _ => {
                return Err(BindError::Metering {
                    file: map.file().to_owned(),
                    what: "instrument air",
                    fix: format!(
                        "map the rest ({}) to meter air, or none of them to leave it uncounted",
                        air_missing.join(", ")
                    ),
                    missing: air_missing,
                });
            }
        };
        Ok(Metering { energy, air })
    }
}

impl fmt::Display for Metering {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.energy {
            EnergyMetering::PerDrive => write!(f, "energy metered per drive")?,
            EnergyMetering::PerModule => write!(
                f,
                "energy metered per module (pump shares estimated from each module's meter)"
            )?,
        }
        match self.air {
            AirMetering::Metered => write!(
                f,
                "; instrument air metered and counted (unless a device `status` word says it \
                 does not count air)"
            ),
            AirMetering::NotCounted => write!(f, "; instrument air not counted (no air counters)"),
        }
    }
}

/// Each vacuum pump's estimated share of its module's meter, accumulated since the run began
/// (with per-module metering; see [`crate::metering::ModuleSplit`]). Differences of two readings give a pump's
/// energy over an interval.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PumpShares {
    /// Vacuum pump 1's share of module 2's meter (kJ).
    pub vacuum_pump_1_kj: f64,
    /// Vacuum pump 2's share of module 3's meter (kJ).
    pub vacuum_pump_2_kj: f64,
    /// Per pump: intervals in which the share could not be estimated (the pump ran before
    /// its co-metered drive's power was known, or the readings had a gap).
    pub blind: [u32; 2],
}
