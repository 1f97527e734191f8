//! The `[plant]` section: what the runtime knows of the plant (its volumes, flows, times and
//! ranges), with the lab plant's published figures (paper section 5, Table 1) as defaults.
//!
//! The data types live here, in the configuration layer, so that the map can hold them; the
//! reasoning over them (load bounds, specific energy, the most efficient speed) is
//! [`crate::control`]'s, which re-exports them. Every key of the section is described once,
//! in the key tables below ([`PlantKey`]): its name (which ends in its unit), its unit for
//! `ecoscan map check`, the values it accepts and the key it must lie above; validation
//! ([`super::validate`]) and [`plant_listing`] both read the tables. Nothing here panics.

use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::raw::{RawBelt, RawPlant, RawPump};

/// The kind of a vacuum pump, a data-sheet fact (`kind` in `[plant.vacuum_pump_1|2]`):
/// what switching it off does to the material it moves. The interlocks depend on it
/// ([`crate::control::interlock`]); the cycle measurement and the learner do not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PumpKind {
    /// Conveys into an internal container that its flap discharges into the buffer below
    /// when it is switched off (the lab plant's pumps, paper section 5.2; the default).
    #[default]
    Container,
    /// Conveys straight into the buffer below while on; switched off, its flow stops.
    Direct,
}

impl PumpKind {
    /// Every kind, in the order the map's error lists them.
    pub const ALL: [PumpKind; 2] = [PumpKind::Container, PumpKind::Direct];

    /// The kind's name in the map.
    pub const fn name(self) -> &'static str {
        match self {
            PumpKind::Container => "container",
            PumpKind::Direct => "direct",
        }
    }

    /// The priming timer's setpoint range (`max_on_s`, s) a pump of this kind gets when the
    /// map does not set one: a timer range, not the pump's best cycle (a range that ends at
    /// the optimum would hand it to the learner, README "How the priming times are learned").
    /// - [`PumpKind::Container`]: 15 s, either lab pump's full cycle with margin (also pump
    ///   2's 11.1 s when it conveys 30 % slower); a longer cycle only holds a full container.
    /// - [`PumpKind::Direct`]: 120 s. A direct pump's cycle gets cheaper per litre the longer
    ///   it runs (its evacuation is spread over more litres) until the plant around it ends
    ///   it: the destination's full switch, or the source running empty. On the lab plant's
    ///   geometry that is tens of seconds: the band between a buffer's switches (10.45 L)
    ///   takes 20 s at pump 1's rate and 28 s at pump 2's before any drain, and longer while
    ///   the buffer drains; 120 s holds it down to a net filling rate of 0.09 L/s. A 15 s
    ///   range cuts those cycles to a fifth of their length.
    pub const fn default_max_on_s(self) -> f64 {
        match self {
            PumpKind::Container => 15.0,
            PumpKind::Direct => 120.0,
        }
    }

    /// The kind named `name` in the map.
    pub fn from_name(name: &str) -> Option<PumpKind> {
        PumpKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The runtime's knowledge of one vacuum pump (used by `rule` and the interlocks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpConstants {
    /// The kind of pump (default: container).
    #[serde(default)]
    pub kind: PumpKind,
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
    /// Longest priming time a decision may ask for (s); when the map does not set it, its
    /// kind's [`PumpKind::default_max_on_s`].
    pub max_on_s: f64,
}

/// The runtime's knowledge of the belt conveyor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltConstants {
    /// Minimum running speed (rpm).
    pub min_rpm: f64,
    /// Maximum speed (rpm).
    pub max_rpm: f64,
    /// Flow per rpm (L/min per rpm), α_bc of eq. 26 times 60.
    pub l_per_min_per_rpm: f64,
    /// Electrical power at minimum speed (W).
    pub min_power_w: f64,
    /// Electrical power at maximum speed (W), linear in between.
    pub max_power_w: f64,
}

impl BeltConstants {
    /// Flow per rpm (L/s per rpm), α_bc of eq. 26.
    pub fn l_per_s_per_rpm(&self) -> f64 {
        self.l_per_min_per_rpm / 60.0
    }
}

