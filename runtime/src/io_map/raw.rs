//! Stage 1 of loading: the serde mirror of `io_map.toml`.
//!
//! Every key is optional here and carries its byte span, so that the serde stage only catches
//! what serde must (syntax, unknown keys through `deny_unknown_fields`, wrong TOML types) and
//! validation ([`super::validate`]) reports everything else with the key's line. Integers are
//! read as `i64` so that an out-of-range value is reported with its value, not as a type error.

use std::fmt;

use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFile {
    pub(super) device: Option<Spanned<RawDevices>>,
    pub(super) plant: Option<Spanned<RawPlant>>,
    #[serde(default)]
    pub(super) signal: Vec<Spanned<RawSignal>>,
}

/// `[device]` (one table: the only device) or `[[device]]` (an array of named tables).
pub(super) enum RawDevices {
    /// A single `[device]`.
    One(Box<RawDevice>),
    /// `[[device]]` entries, each with its span.
    Many(Vec<Spanned<RawDevice>>),
}

impl<'de> Deserialize<'de> for RawDevices {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Either;
        impl<'de> Visitor<'de> for Either {
            type Value = RawDevices;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a [device] table or [[device]] tables")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawDevices, A::Error> {
                RawDevice::deserialize(MapAccessDeserializer::new(map))
                    .map(|d| RawDevices::One(Box::new(d)))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<RawDevices, A::Error> {
                Vec::deserialize(SeqAccessDeserializer::new(seq)).map(RawDevices::Many)
            }
        }
        d.deserialize_any(Either)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDevice {
    pub(super) name: Option<Spanned<String>>,
    pub(super) host: Option<Spanned<String>>,
    pub(super) port: Option<Spanned<i64>>,
    pub(super) unit_id: Option<Spanned<i64>>,
    pub(super) timeout_ms: Option<Spanned<i64>>,
    pub(super) max_gap: Option<Spanned<i64>>,
    pub(super) reconnect_base_ms: Option<Spanned<i64>>,
    pub(super) reconnect_cap_ms: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSignal {
    pub(super) name: Option<Spanned<String>>,
    pub(super) table: Option<Spanned<String>>,
    pub(super) address: Option<Spanned<i64>>,
    #[serde(rename = "type")]
    pub(super) data_type: Option<Spanned<String>>,
    pub(super) scale: Option<Spanned<f64>>,
    pub(super) offset: Option<Spanned<f64>>,
    pub(super) unit: Option<Spanned<String>>,
    pub(super) word_order: Option<Spanned<String>>,
    pub(super) access: Option<Spanned<String>>,
    pub(super) min: Option<Spanned<f64>>,
    pub(super) max: Option<Spanned<f64>>,
    pub(super) description: Option<Spanned<String>>,
    pub(super) max_rate: Option<Spanned<f64>>,
    pub(super) counter: Option<Spanned<String>>,
    pub(super) bit: Option<Spanned<i64>>,
    pub(super) device: Option<Spanned<String>>,
}

/// `[plant]`: every key a number (see [`super::plant`] for the keys and their units).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlant {
    pub(super) buffer_volume_l: Option<Spanned<f64>>,
    pub(super) buffer_full_switch_pct: Option<Spanned<f64>>,
    pub(super) buffer_empty_switch_pct: Option<Spanned<f64>>,
    pub(super) mini_hopper_volume_l: Option<Spanned<f64>>,
    pub(super) bulk_density_kg_per_l: Option<Spanned<f64>>,
    pub(super) vibration_conveyor_l_per_s: Option<Spanned<f64>>,
    pub(super) discharge_s: Option<Spanned<f64>>,
    pub(super) discrepancy_s: Option<Spanned<f64>>,
    pub(super) belt_conveyor: Option<Spanned<RawBelt>>,
    pub(super) vacuum_pump_1: Option<Spanned<RawPump>>,
    pub(super) vacuum_pump_2: Option<Spanned<RawPump>>,
}

/// `[plant.belt_conveyor]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBelt {
    pub(super) min_rpm: Option<Spanned<f64>>,
    pub(super) max_rpm: Option<Spanned<f64>>,
    pub(super) l_per_min_per_rpm: Option<Spanned<f64>>,
    pub(super) min_power_w: Option<Spanned<f64>>,
    pub(super) max_power_w: Option<Spanned<f64>>,
}

/// `[plant.vacuum_pump_1]` and `[plant.vacuum_pump_2]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPump {
    pub(super) kind: Option<Spanned<String>>,
    pub(super) evacuation_s: Option<Spanned<f64>>,
    pub(super) average_flow_l_per_s: Option<Spanned<f64>>,
    pub(super) full_after_s: Option<Spanned<f64>>,
    pub(super) capacity_l: Option<Spanned<f64>>,
    pub(super) flow_margin: Option<Spanned<f64>>,
    pub(super) max_on_s: Option<Spanned<f64>>,
}
