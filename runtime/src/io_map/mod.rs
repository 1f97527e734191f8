//! The I/O map: every signal the soft-PLC reads or writes, loaded from `io_map.toml`.
//!
//! Loading happens in two stages. First a serde mirror of the file ([`toml`] with spanned
//! values, `deny_unknown_fields`) catches syntax errors, unknown keys and wrong value types;
//! then validation turns the mirror into an [`IoMap`], the only form the rest of the runtime
//! sees. An unknown key is set aside (its line blanked) and the file parsed again, so that it
//! does not hide the other errors. Every error names the file, the line and the key, in one
//! format:
//!
//! ```text
//! io_map.toml:57: signal "buffer_2_full": key "address": overlaps signal "buffer_2_empty" (discrete_input 2)
//! ```
//!
//! # Schema
//!
//! `[device]`: `host` (an IP address, so that loading never blocks on name resolution),
//! `port` (1..=65535), `unit_id` (0..=255), `timeout_ms` (1..=60000, the per-exchange bound).
//! A map with several devices declares `[[device]]` entries instead, each with a `name`
//! (`[a-z][a-z0-9_]*`, unique; a single `[device]` may name itself, default
//! [`DEFAULT_DEVICE_NAME`]), at most [`MAX_DEVICES`]. Optional keys added by the runtime:
//! - `max_gap` (0..=[`MAX_MAX_GAP`], default [`DEFAULT_MAX_GAP`]): read requests may bridge up to this many
//!   unmapped addresses to save a request. Set 0 for devices that answer reads of unmapped
//!   addresses with IllegalDataAddress. Writes never bridge gaps.
//! - `reconnect_base_ms`, `reconnect_cap_ms` (1..=600000, defaults
//!   [`DEFAULT_RECONNECT_BASE_MS`] and [`DEFAULT_RECONNECT_CAP_MS`], base ≤ cap): the capped
//!   exponential backoff between reconnect attempts.
//!
//! `[plant]` (optional, every key optional): what the control program, the interlocks and
//! `rule` know of the plant ([`PlantConstants`]); an absent key is the lab plant's figure
//! (paper section 5, Table 1). Every key but a pump's `kind` (`"container"`, the default, or
//! `"direct"`: [`PumpKind`]) is a number whose name ends in its unit:
//! `buffer_volume_l`, `buffer_empty_switch_pct` and `buffer_full_switch_pct` (of the buffer
//! volume, in (0, 100), full above empty), `mini_hopper_volume_l`, `bulk_density_kg_per_l`,
//! `vibration_conveyor_l_per_s`, `discharge_s` (at least 0), `discrepancy_s`. `[plant.belt_conveyor]`:
//! `min_rpm`, `max_rpm` (above `min_rpm`), `l_per_min_per_rpm`, `min_power_w`,
//! `max_power_w`. `[plant.vacuum_pump_1]` and `[plant.vacuum_pump_2]`: `evacuation_s`,
//! `average_flow_l_per_s`, `full_after_s` (above `evacuation_s`), `capacity_l`,
//! `flow_margin` (a factor, at least 1), `max_on_s`. Every other key is finite and above 0.
//! [`plant_listing`] prints the section with the units.
//!
//! `[[signal]]`: `name` (`[a-z][a-z0-9_]*`, at most 64 bytes), `table` (`coil`,
//! `discrete_input`, `input_register`, `holding_register`), `address` (0-based protocol
//! address, Modbus Application Protocol Specification V1.1b3 section 4.4), `type` (`bool`,
//! `u16`, `i16`, `u32`, `i32`, `f32`), `scale` (finite, non-zero, default 1), `offset`
//! (finite, default 0), `unit` (default empty), `word_order` (`big` = high word at the lower
//! address, or `little`; 32-bit types only, default `big`).
//! Optional keys added by the runtime:
//! - `access` (`read` or `write`): default `read` for the read-only tables (discrete inputs,
//!   input registers) and `write` for coils and holding registers; `read` on a writable table
//!   makes the signal an input read with FC 1 / FC 3 (many PLCs expose measurements in
//!   holding registers).
//! - `min`, `max` (finite, min < max): the engineering range. An input outside it is
//!   [`Quality::Bad`](crate::image::Quality::Bad); an output is clamped into it.
//! - `description`: free text for the register table.
//! - `counter` (`wrapping` or `absolute`): how a counter's readings are taken. An integer
//!   type is `wrapping` (the default; its increase a wrapping difference of raw counts). An
//!   `f32` is a counter only when declared `absolute`: a meter's total as a float, its
//!   increase a float subtraction; it must declare `max`, its full scale, and `map check`
//!   warns when one f32 step there is coarser than one count (`scale`): an f32 holds every
//!   count only up to 2^24 counts ([`FloatResolution`]).
//! - `device`: the name of the device that holds the signal; default the only device, and
//!   required when the map has several. Each device has its own address space: signals of
//!   two devices may share addresses. (The I/O image still exchanges with one device:
//!   [`crate::image::Image::new`] refuses a map with several.)
//! - `bit` (0..=[`MAX_BIT`]): a `bool` that is one bit of a register (0 = least significant),
//!   as PLCs pack status words; read access only. The register is read once however many of
//!   its bits are mapped; two signals on one bit overlap, distinct bits of a register do not.
//!   16..=31 (a bit of a 32-bit double word) is refused naming the register and bit to map
//!   instead for either word order.
//!
//! Engineering value = raw × scale + offset. `bool` signals live in the bit tables (coils,
//! discrete inputs), or in a register table with `bit`, and take no scale, offset, min or max;
//! every other type lives only in the register tables (spec section 4.3).
//!
//! A signal the control program needs but the file lacks is reported with the file and the
//! signal's name, without a line (it is on none), before the errors that have one.
//! Validation goes on past the first error and reports all of them in line order, unknown
//! keys included; the serde stage stops at its first other error (syntax, a wrong TOML
//! type), and the required signals are checked once the map is otherwise valid.
//!
//! # Guarantees
//!
//! A validated [`IoMap`] has at least one device, unique device and signal names, every
//! signal on a declared device, addresses that fit the 16-bit address space
//! (computed with `checked_add`), no overlapping signals within a device's table (distinct
//! bits of one register do not overlap), types that agree with
//! their table, finite non-zero scales, and every signal the control program declared as
//! [`Required`]. Nothing here panics on file contents; indexing an `IoMap` with a
//! [`SignalId`] from another map panics (ids are only made by the map they index).
//!
//! # Modules
//!
//! | module | does |
//! |---|---|
//! | `types` | the validated forms: [`Signal`], [`Device`], [`DataType`], [`Access`], [`Required`] |
//! | `plant` | `[plant]`: [`PlantConstants`] and its defaults, the key table, [`plant_listing`] |
//! | `error` | [`MapErrorKind`], [`MapError`] (the one message format), [`MapErrors`] |
//! | `raw` | stage 1: the serde mirror of the file |
//! | `position` | the one line counter; key and section of a serde-stage error |
//! | `validate` | stage 2: the mirror into an [`IoMap`], every key through one helper |
//! | `table` | the register table as text and CSV |
//! | `wire` | what a map sets up below it: `TcpConfig::from_device`, `MemoryBank::for_map` |
//!
//! The protocol's own terms ([`Table`], [`notation`]) come from [`crate::modbus`] and are
//! re-exported here.

