//! Every physical parameter of the simulated plant, in one documented place.
//!
//! The plant is modules 1–3 of the laboratory bulk-good testbed of the reference paper
//! (section 5, mass balances eq. 25–30, energy eq. 31–34). Figures marked "BGLP" are the
//! lab's own measurements as published with their open BGLP model (MLPro, `bglp.py`) and
//! summarised in the project's design notes; everything else is marked "assumed" and says why.
//!
//! [`Params::default`] is the nominal lab plant. A scenario file overrides any field by name
//! (`[params]` table, [`crate::scenario`]); [`ParamsPatch`] is the same set of fields, each
//! optional, used by scenario `[[change]]` entries to change parameters at a plant time.
//!
//! Guarantees: [`Params::validate`] accepts only finite values inside each field's stated
//! range and consistent pairs (min < max, evacuation < full time, empty < full switch); the
//! plant relies on that and never divides by a value this check did not bound away from zero.
//! Nothing here panics.

use serde::Deserialize;

/// A parameter that failed [`Params::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidParam {
    /// The parameter's key, as written in a scenario file.
    pub key: &'static str,
    /// What is wrong with it.
    pub message: String,
    /// The other key of an inconsistent pair (e.g. the minimum of a min/max pair).
    pub related: Option<&'static str>,
}

macro_rules! params {
    ($( $(#[$doc:meta])* $name:ident : $default:expr, [$lo:expr, $hi:expr]; )*) => {
        /// All physical parameters of the plant (see the module header for sources).
        ///
        /// Units are in the field names: `_l` litres, `_l_per_s` litres per second, `_w` watts,
        /// `_s` seconds, `_pct` percent of the element's capacity, `_rpm` revolutions per minute.
        #[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct Params {
            $( $(#[$doc])* pub $name: f64, )*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { $( $name: $default, )* }
            }
        }

        /// The same fields as [`Params`], each optional: a partial override, applied on top of
        /// a full parameter set by [`ParamsPatch::apply`] (scenario `[[change]]` entries).
        #[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct ParamsPatch {
            $( #[doc = concat!("New value of [`Params::", stringify!($name), "`], if set.")]
               pub $name: Option<f64>, )*
        }

        impl ParamsPatch {
            /// Overwrite in `params` every field this patch sets.
            pub fn apply(&self, params: &mut Params) {
                $( if let Some(v) = self.$name { params.$name = v; } )*
            }

            /// The keys this patch sets, in declaration order (for error messages).
            pub fn keys(&self) -> impl Iterator<Item = &'static str> + '_ {
                [$( (stringify!($name), self.$name.is_some()), )*]
                    .into_iter()
                    .filter_map(|(k, set)| set.then_some(k))
            }
        }

        impl Params {
            /// Every parameter key with its allowed inclusive range.
            pub const RANGES: &'static [(&'static str, f64, f64)] = &[
                $( (stringify!($name), $lo, $hi), )*
            ];

            /// Every parameter key with its value, in declaration order (as in a scenario
            /// file's `[params]`).
            pub fn values(&self) -> impl Iterator<Item = (&'static str, f64)> {
                [$( (stringify!($name), self.$name), )*].into_iter()
            }
        }
    };
}

/// Smallest value accepted where a parameter must be strictly positive.
const POS: f64 = 1e-9;

