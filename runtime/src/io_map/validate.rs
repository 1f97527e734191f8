//! Stage 2 of loading: validation of the serde mirror into an [`IoMap`].
//!
//! Every key goes through one helper, [`Validator::key`]: an absent key takes its default or
//! is reported missing at its section's header line; a present key is checked, and a failed
//! check is reported at the key's own line with the key's name. The `[plant]` keys go through it
//! too, driven by their key tables (`super::plant`). Checks that span keys (type
//! against table, the span against the address space, `min` against `max`, `bit` against type,
//! table and access) and the checks across signals (unique names, overlaps; distinct bits of
//! one register share it, the same bit twice is refused) follow. Validation goes on past the first error and
//! returns every error in line order; the required signals are checked once the map is
//! otherwise valid.
//!
//! Nothing here panics on file contents.

use std::collections::{BTreeMap, HashMap};
use std::net::IpAddr;
use std::ops::{Range, RangeInclusive};

use toml::Spanned;

use super::plant::{BELT_KEYS, PLANT_KEYS, PUMP_KEYS, PUMP_KIND_KEY, PlantKey, PumpKind, value_of};
use super::position::Lines;
use super::raw::{RawDevice, RawDevices, RawFile, RawPlant, RawSignal};
use super::{
    Access, CounterForm, DEFAULT_DEVICE_NAME, DEFAULT_MAX_GAP, DEFAULT_RECONNECT_BASE_MS,
    DEFAULT_RECONNECT_CAP_MS, DataType, Device, DeviceId, IoMap, MAX_BIT, MAX_DEVICES, MAX_MAX_GAP,
    MAX_NAME_LEN, MapError, MapErrorKind, MapErrors, PlantConstants, Required, Signal, WordOrder,
};
use crate::modbus::Table;

/// The device of a signal that names a device when one of the map's devices has an invalid
/// name: out of range of every map (at most [`MAX_DEVICES`] devices), never in a valid one.
const UNRESOLVED_DEVICE: DeviceId = DeviceId(u8::MAX);

/// Where a section's errors are reported: its subject and the line of its header.
#[derive(Clone, Copy)]
struct Section<'s> {
    /// `[device]`, `signal "name"` or `signal #N`.
    subject: &'s str,
    /// Line of `[device]` or `[[signal]]`: where a missing key is reported.
    header: usize,
}

/// What an absent key means.
enum Absent<T> {
    /// The key is required: its absence is an error.
    Required,
    /// The key takes this value.
    Default(T),
}

/// Lines of a signal's keys, for the errors found after the keys themselves were accepted.
struct KeyLines {
    name: usize,
    table: usize,
    address: usize,
    data_type: usize,
    /// `None` when `access` is not written (the table's default applies).
    access: Option<usize>,
    /// Line of `bit` (the header when absent).
    bit: usize,
}

pub(super) struct Validator<'a> {
    file: &'a str,
    lines: Lines,
    errors: Vec<MapError>,
}

impl<'a> Validator<'a> {
    pub(super) fn new(file: &'a str, lines: Lines) -> Self {
        Validator {
            file,
            lines,
            errors: Vec::new(),
        }
    }

    fn push(&mut self, line: usize, subject: &str, key: &str, kind: MapErrorKind) {
        self.errors.push(MapError {
            file: self.file.to_string(),
            line,
            subject: subject.to_string(),
            key: key.to_string(),
            kind,
        });
    }

    /// The line of a key, if the key is written.
    fn line_of<T>(&self, value: &Option<Spanned<T>>) -> Option<usize> {
        value.as_ref().map(|v| self.lines.of_span(&v.span()))
    }

    /// One key of `at`: absent, the `absent` default or a [`MapErrorKind::MissingKey`] at the
    /// header line; present, `check` of its value, a failure reported at the key's line.
    /// `None` after an error.
    fn key<T, U>(
        &mut self,
        at: Section<'_>,
        key: &str,
        value: &Option<Spanned<T>>,
        absent: Absent<U>,
        check: impl FnOnce(&T) -> Result<U, MapErrorKind>,
    ) -> Option<U> {
        let Some(v) = value else {
            return match absent {
                Absent::Required => {
                    self.push(at.header, at.subject, key, MapErrorKind::MissingKey);
                    None
                }
                Absent::Default(d) => Some(d),
            };
        };
        match check(v.get_ref()) {
            Ok(u) => Some(u),
            Err(kind) => {
                let line = self.lines.of_span(&v.span());
                self.push(line, at.subject, key, kind);
                None
            }
        }
    }