/// What the runtime knows of the plant: the lab plant's published figures (paper section 5,
/// Table 1) unless the map's `[plant]` says otherwise. Used by `rule` (tuning) and by the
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
    /// Discrepancy time (s): how long an actuator's running feedback may disagree with its
    /// command before the discrepancy alarm ([`crate::control::discrepancy`]).
    pub discrepancy_s: f64,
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
                l_per_min_per_rpm: 0.01,
                min_power_w: 40.0,
                max_power_w: 50.5,
            },
            vibration_conveyor_l_per_s: 0.40,
            // Nominal load 0.53 L/s × (4.575 − 0.567) s = 2.124 L; bound 2.2 L.
            vacuum_pump_1: PumpConstants {
                kind: PumpKind::Container,
                evacuation_s: 0.567,
                average_flow_l_per_s: 0.53,
                full_after_s: 4.575,
                capacity_l: 2.2,
                flow_margin: 1.3,
                max_on_s: PumpKind::Container.default_max_on_s(),
            },
            // Nominal load 0.373 L/s × (9.5 − 0.979) s = 3.178 L; bound 3.5 L.
            vacuum_pump_2: PumpConstants {
                kind: PumpKind::Container,
                evacuation_s: 0.979,
                average_flow_l_per_s: 0.373,
                full_after_s: 9.5,
                capacity_l: 3.5,
                flow_margin: 1.3,
                max_on_s: PumpKind::Container.default_max_on_s(),
            },
            // Assumed flap time; the simulator discharges at switch-off.
            discharge_s: 0.5,
            // Assumed: well above the start-up and run-down of the lab's drives and pumps
            // (they follow their command within a scan in the simulator), short enough that
            // a belt that cannot be stopped is caught before mini hopper 1 overflows.
            discrepancy_s: 2.0,
        }
    }
}

/// The values a `[plant]` key accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Accept {
    /// Finite and above 0 (volumes, flows, speeds, powers, most times).
    Positive,
    /// Finite and at least 0 (a time that may be zero).
    NonNegative,
    /// Finite, above 0 and below 100 (a switch level in % of a volume).
    Percent,
    /// Finite and at least 1 (a margin factor on a rate).
    Factor,
}

impl Accept {
    /// `x` if accepted, else what is accepted (the text of [`super::MapErrorKind::BadReal`]).
    pub(super) fn check(self, x: f64) -> Result<f64, &'static str> {
        let (ok, expected) = match self {
            Accept::Positive => (x > 0.0, "finite and above 0"),
            Accept::NonNegative => (x >= 0.0, "finite and at least 0"),
            Accept::Percent => (x > 0.0 && x < 100.0, "finite and between 0 and 100 %"),
            Accept::Factor => (x >= 1.0, "finite and at least 1"),
        };
        if ok && x.is_finite() {
            Ok(x)
        } else {
            Err(expected)
        }
    }
}

/// One key of a `[plant]` section whose raw mirror is `R` and validated form is `T`.
pub(super) struct PlantKey<R, T> {
    /// The key, as in the file (its name ends in its unit).
    pub(super) name: &'static str,
    /// The unit, as `ecoscan map check` prints it.
    pub(super) unit: &'static str,
    /// The values accepted.
    pub(super) accept: Accept,
    /// The key of the same section this one must lie above, if any.
    pub(super) above: Option<&'static str>,
    /// The key in the raw mirror.
    pub(super) raw: fn(&R) -> &Option<Spanned<f64>>,
    /// The value in the validated form.
    pub(super) get: fn(&T) -> f64,
    /// Set the value in the validated form.
    pub(super) set: fn(&mut T, f64),
}

/// A [`PlantKey`] of a field that has the same name in the raw mirror and the validated form.
macro_rules! key {
    ($field:ident, $unit:literal, $accept:ident) => {
        key!($field, $unit, $accept, None)
    };
    ($field:ident, $unit:literal, $accept:ident, $above:expr) => {
        PlantKey {
            name: stringify!($field),
            unit: $unit,
            accept: Accept::$accept,
            above: $above,
            raw: |r| &r.$field,
            get: |t| t.$field,
            set: |t, x| t.$field = x,
        }
    };
}

