//! The I/O image: every signal as a tag with value, quality and the time it was read.
//!
//! "OPC-like" (as an OPC UA data value: value, status, timestamp): a [`Tag`] holds the engineering value (raw × scale +
//! offset; 0/1 for bits), the raw integer (for counters that wrap modulo 2^32: take
//! differences of `raw` with `wrapping_sub`), a [`Quality`] and `time_ns`, the caller's plant
//! or wall time of the exchange that produced it. The image never reads a clock.
//!
//! A `bool` that is a bit of a register (`bit = N` in the map) is that bit of the register's
//! word, decoded with the quality of the request that read the register like any tag; bits
//! sharing a register share one read.
//!
//! Quality rules, per request of the [`Plan`]:
//! - answered and decoded: [`Quality::Good`]; a non-finite `f32`, a non-finite engineering
//!   value or one outside the signal's `min`/`max` is [`Quality::Bad`] (a non-finite value is
//!   never stored: the tag keeps its last value, which must not be used because it is Bad);
//! - the device answered with an exception (or the request was invalid): [`Quality::Bad`];
//! - no answer (timeout, I/O or protocol error) on a Good or Bad tag: [`Quality::Stale`], the
//!   value kept; a second consecutive failure, or any request while the link is down:
//!   [`Quality::CommLost`]. A transport drops the link on its first failure, so a lost device
//!   turns every tag CommLost by the second scan.
//!
//! Tags start CommLost (never read). Outputs are tags too: [`Image::set_bit`] /
//! [`Image::set_value`] encode into the output buffer at once (engineering → raw with the
//! inverse scaling, clamped to the signal's `min`/`max` and to the type's range, non-finite
//! commands become raw 0; each clamp is reported and counted), and the output tag holds the
//! value actually sent, its quality being that of the last write.
//!
//! All buffers are allocated in [`Image::new`]; reading, decoding, encoding and writing
//! allocate nothing and never panic.

use crate::io_map::{Access, DataType, DeviceId, IoMap, Signal, SignalId, Table, WordOrder};
use crate::plan::{Plan, PlanError, Request};
use crate::transport::{BitTable, FailureCounts, RegisterTable, Transport, TransportError};

/// Quality of a tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Quality {
    /// Read (or written) in the last exchange and valid.
    Good,
    /// The last exchange failed once; the value is the last good one.
    Stale,
    /// The device answered but the value is unusable (exception, non-finite, out of range).
    Bad,
    /// No communication: the link is down or failed repeatedly.
    CommLost,
}

impl Quality {
    /// Whether the value may be used.
    pub const fn is_good(self) -> bool {
        matches!(self, Quality::Good)
    }

    /// The quality after a failed exchange, given the one before.
    pub const fn after_failure(self, error: &TransportError) -> Quality {
        match error {
            TransportError::Exception { .. } | TransportError::InvalidRequest { .. } => {
                Quality::Bad
            }
            TransportError::Disconnected { .. } => Quality::CommLost,
            TransportError::Timeout { .. }
            | TransportError::Io { .. }
            | TransportError::Protocol { .. } => match self {
                Quality::Good | Quality::Bad => Quality::Stale,
                Quality::Stale | Quality::CommLost => Quality::CommLost,
            },
        }
    }
}

/// One tag of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tag {
    /// Engineering value (0.0 / 1.0 for bits).
    pub value: f64,
    /// Raw value: the bit, the register, or the two registers combined in word order
    /// (signed types as their two's complement bits, `f32` as its IEEE 754 bits).
    pub raw: u32,
    /// Quality.
    pub quality: Quality,
    /// Caller's time (ns) of the exchange that last produced `value`.
    pub time_ns: u64,
}

/// The result of decoding one value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    /// Engineering value; NaN when the raw value is not a finite number.
    pub value: f64,
    /// Raw value (see [`Tag::raw`]).
    pub raw: u32,
    /// [`Quality::Good`] or [`Quality::Bad`].
    pub quality: Quality,
}

/// How an output command was encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clamp {
    /// Exactly representable (up to rounding to the raw resolution).
    Exact,
    /// Limited to `min`/`max` or to the raw type's range.
    Clamped,
    /// Not a finite number: raw 0 was sent.
    NotFinite,
}

/// Misuse of an output setter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OutputError {
    /// The id is not in the map.
    #[error("signal #{0} is not in the map")]
    UnknownSignal(usize),
    /// The signal is an input.
    #[error("signal #{0} is an input, not an output")]
    NotAnOutput(usize),
    /// `set_bit` on a number or `set_value` on a bit.
    #[error("signal #{0} has another type")]
    WrongType(usize),
}