    /// `[device]` or `[[device]]`: the devices in file order, and their names as written, one
    /// per device (a device whose other keys failed keeps its name, so that its signals still
    /// resolve; `None` for one whose name failed). `None` after an error.
    fn devices(
        &mut self,
        raw: Option<Spanned<RawDevices>>,
    ) -> (Option<Vec<Device>>, Vec<Option<String>>) {
        let Some(raw) = raw else {
            self.push(1, "", "device", MapErrorKind::MissingDevice);
            return (None, Vec::new());
        };
        let header = self.lines.of_span(&raw.span());
        let entries: Vec<(Option<String>, usize, RawDevice)> = match raw.into_inner() {
            RawDevices::One(d) => vec![(None, header, *d)],
            RawDevices::Many(list) => list
                .into_iter()
                .enumerate()
                .map(|(i, d)| {
                    let line = self.lines.of_span(&d.span());
                    (Some(format!("device #{}", i + 1)), line, d.into_inner())
                })
                .collect(),
        };
        if entries.is_empty() {
            self.push(header, "", "device", MapErrorKind::MissingDevice);
            return (None, Vec::new());
        }
        if entries.len() > MAX_DEVICES {
            let kind = MapErrorKind::TooManyDevices {
                count: entries.len(),
                max: MAX_DEVICES,
            };
            self.push(header, "", "device", kind);
            return (None, Vec::new());
        }
        let mut ok = true;
        let mut devices = Vec::with_capacity(entries.len());
        let mut names: Vec<Option<String>> = Vec::with_capacity(entries.len());
        let mut first_lines: HashMap<String, usize> = HashMap::new();
        for (numbered, header, raw) in entries {
            let device = self.device(numbered.as_deref(), header, raw);
            let name = device.as_ref().map(|(_, name)| name.clone());
            if let Some(name) = &name
                && let Some(&first_line) = first_lines.get(name)
            {
                let subject = format!("device \"{name}\"");
                self.push(
                    header,
                    &subject,
                    "name",
                    MapErrorKind::DuplicateDevice { first_line },
                );
                ok = false;
            }
            if let Some(name) = &name {
                first_lines.entry(name.clone()).or_insert(header);
            }
            names.push(name);
            match device {
                Some((Some(d), _)) => devices.push(d),
                _ => ok = false,
            }
        }
        (ok.then_some(devices), names)
    }

    /// One device: `numbered` is `device #N` for a `[[device]]` entry (its `name` then
    /// required), `None` for a single `[device]`. Its name (when valid) even if another key
    /// failed.
    fn device(
        &mut self,
        numbered: Option<&str>,
        header: usize,
        raw: RawDevice,
    ) -> Option<(Option<Device>, String)> {
        let absent_name = match numbered {
            Some(_) => Absent::Required,
            None => Absent::Default(DEFAULT_DEVICE_NAME.to_owned()),
        };
        let first = Section {
            subject: numbered.unwrap_or("[device]"),
            header,
        };
        let name = self.key(first, "name", &raw.name, absent_name, |n| {
            if valid_name(n) {
                Ok(n.clone())
            } else {
                Err(MapErrorKind::InvalidName(n.clone()))
            }
        })?;
        let subject = match numbered {
            Some(_) => format!("device \"{name}\""),
            None => "[device]".to_owned(),
        };
        let at = Section {
            subject: &subject,
            header,
        };
        Some((self.device_keys(at, name.clone(), raw), name))
    }

