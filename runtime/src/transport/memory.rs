//! An in-memory register bank: four tables sized at construction, served as a [`Transport`].
//!
//! It answers like a device would: a request outside the spec's limits is refused before it
//! is "sent" ([`TransportError::InvalidRequest`]), a request past the end of a table gets the
//! exception IllegalDataAddress (spec section 7, code 0x02). It never allocates after
//! construction and never panics. [`MemoryBank::set_connected`] simulates a lost link.

use super::{
    BitTable, ExceptionCode, FunctionCode, Link, RegisterTable, Transport, TransportCounters,
    TransportError, check_request,
};
use crate::modbus::TABLE_ENTRIES;

/// Four Modbus tables in memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryBank {
    coils: Vec<bool>,
    discrete_inputs: Vec<bool>,
    input_registers: Vec<u16>,
    holding_registers: Vec<u16>,
    connected: bool,
    counters: TransportCounters,
}

impl MemoryBank {
    /// A bank with the given table sizes (entries, each capped at the 65536 addresses of a
    /// table), all zero / off. [`MemoryBank::for_map`] (with the I/O map
    /// in [`crate::io_map`]) sizes one for a map.
    pub fn new(
        coils: usize,
        discrete_inputs: usize,
        input_registers: usize,
        holding_registers: usize,
    ) -> Self {
        MemoryBank {
            coils: vec![false; coils.min(TABLE_ENTRIES)],
            discrete_inputs: vec![false; discrete_inputs.min(TABLE_ENTRIES)],
            input_registers: vec![0; input_registers.min(TABLE_ENTRIES)],
            holding_registers: vec![0; holding_registers.min(TABLE_ENTRIES)],
            connected: true,
            counters: TransportCounters::default(),
        }
    }

    /// The coils.
    pub fn coils(&self) -> &[bool] {
        &self.coils
    }
    /// The coils, for the device side.
    pub fn coils_mut(&mut self) -> &mut [bool] {
        &mut self.coils
    }
    /// The discrete inputs.
    pub fn discrete_inputs(&self) -> &[bool] {
        &self.discrete_inputs
    }
    /// The discrete inputs, for the device side.
    pub fn discrete_inputs_mut(&mut self) -> &mut [bool] {
        &mut self.discrete_inputs
    }
    /// The input registers.
    pub fn input_registers(&self) -> &[u16] {
        &self.input_registers
    }
    /// The input registers, for the device side.
    pub fn input_registers_mut(&mut self) -> &mut [u16] {
        &mut self.input_registers
    }
    /// The holding registers.
    pub fn holding_registers(&self) -> &[u16] {
        &self.holding_registers
    }
    /// The holding registers, for the device side.
    pub fn holding_registers_mut(&mut self) -> &mut [u16] {
        &mut self.holding_registers
    }

    /// Simulate losing (`false`) or regaining (`true`) the link. While down, every request
    /// fails with [`TransportError::Disconnected`] and [`Transport::poll_reconnect`] reports
    /// the link down with the next attempt due immediately.
    pub fn set_connected(&mut self, connected: bool) {
        if self.connected && !connected {
            self.counters.disconnects += 1;
        }
        self.connected = connected;
    }

    fn begin(
        &mut self,
        function: FunctionCode,
        address: u16,
        quantity: usize,
        len: usize,
    ) -> Result<std::ops::Range<usize>, TransportError> {
        let q = check_request(function, address, quantity)?;
        if !self.connected {
            return Err(TransportError::Disconnected { function });
        }
        self.counters.requests += 1;
        let start = usize::from(address);
        let end = start + usize::from(q);
        if end > len {
            self.counters.exceptions += 1;
            return Err(TransportError::Exception {
                function,
                code: ExceptionCode::IllegalDataAddress,
            });
        }
        Ok(start..end)
    }
}

impl Transport for MemoryBank {
    fn read_bits(
        &mut self,
        table: BitTable,
        address: u16,
        out: &mut [bool],
    ) -> Result<(), TransportError> {
        let function = FunctionCode::read_bits(table);
        let len = match table {
            BitTable::Coil => self.coils.len(),
            BitTable::DiscreteInput => self.discrete_inputs.len(),
        };
        let range = self.begin(function, address, out.len(), len)?;
        let src = match table {
            BitTable::Coil => &self.coils[range],
            BitTable::DiscreteInput => &self.discrete_inputs[range],
        };
        out.copy_from_slice(src);
        Ok(())
    }

    fn read_registers(
        &mut self,
        table: RegisterTable,
        address: u16,
        out: &mut [u16],
    ) -> Result<(), TransportError> {
        let function = FunctionCode::read_registers(table);
        let len = match table {
            RegisterTable::InputRegister => self.input_registers.len(),
            RegisterTable::HoldingRegister => self.holding_registers.len(),
        };
        let range = self.begin(function, address, out.len(), len)?;
        let src = match table {
            RegisterTable::InputRegister => &self.input_registers[range],
            RegisterTable::HoldingRegister => &self.holding_registers[range],
        };
        out.copy_from_slice(src);
        Ok(())
    }

    fn write_coils(&mut self, address: u16, values: &[bool]) -> Result<(), TransportError> {
        let len = self.coils.len();
        let range = self.begin(FunctionCode::WriteMultipleCoils, address, values.len(), len)?;
        self.coils[range].copy_from_slice(values);
        Ok(())
    }

    fn write_registers(&mut self, address: u16, values: &[u16]) -> Result<(), TransportError> {
        let len = self.holding_registers.len();
        let function = FunctionCode::WriteMultipleRegisters;
        let range = self.begin(function, address, values.len(), len)?;
        self.holding_registers[range].copy_from_slice(values);
        Ok(())
    }

    fn is_connected(&self) -> bool {
        self.connected
    }

    fn poll_reconnect(&mut self, now_ns: u64) -> Link {
        if self.connected {
            Link::Up
        } else {
            Link::Down {
                next_attempt_ns: now_ns,
            }
        }
    }

    fn counters(&self) -> TransportCounters {
        self.counters
    }
}
