//! The validated forms: what a signal and the device are once the map has loaded, and what
//! the control program may require of a signal.
//!
//! Everything here is plain data; the invariants (see [`crate::io_map`]) are established by
//! validation, the only code that makes a [`Signal`] or a [`Device`] from a file. Nothing here
//! panics.

use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::ops::Range;

use crate::modbus::{MAX_READ_REGISTERS, Table, notation};

/// Default of `[device] max_gap`: bridge up to this many unmapped addresses in a read.
pub const DEFAULT_MAX_GAP: u16 = 8;
/// Default of `[device] reconnect_base_ms`.
pub const DEFAULT_RECONNECT_BASE_MS: u32 = 50;
/// Default of `[device] reconnect_cap_ms`.
pub const DEFAULT_RECONNECT_CAP_MS: u32 = 2_000;
/// Largest accepted `max_gap`: one less than the read limit of 125 registers (spec 6.3), so
/// that a gap always leaves room for a register on either side.
pub const MAX_MAX_GAP: u16 = MAX_READ_REGISTERS - 1;
/// Highest accepted `bit`: a register holds 16 bits (Modbus spec 4.3).
pub const MAX_BIT: u8 = 15;
/// The name of a single `[device]` that names none.
pub const DEFAULT_DEVICE_NAME: &str = "device";
/// Most devices a map may declare.
pub const MAX_DEVICES: usize = 32;
/// Longest accepted signal name, in bytes.
pub const MAX_NAME_LEN: usize = 64;

/// The data type of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataType {
    /// One bit (coil or discrete input).
    Bool,
    /// One unsigned 16-bit register.
    U16,
    /// One signed (two's complement) 16-bit register.
    I16,
    /// Two registers, unsigned 32-bit.
    U32,
    /// Two registers, signed 32-bit.
    I32,
    /// Two registers, IEEE 754 single precision.
    F32,
}

impl DataType {
    /// Every type, in the order the schema lists them.
    pub const ALL: [DataType; 6] = [
        DataType::Bool,
        DataType::U16,
        DataType::I16,
        DataType::U32,
        DataType::I32,
        DataType::F32,
    ];

    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            DataType::Bool => "bool",
            DataType::U16 => "u16",
            DataType::I16 => "i16",
            DataType::U32 => "u32",
            DataType::I32 => "i32",
            DataType::F32 => "f32",
        }
    }

    /// How many table entries (bits or registers) a value occupies.
    pub const fn width(self) -> u16 {
        match self {
            DataType::Bool | DataType::U16 | DataType::I16 => 1,
            DataType::U32 | DataType::I32 | DataType::F32 => 2,
        }
    }

    /// Whether raw values are integer counts (every register type but `f32`).
    pub const fn is_integer(self) -> bool {
        !matches!(self, DataType::Bool | DataType::F32)
    }

    pub(super) fn from_name(s: &str) -> Option<DataType> {
        DataType::ALL.into_iter().find(|t| t.name() == s)
    }
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Word order of 32-bit values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WordOrder {
    /// High word at the lower address ("big-endian words", the Modbus convention).
    Big,
    /// Low word at the lower address ("word-swapped").
    Little,
}

impl WordOrder {
    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            WordOrder::Big => "big",
            WordOrder::Little => "little",
        }
    }

    pub(super) fn from_name(s: &str) -> Option<WordOrder> {
        [WordOrder::Big, WordOrder::Little]
            .into_iter()
            .find(|w| w.name() == s)
    }
}

/// How a counter's readings are taken (`counter` key of a signal).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CounterForm {
    /// Raw integer counts that wrap modulo 2^32 like a real meter's register: the increase
    /// is a wrapping difference of counts (the default of every integer type).
    Wrapping,
    /// An `f32` absolute reading (a meter that shows its total as a float): the increase is
    /// a float subtraction, never wrapped, and a reading below the one before is a reset
    /// (see [`crate::process::Counter::since`]), refused by the plausibility check.
    Absolute,
}