    /// The keys of one device but its name.
    fn device_keys(&mut self, at: Section<'_>, name: String, raw: RawDevice) -> Option<Device> {
        let host = self.key(at, "host", &raw.host, Absent::Required, |h| {
            h.parse::<IpAddr>()
                .map_err(|_| MapErrorKind::HostNotIp(h.clone()))
        });
        let port = self.key(at, "port", &raw.port, Absent::Required, |&n| {
            ranged::<u16>(n, 1..=65_535)
        });
        let unit_id = self.key(at, "unit_id", &raw.unit_id, Absent::Required, |&n| {
            ranged::<u8>(n, 0..=255)
        });
        let timeout_ms = self.key(at, "timeout_ms", &raw.timeout_ms, Absent::Required, |&n| {
            ranged::<u32>(n, 1..=60_000)
        });
        let max_gap = self.key(
            at,
            "max_gap",
            &raw.max_gap,
            Absent::Default(DEFAULT_MAX_GAP),
            |&n| ranged::<u16>(n, 0..=i64::from(MAX_MAX_GAP)),
        );
        let backoff = 1..=600_000;
        let base = self.key(
            at,
            "reconnect_base_ms",
            &raw.reconnect_base_ms,
            Absent::Default(DEFAULT_RECONNECT_BASE_MS),
            |&n| ranged::<u32>(n, backoff.clone()),
        );
        let cap = self.key(
            at,
            "reconnect_cap_ms",
            &raw.reconnect_cap_ms,
            Absent::Default(DEFAULT_RECONNECT_CAP_MS),
            |&n| ranged::<u32>(n, backoff),
        );
        let (
            Some(host),
            Some(port),
            Some(unit_id),
            Some(timeout_ms),
            Some(max_gap),
            Some(base),
            Some(cap),
        ) = (host, port, unit_id, timeout_ms, max_gap, base, cap)
        else {
            return None;
        };
        if cap < base {
            let line = self
                .line_of(&raw.reconnect_cap_ms)
                .or(self.line_of(&raw.reconnect_base_ms))
                .unwrap_or(at.header);
            self.push(
                line,
                at.subject,
                "reconnect_cap_ms",
                MapErrorKind::BackoffCapBelowBase { base, cap },
            );
            return None;
        }
        Some(Device {
            name,
            host,
            port,
            unit_id,
            timeout_ms,
            max_gap,
            reconnect_base_ms: base,
            reconnect_cap_ms: cap,
        })
    }

    /// `[plant]`: every key through [`Validator::key`] by its [`PlantKey`], an absent key (or
    /// section) the lab plant's figure; then each key against the one it must lie above,
    /// reported at its own line (or its section's header when it took the default).
    fn plant(&mut self, raw: Option<Spanned<RawPlant>>) -> Option<PlantConstants> {
        let mut plant = PlantConstants::default();
        let Some(raw) = raw else {
            return Some(plant);
        };
        let header = self.lines.of_span(&raw.span());
        let raw = raw.into_inner();
        let mut ok = self.plant_keys("[plant]", header, &raw, &mut plant, &PLANT_KEYS);
        if let Some(belt) = &raw.belt_conveyor {
            let header = self.lines.of_span(&belt.span());
            let subject = "[plant.belt_conveyor]";
            ok &= self.plant_keys(
                subject,
                header,
                belt.get_ref(),
                &mut plant.belt_conveyor,
                &BELT_KEYS,
            );
        }
        for (subject, pump, into) in [
            (
                "[plant.vacuum_pump_1]",
                &raw.vacuum_pump_1,
                &mut plant.vacuum_pump_1,
            ),
            (
                "[plant.vacuum_pump_2]",
                &raw.vacuum_pump_2,
                &mut plant.vacuum_pump_2,
            ),
        ] {
            if let Some(pump) = pump {
                let header = self.lines.of_span(&pump.span());
                let at = Section { subject, header };
                let kind = self.key(
                    at,
                    PUMP_KIND_KEY,
                    &pump.get_ref().kind,
                    Absent::Default(PumpKind::default()),
                    |k| {
                        PumpKind::from_name(k)
                            .ok_or_else(|| MapErrorKind::UnknownPumpKind(k.clone()))
                    },
                );
                match kind {
                    // The kind's timer range unless the section sets `max_on_s` (below).
                    Some(k) => {
                        into.kind = k;
                        into.max_on_s = k.default_max_on_s();
                    }
                    None => ok = false,
                }
                ok &= self.plant_keys(subject, header, pump.get_ref(), into, &PUMP_KEYS);
            }
        }
        ok.then_some(plant)
    }

