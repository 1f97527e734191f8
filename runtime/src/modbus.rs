//! The Modbus protocol itself, as far as the runtime uses it: the four data tables, the
//! function codes, the exception codes, the quantity limits and the two ways of writing an
//! address.
//!
//! Section numbers are those of the Modbus Application Protocol Specification V1.1b3 ("spec").
//! This module is a leaf: it imports nothing from the rest of the crate. The I/O map
//! ([`crate::io_map`]), the request plan ([`crate::plan`]) and the transports
//! ([`crate::transport`]) all build on it, so the wire layer and the configuration layer agree
//! on one description of the protocol.
//!
//! # Addresses
//!
//! Spec 4.4: every table holds up to 65536 entries, addressed in the PDU from 0 to 65535; "the
//! data element numbered X is addressed X-1". The runtime works with the 0-based *protocol
//! address* everywhere; the 1-based "Modicon" *notation* of PLC manuals and HMI tools
//! ([`notation`]) is only rendered for people.
//!
//! # Guarantees
//!
//! Nothing here panics. Everything is `const` or allocation-free except [`notation`], which
//! returns a `String` (it is for tables and messages, never used inside the scan).

use std::fmt;

/// Entries per table (spec 4.4: protocol addresses 0 to 65535).
pub const TABLE_ENTRIES: usize = 1 << 16;

/// Spec 6.1 (FC 1) and 6.2 (FC 2): most bits one read may ask for.
pub const MAX_READ_BITS: u16 = 2000;
/// Spec 6.3 (FC 3) and 6.4 (FC 4): most registers one read may ask for.
pub const MAX_READ_REGISTERS: u16 = 125;
/// Spec 6.11 (FC 15): most coils one write may carry (0x07B0).
pub const MAX_WRITE_COILS: u16 = 1968;
/// Spec 6.12 (FC 16): most registers one write may carry (0x007B).
pub const MAX_WRITE_REGISTERS: u16 = 123;

/// A Modbus data table (spec 4.3).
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

    /// The table's name in snake case, as `io_map.toml` and the register table write it.
    pub const fn name(self) -> &'static str {
        match self {
            Table::Coil => "coil",
            Table::DiscreteInput => "discrete_input",
            Table::InputRegister => "input_register",
            Table::HoldingRegister => "holding_register",
        }
    }

    /// The table called `name` (the inverse of [`Table::name`]).
    pub fn from_name(name: &str) -> Option<Table> {
        Table::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The position of the table in [`Table::ALL`], for per-table arrays.
    pub const fn index(self) -> usize {
        match self {
            Table::Coil => 0,
            Table::DiscreteInput => 1,
            Table::InputRegister => 2,
            Table::HoldingRegister => 3,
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

    /// Whether a Modbus client may write this table (spec 4.3: coils and holding registers).
    pub const fn writable(self) -> bool {
        matches!(self, Table::Coil | Table::HoldingRegister)
    }

    /// Every public function code that reaches this table (spec 6.1–6.6, 6.11, 6.12).
    pub const fn functions(self) -> &'static [FunctionCode] {
        match self {
            Table::Coil => &[
                FunctionCode::ReadCoils,
                FunctionCode::WriteSingleCoil,
                FunctionCode::WriteMultipleCoils,
            ],
            Table::DiscreteInput => &[FunctionCode::ReadDiscreteInputs],
            Table::InputRegister => &[FunctionCode::ReadInputRegisters],
            Table::HoldingRegister => &[
                FunctionCode::ReadHoldingRegisters,
                FunctionCode::WriteSingleRegister,
                FunctionCode::WriteMultipleRegisters,
            ],
        }
    }
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A bit table: what FC 1 and FC 2 read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BitTable {
    /// Coils (FC 1).
    Coil,
    /// Discrete inputs (FC 2).
    DiscreteInput,
}

/// A register table: what FC 3 and FC 4 read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RegisterTable {
    /// Input registers (FC 4).
    InputRegister,
    /// Holding registers (FC 3).
    HoldingRegister,
}

impl From<BitTable> for Table {
    fn from(t: BitTable) -> Table {
        match t {
            BitTable::Coil => Table::Coil,
            BitTable::DiscreteInput => Table::DiscreteInput,
        }
    }
}

impl From<RegisterTable> for Table {
    fn from(t: RegisterTable) -> Table {
        match t {
            RegisterTable::InputRegister => Table::InputRegister,
            RegisterTable::HoldingRegister => Table::HoldingRegister,
        }
    }
}

/// The 1-based "0xxxx/1xxxx/3xxxx/4xxxx" notation of a 0-based protocol address: the table's
/// digit followed by address + 1 (spec 4.4, "element X is addressed X-1").
///
/// Addresses 0..=9998 take the 5-digit form (`40001`..`49999`: digit + 4 digits); above 9998
/// four digits cannot hold address + 1, so the 6-digit form follows (`410000`..`465536`:
/// digit + 5 digits), as extended-notation tools write it. Never the ambiguous `50000`.
pub fn notation(table: Table, address: u16) -> String {
    let one_based = u32::from(address) + 1;
    let digits = if one_based <= 9_999 { 4 } else { 5 };
    format!("{}{one_based:0digits$}", table.notation_prefix())
}

/// The function codes of the spec's public data-access functions (spec 5.1, 6), named as in
/// the spec. The runtime puts FC 1–4, 15 and 16 on the wire; FC 5 and 6 are named for the
/// register table's list of what reaches a table ([`Table::functions`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FunctionCode {
    /// 0x01 (spec 6.1)
    ReadCoils,
    /// 0x02 (spec 6.2)
    ReadDiscreteInputs,
    /// 0x03 (spec 6.3)
    ReadHoldingRegisters,
    /// 0x04 (spec 6.4)
    ReadInputRegisters,
    /// 0x05 (spec 6.5)
    WriteSingleCoil,
    /// 0x06 (spec 6.6)
    WriteSingleRegister,
    /// 0x0F (spec 6.11)
    WriteMultipleCoils,
    /// 0x10 (spec 6.12)
    WriteMultipleRegisters,
}