impl CounterForm {
    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            CounterForm::Wrapping => "wrapping",
            CounterForm::Absolute => "absolute",
        }
    }

    /// The one type each form admits a counter of: integer types wrap, `f32` is absolute.
    pub const fn admits(self, data_type: DataType) -> bool {
        match self {
            CounterForm::Wrapping => data_type.is_integer(),
            CounterForm::Absolute => matches!(data_type, DataType::F32),
        }
    }

    pub(super) fn from_name(s: &str) -> Option<CounterForm> {
        [CounterForm::Wrapping, CounterForm::Absolute]
            .into_iter()
            .find(|c| c.name() == s)
    }
}

/// Counts an `f32` holds exactly: its significand has 24 bits (IEEE 754 binary32), so above
/// 2^24 the step between two representable values is more than one.
pub const F32_EXACT_COUNTS: f64 = 16_777_216.0;

/// The resolution of an absolute `f32` counter at its full scale (`max`), and the bound it is
/// held to: one count (the signal's `scale`), what an integer counter of the same scale
/// resolves. An f32 meter in J at scale 1 holds every joule up to 2^24 J (16.8 MJ); above
/// that, readings step by 2 J, then 4 J, and small increases are lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatResolution {
    /// Full scale (the signal's `max`), engineering units.
    pub full_scale: f64,
    /// The step between two f32 readings at full scale, engineering units.
    pub step: f64,
    /// The bound: one count (`|scale|`), engineering units.
    pub bound: f64,
    /// Largest reading at which every count is held (2^24 counts), engineering units.
    pub exact_up_to: f64,
}

impl FloatResolution {
    /// Whether the step at full scale is coarser than the bound (`map check` warns).
    pub fn coarse(&self) -> bool {
        self.step > self.bound
    }
}

/// Direction of a signal, as seen by the soft-PLC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Access {
    /// Read every scan (an input).
    Read,
    /// Written by the soft-PLC (an output; coils and holding registers only).
    Write,
}

impl Access {
    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            Access::Read => "read",
            Access::Write => "write",
        }
    }

    /// The access of a signal that names none: `write` where a client may write the table.
    pub const fn default_for(table: Table) -> Access {
        if table.writable() {
            Access::Write
        } else {
            Access::Read
        }
    }

    pub(super) fn from_name(s: &str) -> Option<Access> {
        [Access::Read, Access::Write]
            .into_iter()
            .find(|a| a.name() == s)
    }
}

/// Index of a signal in its [`IoMap`](super::IoMap) (file order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SignalId(pub(super) u16);

impl SignalId {
    /// The index into [`IoMap::signals`](super::IoMap::signals).
    pub const fn index(self) -> usize {
        self.0 as usize
    }

    /// Only for indices proven in range of a map (at most 65535 signals).
    pub(crate) const fn from_index(i: usize) -> Self {
        SignalId(i as u16)
    }
}

/// Index of a device in its [`IoMap`](super::IoMap) (file order): `devices()[id.index()]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct DeviceId(pub(super) u8);

impl DeviceId {
    /// The first device of a map: the only one of a single-device map.
    pub const FIRST: DeviceId = DeviceId(0);

    /// The device at `index` of a map's devices, if it can be one ([`MAX_DEVICES`]).
    pub fn from_index(index: usize) -> Option<DeviceId> {
        u8::try_from(index)
            .ok()
            .filter(|_| index < MAX_DEVICES)
            .map(DeviceId)
    }

