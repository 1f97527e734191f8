//! Stage 1 of loading: the serde mirror of `io_map.toml`.
//!
//! Every key is optional here and carries its byte span, so that the serde stage only catches
//! what serde must (syntax, unknown keys through `deny_unknown_fields`, wrong TOML types) and
//! validation ([`super::validate`]) reports everything else with the key's line. Integers are
//! read as `i64` so that an out-of-range value is reported with its value, not as a type error.

use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFile {
    pub(super) device: Option<Spanned<RawDevice>>,
    #[serde(default)]
    pub(super) signal: Vec<Spanned<RawSignal>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDevice {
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
}