impl FunctionCode {
    /// The code on the wire.
    pub const fn code(self) -> u8 {
        match self {
            FunctionCode::ReadCoils => 0x01,
            FunctionCode::ReadDiscreteInputs => 0x02,
            FunctionCode::ReadHoldingRegisters => 0x03,
            FunctionCode::ReadInputRegisters => 0x04,
            FunctionCode::WriteSingleCoil => 0x05,
            FunctionCode::WriteSingleRegister => 0x06,
            FunctionCode::WriteMultipleCoils => 0x0F,
            FunctionCode::WriteMultipleRegisters => 0x10,
        }
    }

    /// The spec's name.
    pub const fn name(self) -> &'static str {
        match self {
            FunctionCode::ReadCoils => "ReadCoils",
            FunctionCode::ReadDiscreteInputs => "ReadDiscreteInputs",
            FunctionCode::ReadHoldingRegisters => "ReadHoldingRegisters",
            FunctionCode::ReadInputRegisters => "ReadInputRegisters",
            FunctionCode::WriteSingleCoil => "WriteSingleCoil",
            FunctionCode::WriteSingleRegister => "WriteSingleRegister",
            FunctionCode::WriteMultipleCoils => "WriteMultipleCoils",
            FunctionCode::WriteMultipleRegisters => "WriteMultipleRegisters",
        }
    }

    /// The read function of a table (FC 1–4; spec 6.1–6.4).
    pub const fn read(table: Table) -> Self {
        match table {
            Table::Coil => FunctionCode::ReadCoils,
            Table::DiscreteInput => FunctionCode::ReadDiscreteInputs,
            Table::InputRegister => FunctionCode::ReadInputRegisters,
            Table::HoldingRegister => FunctionCode::ReadHoldingRegisters,
        }
    }

    /// The read function of a bit table.
    pub const fn read_bits(table: BitTable) -> Self {
        match table {
            BitTable::Coil => FunctionCode::ReadCoils,
            BitTable::DiscreteInput => FunctionCode::ReadDiscreteInputs,
        }
    }

    /// The read function of a register table.
    pub const fn read_registers(table: RegisterTable) -> Self {
        match table {
            RegisterTable::InputRegister => FunctionCode::ReadInputRegisters,
            RegisterTable::HoldingRegister => FunctionCode::ReadHoldingRegisters,
        }
    }

    /// The write-multiple function of a table (FC 15 or 16; spec 6.11, 6.12), `None` for the
    /// read-only tables.
    pub const fn write_multiple(table: Table) -> Option<Self> {
        match table {
            Table::Coil => Some(FunctionCode::WriteMultipleCoils),
            Table::HoldingRegister => Some(FunctionCode::WriteMultipleRegisters),
            Table::DiscreteInput | Table::InputRegister => None,
        }
    }

    /// Largest quantity one request of this function may carry (spec 6.1–6.6, 6.11, 6.12).
    pub const fn max_quantity(self) -> u16 {
        match self {
            FunctionCode::ReadCoils | FunctionCode::ReadDiscreteInputs => MAX_READ_BITS,
            FunctionCode::ReadHoldingRegisters | FunctionCode::ReadInputRegisters => {
                MAX_READ_REGISTERS
            }
            FunctionCode::WriteSingleCoil | FunctionCode::WriteSingleRegister => 1,
            FunctionCode::WriteMultipleCoils => MAX_WRITE_COILS,
            FunctionCode::WriteMultipleRegisters => MAX_WRITE_REGISTERS,
        }
    }

    /// `quantity` as the request's 16-bit quantity field, if a request of this function may
    /// carry it from `address`: 1 up to [`FunctionCode::max_quantity`], and the last address
    /// (address + quantity - 1) within the table (spec 4.4).
    pub fn checked_quantity(self, address: u16, quantity: usize) -> Option<u16> {
        let q = u16::try_from(quantity).ok()?;
        if q == 0 || q > self.max_quantity() {
            return None;
        }
        address.checked_add(q - 1).map(|_| q)
    }
}