params! {
    /// Integration step (s). Assumed: 10 ms resolves the pumps' 0.5 s scale finely; the pump
    /// curve is integrated in closed form so coarser steps stay exact for step-aligned commands.
    step_s: 0.010, [1e-5, 10.0];
    /// Bulk density of the granulate (kg/L), used only for the dosing buffer's weight.
    /// Assumed: plastic granulate (PE/PP pellets) ≈ 0.6 kg/L.
    bulk_density_kg_per_l: 0.6, [POS, 5.0];

    /// Buffer 1 (the container of module 1) capacity (L). BGLP.
    buffer_1_capacity_l: 17.42, [POS, 1e6];
    /// Buffer 2 (module 2) capacity (L). BGLP.
    buffer_2_capacity_l: 17.42, [POS, 1e6];
    /// Dosing buffer 3 (module 3, weighed) capacity (L). BGLP.
    buffer_3_capacity_l: 17.42, [POS, 1e6];
    /// Mini hopper 1 capacity (L). BGLP.
    mini_hopper_1_capacity_l: 9.1, [POS, 1e6];
    /// Mini hopper 2 capacity (L). BGLP.
    mini_hopper_2_capacity_l: 9.1, [POS, 1e6];
    /// Buffer "empty" level switch: reads true below this level (%). BGLP (20 %).
    buffer_empty_switch_pct: 20.0, [0.0, 100.0];
    /// Buffer "full" level switch: reads true at or above this level (%). BGLP (80 %).
    buffer_full_switch_pct: 80.0, [0.0, 100.0];
    /// Mini hopper overflow switch: reads true at or above this level (%). Assumed: 95 %, a
    /// typical high-high probe just below the rim.
    mini_hopper_overflow_switch_pct: 95.0, [0.0, 100.0];

    /// Supply into buffer 1 from upstream (L/s) while buffer 1 is below `supply_stop_pct`.
    /// Assumed: an upstream refill faster than the belt's maximum (0.308 L/s), so the supply is
    /// never the bottleneck; 0 disables the supply.
    supply_l_per_s: 1.0, [0.0, 1e3];
    /// The supply tops buffer 1 up to this level (%) and never beyond it by itself.
    /// Assumed: the full switch (80 %), as an upstream PLC would do.
    supply_stop_pct: 80.0, [0.0, 100.0];

    /// Belt conveyor minimum running speed (rpm). BGLP.
    belt_conveyor_min_rpm: 450.0, [POS, 1e5];
    /// Belt conveyor maximum speed (rpm). BGLP.
    belt_conveyor_max_rpm: 1850.0, [POS, 1e5];
    /// Belt conveyor mass-flow coefficient α_bc of eq. 26 (L/s per rpm). BGLP (0.01/60).
    belt_conveyor_l_per_s_per_rpm: 0.01 / 60.0, [0.0, 1e3];
    /// Belt conveyor electrical power at minimum speed (W). BGLP.
    belt_conveyor_min_power_w: 40.0, [0.0, 1e5];
    /// Belt conveyor electrical power at maximum speed (W), linear in between. BGLP.
    belt_conveyor_max_power_w: 50.5, [0.0, 1e5];

    /// Vibration conveyor flow while on (L/s), α_vc·n_vc of eq. 28–29. BGLP.
    vibration_conveyor_l_per_s: 0.40, [0.0, 1e3];
    /// Vibration conveyor electrical power while on (W). BGLP.
    vibration_conveyor_power_w: 26.9, [0.0, 1e5];
    /// Vibration conveyor instrument-air use while on (Nm³/h), eq. 32's E_p term. Assumed:
    /// a small pneumatic vibrator.
    vibration_conveyor_air_nm3_per_h: 0.5, [0.0, 1e4];

    /// Vacuum pump 1 electrical power while on, in every phase (W). BGLP.
    vacuum_pump_1_power_w: 305.0, [0.0, 1e5];
    /// Vacuum pump 1 evacuation time after switch-on before conveying starts (s). BGLP.
    vacuum_pump_1_evacuation_s: 0.567, [0.0, 1e4];
    /// Vacuum pump 1 average conveying rate over its conveying phase (L/s). BGLP (≈0.53).
    vacuum_pump_1_average_flow_l_per_s: 0.53, [POS, 1e3];
    /// Vacuum pump 1 on-time after which its internal container is full (s). BGLP (maximum
    /// useful on-time 4.575 s).
    vacuum_pump_1_full_after_s: 4.575, [POS, 1e4];
    /// Vacuum pump 1 conveying-rate factor (1 = nominal; the drift scenario sets 1.3). The
    /// internal container's capacity does not change, so it fills sooner.
    vacuum_pump_1_flow_factor: 1.0, [0.0, 100.0];
    /// Vacuum pump 1 instrument-air use while on (Nm³/h), eq. 31's E_p term. Assumed.
    vacuum_pump_1_air_nm3_per_h: 1.0, [0.0, 1e4];

    /// Vacuum pump 2 electrical power while on (W). BGLP.
    vacuum_pump_2_power_w: 456.0, [0.0, 1e5];
    /// Vacuum pump 2 evacuation time (s). BGLP.
    vacuum_pump_2_evacuation_s: 0.979, [0.0, 1e4];
    /// Vacuum pump 2 average conveying rate over its conveying phase (L/s). BGLP (≈0.373).
    vacuum_pump_2_average_flow_l_per_s: 0.373, [POS, 1e3];
    /// Vacuum pump 2 on-time after which its internal container is full (s). BGLP (9.5 s).
    vacuum_pump_2_full_after_s: 9.5, [POS, 1e4];
    /// Vacuum pump 2 conveying-rate factor (1 = nominal; the drift scenario sets 0.7).
    vacuum_pump_2_flow_factor: 1.0, [0.0, 100.0];
    /// Vacuum pump 2 instrument-air use while on (Nm³/h), eq. 32's E_p term. Assumed.
    vacuum_pump_2_air_nm3_per_h: 1.0, [0.0, 1e4];
    /// Shape of both pumps' conveying curve: flow at the start of conveying as a fraction of
    /// the average flow (see [`crate::plant::PumpCurve`]). Assumed 0.5: flow rises
    /// quadratically from half to twice the average as the conveying line clears.
    /// Range 0..=1 keeps the flow non-negative and rising (flat at 1) at every on-time, also
    /// past the nominal full time when a flow factor below 1 makes the container fill later.
    vacuum_pump_flow_start_ratio: 0.5, [0.0, 1.0];

    /// Rotary feeder minimum running speed (rpm). BGLP.
    rotary_feeder_min_rpm: 450.0, [POS, 1e5];
    /// Rotary feeder maximum speed (rpm). BGLP.
    rotary_feeder_max_rpm: 1450.0, [POS, 1e5];
    /// Rotary feeder mass-flow coefficient α_rot of eq. 30 (L/s per rpm). BGLP (0.01249/60).
    rotary_feeder_l_per_s_per_rpm: 0.01249 / 60.0, [POS, 1e3];
    /// Rotary feeder electrical power at minimum speed (W). BGLP.
    rotary_feeder_min_power_w: 114.8, [0.0, 1e5];
    /// Rotary feeder electrical power at maximum speed (W), linear in between. BGLP.
    rotary_feeder_max_power_w: 370.0, [0.0, 1e5];
    /// Factor on the scenario's demand (1 = as scheduled; the drift scenario sets 1.2).
    demand_factor: 1.0, [0.0, 100.0];

    /// Electrical energy to produce one Nm³ of instrument air (kWh/Nm³), the conversion of
    /// eq. 31–33's E_p terms. Assumed 0.11 kWh/Nm³ for an efficient station at 7 bar(g).
    /// Source for the order of magnitude: planetdecarb.com, knowledge base "Compressed air":
    /// a common specific energy consumption of about 120 Wh/Nm³ at 7.5 bar discharge
    /// (without drying), and +7.5 % power per additional bar, i.e. ≈ 0.115 kWh/Nm³ at 7 bar.
    air_kwh_per_nm3: 0.11, [0.0, 10.0];
}