use std::net::SocketAddr;
use std::ops::Index;
use std::path::Path;

mod error;
mod plant;
mod position;
mod raw;
mod table;
mod types;
mod validate;
mod wire;

pub use crate::modbus::{Table, notation};
pub use error::{MapError, MapErrorKind, MapErrors};
pub use plant::{BeltConstants, PlantConstants, PumpConstants, PumpKind, plant_listing};
pub use table::{register_table, register_table_csv};
pub use types::{
    Access, CounterForm, DEFAULT_DEVICE_NAME, DEFAULT_MAX_GAP, DEFAULT_RECONNECT_BASE_MS,
    DEFAULT_RECONNECT_CAP_MS, DataType, Device, DeviceId, F32_EXACT_COUNTS, FloatResolution, Kind,
    MAX_BIT, MAX_DEVICES, MAX_MAX_GAP, MAX_NAME_LEN, Required, Signal, SignalId, WordOrder,
};

use position::{Lines, serde_error};
use raw::RawFile;
use validate::Validator;

/// The validated I/O map.
#[derive(Debug, Clone, PartialEq)]
pub struct IoMap {
    file: String,
    devices: Vec<Device>,
    plant: PlantConstants,
    signals: Vec<Signal>,
}

impl IoMap {
    /// Read and validate `path`. Error messages name the file as `path` displays.
    pub fn load(path: impl AsRef<Path>, required: &[Required<'_>]) -> Result<IoMap, MapErrors> {
        let path = path.as_ref();
        let file = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => IoMap::parse(&file, &text, required),
            Err(e) => Err(MapErrors(vec![MapError {
                file,
                line: 0,
                subject: String::new(),
                key: String::new(),
                kind: MapErrorKind::Read(e.to_string()),
            }])),
        }
    }