/// Counts kept by the image since construction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImageCounters {
    /// Requests made (reads and writes).
    pub requests: u64,
    /// Requests that failed.
    pub failed_requests: u64,
    /// Input values decoded Bad (non-finite or out of range).
    pub bad_values: u64,
    /// Output commands clamped or not finite.
    pub clamped_outputs: u64,
    /// The failed requests by kind.
    pub failures: FailureCounts,
}

/// What one [`Image::read_inputs`] or [`Image::write_outputs`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExchangeReport {
    /// Requests made.
    pub requests: u16,
    /// Requests that failed.
    pub failed: u16,
    /// The first failure.
    pub first_error: Option<TransportError>,
    /// The index of the request that failed first, in the plan's reads or writes (0 when
    /// none failed).
    pub first_failed: u16,
}

impl ExchangeReport {
    /// Whether every request succeeded.
    pub const fn ok(&self) -> bool {
        self.failed == 0
    }

    /// Record the result of the request at `index` of the plan's reads or writes.
    fn record(
        &mut self,
        index: usize,
        result: &Result<(), TransportError>,
        failures: &mut FailureCounts,
    ) {
        if let Err(e) = result {
            failures.record(e);
            self.failed = self.failed.saturating_add(1);
            if self.first_error.is_none() {
                self.first_error = Some(*e);
                self.first_failed = u16::try_from(index).unwrap_or(u16::MAX);
            }
        }
        self.requests = self.requests.saturating_add(1);
    }
}

/// What decoding and encoding need of a signal, without its strings.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Codec {
    table: Table,
    data_type: DataType,
    scale: f64,
    offset: f64,
    word_order: WordOrder,
    access: Access,
    min: Option<f64>,
    max: Option<f64>,
    /// The bit of the register, for a `bool` in a register table.
    bit: Option<u8>,
}

impl Codec {
    fn of(s: &Signal) -> Self {
        Codec {
            table: s.table,
            data_type: s.data_type,
            scale: s.scale,
            offset: s.offset,
            word_order: s.word_order,
            access: s.access,
            min: s.min,
            max: s.max,
            bit: s.bit,
        }
    }

    fn combine(&self, words: &[u16]) -> Option<u32> {
        match (self.data_type.width(), words) {
            (1, [w, ..]) => Some(match self.bit {
                // A packed status bit: 0 is the least significant bit of the register.
                Some(b) => u32::from((*w >> b) & 1),
                None => u32::from(*w),
            }),
            (2, [a, b, ..]) => Some(match self.word_order {
                WordOrder::Big => (u32::from(*a) << 16) | u32::from(*b),
                WordOrder::Little => (u32::from(*b) << 16) | u32::from(*a),
            }),
            _ => None,
        }
    }

    fn split(&self, raw: u32, out: &mut [u16]) {
        let (hi, lo) = ((raw >> 16) as u16, raw as u16);
        match (self.data_type.width(), out) {
            (1, [w, ..]) => *w = lo,
            (2, [a, b, ..]) => match self.word_order {
                WordOrder::Big => (*a, *b) = (hi, lo),
                WordOrder::Little => (*a, *b) = (lo, hi),
            },
            _ => {}
        }
    }

    fn engineering(&self, raw: u32) -> f64 {
        let x = match self.data_type {
            DataType::Bool => f64::from(u8::from(raw != 0)),
            DataType::U16 | DataType::U32 => f64::from(raw),
            DataType::I16 => f64::from(raw as u16 as i16),
            DataType::I32 => f64::from(raw as i32),
            DataType::F32 => f64::from(f32::from_bits(raw)),
        };
        if self.data_type == DataType::Bool {
            x
        } else {
            x * self.scale + self.offset
        }
    }

    fn decode_words(&self, words: &[u16]) -> Decoded {
        let Some(raw) = self.combine(words) else {
            return Decoded {
                value: f64::NAN,
                raw: 0,
                quality: Quality::Bad,
            };
        };
        let value = self.engineering(raw);
        let in_range = value.is_finite()
            && self.min.is_none_or(|lo| value >= lo)
            && self.max.is_none_or(|hi| value <= hi);
        Decoded {
            value: if value.is_finite() { value } else { f64::NAN },
            raw,
            quality: if in_range {
                Quality::Good
            } else {
                Quality::Bad
            },
        }
    }

