//! The loader's errors: what is wrong ([`MapErrorKind`]), where ([`MapError`]: file, line,
//! subject, key) and all of them together ([`MapErrors`]).
//!
//! The one message format of every error, `file:line: subject: key "k": what`, is
//! [`MapError`]'s `Display`; tests hold every message to the letter. Nothing here panics.

use std::fmt;

use super::{CounterForm, DataType};
use crate::modbus::Table;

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
    /// Two devices with one name.
    #[error("duplicate device name; first defined at line {first_line}")]
    DuplicateDevice {
        /// Line of the first definition.
        first_line: usize,
    },
    /// More devices than [`super::MAX_DEVICES`].
    #[error("{count} devices; a map may declare at most {max}")]
    TooManyDevices {
        /// Devices declared.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// A signal names a device the map does not declare.
    #[error("no device \"{name}\"; the map declares {known}")]
    UnknownDevice {
        /// The name given.
        name: String,
        /// The devices declared, quoted and comma-separated.
        known: String,
    },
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
    /// Unknown vacuum pump `kind`.
    #[error("unknown vacuum pump kind \"{0}\"; expected container or direct")]
    UnknownPumpKind(String),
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
    /// Two bits of one register at the same bit.
    #[error("is the same bit as signal \"{other}\" ({table} {address} bit {bit})")]
    SameBit {
        /// The signal defined earlier in the file.
        other: String,
        /// The table.
        table: Table,
        /// The register.
        address: u16,
        /// The bit.
        bit: u8,
    },
    /// `bit` on a signal that is not a `bool` in a register table.
    #[error(
        "applies to type bool in a register table (input_register or holding_register) only, not {0}"
    )]
    BitNotApplicable(String),
    /// `bit` past a register's bits, within a 32-bit double word's.
    #[error(
        "{bit} is outside 0..={max}: a register has 16 bits; bit {bit} of a 32-bit double word at address {address} is `bit = {low}` of one of its registers: at address {address} when the high word comes first (word_order = \"big\"), at address {next} when the low word comes first (\"little\")",
        low = bit - max - 1,
        next = u32::from(*address) + 1
    )]
    BitOfDoubleWord {
        /// The bit given (16..=31).
        bit: i64,
        /// The signal's address.
        address: u16,
        /// The register's highest bit.
        max: i64,
    },
    /// `bit` on an output.
    #[error(
        "a bit of a register can only be read (writing one bit would rewrite the whole register); access must be \"read\""
    )]
    BitOnOutput,
    /// `bool` in a register table.
    #[error(
        "type bool needs a bit table (coil or discrete_input), not {0}; a bit of a register needs `bit = N`"
    )]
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
    /// A `[plant]` number outside what its key accepts.
    #[error("must be {expected}, got {value}")]
    BadReal {
        /// The value given.
        value: f64,
        /// What the key accepts.
        expected: &'static str,
    },
    /// A `[plant]` number not above the key of its section it must exceed.
    #[error("{value} is not above {other} {other_value}")]
    NotAbove {
        /// The value given.
        value: f64,
        /// The key it must exceed.
        other: &'static str,
        /// That key's value (given or default).
        other_value: f64,
    },
    /// `max_rate` on a type whose raw values are not counts.
    #[error(
        "applies to counters only: integer types (u16, i16, u32, i32), or an f32 declared counter = \"absolute\"; not {0}"
    )]
    RateOnNonInteger(DataType),
    /// `counter` with a value other than `wrapping` or `absolute`.
    #[error("unknown counter form \"{0}\" (expected \"wrapping\" or \"absolute\")")]
    UnknownCounterForm(String),
    /// `counter` on a type the form does not admit.
    #[error(
        "counter = \"{}\" does not apply to type {data_type} (\"wrapping\": u16, i16, u32, i32; \"absolute\": f32)",
        .form.name()
    )]
    CounterFormOnType {
        /// The form given.
        form: CounterForm,
        /// The signal's type.
        data_type: DataType,
    },
    /// An absolute `f32` counter without `max`, its full scale.
    #[error(
        "an absolute f32 counter needs max (its full scale), against which its resolution is stated"
    )]
    AbsoluteWithoutMax,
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
    #[error("not in the map (class {class}); the control program needs {need}")]
    RequiredMissing {
        /// What the program needs.
        need: String,
        /// The signal's class.
        class: String,
    },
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
    /// File name as given to [`IoMap::load`](super::IoMap::load) / [`IoMap::parse`](super::IoMap::parse).
    pub file: String,
    /// 1-based line, 0 if the error has no line (e.g. the file cannot be read).
    pub line: usize,
    /// `[device]`, `[plant]`, `[plant.belt_conveyor]` …, `signal "name"`, `signal #N`
    /// (1-based, when the name is unusable) or empty.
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

/// All errors found in a map, in file order (validation continues past the first error and
/// past unknown keys; the serde stage stops at its first other error).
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