    /// The index into [`IoMap::devices`](super::IoMap::devices).
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

/// One validated signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Unique name.
    pub name: String,
    /// Modbus table.
    pub table: Table,
    /// 0-based protocol address of the first (or only) entry.
    pub address: u16,
    /// Data type.
    pub data_type: DataType,
    /// Engineering value = raw × scale + offset.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
    /// Engineering unit (may be empty).
    pub unit: String,
    /// Word order (meaningful for 32-bit types only).
    pub word_order: WordOrder,
    /// Read (input) or written (output).
    pub access: Access,
    /// Lower end of the engineering range, if declared.
    pub min: Option<f64>,
    /// Upper end of the engineering range, if declared.
    pub max: Option<f64>,
    /// Free text for the register table (may be empty).
    pub description: String,
    /// Largest plausible increase of a counter, engineering units per second of plant
    /// time (counters only: integer types or an absolute `f32`; checked on the process
    /// image's counters).
    pub max_rate: Option<f64>,
    /// How a counter's readings are taken (`counter` key); `None` when not written (an
    /// integer type then wraps, an `f32` is no counter).
    pub counter: Option<CounterForm>,
    /// For a `bool` in a register table: the bit of its register (0 = least significant),
    /// as PLCs pack status words. `None` for every other signal. Such a bit is always an
    /// input: writing one bit would need a read-modify-write of the whole register.
    pub bit: Option<u8>,
    /// The device that holds the signal (`device` key; the only device when there is one).
    pub device: DeviceId,
    /// Line of the signal's `[[signal]]` header in the file.
    pub line: usize,
}

impl Signal {
    /// The 0-based address of the signal's last entry. Cannot overflow: validation proved
    /// `address + width - 1 <= 65535`.
    pub fn last_address(&self) -> u16 {
        self.address
            .saturating_add(self.data_type.width().saturating_sub(1))
    }

    /// The addresses occupied, as a half-open `u32` range (end may be 65536).
    pub fn span(&self) -> Range<u32> {
        let start = u32::from(self.address);
        start..start + u32::from(self.data_type.width())
    }

    /// Whether the signal is an absolute `f32` counter reading (`counter = "absolute"`).
    pub fn is_absolute_counter(&self) -> bool {
        self.counter == Some(CounterForm::Absolute)
    }

    /// For an absolute `f32` counter with a full scale (`max`): its resolution there
    /// ([`FloatResolution`]). None for every other signal.
    pub fn float_resolution(&self) -> Option<FloatResolution> {
        let full_scale = self.max.filter(|_| self.is_absolute_counter())?;
        let raw = ((full_scale - self.offset) / self.scale).abs();
        // The step between f32 values at `raw`: 2^(exponent - 23) (IEEE 754 binary32).
        let at = raw as f32;
        let step_raw = if at.is_finite() && at > 0.0 {
            f64::from(f32::from_bits(at.to_bits() + 1)) - f64::from(at)
        } else {
            f64::from(f32::from_bits(1))
        };
        Some(FloatResolution {
            full_scale,
            step: step_raw * self.scale.abs(),
            bound: self.scale.abs(),
            exact_up_to: F32_EXACT_COUNTS * self.scale.abs() + self.offset,
        })
    }

    /// Decimal places that show the signal's resolution, one raw count (`scale`): 0 for a
    /// whole-number scale and for bits, 1 for 0.1 or 0.5, 3 for 0.001; at most 9. None for
    /// `f32`, whose resolution is not its scale ([`Signal::display_value`] prints it at
    /// single precision).
    pub fn decimals(&self) -> Option<usize> {
        match self.data_type {
            DataType::F32 => None,
            DataType::Bool => Some(0),
            _ => {
                // The tolerance keeps log10 of a power of ten (0.1 -> -1) from rounding up.
                let d = (-self.scale.abs().log10() - 1e-9).ceil();
                Some(if d.is_finite() {
                    d.clamp(0.0, 9.0) as usize
                } else {
                    0
                })
            }
        }
    }

    /// An engineering value of this signal as text, at the signal's resolution
    /// ([`Signal::decimals`]): `2.917`, not `2.9170000000000003`.
    pub fn display_value(&self, value: f64) -> String {
        match self.decimals() {
            Some(d) => format!("{value:.d$}"),
            // Single precision is what the device holds: its shortest text.
            None => format!("{}", value as f32),
        }
    }