impl Params {
    /// Check every field against its range and the consistency of related fields.
    pub fn validate(&self) -> Result<(), InvalidParam> {
        for ((key, v), &(_, lo, hi)) in self.values().zip(Params::RANGES) {
            if !v.is_finite() {
                return Err(InvalidParam {
                    key,
                    message: format!("must be a finite number, got {v}"),
                    related: None,
                });
            }
            if v < lo || v > hi {
                return Err(InvalidParam {
                    key,
                    message: format!("{v} is outside the allowed range {lo}..={hi}"),
                    related: None,
                });
            }
        }
        let pairs: [(&'static str, f64, &'static str, f64); 6] = [
            (
                "belt_conveyor_max_rpm",
                self.belt_conveyor_max_rpm,
                "belt_conveyor_min_rpm",
                self.belt_conveyor_min_rpm,
            ),
            (
                "rotary_feeder_max_rpm",
                self.rotary_feeder_max_rpm,
                "rotary_feeder_min_rpm",
                self.rotary_feeder_min_rpm,
            ),
            (
                "vacuum_pump_1_full_after_s",
                self.vacuum_pump_1_full_after_s,
                "vacuum_pump_1_evacuation_s",
                self.vacuum_pump_1_evacuation_s,
            ),
            (
                "vacuum_pump_2_full_after_s",
                self.vacuum_pump_2_full_after_s,
                "vacuum_pump_2_evacuation_s",
                self.vacuum_pump_2_evacuation_s,
            ),
            (
                "buffer_full_switch_pct",
                self.buffer_full_switch_pct,
                "buffer_empty_switch_pct",
                self.buffer_empty_switch_pct,
            ),
            (
                "supply_stop_pct",
                self.supply_stop_pct,
                "buffer_empty_switch_pct",
                self.buffer_empty_switch_pct,
            ),
        ];
        for (big_key, big, small_key, small) in pairs {
            if big <= small {
                return Err(InvalidParam {
                    key: big_key,
                    message: format!(
                        "{big_key} ({big}) must be greater than {small_key} ({small})"
                    ),
                    related: Some(small_key),
                });
            }
        }
        Ok(())
    }

