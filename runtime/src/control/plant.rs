//! What the runtime knows of the plant: its published figures (paper section 5, Table 1),
//! used by `rule` (tuning) and by the interlocks (volume reasoning); the learner is never
//! given them.

use serde::{Deserialize, Serialize};

/// The runtime's knowledge of one vacuum pump (used by `rule` and the interlocks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpConstants {
    /// Evacuation time after switch-on before conveying starts (s).
    pub evacuation_s: f64,
    /// Average conveying rate over the conveying phase (L/s).
    pub average_flow_l_per_s: f64,
    /// On-time after which the internal container is full: the full useful on-time (s).
    pub full_after_s: f64,
    /// Upper bound of the internal container's volume (L), with margin.
    pub capacity_l: f64,
    /// Upper bound of the conveying rate factor (drift margin, 1.3 = 30 % faster).
    pub flow_margin: f64,
    /// Longest priming time a decision may ask for (s).
    pub max_on_s: f64,
}

impl PumpConstants {
    /// Nominal volume a full cycle moves (L): average rate × conveying time.
    pub fn nominal_load_l(&self) -> f64 {
        self.average_flow_l_per_s * (self.full_after_s - self.evacuation_s).max(0.0)
    }

    /// Upper bound of the container's content after `on_s` seconds on (L).
    ///
    /// The conveying flow rises over the conveying phase (paper section 5.2: "follows a
    /// polynomial function until the buffer in the vacuum pump is full"), so the average rate
    /// times the conveying time bounds the content from above at every on-time; the drift
    /// margin and the container capacity cap it.
    pub fn load_bound_l(&self, on_s: f64) -> f64 {
        let conveying = (on_s - self.evacuation_s).max(0.0);
        (self.flow_margin * self.average_flow_l_per_s * conveying).min(self.capacity_l)
    }
}

/// The runtime's knowledge of the belt conveyor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltConstants {
    /// Minimum running speed (rpm).
    pub min_rpm: f64,
    /// Maximum speed (rpm).
    pub max_rpm: f64,
    /// Flow per rpm (L/s per rpm), α_bc of eq. 26.
    pub l_per_s_per_rpm: f64,
    /// Electrical power at minimum speed (W).
    pub min_power_w: f64,
    /// Electrical power at maximum speed (W), linear in between.
    pub max_power_w: f64,
}

impl BeltConstants {
    /// A requested speed as a setpoint: 0 (off) when below the minimum running speed or not
    /// finite, otherwise clamped to the maximum.
    pub fn command_rpm(&self, rpm: f64) -> f64 {
        if !rpm.is_finite() || rpm < self.min_rpm {
            0.0
        } else {
            rpm.min(self.max_rpm)
        }
    }

    /// Specific energy at a running speed (J/L): power / flow (eq. 26, 31).
    pub fn specific_energy_j_per_l(&self, rpm: f64) -> f64 {
        let span = (self.max_rpm - self.min_rpm).max(f64::MIN_POSITIVE);
        let power = self.min_power_w
            + (self.max_power_w - self.min_power_w) * ((rpm - self.min_rpm) / span);
        power / (self.l_per_s_per_rpm * rpm).max(f64::MIN_POSITIVE)
    }

    /// The running speed with the lowest specific energy, searched over the range in 1 rpm
    /// steps (the published linear power and flow make it the maximum speed).
    pub fn most_efficient_rpm(&self) -> f64 {
        let mut best = self.max_rpm;
        let mut best_e = self.specific_energy_j_per_l(best);
        let mut rpm = self.min_rpm;
        while rpm < self.max_rpm {
            let e = self.specific_energy_j_per_l(rpm);
            if e < best_e {
                best = rpm;
                best_e = e;
            }
            rpm += 1.0;
        }
        best
    }
}

/// What the runtime knows of the plant: the lab plant's published figures (paper section 5,
/// Table 1); a real plant's engineer edits them. Used by `rule` (tuning) and by the
/// interlocks (volume reasoning); the learner is never given them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConstants {
    /// Buffer 2 and dosing buffer 3 volume (L).
    pub buffer_volume_l: f64,
    /// Buffer full switch level (% of volume).
    pub buffer_full_switch_pct: f64,
    /// Buffer empty switch level (% of volume).
    pub buffer_empty_switch_pct: f64,
    /// Mini hopper volume (L).
    pub mini_hopper_volume_l: f64,
    /// Bulk density of the good (kg/L), to turn the dosing buffer's weight into volume.
    pub bulk_density_kg_per_l: f64,
    /// Belt conveyor.
    pub belt_conveyor: BeltConstants,
    /// Vibration conveyor flow while on (L/s).
    pub vibration_conveyor_l_per_s: f64,
    /// Vacuum pump 1 (mini hopper 1 -> buffer 2).
    pub vacuum_pump_1: PumpConstants,
    /// Vacuum pump 2 (mini hopper 2 -> dosing buffer 3).
    pub vacuum_pump_2: PumpConstants,
    /// Off time after a pump cycle for its flap to discharge before the next start (s).
    pub discharge_s: f64,
}

impl Default for PlantConstants {
    fn default() -> Self {
        PlantConstants {
            buffer_volume_l: 17.42,
            buffer_full_switch_pct: 80.0,
            buffer_empty_switch_pct: 20.0,
            mini_hopper_volume_l: 9.1,
            // Assumed (plastic granulate); the simulator's default too.
            bulk_density_kg_per_l: 0.6,
            belt_conveyor: BeltConstants {
                min_rpm: 450.0,
                max_rpm: 1850.0,
                l_per_s_per_rpm: 0.01 / 60.0,
                min_power_w: 40.0,
                max_power_w: 50.5,
            },
            vibration_conveyor_l_per_s: 0.40,
            // Nominal load 0.53 L/s × (4.575 − 0.567) s = 2.124 L; bound 2.2 L.
            vacuum_pump_1: PumpConstants {
                evacuation_s: 0.567,
                average_flow_l_per_s: 0.53,
                full_after_s: 4.575,
                capacity_l: 2.2,
                flow_margin: 1.3,
                // The priming timer's setpoint range, not the pump's full time: a range that
                // ends at the optimum would hand it to the learner (README, "How the priming
                // times are learned"). 15 s holds either pump's full cycle with margin, also
                // pump 2's 11.1 s when it conveys 30 % slower.
                max_on_s: 15.0,
            },
            // Nominal load 0.373 L/s × (9.5 − 0.979) s = 3.178 L; bound 3.5 L.
            vacuum_pump_2: PumpConstants {
                evacuation_s: 0.979,
                average_flow_l_per_s: 0.373,
                full_after_s: 9.5,
                capacity_l: 3.5,
                flow_margin: 1.3,
                max_on_s: 15.0,
            },
            // Assumed flap time; the simulator discharges at switch-off.
            discharge_s: 0.5,
        }
    }
}

impl PlantConstants {
    /// Volume above the full switch (L): the room a buffer surely has while its full switch
    /// is off (17.42 L × 20 % = 3.484 L for the lab plant).
    pub fn room_above_full_switch_l(&self) -> f64 {
        self.buffer_volume_l * (1.0 - self.buffer_full_switch_pct / 100.0)
    }

    /// A mini hopper level (%) as litres.
    pub fn mini_hopper_l(&self, level_pct: f64) -> f64 {
        self.mini_hopper_volume_l * level_pct / 100.0
    }
}