    /// Engineering → raw, clamped.
    fn encode(&self, value: f64) -> (u32, Clamp) {
        if !value.is_finite() {
            return (0, Clamp::NotFinite);
        }
        let mut clamp = Clamp::Exact;
        let mut v = value;
        if let Some(lo) = self.min
            && v < lo
        {
            v = lo;
            clamp = Clamp::Clamped;
        }
        if let Some(hi) = self.max
            && v > hi
        {
            v = hi;
            clamp = Clamp::Clamped;
        }
        let x = (v - self.offset) / self.scale;
        let mut limit = |x: f64, lo: f64, hi: f64| {
            if x < lo {
                clamp = Clamp::Clamped;
                lo
            } else if x > hi {
                clamp = Clamp::Clamped;
                hi
            } else {
                x
            }
        };
        // `as` from f64 saturates; the limits above make every cast exact after rounding.
        let raw = match self.data_type {
            DataType::Bool => u32::from(x != 0.0),
            DataType::U16 => limit(x.round(), 0.0, f64::from(u16::MAX)) as u32,
            DataType::I16 => {
                let r = limit(x.round(), f64::from(i16::MIN), f64::from(i16::MAX));
                u32::from(r as i16 as u16)
            }
            DataType::U32 => limit(x.round(), 0.0, f64::from(u32::MAX)) as u32,
            DataType::I32 => {
                let r = limit(x.round(), f64::from(i32::MIN), f64::from(i32::MAX));
                r as i32 as u32
            }
            DataType::F32 => {
                let r = limit(x, f64::from(f32::MIN), f64::from(f32::MAX));
                (r as f32).to_bits()
            }
        };
        (raw, clamp)
    }
}

/// Decode a register signal from its `width` words (in address order).
/// A slice shorter than the signal's width decodes as Bad.
pub fn decode_registers(signal: &Signal, words: &[u16]) -> Decoded {
    Codec::of(signal).decode_words(words)
}

/// Encode an engineering value of a register signal into its words (in address order).
/// Returns the raw value sent and how it was clamped. `out` shorter than the width is left
/// as is.
pub fn encode_value(signal: &Signal, value: f64, out: &mut [u16]) -> (u32, Clamp) {
    let codec = Codec::of(signal);
    let (raw, clamp) = codec.encode(value);
    codec.split(raw, out);
    (raw, clamp)
}

/// The I/O image of one map. See the module documentation.
#[derive(Debug, Clone)]
pub struct Image {
    plan: Plan,
    codecs: Vec<Codec>,
    tags: Vec<Tag>,
    bits: Vec<bool>,
    words: Vec<u16>,
    counters: ImageCounters,
}

impl Image {
    /// The image of `map`, with its [`Plan`]; `on_demand` outputs are kept out of the cyclic
    /// writes (see [`Image::write_on_demand`]). A map with several devices exchanges each
    /// device's requests through that device's transport ([`Image::read_device`],
    /// [`Image::write_device`]).
    pub fn new(map: &IoMap, on_demand: &[SignalId]) -> Result<Image, PlanError> {
        let plan = Plan::new(map, on_demand)?;
        let initial = Tag {
            value: 0.0,
            raw: 0,
            quality: Quality::CommLost,
            time_ns: 0,
        };
        Ok(Image {
            codecs: map.signals().iter().map(Codec::of).collect(),
            tags: vec![initial; map.len()],
            bits: vec![false; plan.bit_len()],
            words: vec![0; plan.word_len()],
            counters: ImageCounters::default(),
            plan,
        })
    }

    /// The request plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// All tags, indexed by [`SignalId::index`].
    pub fn tags(&self) -> &[Tag] {
        &self.tags
    }

    /// The tag of `id`.
    pub fn tag(&self, id: SignalId) -> Option<&Tag> {
        self.tags.get(id.index())
    }

    /// The quality of `id` (CommLost for an unknown id).
    pub fn quality(&self, id: SignalId) -> Quality {
        self.tag(id).map_or(Quality::CommLost, |t| t.quality)
    }

    /// The engineering value of `id` if Good.
    pub fn value(&self, id: SignalId) -> Option<f64> {
        self.tag(id)
            .filter(|t| t.quality.is_good())
            .map(|t| t.value)
    }

    /// The bit of `id` if Good.
    pub fn bit(&self, id: SignalId) -> Option<bool> {
        self.tag(id)
            .filter(|t| t.quality.is_good())
            .map(|t| t.raw != 0)
    }