    /// Belt conveyor flow (L/s) at a running speed (rpm), eq. 26's α_bc·n_bc.
    pub fn belt_conveyor_flow_l_per_s(&self, rpm: f64) -> f64 {
        self.belt_conveyor_l_per_s_per_rpm * rpm
    }

    /// Belt conveyor electrical power (W) at a running speed (rpm): linear between the
    /// minimum and maximum speed's power (eq. 31's f_bc(n)).
    pub fn belt_conveyor_power_w(&self, rpm: f64) -> f64 {
        linear(
            rpm,
            self.belt_conveyor_min_rpm,
            self.belt_conveyor_max_rpm,
            self.belt_conveyor_min_power_w,
            self.belt_conveyor_max_power_w,
        )
    }

    /// Rotary feeder electrical power (W) at a running speed (rpm), linear like the belt's
    /// (eq. 33's f_rot(n)).
    pub fn rotary_feeder_power_w(&self, rpm: f64) -> f64 {
        linear(
            rpm,
            self.rotary_feeder_min_rpm,
            self.rotary_feeder_max_rpm,
            self.rotary_feeder_min_power_w,
            self.rotary_feeder_max_power_w,
        )
    }

    /// Electrical-equivalent energy of one Nm³ of instrument air (J/Nm³).
    pub fn air_j_per_nm3(&self) -> f64 {
        self.air_kwh_per_nm3 * 3.6e6
    }
}

/// Linear interpolation of `y` between `(x0, y0)` and `(x1, y1)`; `x1 > x0` (validated).
fn linear(x: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_patch_applies() {
        let mut p = Params::default();
        assert_eq!(p.validate(), Ok(()));
        let patch = ParamsPatch {
            vacuum_pump_1_flow_factor: Some(1.3),
            ..ParamsPatch::default()
        };
        patch.apply(&mut p);
        assert_eq!(p.vacuum_pump_1_flow_factor, 1.3);
        assert_eq!(p.vacuum_pump_2_flow_factor, 1.0);
        assert_eq!(
            patch.keys().collect::<Vec<_>>(),
            ["vacuum_pump_1_flow_factor"]
        );
    }

    #[test]
    fn validate_names_the_key() {
        let p = Params {
            belt_conveyor_min_rpm: 2000.0,
            ..Params::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.key, "belt_conveyor_max_rpm");
        let p = Params {
            step_s: f64::NAN,
            ..Params::default()
        };
        assert_eq!(p.validate().unwrap_err().key, "step_s");
        let p = Params {
            mini_hopper_1_capacity_l: -1.0,
            ..Params::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.key, "mini_hopper_1_capacity_l");
        assert!(
            e.message.contains("outside the allowed range"),
            "{}",
            e.message
        );
    }

    #[test]
    fn belt_and_feeder_power_are_linear_in_speed() {
        let p = Params::default();
        // (rpm, belt W, belt L/s) hand-computed: 40 + 10.5·(n−450)/1400, n·0.01/60.
        for (rpm, w, q) in [
            (450.0, 40.0, 0.075),
            (1150.0, 45.25, 0.191_666_666_666_666_7),
        ] {
            assert!((p.belt_conveyor_power_w(rpm) - w).abs() < 1e-12);
            assert!((p.belt_conveyor_flow_l_per_s(rpm) - q).abs() < 1e-15);
        }
        assert!((p.belt_conveyor_power_w(1850.0) - 50.5).abs() < 1e-12);
        // Rotary feeder: 114.8 + 255.2·(n−450)/1000.
        assert!((p.rotary_feeder_power_w(950.0) - 242.4).abs() < 1e-12);
        assert!((p.air_j_per_nm3() - 396_000.0).abs() < 1e-6);
    }
}
