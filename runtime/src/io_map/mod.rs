//! The I/O map: every signal the soft-PLC reads or writes, loaded from `io_map.toml`.
//!
//! Loading happens in two stages. First a serde mirror of the file ([`toml`] with spanned
//! values, `deny_unknown_fields`) catches syntax errors, unknown keys and wrong value types;
//! then validation turns the mirror into an [`IoMap`], the only form the rest of the runtime
//! sees. Every error names the file, the line and the key, in one format:
//!
//! ```text
//! io_map.toml:57: signal "buffer_2_full": key "address": overlaps signal "buffer_2_empty" (discrete_input 2)
//! ```
//!
//! # Schema
//!
//! `[device]`: `host` (an IP address, so that loading never blocks on name resolution),
//! `port` (1..=65535), `unit_id` (0..=255), `timeout_ms` (1..=60000, the per-exchange bound).
//! Optional keys added by the runtime:
//! - `max_gap` (0..=124, default [`DEFAULT_MAX_GAP`]): read requests may bridge up to this many
//!   unmapped addresses to save a request. Set 0 for devices that answer reads of unmapped
//!   addresses with IllegalDataAddress. Writes never bridge gaps.
//! - `reconnect_base_ms`, `reconnect_cap_ms` (1..=600000, defaults
//!   [`DEFAULT_RECONNECT_BASE_MS`] and [`DEFAULT_RECONNECT_CAP_MS`], base ≤ cap): the capped
//!   exponential backoff between reconnect attempts.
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
//!
//! Engineering value = raw × scale + offset. `bool` signals live only in the bit tables
//! (coils, discrete inputs) and take no scale, offset, min or max; every other type lives only
//! in the register tables (spec section 4.3).
//!
//! A signal the control program needs but the file lacks is reported at the file's last
//! line (where it would be added), with the key `name`. Validation goes on past the first
//! error and reports all of them in line order; the serde stage stops at its first, and the
//! required signals are checked once the map is otherwise valid.
//!
//! # Guarantees
//!
//! A validated [`IoMap`] has unique names, addresses that fit the 16-bit address space
//! (computed with `checked_add`), no overlapping signals within a table, types that agree with
//! their table, finite non-zero scales, and every signal the control program declared as
//! [`Required`]. Nothing here panics on file contents; indexing an `IoMap` with a
//! [`SignalId`] from another map panics (ids are only made by the map they index).

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::ops::{Index, Range};
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

/// Default of `[device] max_gap`: bridge up to this many unmapped addresses in a read.
pub const DEFAULT_MAX_GAP: u16 = 8;
/// Default of `[device] reconnect_base_ms`.
pub const DEFAULT_RECONNECT_BASE_MS: u32 = 50;
/// Default of `[device] reconnect_cap_ms`.
pub const DEFAULT_RECONNECT_CAP_MS: u32 = 2_000;
/// Largest accepted `max_gap`: one less than the read limit of 125 registers (spec 6.3).
pub const MAX_MAX_GAP: u16 = 124;
/// Longest accepted signal name, in bytes.
pub const MAX_NAME_LEN: usize = 64;

/// A Modbus data table (Modbus Application Protocol Specification V1.1b3, section 4.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Table {
    /// Single bit, read-write (FC 1, 5, 15).
    Coil,
    /// Single bit, read-only (FC 2).
    DiscreteInput,
    /// 16-bit word, read-only (FC 4).
    InputRegister,
    /// 16-bit word, read-write (FC 3, 6, 16).
    HoldingRegister,
}

impl Table {
    /// All four tables in notation order (0xxxx, 1xxxx, 3xxxx, 4xxxx).
    pub const ALL: [Table; 4] = [
        Table::Coil,
        Table::DiscreteInput,
        Table::InputRegister,
        Table::HoldingRegister,
    ];

    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            Table::Coil => "coil",
            Table::DiscreteInput => "discrete_input",
            Table::InputRegister => "input_register",
            Table::HoldingRegister => "holding_register",
        }
    }

    /// The leading digit of the 1-based notation.
    pub const fn notation_prefix(self) -> u32 {
        match self {
            Table::Coil => 0,
            Table::DiscreteInput => 1,
            Table::InputRegister => 3,
            Table::HoldingRegister => 4,
        }
    }

    /// Whether entries are single bits (coils, discrete inputs).
    pub const fn is_bit(self) -> bool {
        matches!(self, Table::Coil | Table::DiscreteInput)
    }

    /// Whether a Modbus client may write this table.
    pub const fn writable(self) -> bool {
        matches!(self, Table::Coil | Table::HoldingRegister)
    }

    fn parse(s: &str) -> Option<Table> {
        Table::ALL.into_iter().find(|t| t.name() == s)
    }
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The 1-based "0xxxx/1xxxx/3xxxx/4xxxx" notation of a 0-based address: the table's digit
/// followed by address + 1 in 4 digits (5 digits, e.g. `465536`, above address 9998).
pub fn notation(table: Table, address: u16) -> String {
    let one_based = u32::from(address) + 1;
    if one_based <= 9_999 {
        format!("{}{:04}", table.notation_prefix(), one_based)
    } else {
        format!("{}{:05}", table.notation_prefix(), one_based)
    }
}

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

    fn parse(s: &str) -> Option<DataType> {
        [
            DataType::Bool,
            DataType::U16,
            DataType::I16,
            DataType::U32,
            DataType::I32,
            DataType::F32,
        ]
        .into_iter()
        .find(|t| t.name() == s)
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
}