    /// The keys of one `[plant…]` section into `into`; false after an error.
    fn plant_keys<R, T>(
        &mut self,
        subject: &str,
        header: usize,
        raw: &R,
        into: &mut T,
        keys: &[PlantKey<R, T>],
    ) -> bool {
        let at = Section { subject, header };
        let mut ok = true;
        for k in keys {
            let value = self.key(at, k.name, (k.raw)(raw), Absent::Default(None), |&x| {
                k.accept
                    .check(x)
                    .map(Some)
                    .map_err(|expected| MapErrorKind::BadReal { value: x, expected })
            });
            match value {
                Some(Some(x)) => (k.set)(into, x),
                Some(None) => {}
                None => ok = false,
            }
        }
        if !ok {
            return false;
        }
        for k in keys {
            let Some(other) = k.above else { continue };
            let (value, other_value) = ((k.get)(into), value_of(keys, into, other));
            if let Some(other_value) = other_value
                && value <= other_value
            {
                let line = self.line_of((k.raw)(raw)).unwrap_or(header);
                let kind = MapErrorKind::NotAbove {
                    value,
                    other,
                    other_value,
                };
                self.push(line, subject, k.name, kind);
                ok = false;
            }
        }
        ok
    }

    /// Validate one signal; `index` is 1-based, `devices` the names of the map's devices.
    fn signal(
        &mut self,
        index: usize,
        raw: Spanned<RawSignal>,
        devices: &[Option<String>],
    ) -> Option<(Signal, KeyLines)> {
        let header = self.lines.of_span(&raw.span());
        let raw = raw.into_inner();
        let mut ok = true;

        // Name first: it names the subject of every later error.
        let numbered = format!("signal #{index}");
        let at = Section {
            subject: &numbered,
            header,
        };
        let name = self.key(at, "name", &raw.name, Absent::Required, |n| {
            if valid_name(n) {
                Ok(n.clone())
            } else {
                Err(MapErrorKind::InvalidName(n.clone()))
            }
        });
        let subject = name.as_ref().map_or(numbered, |n| signal_subject(n));
        let at = Section {
            subject: &subject,
            header,
        };
        let lines = KeyLines {
            name: self.line_of(&raw.name).unwrap_or(header),
            table: self.line_of(&raw.table).unwrap_or(header),
            address: self.line_of(&raw.address).unwrap_or(header),
            data_type: self.line_of(&raw.data_type).unwrap_or(header),
            access: self.line_of(&raw.access),
            bit: self.line_of(&raw.bit).unwrap_or(header),
        };

        let table = self.key(at, "table", &raw.table, Absent::Required, |t| {
            Table::from_name(t).ok_or_else(|| MapErrorKind::UnknownTable(t.clone()))
        });
        let data_type = self.key(at, "type", &raw.data_type, Absent::Required, |t| {
            DataType::from_name(t).ok_or_else(|| MapErrorKind::UnknownType(t.clone()))
        });
        let address = self.key(at, "address", &raw.address, Absent::Required, |&a| {
            ranged::<u16>(a, 0..=65_535)
        });

        // Type against table (spec 4.3: bits in coils/discrete inputs, words in registers).
        if let (Some(t), Some(ty)) = (table, data_type) {
            // A bool in a register table is a bit of it when `bit` is written (checked below).
            let mismatch = if ty == DataType::Bool && !t.is_bit() && raw.bit.is_none() {
                Some(MapErrorKind::BoolInRegisterTable(t))
            } else if ty != DataType::Bool && t.is_bit() {
                Some(MapErrorKind::NumberInBitTable {
                    data_type: ty,
                    table: t,
                })
            } else {
                None
            };
            if let Some(kind) = mismatch {
                self.push(lines.data_type, at.subject, "type", kind);
                ok = false;
            }
        }
        // Span within the 16-bit address space (spec 4.4).
        if let (Some(a), Some(ty)) = (address, data_type)
            && a.checked_add(ty.width() - 1).is_none()
        {
            let kind = MapErrorKind::PastEnd {
                data_type: ty,
                address: a,
                width: ty.width(),
            };
            self.push(lines.address, at.subject, "address", kind);
            ok = false;
        }

        let is_bool = data_type == Some(DataType::Bool);
        let scale = self.key(at, "scale", &raw.scale, Absent::Default(1.0), |&x| {
            real(x, is_bool, Real::Scale)
        });
        let offset = self.key(at, "offset", &raw.offset, Absent::Default(0.0), |&x| {
            real(x, is_bool, Real::Other)
        });
        let min = self.key(at, "min", &raw.min, Absent::Default(None), |&x| {
            real(x, is_bool, Real::Other).map(Some)
        });
        let max = self.key(at, "max", &raw.max, Absent::Default(None), |&x| {
            real(x, is_bool, Real::Other).map(Some)
        });
        let (min, max) = match (min, max) {
            (Some(min), Some(max)) => (min, max),
            _ => {
                ok = false;
                (None, None)
            }
        };
        if let (Some(lo), Some(hi)) = (min, max)
            && hi <= lo
        {
            let line = self.line_of(&raw.max).unwrap_or(header);
            let kind = MapErrorKind::EmptyRange { min: lo, max: hi };
            self.push(line, at.subject, "max", kind);
            ok = false;
        }

        let counter = self.key(at, "counter", &raw.counter, Absent::Default(None), |c| {
            let form = CounterForm::from_name(c)
                .ok_or_else(|| MapErrorKind::UnknownCounterForm(c.clone()))?;
            match data_type {
                Some(ty) if !form.admits(ty) => Err(MapErrorKind::CounterFormOnType {
                    form,
                    data_type: ty,
                }),
                // An absolute float's resolution depends on where in its range it reads:
                // it is stated against the full scale (`FloatResolution`).
                _ if form == CounterForm::Absolute && raw.max.is_none() => {
                    Err(MapErrorKind::AbsoluteWithoutMax)
                }
                _ => Ok(Some(form)),
            }
        });
        // A written `counter` is checked against the type above: a wrong form is its own
        // error, not a reason to refuse `max_rate` too.
        let declared_counter = raw.counter.is_some();
        let max_rate =
            self.key(
                at,
                "max_rate",
                &raw.max_rate,
                Absent::Default(None),
                |&x| match data_type {
                    Some(ty) if !ty.is_integer() && !declared_counter => {
                        Err(MapErrorKind::RateOnNonInteger(ty))
                    }
                    _ if !(x.is_finite() && x > 0.0) => Err(MapErrorKind::BadReal {
                        value: x,
                        expected: "finite and above 0",
                    }),
                    _ => Ok(Some(x)),
                },
            );
        let word_order = self.key(
            at,
            "word_order",
            &raw.word_order,
            Absent::Default(WordOrder::Big),
            |w| {
                let order = WordOrder::from_name(w)
                    .ok_or_else(|| MapErrorKind::UnknownWordOrder(w.clone()))?;
                match data_type {
                    Some(ty) if ty.width() != 2 => Err(MapErrorKind::WordOrderOnNarrowType(ty)),
                    _ => Ok(order),
                }
            },
        );
        // Without a valid table the signal is rejected anyway; the default is then moot.
        let default_access = table.map_or(Access::Read, Access::default_for);
        let access = self.key(
            at,
            "access",
            &raw.access,
            Absent::Default(default_access),
            |a| match (Access::from_name(a), table) {
                (None, _) => Err(MapErrorKind::UnknownAccess(a.clone())),
                (Some(Access::Write), Some(t)) if !t.writable() => {
                    Err(MapErrorKind::WriteToReadOnly(t))
                }
                (Some(access), _) => Ok(access),
            },
        );
        // With one device (or none valid: its error is reported) a signal needs not name it.
        let absent_device = if devices.len() > 1 {
            Absent::Required
        } else {
            Absent::Default(DeviceId(0))
        };
        let device = self.key(at, "device", &raw.device, absent_device, |d| {
            let found = devices
                .iter()
                .position(|n| n.as_deref() == Some(d.as_str()))
                .and_then(|i| u8::try_from(i).ok())
                .map(DeviceId);
            match found {
                Some(id) => Ok(id),
                // A device whose name failed may be the one meant: its error stands alone,
                // and the signal, on no known device, is left out of the overlap checks.
                None if devices.iter().any(Option::is_none) => Ok(UNRESOLVED_DEVICE),
                None => Err(MapErrorKind::UnknownDevice {
                    name: d.clone(),
                    known: devices
                        .iter()
                        .enumerate()
                        .filter(|&(i, n)| !devices[..i].contains(n))
                        .filter_map(|(_, n)| n.as_ref().map(|n| format!("\"{n}\"")))
                        .collect::<Vec<_>>()
                        .join(", "),
                }),
            }
        });
        let bit = self.key(at, "bit", &raw.bit, Absent::Default(None), |&n| {
            match (data_type, table) {
                (Some(ty), _) if ty != DataType::Bool => {
                    return Err(MapErrorKind::BitNotApplicable(format!("type {ty}")));
                }
                (_, Some(t)) if t.is_bit() => {
                    return Err(MapErrorKind::BitNotApplicable(t.name().to_string()));
                }
                _ => {}
            }
            if access == Some(Access::Write) {
                return Err(MapErrorKind::BitOnOutput);
            }
            // A register has 16 bits (spec 4.3); a double word's upper bits are in one of
            // its two registers, which the map must name.
            let register_bits = 0..=i64::from(MAX_BIT);
            let double_word_bits = i64::from(MAX_BIT) + 1..=2 * i64::from(MAX_BIT) + 1;
            match (double_word_bits.contains(&n), address) {
                (true, Some(address)) => Err(MapErrorKind::BitOfDoubleWord {
                    bit: n,
                    address,
                    max: i64::from(MAX_BIT),
                }),
                _ => ranged::<u8>(n, register_bits).map(Some),
            }
        });

        let (
            Some(name),
            Some(table),
            Some(address),
            Some(data_type),
            Some(scale),
            Some(offset),
            Some(word_order),
            Some(access),
            Some(max_rate),
            Some(counter),
            Some(bit),
            Some(device),
        ) = (
            name, table, address, data_type, scale, offset, word_order, access, max_rate, counter,
            bit, device,
        )
        else {
            return None;
        };
        if !ok {
            return None;
        }
        Some((
            Signal {
                name,
                table,
                address,
                data_type,
                scale,
                offset,
                unit: raw.unit.map(Spanned::into_inner).unwrap_or_default(),
                word_order,
                access,
                min,
                max,
                description: raw.description.map(Spanned::into_inner).unwrap_or_default(),
                max_rate,
                counter,
                bit,
                device,
                line: header,
            },
            lines,
        ))
    }

