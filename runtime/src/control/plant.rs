//! What the runtime knows of the plant, and its reasoning over it: the constants are the
//! map's `[plant]` section ([`crate::io_map::PlantConstants`], the lab plant's published
//! figures by default, paper section 5, Table 1), re-exported here; used by `rule` (tuning)
//! and by the interlocks (volume reasoning); the learner is never given them.

pub use crate::io_map::{BeltConstants, PlantConstants, PumpConstants, PumpKind};
use crate::process::ProcessInputs;

/// Nominal loads of room a direct pump waits for after its destination's full switch stopped
/// it ([`PlantConstants::direct_restart_room_l`]). The longer a direct pump's cycle, the less
/// its evacuation weighs, so the more room the better, until the source runs dry during the
/// cycle: then the pump runs at full power for what the source's feeder brings. Measured on
/// the direct-pump drift scenario (README, "Direct vacuum pumps"; 10 seeds): the learner at
/// 1.032 × the limit waiting for 1 load, 1.019 × for 1.5, 1.012 × for 2, 1.031 ± 0.025 × for
/// 3 and 1.044 × for the whole band (pump 1's source ran dry 29 % of its on-time).
pub const DIRECT_RESTART_LOADS: f64 = 2.0;

impl PumpConstants {
    /// Nominal volume a full cycle moves (L): average rate × conveying time.
    pub fn nominal_load_l(&self) -> f64 {
        self.average_flow_l_per_s * (self.full_after_s - self.evacuation_s).max(0.0)
    }

    /// Upper bound of what the pump can still put into the buffer below once it is running
    /// `on_s` seconds and kept on for `ahead_s` more (L): what the "would not fit" interlock
    /// must find room for ([`super::interlock`]).
    /// - [`PumpKind::Container`]: its whole content then ([`PumpConstants::load_bound_l`]),
    ///   all of it discharged at switch-off, whenever that is.
    /// - [`PumpKind::Direct`]: only what it conveys in those `ahead_s`, at most the drift
    ///   margin times its average rate after the evacuation time; what it conveyed before is
    ///   in the buffer already (and in its weight), and switched off its flow stops.
    pub fn still_to_come_l(&self, on_s: f64, ahead_s: f64) -> f64 {
        match self.kind {
            PumpKind::Container => self.load_bound_l(on_s + ahead_s),
            PumpKind::Direct => {
                let conveying = |t: f64| (t - self.evacuation_s).max(0.0);
                self.flow_margin
                    * self.average_flow_l_per_s
                    * (conveying(on_s + ahead_s) - conveying(on_s))
            }
        }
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
        power / (self.l_per_s_per_rpm() * rpm).max(f64::MIN_POSITIVE)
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

impl PlantConstants {
    /// Volume above the full switch (L): the room a buffer surely has while its full switch
    /// is off (17.42 L × 20 % = 3.484 L for the lab plant).
    pub fn room_above_full_switch_l(&self) -> f64 {
        self.buffer_volume_l * (1.0 - self.buffer_full_switch_pct / 100.0)
    }

    /// Volume between a buffer's empty and full switches (L): 17.42 L × 60 % = 10.45 L for
    /// the lab plant.
    pub fn switch_band_l(&self) -> f64 {
        self.buffer_volume_l * (self.buffer_full_switch_pct - self.buffer_empty_switch_pct) / 100.0
    }

    /// The room (L) below its destination's full switch that a direct pump stopped by that
    /// switch waits for before it starts again ([`super::interlock`]): [`DIRECT_RESTART_LOADS`]
    /// nominal loads, at most [`PlantConstants::switch_band_l`] (the lab plant: 4.25 L for
    /// pump 1, 6.36 L for pump 2).
    pub fn direct_restart_room_l(&self, pump: &PumpConstants) -> f64 {
        (DIRECT_RESTART_LOADS * pump.nominal_load_l()).min(self.switch_band_l())
    }

    /// A mini hopper level (%) as litres.
    pub fn mini_hopper_l(&self, level_pct: f64) -> f64 {
        self.mini_hopper_volume_l * level_pct / 100.0
    }

    /// Buffer 2's content (L) from its continuous level: `None` when the level is unmapped,
    /// not good or not finite.
    pub fn buffer_2_l(&self, inputs: &ProcessInputs) -> Option<f64> {
        inputs
            .buffer_2_level_pct
            .get()
            .flatten()
            .filter(|pct| pct.is_finite())
            .map(|pct| pct / 100.0 * self.buffer_volume_l)
    }

    /// Dosing buffer 3's content (L) from its scale and the bulk density: `None` when the
    /// weight is not good or not finite, or the density is not positive.
    pub fn buffer_3_l(&self, inputs: &ProcessInputs) -> Option<f64> {
        let density = self.bulk_density_kg_per_l;
        inputs
            .buffer_3_weight_kg
            .get()
            .filter(|w| w.is_finite() && density > 0.0)
            .map(|kg| kg / density)
    }
}