    /// Whether every tag in `ids` is Good.
    pub fn all_good(&self, ids: &[SignalId]) -> bool {
        ids.iter().all(|&id| self.quality(id).is_good())
    }

    /// Mark every input of `device` [`Quality::CommLost`]: a device the scan has no
    /// transport for, or gave up on.
    pub fn lose_device(&mut self, device: DeviceId) {
        for i in 0..self.plan.reads().len() {
            let r = self.plan.reads()[i];
            if r.device == device {
                for k in r.member_range() {
                    let id = self.plan_member(k);
                    if let Some(t) = self.tags.get_mut(id) {
                        t.quality = Quality::CommLost;
                    }
                }
            }
        }
    }

    /// Mark the input `id` [`Quality::Bad`]: a reading a check above the image refused (an
    /// implausible counter, [`crate::process::CounterCheck`]). An unknown id does nothing.
    pub fn mark_bad(&mut self, id: SignalId) {
        if let Some(tag) = self.tags.get_mut(id.index()) {
            tag.quality = Quality::Bad;
        }
    }

    /// Counters since construction.
    pub fn counters(&self) -> ImageCounters {
        self.counters
    }

    /// Poll the transport's reconnect, then make every read request of the plan and decode
    /// the answers into the tags, stamped `now_ns`: the map's first device (the only one of
    /// a single-device map; see [`Image::read_device`]).
    pub fn read_inputs<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        now_ns: u64,
    ) -> ExchangeReport {
        self.read_device(DeviceId::FIRST, transport, now_ns)
    }

    /// As [`Image::read_inputs`], for the read requests of `device` only, through its
    /// `transport`.
    pub fn read_device<T: Transport + ?Sized>(
        &mut self,
        device: DeviceId,
        transport: &mut T,
        now_ns: u64,
    ) -> ExchangeReport {
        transport.poll_reconnect(now_ns);
        let mut report = ExchangeReport::default();
        for i in 0..self.plan.reads().len() {
            let r = self.plan.reads()[i];
            if r.device != device {
                continue;
            }
            let buf = r.buf();
            let result = match r.table {
                Table::Coil => transport.read_bits(BitTable::Coil, r.address, &mut self.bits[buf]),
                Table::DiscreteInput => {
                    transport.read_bits(BitTable::DiscreteInput, r.address, &mut self.bits[buf])
                }
                Table::InputRegister => transport.read_registers(
                    RegisterTable::InputRegister,
                    r.address,
                    &mut self.words[buf],
                ),
                Table::HoldingRegister => transport.read_registers(
                    RegisterTable::HoldingRegister,
                    r.address,
                    &mut self.words[buf],
                ),
            };
            report.record(i, &result, &mut self.counters.failures);
            match result {
                Ok(()) => self.decode_request(&r, now_ns),
                Err(e) => self.fail_request(&r, &e),
            }
        }
        self.count(&report);
        report
    }

    /// Make every cyclic write request of the plan from the output buffer: the map's first
    /// device (the only one of a single-device map; see [`Image::write_device`]).
    pub fn write_outputs<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        now_ns: u64,
    ) -> ExchangeReport {
        self.write_device(DeviceId::FIRST, transport, now_ns)
    }

    /// As [`Image::write_outputs`], for the cyclic writes of `device` only, through its
    /// `transport`.
    pub fn write_device<T: Transport + ?Sized>(
        &mut self,
        device: DeviceId,
        transport: &mut T,
        now_ns: u64,
    ) -> ExchangeReport {
        let mut report = ExchangeReport::default();
        for i in 0..self.plan.writes().len() {
            let r = self.plan.writes()[i];
            if r.device != device {
                continue;
            }
            let result = self.send(transport, &r);
            report.record(i, &result, &mut self.counters.failures);
            self.after_write(&r, &result, now_ns);
        }
        self.count(&report);
        report
    }

    /// Poll the transport's reconnect (this is typically the scan's first exchange, e.g. the
    /// lockstep step), then write one on-demand output (named in [`Image::new`]) from the
    /// output buffer. An `id` not named on demand is refused with
    /// [`TransportError::InvalidRequest`] (quantity 0) and nothing is sent.
    pub fn write_on_demand<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        id: SignalId,
        now_ns: u64,
    ) -> Result<(), TransportError> {
        transport.poll_reconnect(now_ns);
        let Some(&r) = self.plan.on_demand_request(id) else {
            return Err(TransportError::InvalidRequest {
                function: crate::transport::FunctionCode::WriteMultipleRegisters,
                address: 0,
                quantity: 0,
            });
        };
        let result = self.send(transport, &r);
        let mut report = ExchangeReport::default();
        report.record(0, &result, &mut self.counters.failures);
        self.count(&report);
        self.after_write(&r, &result, now_ns);
        result
    }

    /// Command a bit output.
    pub fn set_bit(&mut self, id: SignalId, on: bool) -> Result<(), OutputError> {
        let codec = self.output(id)?;
        if codec.data_type != DataType::Bool {
            return Err(OutputError::WrongType(id.index()));
        }
        let slot = self.plan.slot(id);
        if let Some(b) = self.bits.get_mut(slot) {
            *b = on;
        }
        if let Some(t) = self.tags.get_mut(id.index()) {
            t.raw = u32::from(on);
            t.value = f64::from(u8::from(on));
        }
        Ok(())
    }

    /// Command a numeric output in engineering units; see [`Clamp`].
    pub fn set_value(&mut self, id: SignalId, value: f64) -> Result<Clamp, OutputError> {
        let codec = self.output(id)?;
        if codec.data_type == DataType::Bool {
            return Err(OutputError::WrongType(id.index()));
        }
        let (raw, clamp) = codec.encode(value);
        let slot = self.plan.slot(id);
        let width = usize::from(codec.data_type.width());
        if let Some(out) = self.words.get_mut(slot..slot + width) {
            codec.split(raw, out);
        }
        if let Some(t) = self.tags.get_mut(id.index()) {
            t.raw = raw;
            t.value = codec.engineering(raw);
        }
        if clamp != Clamp::Exact {
            self.counters.clamped_outputs += 1;
        }
        Ok(clamp)
    }

    fn output(&self, id: SignalId) -> Result<Codec, OutputError> {
        let codec = *self
            .codecs
            .get(id.index())
            .ok_or(OutputError::UnknownSignal(id.index()))?;
        if codec.access != Access::Write {
            return Err(OutputError::NotAnOutput(id.index()));
        }
        Ok(codec)
    }

    fn send<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        r: &Request,
    ) -> Result<(), TransportError> {
        let buf = r.buf();
        if r.table == Table::Coil {
            transport.write_coils(r.address, &self.bits[buf])
        } else {
            transport.write_registers(r.address, &self.words[buf])
        }
    }

    fn after_write(&mut self, r: &Request, result: &Result<(), TransportError>, now_ns: u64) {
        for k in r.member_range() {
            let id = self.plan_member(k);
            if let Some(t) = self.tags.get_mut(id) {
                match result {
                    Ok(()) => {
                        t.quality = Quality::Good;
                        t.time_ns = now_ns;
                    }
                    Err(e) => t.quality = t.quality.after_failure(e),
                }
            }
        }
    }

    fn decode_request(&mut self, r: &Request, now_ns: u64) {
        for k in r.member_range() {
            let id = self.plan_member(k);
            let (Some(codec), Some(tag)) = (self.codecs.get(id), self.tags.get_mut(id)) else {
                continue;
            };
            let slot = self.plan.slot(SignalId::from_index(id));
            let d = if codec.table.is_bit() {
                let on = self.bits.get(slot).copied().unwrap_or(false);
                Decoded {
                    value: f64::from(u8::from(on)),
                    raw: u32::from(on),
                    quality: Quality::Good,
                }
            } else {
                let width = usize::from(codec.data_type.width());
                codec.decode_words(self.words.get(slot..slot + width).unwrap_or(&[]))
            };
            tag.raw = d.raw;
            tag.quality = d.quality;
            tag.time_ns = now_ns;
            if d.value.is_finite() {
                tag.value = d.value;
            }
            if d.quality == Quality::Bad {
                self.counters.bad_values += 1;
            }
        }
    }

    fn fail_request(&mut self, r: &Request, e: &TransportError) {
        for k in r.member_range() {
            let id = self.plan_member(k);
            if let Some(t) = self.tags.get_mut(id) {
                t.quality = t.quality.after_failure(e);
            }
        }
    }

    fn plan_member(&self, k: usize) -> usize {
        self.plan.member_at(k).map_or(usize::MAX, SignalId::index)
    }

    fn count(&mut self, report: &ExchangeReport) {
        self.counters.requests += u64::from(report.requests);
        self.counters.failed_requests += u64::from(report.failed);
    }
}
