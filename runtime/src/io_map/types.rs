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
    /// time (integer types only; checked on the process image's counters).
    pub max_rate: Option<f64>,
    /// For a `bool` in a register table: the bit of its register (0 = least significant),
    /// as PLCs pack status words. `None` for every other signal. Such a bit is always an
    /// input: writing one bit would need a read-modify-write of the whole register.
    pub bit: Option<u8>,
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

/// The `[device]` section, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Device {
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
    /// which the raw bits of an `f32` are not).
    Counter,
}

impl Kind {
    /// Whether a signal of type `data_type` is what this kind needs.
    pub const fn admits(self, data_type: DataType) -> bool {
        match self {
            Kind::Bit => matches!(data_type, DataType::Bool),
            Kind::Number => !matches!(data_type, DataType::Bool),
            Kind::Counter => data_type.is_integer(),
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
                "an integer counter (u16, i16, u32 or i32: its increase is a difference of raw counts, which a float's bits are not)"
            }
        };
        let verb = match self.access {
            Access::Read => "reads",
            Access::Write => "writes",
        };
        write!(f, "{kind} it {verb}")
    }
}