    /// Validate the text of a map; `file` names it in error messages.
    ///
    /// An unknown key is reported and set aside (its line blanked) so that the rest of the
    /// file is still checked: every unknown key and every validation error come out together,
    /// in line order. Any other serde-stage error stops there.
    pub fn parse(file: &str, text: &str, required: &[Required<'_>]) -> Result<IoMap, MapErrors> {
        let lines = Lines::new(text);
        let mut unknown: Vec<MapError> = Vec::new();
        let mut current = text.to_owned();
        let raw: RawFile = loop {
            match toml::from_str(&current) {
                Ok(raw) => break raw,
                Err(e) => {
                    let error = serde_error(file, &current, &lines, &e);
                    let set_aside = match (&error.kind, e.span()) {
                        (MapErrorKind::UnknownKey { .. }, Some(span)) => {
                            position::without_key_line(&current, span.start)
                        }
                        _ => None,
                    };
                    unknown.push(error);
                    match set_aside {
                        Some(next) => current = next,
                        None => {
                            unknown.sort_by_key(|e| e.line);
                            return Err(MapErrors(unknown));
                        }
                    }
                }
            }
        };
        match Validator::new(file, lines).run(raw, required) {
            Ok(map) if unknown.is_empty() => Ok(map),
            Ok(_) => Err(MapErrors(unknown)),
            Err(MapErrors(mut errors)) => {
                errors.extend(unknown);
                errors.sort_by_key(|e| e.line);
                Err(MapErrors(errors))
            }
        }
    }

    /// The file name the map was loaded from.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The first device: the only one of a map with a single `[device]`.
    pub fn device(&self) -> &Device {
        // A validated map has at least one device.
        &self.devices[0]
    }

    /// Every device, in file order; `devices()[id.index()]` is the device of `id`.
    pub fn devices(&self) -> &[Device] {
        &self.devices
    }

    /// The ids of the devices, in file order.
    pub fn device_ids(&self) -> impl Iterator<Item = DeviceId> + '_ {
        (0..self.devices.len()).filter_map(|i| u8::try_from(i).ok().map(DeviceId))
    }

    /// The id of the device called `name`.
    pub fn device_named(&self, name: &str) -> Option<DeviceId> {
        self.devices
            .iter()
            .position(|d| d.name == name)
            .and_then(|i| u8::try_from(i).ok())
            .map(DeviceId)
    }

    /// The device of `id`, if `id` belongs to this map.
    pub fn device_by_id(&self, id: DeviceId) -> Option<&Device> {
        self.devices.get(id.index())
    }

    /// The `[plant]` section: the lab plant's figures where the file sets none.
    pub fn plant(&self) -> &PlantConstants {
        &self.plant
    }

    /// Replace the first device's address (e.g. from `--device HOST:PORT`, for a map with
    /// one device), keeping the rest.
    pub fn set_device_addr(&mut self, addr: SocketAddr) {
        self.set_addr_of(DeviceId::FIRST, addr);
    }

    /// Replace the address of `device` (e.g. from `--device NAME=HOST:PORT`); an id not of
    /// this map does nothing.
    pub fn set_addr_of(&mut self, device: DeviceId, addr: SocketAddr) {
        if let Some(device) = self.devices.get_mut(device.index()) {
            device.host = addr.ip();
            device.port = addr.port();
        }
    }

    /// All signals in file order; `signals()[id.index()]` is the signal of `id`.
    pub fn signals(&self) -> &[Signal] {
        &self.signals
    }

    /// The id of the signal called `name`.
    pub fn signal(&self, name: &str) -> Option<SignalId> {
        self.signals
            .iter()
            .position(|s| s.name == name)
            .and_then(|i| u16::try_from(i).ok())
            .map(SignalId)
    }

    /// The signal of `id`, if `id` belongs to this map.
    pub fn get(&self, id: SignalId) -> Option<&Signal> {
        self.signals.get(id.index())
    }

    /// All ids, in file order.
    pub fn ids(&self) -> impl Iterator<Item = SignalId> + '_ {
        (0..self.signals.len()).filter_map(|i| u16::try_from(i).ok().map(SignalId))
    }

    /// Number of signals.
    pub fn len(&self) -> usize {
        self.signals.len()
    }

    /// Whether the map has no signals (never true for a validated map).
    pub fn is_empty(&self) -> bool {
        self.signals.is_empty()
    }
}

impl Index<SignalId> for IoMap {
    type Output = Signal;

    /// Panics if `id` comes from another, smaller map.
    fn index(&self, id: SignalId) -> &Signal {
        &self.signals[id.index()]
    }
}