    /// The 1-based notation of the first entry, e.g. `40001` for holding register 0, and
    /// `30003.2` for bit 2 of input register 2.
    pub fn notation(&self) -> String {
        let register = notation(self.table, self.address);
        match self.bit {
            Some(b) => format!("{register}.{b}"),
            None => register,
        }
    }
}

/// A `[device]` section (or one `[[device]]` entry), validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Device {
    /// The device's name (`name` key; [`DEFAULT_DEVICE_NAME`] for a single `[device]` that
    /// names none). Unique in a map.
    pub name: String,
    /// IP address of the Modbus TCP server.
    pub host: IpAddr,
    /// TCP port.
    pub port: u16,
    /// Modbus unit identifier (MBAP header, Modbus Messaging on TCP/IP Implementation Guide).
    pub unit_id: u8,
    /// Bound of every exchange and every connection attempt, ms.
    pub timeout_ms: u32,
    /// Unmapped addresses a read request may bridge.
    pub max_gap: u16,
    /// First reconnect backoff, ms.
    pub reconnect_base_ms: u32,
    /// Largest reconnect backoff, ms.
    pub reconnect_cap_ms: u32,
}

impl Device {
    /// The server's socket address.
    pub fn socket_addr(&self) -> SocketAddr {
        SocketAddr::new(self.host, self.port)
    }
}

/// What the control program needs a signal to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A `bool` (coil or discrete input).
    Bit,
    /// A numeric value (any register type).
    Number,
    /// A counter: an integer register type (its increase is a difference of raw counts,
    /// which the raw bits of an `f32` are not), or an `f32` declared an absolute reading
    /// (`counter = "absolute"`, its increase a float subtraction).
    Counter,
}

impl Kind {
    /// Whether `signal` (its type and, for a counter, its declared form) is what this kind
    /// needs.
    pub fn admits(self, signal: &Signal) -> bool {
        let data_type = signal.data_type;
        match self {
            Kind::Bit => matches!(data_type, DataType::Bool),
            Kind::Number => !matches!(data_type, DataType::Bool),
            Kind::Counter => signal
                .counter
                .unwrap_or(CounterForm::Wrapping)
                .admits(data_type),
        }
    }
}

/// A signal the control program cannot run without, declared by the control program.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Required<'a> {
    /// Signal name.
    pub name: &'a str,
    /// Bit or number.
    pub kind: Kind,
    /// Whether the program reads or writes it.
    pub access: Access,
    /// Its class in the control program's description, named in the error when it is
    /// missing ("required" from the constructors below).
    pub class: &'a str,
}

impl<'a> Required<'a> {
    /// A bit the program reads.
    pub const fn bit_in(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Bit,
            access: Access::Read,
            class: "required",
        }
    }
    /// A bit the program writes.
    pub const fn bit_out(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Bit,
            access: Access::Write,
            class: "required",
        }
    }
    /// A number the program reads.
    pub const fn number_in(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Number,
            access: Access::Read,
            class: "required",
        }
    }
    /// A counter the program reads.
    pub const fn counter_in(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Counter,
            access: Access::Read,
            class: "required",
        }
    }
    /// A number the program writes.
    pub const fn number_out(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Number,
            access: Access::Write,
            class: "required",
        }
    }
}

impl fmt::Display for Required<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            Kind::Bit => "a bit",
            Kind::Number => "a number",
            Kind::Counter => {
                "a counter: an integer type (u16, i16, u32 or i32: its increase is a difference of raw counts, which a float's bits are not) or an f32 declared counter = \"absolute\""
            }
        };
        let verb = match self.access {
            Access::Read => "reads",
            Access::Write => "writes",
        };
        write!(f, "{kind} it {verb}")
    }
}