/// Index of a signal in its [`IoMap`] (file order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SignalId(u16);

impl SignalId {
    /// The index into [`IoMap::signals`].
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

    /// The 1-based notation of the first entry, e.g. `40001` for holding register 0.
    pub fn notation(&self) -> String {
        notation(self.table, self.address)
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
}

impl<'a> Required<'a> {
    /// A bit the program reads.
    pub const fn bit_in(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Bit,
            access: Access::Read,
        }
    }
    /// A bit the program writes.
    pub const fn bit_out(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Bit,
            access: Access::Write,
        }
    }
    /// A number the program reads.
    pub const fn number_in(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Number,
            access: Access::Read,
        }
    }
    /// A number the program writes.
    pub const fn number_out(name: &'a str) -> Self {
        Required {
            name,
            kind: Kind::Number,
            access: Access::Write,
        }
    }
}

impl fmt::Display for Required<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            Kind::Bit => "a bit",
            Kind::Number => "a number",
        };
        let verb = match self.access {
            Access::Read => "reads",
            Access::Write => "writes",
        };
        write!(f, "{kind} it {verb}")
    }
}

/// What is wrong, without the where (see [`MapError`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Read(String),
    /// Not valid TOML.
    #[error("TOML syntax error: {0}")]
    Syntax(String),
    /// A key the schema does not know.
    #[error("unknown key; expected {expected}")]
    UnknownKey {
        /// The keys allowed here.
        expected: String,
    },
    /// A key given twice in one table.
    #[error("key given twice")]
    DuplicateKey,
    /// A value of the wrong TOML type.
    #[error("wrong type: {0}")]
    WrongType(String),
    /// Any other error of the serde stage.
    #[error("{0}")]
    Malformed(String),
    /// The `[device]` table is absent.
    #[error("missing [device] table")]
    MissingDevice,
    /// There is no `[[signal]]` at all.
    #[error("no [[signal]] tables")]
    NoSignals,
    /// A required key is absent.
    #[error("required key is missing")]
    MissingKey,
    /// `host` is not an IP address.
    #[error("\"{0}\" is not an IP address (name resolution would block; resolve it beforehand)")]
    HostNotIp(String),
    /// An integer outside its allowed range.
    #[error("{value} is outside {min}..={max}")]
    OutOfRange {
        /// The value given.
        value: i64,
        /// Smallest allowed.
        min: i64,
        /// Largest allowed.
        max: i64,
    },
    /// `reconnect_cap_ms` below `reconnect_base_ms`.
    #[error("{cap} is below reconnect_base_ms {base}")]
    BackoffCapBelowBase {
        /// The base given.
        base: u32,
        /// The cap given.
        cap: u32,
    },
    /// A name that is not `[a-z][a-z0-9_]*` of at most 64 bytes.
    #[error("\"{0}\" is not a valid name (a-z first, then a-z, 0-9 or _; at most 64 bytes)")]
    InvalidName(String),
    /// Two signals with one name.
    #[error("duplicate name; first defined at line {first_line}")]
    DuplicateName {
        /// Line of the first definition.
        first_line: usize,
    },
    /// Unknown `table`.
    #[error(
        "unknown table \"{0}\"; expected coil, discrete_input, input_register or holding_register"
    )]
    UnknownTable(String),
    /// Unknown `type`.
    #[error("unknown type \"{0}\"; expected bool, u16, i16, u32, i32 or f32")]
    UnknownType(String),
    /// Unknown `word_order`.
    #[error("unknown word order \"{0}\"; expected big or little")]
    UnknownWordOrder(String),
    /// Unknown `access`.
    #[error("unknown access \"{0}\"; expected read or write")]
    UnknownAccess(String),
    /// A 32-bit value starting at 65535.
    #[error(
        "{data_type} at address {address} needs {width} entries and runs past the end of the address space (65535)"
    )]
    PastEnd {
        /// Type of the signal.
        data_type: DataType,
        /// Its first address.
        address: u16,
        /// Entries it needs.
        width: u16,
    },
    /// Two signals share an address of a table.
    #[error("overlaps signal \"{other}\" ({table} {address})")]
    Overlap {
        /// The signal defined earlier in the file.
        other: String,
        /// The table.
        table: Table,
        /// First shared address.
        address: u16,
    },
    /// `bool` in a register table.
    #[error("type bool needs a bit table (coil or discrete_input), not {0}")]
    BoolInRegisterTable(Table),
    /// A register type in a bit table.
    #[error(
        "type {data_type} needs a register table (input_register or holding_register), not {table}"
    )]
    NumberInBitTable {
        /// The type given.
        data_type: DataType,
        /// The bit table given.
        table: Table,
    },
    /// `word_order` on a 16-bit or bool type.
    #[error("word_order applies to 32-bit types only, not {0}")]
    WordOrderOnNarrowType(DataType),
    /// `scale`, `offset`, `min` or `max` on a bool.
    #[error("does not apply to type bool")]
    NotForBool,
    /// `scale` zero or non-finite.
    #[error("must be finite and non-zero, got {0}")]
    BadScale(f64),
    /// `offset`, `min` or `max` non-finite.
    #[error("must be finite, got {0}")]
    NotFinite(f64),
    /// `max` not above `min`.
    #[error("{max} is not above min {min}")]
    EmptyRange {
        /// The min given.
        min: f64,
        /// The max given.
        max: f64,
    },
    /// `access = "write"` on a read-only table.
    #[error("{0} is read-only (Modbus spec 4.3); access must be \"read\"")]
    WriteToReadOnly(Table),
    /// A signal the control program needs is absent.
    #[error("no such signal; the control program needs {0}")]
    RequiredMissing(String),
    /// A required signal has the wrong kind (bit vs. number).
    #[error("the control program needs {need}, found type {found}")]
    RequiredWrongKind {
        /// What the program needs.
        need: String,
        /// The type in the map.
        found: DataType,
    },
    /// A required signal has the wrong direction.
    #[error("the control program needs {need}, found access \"{found}\"")]
    RequiredWrongAccess {
        /// What the program needs.
        need: String,
        /// The access in the map.
        found: &'static str,
    },
}