impl fmt::Display for FunctionCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A Modbus exception code (spec 7), named as in the spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExceptionCode {
    /// 0x01
    IllegalFunction,
    /// 0x02
    IllegalDataAddress,
    /// 0x03
    IllegalDataValue,
    /// 0x04
    ServerDeviceFailure,
    /// 0x05
    Acknowledge,
    /// 0x06
    ServerDeviceBusy,
    /// 0x08
    MemoryParityError,
    /// 0x0A
    GatewayPathUnavailable,
    /// 0x0B
    GatewayTargetDeviceFailedToRespond,
    /// Any other code.
    Other(u8),
}

impl ExceptionCode {
    /// From the code on the wire.
    pub const fn from_code(code: u8) -> Self {
        match code {
            0x01 => ExceptionCode::IllegalFunction,
            0x02 => ExceptionCode::IllegalDataAddress,
            0x03 => ExceptionCode::IllegalDataValue,
            0x04 => ExceptionCode::ServerDeviceFailure,
            0x05 => ExceptionCode::Acknowledge,
            0x06 => ExceptionCode::ServerDeviceBusy,
            0x08 => ExceptionCode::MemoryParityError,
            0x0A => ExceptionCode::GatewayPathUnavailable,
            0x0B => ExceptionCode::GatewayTargetDeviceFailedToRespond,
            other => ExceptionCode::Other(other),
        }
    }

    /// The code on the wire.
    pub const fn code(self) -> u8 {
        match self {
            ExceptionCode::IllegalFunction => 0x01,
            ExceptionCode::IllegalDataAddress => 0x02,
            ExceptionCode::IllegalDataValue => 0x03,
            ExceptionCode::ServerDeviceFailure => 0x04,
            ExceptionCode::Acknowledge => 0x05,
            ExceptionCode::ServerDeviceBusy => 0x06,
            ExceptionCode::MemoryParityError => 0x08,
            ExceptionCode::GatewayPathUnavailable => 0x0A,
            ExceptionCode::GatewayTargetDeviceFailedToRespond => 0x0B,
            ExceptionCode::Other(c) => c,
        }
    }

    /// The spec's name.
    pub const fn name(self) -> &'static str {
        match self {
            ExceptionCode::IllegalFunction => "IllegalFunction",
            ExceptionCode::IllegalDataAddress => "IllegalDataAddress",
            ExceptionCode::IllegalDataValue => "IllegalDataValue",
            ExceptionCode::ServerDeviceFailure => "ServerDeviceFailure",
            ExceptionCode::Acknowledge => "Acknowledge",
            ExceptionCode::ServerDeviceBusy => "ServerDeviceBusy",
            ExceptionCode::MemoryParityError => "MemoryParityError",
            ExceptionCode::GatewayPathUnavailable => "GatewayPathUnavailable",
            ExceptionCode::GatewayTargetDeviceFailedToRespond => {
                "GatewayTargetDeviceFailedToRespond"
            }
            ExceptionCode::Other(_) => "unknown exception",
        }
    }
}

impl fmt::Display for ExceptionCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#04x} {}", self.code(), self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_stop_at_the_spec_limits_and_the_end_of_the_table() {
        let cases = [
            (FunctionCode::ReadCoils, 0, 2000, Some(2000)),
            (FunctionCode::ReadCoils, 0, 2001, None),
            (FunctionCode::ReadInputRegisters, 0, 125, Some(125)),
            (FunctionCode::ReadHoldingRegisters, 0, 126, None),
            (FunctionCode::WriteMultipleCoils, 0, 1968, Some(1968)),
            (FunctionCode::WriteMultipleCoils, 0, 1969, None),
            (FunctionCode::WriteMultipleRegisters, 0, 123, Some(123)),
            (FunctionCode::WriteMultipleRegisters, 0, 124, None),
            (FunctionCode::WriteSingleRegister, 7, 1, Some(1)),
            (FunctionCode::WriteSingleRegister, 7, 2, None),
            (FunctionCode::ReadInputRegisters, 0, 0, None),
            (FunctionCode::ReadInputRegisters, 65_535, 1, Some(1)),
            (FunctionCode::ReadInputRegisters, 65_535, 2, None),
            (FunctionCode::ReadCoils, 0, usize::MAX, None),
        ];
        for (function, address, quantity, expected) in cases {
            assert_eq!(
                function.checked_quantity(address, quantity),
                expected,
                "{function} {address} {quantity}"
            );
        }
    }

    #[test]
    fn tables_know_their_functions() {
        for table in Table::ALL {
            assert_eq!(Table::from_name(table.name()), Some(table));
            assert_eq!(Table::ALL[table.index()], table);
            let functions = table.functions();
            assert!(functions.contains(&FunctionCode::read(table)), "{table}");
            assert_eq!(
                FunctionCode::write_multiple(table).is_some(),
                table.writable(),
                "{table}"
            );
            if let Some(write) = FunctionCode::write_multiple(table) {
                assert!(functions.contains(&write), "{table}");
            }
        }
        assert_eq!(Table::from_name("coils"), None);
    }

    #[test]
    fn exception_codes_round_trip() {
        for code in 0..=u8::MAX {
            assert_eq!(ExceptionCode::from_code(code).code(), code);
        }
    }
}