    /// Check that every signal the control program needs is mapped, as what it needs.
    fn required(
        &mut self,
        signals: &[(Signal, KeyLines)],
        names: &HashMap<String, usize>,
        required: &[Required<'_>],
    ) {
        for need in required {
            let subject = signal_subject(need.name);
            let Some((sig, lines)) = names.get(need.name).map(|&i| &signals[i]) else {
                // No line: the signal is nowhere in the file (the message names the file).
                let kind = MapErrorKind::RequiredMissing {
                    need: need.to_string(),
                    class: need.class.to_owned(),
                };
                self.push(0, &subject, "", kind);
                continue;
            };
            if !need.kind.admits(sig) {
                let kind = MapErrorKind::RequiredWrongKind {
                    need: need.to_string(),
                    found: sig.data_type,
                };
                self.push(lines.data_type, &subject, "type", kind);
            } else if sig.access != need.access {
                // Blame the key that set the access: `access`, or the table's default.
                let (line, key) = match lines.access {
                    Some(line) => (line, "access"),
                    None => (lines.table, "table"),
                };
                let kind = MapErrorKind::RequiredWrongAccess {
                    need: need.to_string(),
                    found: sig.access.name(),
                };
                self.push(line, &subject, key, kind);
            }
        }
    }

    pub(super) fn run(
        mut self,
        raw: RawFile,
        required: &[Required<'_>],
    ) -> Result<IoMap, MapErrors> {
        let (devices, device_names) = self.devices(raw.device);
        let plant = self.plant(raw.plant);
        if raw.signal.is_empty() {
            let line = self.lines.last();
            self.push(line, "", "signal", MapErrorKind::NoSignals);
        }
        let mut signals: Vec<(Signal, KeyLines)> = Vec::with_capacity(raw.signal.len());
        // Names seen (index into `signals`) and, per device and table, the spans taken:
        // start -> (end, index). Spans within a table never overlap, so only the neighbours
        // of a new span can overlap it: O(n log n) for the whole map. Each device has its own
        // address space: two devices may use the same addresses.
        let mut names: HashMap<String, usize> = HashMap::with_capacity(raw.signal.len());
        let mut taken: Vec<[BTreeMap<u32, (u32, usize)>; 4]> =
            vec![Default::default(); device_names.len().max(1)];
        // Bits of registers: (device, table, register, bit) -> index. Only the first bit
        // signal of a register is in `taken`; the others share its span.
        let mut bits: HashMap<(usize, usize, u16, u8), usize> = HashMap::new();
        for (i, rs) in raw.signal.into_iter().enumerate() {
            let Some((sig, lines)) = self.signal(i + 1, rs, &device_names) else {
                continue;
            };
            let subject = signal_subject(&sig.name);
            if let Some(&first) = names.get(&sig.name) {
                let first_line = signals[first].0.line;
                let kind = MapErrorKind::DuplicateName { first_line };
                self.push(lines.name, &subject, "name", kind);
                continue;
            }
            let span = sig.span();
            let Some(space) = taken.get_mut(sig.device.index()) else {
                continue; // UNRESOLVED_DEVICE: the map has a device error already
            };
            let table = &mut space[sig.table.index()];
            let before = table.range(..span.end).next_back();
            let clash = before
                .filter(|&(&start, &(end, _))| ranges_overlap(&(start..end), &span))
                .map(|(&start, &(_, idx))| (start, idx));
            let other_bit = clash.and_then(|(_, idx)| signals[idx].0.bit);
            if let (Some(bit), Some(_)) = (sig.bit, other_bit) {
                // Both are bits of the same register (a bit spans its one register).
                let key = (sig.device.index(), sig.table.index(), sig.address, bit);
                if let Some(&idx) = bits.get(&key) {
                    let kind = MapErrorKind::SameBit {
                        other: signals[idx].0.name.clone(),
                        table: sig.table,
                        address: sig.address,
                        bit,
                    };
                    self.push(lines.bit, &subject, "bit", kind);
                    continue;
                }
                bits.insert(key, signals.len());
                names.insert(sig.name.clone(), signals.len());
                signals.push((sig, lines));
                continue;
            }
            if let Some((start, idx)) = clash {
                let kind = MapErrorKind::Overlap {
                    other: signals[idx].0.name.clone(),
                    table: sig.table,
                    address: u16::try_from(span.start.max(start)).unwrap_or(u16::MAX),
                };
                self.push(lines.address, &subject, "address", kind);
                continue;
            }
            table.insert(span.start, (span.end, signals.len()));
            if let Some(bit) = sig.bit {
                let key = (sig.device.index(), sig.table.index(), sig.address, bit);
                bits.insert(key, signals.len());
            }
            names.insert(sig.name.clone(), signals.len());
            signals.push((sig, lines));
        }
        if self.errors.is_empty() {
            self.required(&signals, &names, required);
        }
        match (devices, plant) {
            (Some(devices), Some(plant)) if self.errors.is_empty() => {
                if signals.len() > usize::from(u16::MAX) {
                    let line = self.lines.last();
                    let kind = MapErrorKind::OutOfRange {
                        value: i64::try_from(signals.len()).unwrap_or(i64::MAX),
                        min: 1,
                        max: i64::from(u16::MAX),
                    };
                    self.push(line, "", "signal", kind);
                    return Err(MapErrors(self.errors));
                }
                Ok(IoMap {
                    file: self.file.to_string(),
                    devices,
                    plant,
                    signals: signals.into_iter().map(|(s, _)| s).collect(),
                })
            }
            _ => {
                self.errors.sort_by_key(|e| e.line);
                Err(MapErrors(self.errors))
            }
        }
    }
}

/// The subject of a named signal's errors.
fn signal_subject(name: &str) -> String {
    format!("signal \"{name}\"")
}

/// An integer key within `range`, as the type it is stored in.
fn ranged<U: TryFrom<i64>>(value: i64, range: RangeInclusive<i64>) -> Result<U, MapErrorKind> {
    let out_of_range = MapErrorKind::OutOfRange {
        value,
        min: *range.start(),
        max: *range.end(),
    };
    if !range.contains(&value) {
        return Err(out_of_range);
    }
    U::try_from(value).map_err(|_| out_of_range)
}

/// Which real key of a signal is checked.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Real {
    /// `scale`: also non-zero (a zero scale would map every raw value to the offset).
    Scale,
    /// `offset`, `min` or `max`.
    Other,
}

/// A real key of a signal: not on a `bool` (bits are not scaled), finite.
fn real(x: f64, is_bool: bool, which: Real) -> Result<f64, MapErrorKind> {
    if is_bool {
        Err(MapErrorKind::NotForBool)
    } else if which == Real::Scale && (!x.is_finite() || x == 0.0) {
        Err(MapErrorKind::BadScale(x))
    } else if !x.is_finite() {
        Err(MapErrorKind::NotFinite(x))
    } else {
        Ok(x)
    }
}

fn ranges_overlap(a: &Range<u32>, b: &Range<u32>) -> bool {
    a.start < b.end && b.start < a.end
}

fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    name.len() <= MAX_NAME_LEN
        && chars.next().is_some_and(|c| c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}