/// The keys of `[plant]` itself.
pub(super) const PLANT_KEYS: [PlantKey<RawPlant, PlantConstants>; 8] = [
    key!(buffer_volume_l, "L", Positive),
    key!(buffer_empty_switch_pct, "% of the volume", Percent),
    key!(
        buffer_full_switch_pct,
        "% of the volume",
        Percent,
        Some("buffer_empty_switch_pct")
    ),
    key!(mini_hopper_volume_l, "L", Positive),
    key!(bulk_density_kg_per_l, "kg/L", Positive),
    key!(vibration_conveyor_l_per_s, "L/s", Positive),
    key!(discharge_s, "s", NonNegative),
    key!(discrepancy_s, "s", Positive),
];

/// The keys of `[plant.belt_conveyor]`.
pub(super) const BELT_KEYS: [PlantKey<RawBelt, BeltConstants>; 5] = [
    key!(min_rpm, "rpm", Positive),
    key!(max_rpm, "rpm", Positive, Some("min_rpm")),
    key!(l_per_min_per_rpm, "L/min per rpm", Positive),
    key!(min_power_w, "W", Positive),
    key!(max_power_w, "W", Positive),
];

/// The key of a pump's [`PumpKind`] in `[plant.vacuum_pump_1]` and `[plant.vacuum_pump_2]`
/// (a name, not a number: not in [`PUMP_KEYS`]).
pub(super) const PUMP_KIND_KEY: &str = "kind";

/// The numeric keys of `[plant.vacuum_pump_1]` and `[plant.vacuum_pump_2]`.
pub(super) const PUMP_KEYS: [PlantKey<RawPump, PumpConstants>; 6] = [
    key!(evacuation_s, "s", Positive),
    key!(average_flow_l_per_s, "L/s", Positive),
    key!(full_after_s, "s", Positive, Some("evacuation_s")),
    key!(capacity_l, "L", Positive),
    key!(flow_margin, "factor on the flow", Factor),
    key!(max_on_s, "s", Positive),
];

/// The value of the key `name` among `keys` in `t` (None when there is no such key).
pub(super) fn value_of<R, T>(keys: &[PlantKey<R, T>], t: &T, name: &str) -> Option<f64> {
    keys.iter().find(|k| k.name == name).map(|k| (k.get)(t))
}

/// The plant as `[plant]` sections, one `key = value  # unit` line per key: what
/// `ecoscan map check` prints, valid TOML that reproduces `plant` bit for bit.
pub fn plant_listing(plant: &PlantConstants) -> String {
    fn section<R, T>(out: &mut String, header: &str, keys: &[PlantKey<R, T>], t: &T) {
        out.push_str(header);
        out.push('\n');
        section_keys(out, keys, t);
    }
    fn section_keys<R, T>(out: &mut String, keys: &[PlantKey<R, T>], t: &T) {
        for k in keys {
            // `{:?}` of an f64 is the shortest text that parses back to the same value.
            let line = format!("{} = {:?}", k.name, (k.get)(t));
            out.push_str(&format!("{line:<40} # {}\n", k.unit));
        }
    }
    let mut out = String::new();
    section(&mut out, "[plant]", &PLANT_KEYS, plant);
    section(
        &mut out,
        "[plant.belt_conveyor]",
        &BELT_KEYS,
        &plant.belt_conveyor,
    );
    for (header, pump) in [
        ("[plant.vacuum_pump_1]", &plant.vacuum_pump_1),
        ("[plant.vacuum_pump_2]", &plant.vacuum_pump_2),
    ] {
        out.push_str(header);
        out.push('\n');
        let line = format!("{PUMP_KIND_KEY} = \"{}\"", pump.kind.name());
        out.push_str(&format!(
            "{line:<40} # {}\n",
            PumpKind::ALL.map(PumpKind::name).join(" or ")
        ));
        section_keys(&mut out, &PUMP_KEYS, pump);
    }
    out
}