/// One error of the map: file, line (0 when there is none), place (`[device]`,
/// `signal "name"` or `signal #N`, and the key) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct MapError {
    /// File name as given to [`IoMap::load`] / [`IoMap::parse`].
    pub file: String,
    /// 1-based line, 0 if the error has no line (e.g. the file cannot be read).
    pub line: usize,
    /// `[device]`, `signal "name"`, `signal #N` (1-based, when the name is unusable) or empty.
    pub subject: String,
    /// The key, empty if none.
    pub key: String,
    /// What is wrong.
    pub kind: MapErrorKind,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        f.write_str(": ")?;
        if !self.subject.is_empty() {
            write!(f, "{}: ", self.subject)?;
        }
        if !self.key.is_empty() {
            write!(f, "key \"{}\": ", self.key)?;
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for MapError {}

/// All errors found in a map, in file order (validation continues past the first error;
/// the serde stage stops at its first).
#[derive(Debug, Clone, PartialEq)]
pub struct MapErrors(pub Vec<MapError>);

impl MapErrors {
    /// The first error (there is always at least one).
    pub fn first(&self) -> Option<&MapError> {
        self.0.first()
    }
}

impl fmt::Display for MapErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for MapErrors {}

/// The validated I/O map.
#[derive(Debug, Clone, PartialEq)]
pub struct IoMap {
    file: String,
    device: Device,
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
    pub fn parse(file: &str, text: &str, required: &[Required<'_>]) -> Result<IoMap, MapErrors> {
        let raw: RawFile = match toml::from_str(text) {
            Ok(raw) => raw,
            Err(e) => return Err(MapErrors(vec![serde_error(file, text, &e)])),
        };
        Validator::new(file, text).run(raw, required)
    }

    /// The file name the map was loaded from.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The `[device]` section.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Replace the device address (e.g. from `--device HOST:PORT`), keeping the rest.
    pub fn set_device_addr(&mut self, addr: SocketAddr) {
        self.device.host = addr.ip();
        self.device.port = addr.port();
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

// ---------------------------------------------------------------------------------------------
// Stage 1: the serde mirror.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    device: Option<Spanned<RawDevice>>,
    #[serde(default)]
    signal: Vec<Spanned<RawSignal>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDevice {
    host: Option<Spanned<String>>,
    port: Option<Spanned<i64>>,
    unit_id: Option<Spanned<i64>>,
    timeout_ms: Option<Spanned<i64>>,
    max_gap: Option<Spanned<i64>>,
    reconnect_base_ms: Option<Spanned<i64>>,
    reconnect_cap_ms: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSignal {
    name: Option<Spanned<String>>,
    table: Option<Spanned<String>>,
    address: Option<Spanned<i64>>,
    #[serde(rename = "type")]
    data_type: Option<Spanned<String>>,
    scale: Option<Spanned<f64>>,
    offset: Option<Spanned<f64>>,
    unit: Option<Spanned<String>>,
    word_order: Option<Spanned<String>>,
    access: Option<Spanned<String>>,
    min: Option<Spanned<f64>>,
    max: Option<Spanned<f64>>,
    description: Option<Spanned<String>>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Turn a serde-stage error into a [`MapError`], recovering the key and the subject
/// (`[device]` / `signal "name"`) from the text around the error's span.
fn serde_error(file: &str, text: &str, e: &toml::de::Error) -> MapError {
    let msg = e.message();
    let span = e.span();
    let offset = span.as_ref().map_or(0, |s| s.start);
    let line = if span.is_some() {
        line_of(text, offset)
    } else {
        0
    };
    let subject = subject_at(text, offset);
    let (key, kind) = if let Some(rest) = msg.strip_prefix("unknown field `") {
        let key = rest.split('`').next().unwrap_or("").to_string();
        let expected = rest
            .split_once("expected ")
            .map_or_else(String::new, |(_, ex)| ex.replace('`', ""));
        (key, MapErrorKind::UnknownKey { expected })
    } else if msg == "duplicate key" {
        let key = span
            .as_ref()
            .and_then(|s| text.get(s.clone()))
            .unwrap_or("")
            .trim()
            .trim_matches('"')
            .to_string();
        (key, MapErrorKind::DuplicateKey)
    } else if let Some(rest) = msg.strip_prefix("invalid type: ") {
        (
            key_before(text, offset),
            MapErrorKind::WrongType(plain_types(rest)),
        )
    } else if msg.starts_with("invalid value") || msg.starts_with("missing field") {
        (
            key_before(text, offset),
            MapErrorKind::Malformed(plain_types(msg)),
        )
    } else {
        (
            key_before(text, offset),
            MapErrorKind::Syntax(msg.to_string()),
        )
    };
    MapError {
        file: file.to_string(),
        line,
        subject,
        key,
        kind,
    }
}

/// serde's Rust type names in the words of the file.
fn plain_types(msg: &str) -> String {
    msg.replace("expected i64", "expected an integer")
        .replace("expected f64", "expected a number")
}

/// The key of the `key = value` pair whose value starts at `offset`.
fn key_before(text: &str, offset: usize) -> String {
    let before = text.get(..offset).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let segment = &before[line_start..];
    let Some(eq) = segment.rfind('=') else {
        return String::new();
    };
    let head = segment[..eq].trim_end();
    let key: String = head
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-' || *c == '"')
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    key.trim_matches('"').to_string()
}

/// `[device]`, `signal "name"` or `signal #N` for the section containing `offset`.
fn subject_at(text: &str, offset: usize) -> String {
    let mut subject = String::new();
    let mut signal_index = 0usize;
    let mut pos = 0usize;
    for raw_line in text.split_inclusive('\n') {
        let line = raw_line.trim();
        if pos > offset {
            break;
        }
        if line.starts_with("[[") {
            if line.starts_with("[[signal]]") {
                signal_index += 1;
                subject = format!("signal #{signal_index}");
            } else {
                subject.clear();
            }
        } else if line.starts_with('[') {
            subject = if line.starts_with("[device]") {
                "[device]".to_string()
            } else {
                String::new()
            };
        }
        pos += raw_line.len();
    }
    // Prefer the signal's name when the block has a plain `name = "..."` line.
    if signal_index > 0
        && subject.starts_with("signal #")
        && let Some(name) = block_name(text, signal_index)
    {
        subject = format!("signal \"{name}\"");
    }
    subject
}

/// The `name = "..."` of the `index`-th (1-based) `[[signal]]` block, if plainly written.
fn block_name(text: &str, index: usize) -> Option<String> {
    let mut current = 0usize;
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            if current == index {
                return None;
            }
            if line.starts_with("[[signal]]") {
                current += 1;
            }
            continue;
        }
        if current == index
            && let Some(rest) = line.strip_prefix("name")
            && let Some(value) = rest.trim_start().strip_prefix('=')
            && let Some(inner) = value.trim().strip_prefix('"')
            && let Some(end) = inner.find('"')
        {
            return Some(inner[..end].to_string());
        }
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Stage 2: validation.

struct Validator<'a> {
    file: &'a str,
    text: &'a str,
    /// Byte offsets of every `\n` in `text`.
    newlines: Vec<usize>,
    errors: Vec<MapError>,
}

impl<'a> Validator<'a> {
    fn new(file: &'a str, text: &'a str) -> Self {
        Validator {
            file,
            text,
            newlines: text
                .bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i)
                .collect(),
            errors: Vec::new(),
        }
    }

    fn line(&self, span: &Range<usize>) -> usize {
        // Lines before `span.start` = newlines before it; binary search keeps big maps fast.
        self.newlines.partition_point(|&nl| nl < span.start) + 1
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

    fn end_line(&self) -> usize {
        self.text.lines().count().max(1)
    }

    /// An integer key of `[device]` checked against `range`.
    fn int(
        &mut self,
        key: &str,
        value: &Option<Spanned<i64>>,
        header_line: usize,
        default: Option<i64>,
        range: std::ops::RangeInclusive<i64>,
    ) -> Option<i64> {
        let subject = "[device]";
        let (min, max) = (*range.start(), *range.end());
        match value {
            None => {
                if default.is_none() {
                    self.push(header_line, subject, key, MapErrorKind::MissingKey);
                }
                default
            }
            Some(v) => {
                let n = *v.get_ref();
                if n < min || n > max {
                    let line = self.line(&v.span());
                    self.push(
                        line,
                        subject,
                        key,
                        MapErrorKind::OutOfRange { value: n, min, max },
                    );
                    None
                } else {
                    Some(n)
                }
            }
        }
    }

    fn device(&mut self, raw: Option<Spanned<RawDevice>>) -> Option<Device> {
        let Some(raw) = raw else {
            self.push(1, "", "device", MapErrorKind::MissingDevice);
            return None;
        };
        let header = self.line(&raw.span());
        let raw = raw.into_inner();
        let s = "[device]";
        let host = match &raw.host {
            None => {
                self.push(header, s, "host", MapErrorKind::MissingKey);
                None
            }
            Some(h) => match h.get_ref().parse::<IpAddr>() {
                Ok(ip) => Some(ip),
                Err(_) => {
                    let line = self.line(&h.span());
                    self.push(
                        line,
                        s,
                        "host",
                        MapErrorKind::HostNotIp(h.get_ref().clone()),
                    );
                    None
                }
            },
        };
        let port = self.int("port", &raw.port, header, None, 1..=65_535);
        let unit_id = self.int("unit_id", &raw.unit_id, header, None, 0..=255);
        let timeout_ms = self.int("timeout_ms", &raw.timeout_ms, header, None, 1..=60_000);
        let max_gap = self.int(
            "max_gap",
            &raw.max_gap,
            header,
            Some(i64::from(DEFAULT_MAX_GAP)),
            0..=i64::from(MAX_MAX_GAP),
        );
        let base = self.int(
            "reconnect_base_ms",
            &raw.reconnect_base_ms,
            header,
            Some(i64::from(DEFAULT_RECONNECT_BASE_MS)),
            1..=600_000,
        );
        let cap = self.int(
            "reconnect_cap_ms",
            &raw.reconnect_cap_ms,
            header,
            Some(i64::from(DEFAULT_RECONNECT_CAP_MS)),
            1..=600_000,
        );
        let (Some(host), Some(port), Some(unit_id), Some(timeout_ms), Some(max_gap)) =
            (host, port, unit_id, timeout_ms, max_gap)
        else {
            return None;
        };
        let (Some(base), Some(cap)) = (base, cap) else {
            return None;
        };
        // The ranges checked above make these conversions lossless.
        let (base, cap) = (u32::try_from(base).ok()?, u32::try_from(cap).ok()?);
        if cap < base {
            let line = raw
                .reconnect_cap_ms
                .as_ref()
                .or(raw.reconnect_base_ms.as_ref())
                .map_or(header, |v| self.line(&v.span()));
            self.push(
                line,
                s,
                "reconnect_cap_ms",
                MapErrorKind::BackoffCapBelowBase { base, cap },
            );
            return None;
        }
        Some(Device {
            host,
            port: u16::try_from(port).ok()?,
            unit_id: u8::try_from(unit_id).ok()?,
            timeout_ms: u32::try_from(timeout_ms).ok()?,
            max_gap: u16::try_from(max_gap).ok()?,
            reconnect_base_ms: base,
            reconnect_cap_ms: cap,
        })
    }

    /// Validate one signal; `index` is 1-based.
    fn signal(&mut self, index: usize, raw: Spanned<RawSignal>) -> Option<(Signal, KeyLines)> {
        let header = self.line(&raw.span());
        let raw = raw.into_inner();
        let mut lines = KeyLines::default();
        let mut ok = true;

        // Name first: it names the subject of every later error.
        let mut subject = format!("signal #{index}");
        let name = match &raw.name {
            None => {
                self.push(header, &subject, "name", MapErrorKind::MissingKey);
                None
            }
            Some(n) => {
                lines.name = self.line(&n.span());
                let name = n.get_ref();
                if valid_name(name) {
                    subject = format!("signal \"{name}\"");
                    Some(name.clone())
                } else {
                    self.push(
                        lines.name,
                        &subject,
                        "name",
                        MapErrorKind::InvalidName(name.clone()),
                    );
                    None
                }
            }
        };
        let s = subject.as_str();

        let table = match &raw.table {
            None => {
                self.push(header, s, "table", MapErrorKind::MissingKey);
                None
            }
            Some(t) => {
                lines.table = self.line(&t.span());
                let parsed = Table::parse(t.get_ref());
                if parsed.is_none() {
                    self.push(
                        lines.table,
                        s,
                        "table",
                        MapErrorKind::UnknownTable(t.get_ref().clone()),
                    );
                }
                parsed
            }
        };
        let data_type = match &raw.data_type {
            None => {
                self.push(header, s, "type", MapErrorKind::MissingKey);
                None
            }
            Some(t) => {
                lines.data_type = self.line(&t.span());
                let parsed = DataType::parse(t.get_ref());
                if parsed.is_none() {
                    self.push(
                        lines.data_type,
                        s,
                        "type",
                        MapErrorKind::UnknownType(t.get_ref().clone()),
                    );
                }
                parsed
            }
        };
        let address = match &raw.address {
            None => {
                self.push(header, s, "address", MapErrorKind::MissingKey);
                None
            }
            Some(a) => {
                lines.address = self.line(&a.span());
                let v = *a.get_ref();
                match u16::try_from(v) {
                    Ok(a) => Some(a),
                    Err(_) => {
                        self.push(
                            lines.address,
                            s,
                            "address",
                            MapErrorKind::OutOfRange {
                                value: v,
                                min: 0,
                                max: 65_535,
                            },
                        );
                        None
                    }
                }
            }
        };

        // Type against table (spec 4.3: bits in coils/discrete inputs, words in registers).
        if let (Some(t), Some(ty)) = (table, data_type) {
            if ty == DataType::Bool && !t.is_bit() {
                self.push(
                    lines.data_type,
                    s,
                    "type",
                    MapErrorKind::BoolInRegisterTable(t),
                );
                ok = false;
            } else if ty != DataType::Bool && t.is_bit() {
                self.push(
                    lines.data_type,
                    s,
                    "type",
                    MapErrorKind::NumberInBitTable {
                        data_type: ty,
                        table: t,
                    },
                );
                ok = false;
            }
        }
        // Span within the 16-bit address space.
        if let (Some(a), Some(ty)) = (address, data_type)
            && a.checked_add(ty.width() - 1).is_none()
        {
            self.push(
                lines.address,
                s,
                "address",
                MapErrorKind::PastEnd {
                    data_type: ty,
                    address: a,
                    width: ty.width(),
                },
            );
            ok = false;
        }

        let is_bool = data_type == Some(DataType::Bool);
        let real = |v: &Option<Spanned<f64>>, key: &str, default: f64, me: &mut Self| match v {
            None => Some(default),
            Some(x) => {
                let line = me.line(&x.span());
                let x = *x.get_ref();
                if is_bool {
                    me.push(line, s, key, MapErrorKind::NotForBool);
                    None
                } else if key == "scale" && (!x.is_finite() || x == 0.0) {
                    me.push(line, s, key, MapErrorKind::BadScale(x));
                    None
                } else if !x.is_finite() {
                    me.push(line, s, key, MapErrorKind::NotFinite(x));
                    None
                } else {
                    Some(x)
                }
            }
        };
        let scale = real(&raw.scale, "scale", 1.0, self);
        let offset = real(&raw.offset, "offset", 0.0, self);
        let min = raw.min.as_ref().map(|_| real(&raw.min, "min", 0.0, self));
        let max = raw.max.as_ref().map(|_| real(&raw.max, "max", 0.0, self));
        let (min, max) = match (min, max) {
            (Some(None), _) | (_, Some(None)) => {
                ok = false;
                (None, None)
            }
            (a, b) => (a.flatten(), b.flatten()),
        };
        if let (Some(lo), Some(hi)) = (min, max)
            && hi <= lo
        {
            let line = raw.max.as_ref().map_or(header, |v| self.line(&v.span()));
            self.push(
                line,
                s,
                "max",
                MapErrorKind::EmptyRange { min: lo, max: hi },
            );
            ok = false;
        }

        let word_order = match &raw.word_order {
            None => Some(WordOrder::Big),
            Some(w) => {
                let line = self.line(&w.span());
                let parsed = match w.get_ref().as_str() {
                    "big" => Some(WordOrder::Big),
                    "little" => Some(WordOrder::Little),
                    other => {
                        self.push(
                            line,
                            s,
                            "word_order",
                            MapErrorKind::UnknownWordOrder(other.to_string()),
                        );
                        None
                    }
                };
                if let Some(ty) = data_type
                    && parsed.is_some()
                    && ty.width() != 2
                {
                    self.push(
                        line,
                        s,
                        "word_order",
                        MapErrorKind::WordOrderOnNarrowType(ty),
                    );
                    ok = false;
                }
                parsed
            }
        };

        let access = match &raw.access {
            None => table.map(|t| {
                if t.writable() {
                    Access::Write
                } else {
                    Access::Read
                }
            }),
            Some(a) => {
                lines.access = self.line(&a.span());
                match a.get_ref().as_str() {
                    "read" => Some(Access::Read),
                    "write" => {
                        if let Some(t) = table
                            && !t.writable()
                        {
                            self.push(lines.access, s, "access", MapErrorKind::WriteToReadOnly(t));
                            ok = false;
                        }
                        Some(Access::Write)
                    }
                    other => {
                        self.push(
                            lines.access,
                            s,
                            "access",
                            MapErrorKind::UnknownAccess(other.to_string()),
                        );
                        None
                    }
                }
            }
        };

        let (
            Some(name),
            Some(table),
            Some(address),
            Some(data_type),
            Some(scale),
            Some(offset),
            Some(word_order),
            Some(access),
        ) = (
            name, table, address, data_type, scale, offset, word_order, access,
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
                line: header,
            },
            lines,
        ))
    }

    fn run(mut self, raw: RawFile, required: &[Required<'_>]) -> Result<IoMap, MapErrors> {
        let device = self.device(raw.device);
        if raw.signal.is_empty() {
            let line = self.end_line();
            self.push(line, "", "signal", MapErrorKind::NoSignals);
        }
        let mut signals: Vec<(Signal, KeyLines)> = Vec::with_capacity(raw.signal.len());
        // Names seen (index into `signals`) and, per table, the spans taken: start -> (end,
        // index). Spans within a table never overlap, so only the neighbours of a new span
        // can overlap it: O(n log n) for the whole map.
        let mut names: HashMap<String, usize> = HashMap::with_capacity(raw.signal.len());
        let mut taken: [BTreeMap<u32, (u32, usize)>; 4] = Default::default();
        for (i, rs) in raw.signal.into_iter().enumerate() {
            let Some((sig, lines)) = self.signal(i + 1, rs) else {
                continue;
            };
            let subject = format!("signal \"{}\"", sig.name);
            if let Some(&first) = names.get(&sig.name) {
                let first_line = signals[first].0.line;
                self.push(
                    lines.name,
                    &subject,
                    "name",
                    MapErrorKind::DuplicateName { first_line },
                );
                continue;
            }
            let span = sig.span();
            let table = &mut taken[table_index(sig.table)];
            let before = table.range(..span.end).next_back();
            let clash = before
                .filter(|&(&start, &(end, _))| ranges_overlap(&(start..end), &span))
                .map(|(&start, &(_, idx))| (start, idx));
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
            names.insert(sig.name.clone(), signals.len());
            signals.push((sig, lines));
        }
        if self.errors.is_empty() {
            let end = self.end_line();
            for need in required {
                let subject = format!("signal \"{}\"", need.name);
                let Some((sig, lines)) = names.get(need.name).map(|&i| &signals[i]) else {
                    self.push(
                        end,
                        &subject,
                        "name",
                        MapErrorKind::RequiredMissing(need.to_string()),
                    );
                    continue;
                };
                let is_bit = sig.data_type == DataType::Bool;
                if is_bit != (need.kind == Kind::Bit) {
                    let line = lines.data_type;
                    let found = sig.data_type;
                    self.push(
                        line,
                        &subject,
                        "type",
                        MapErrorKind::RequiredWrongKind {
                            need: need.to_string(),
                            found,
                        },
                    );
                } else if sig.access != need.access {
                    let line = if lines.access > 0 {
                        lines.access
                    } else {
                        lines.table
                    };
                    let key = if lines.access > 0 { "access" } else { "table" };
                    let found = sig.access.name();
                    self.push(
                        line,
                        &subject,
                        key,
                        MapErrorKind::RequiredWrongAccess {
                            need: need.to_string(),
                            found,
                        },
                    );
                }
            }
        }
        match device {
            Some(device) if self.errors.is_empty() => {
                if signals.len() > usize::from(u16::MAX) {
                    let line = self.end_line();
                    self.push(
                        line,
                        "",
                        "signal",
                        MapErrorKind::OutOfRange {
                            value: i64::try_from(signals.len()).unwrap_or(i64::MAX),
                            min: 1,
                            max: i64::from(u16::MAX),
                        },
                    );
                    return Err(MapErrors(self.errors));
                }
                Ok(IoMap {
                    file: self.file.to_string(),
                    device,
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

/// Lines of a signal's keys, for error messages after the first stage.
#[derive(Default)]
struct KeyLines {
    name: usize,
    table: usize,
    address: usize,
    data_type: usize,
    access: usize,
}

fn table_index(t: Table) -> usize {
    match t {
        Table::Coil => 0,
        Table::DiscreteInput => 1,
        Table::InputRegister => 2,
        Table::HoldingRegister => 3,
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

// ---------------------------------------------------------------------------------------------
// The register table an engineer hands to a PLC programmer.

const TABLE_HEADER: [&str; 12] = [
    "name",
    "table",
    "address",
    "notation",
    "type",
    "words",
    "scale",
    "offset",
    "unit",
    "access",
    "range",
    "description",
];

fn table_rows(map: &IoMap) -> Vec<[String; 12]> {
    let mut order: Vec<&Signal> = map.signals().iter().collect();
    order.sort_by_key(|s| (s.table, s.address));
    order
        .into_iter()
        .map(|s| {
            let words = if s.data_type.width() == 2 {
                format!("2 ({})", s.word_order.name())
            } else {
                "1".to_string()
            };
            let (scale, offset) = if s.data_type == DataType::Bool {
                (String::new(), String::new())
            } else {
                (format!("{}", s.scale), format!("{}", s.offset))
            };
            let range = match (s.min, s.max) {
                (None, None) => String::new(),
                (lo, hi) => format!(
                    "{}..{}",
                    lo.map_or(String::new(), |v| v.to_string()),
                    hi.map_or(String::new(), |v| v.to_string())
                ),
            };
            [
                s.name.clone(),
                s.table.name().to_string(),
                s.address.to_string(),
                s.notation(),
                s.data_type.name().to_string(),
                words,
                scale,
                offset,
                s.unit.clone(),
                match s.access {
                    Access::Read => "R".to_string(),
                    Access::Write => "RW".to_string(),
                },
                range,
                s.description.clone(),
            ]
        })
        .collect()
}

/// The register table as aligned text, one signal per line in table and address order:
/// name, table, 0-based address, 1-based notation, type, registers (and word order), scale,
/// offset, unit, access (R = read by the soft-PLC, RW = written), range, description.
pub fn register_table(map: &IoMap) -> String {
    let rows = table_rows(map);
    let mut widths = TABLE_HEADER.map(str::len);
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let numeric = [
        false, false, true, true, false, false, true, true, false, false, false, false,
    ];
    let mut out = String::new();
    let mut line = |cells: &[&str]| {
        let mut l = String::new();
        for (i, cell) in cells.iter().enumerate() {
            if i > 0 {
                l.push_str("  ");
            }
            let pad = widths[i].saturating_sub(cell.chars().count());
            if numeric[i] {
                l.extend(std::iter::repeat_n(' ', pad));
                l.push_str(cell);
            } else {
                l.push_str(cell);
                l.extend(std::iter::repeat_n(' ', pad));
            }
        }
        out.push_str(l.trim_end());
        out.push('\n');
    };
    line(&TABLE_HEADER);
    let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
    line(&rule.iter().map(String::as_str).collect::<Vec<_>>());
    for row in &rows {
        line(&row.iter().map(String::as_str).collect::<Vec<_>>());
    }
    out
}

/// The register table as CSV (RFC 4180: comma separated, fields with a comma, quote or line
/// break quoted, quotes doubled), same columns and order as [`register_table`].
pub fn register_table_csv(map: &IoMap) -> String {
    fn field(out: &mut String, s: &str) {
        if s.contains([',', '"', '\n', '\r']) {
            out.push('"');
            out.push_str(&s.replace('"', "\"\""));
            out.push('"');
        } else {
            out.push_str(s);
        }
    }
    let mut out = String::new();
    let mut row = |cells: &[&str]| {
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            field(&mut out, c);
        }
        out.push_str("\r\n");
    };
    // The text table's columns, plus what PLC tooling imports: the IEC 61131-3 elementary
    // type of the raw value and the Modbus function codes that reach it (spec section 6).
    let mut header = TABLE_HEADER.to_vec();
    header.extend(["iec_type", "function_codes"]);
    row(&header);
    let mut order: Vec<&Signal> = map.signals().iter().collect();
    order.sort_by_key(|s| (s.table, s.address));
    for (r, s) in table_rows(map).iter().zip(order) {
        let mut cells: Vec<&str> = r.iter().map(String::as_str).collect();
        cells.push(iec_type(s.data_type));
        cells.push(match s.table {
            Table::Coil => "1 5 15",
            Table::DiscreteInput => "2",
            Table::InputRegister => "4",
            Table::HoldingRegister => "3 6 16",
        });
        row(&cells);
    }
    out
}

/// The IEC 61131-3 elementary type that holds a signal's raw value.
const fn iec_type(t: DataType) -> &'static str {
    match t {
        DataType::Bool => "BOOL",
        DataType::U16 => "UINT",
        DataType::I16 => "INT",
        DataType::U32 => "UDINT",
        DataType::I32 => "DINT",
        DataType::F32 => "REAL",
    }
}
