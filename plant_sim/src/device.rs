//! The simulated device: the [`Plant`] behind its register bank (the layout of
//! [`crate::layout`]), a heartbeat watchdog and a clock mode.
//!
//! [`Device`] offers a synchronous, allocation-free request API, one method per Modbus
//! function (Modbus Application Protocol Specification V1.1b3, section 6): the TCP server
//! ([`crate::server`]) decodes a request and calls exactly these methods, and the in-process
//! co-simulation calls them directly, so both run the same checks and the same encoding.
//!
//! # Checks, in the order of the spec's state diagrams (section 6.1-6.12)
//! 1. quantity: 0 or above the function's limit (2000 bits read, 125 registers read,
//!    1968 coils write, 123 registers write) is [`Exception::IllegalDataValue`] (03);
//! 2. address: the range `address .. address + quantity` is computed with `checked_add`;
//!    any address of it outside the table is [`Exception::IllegalDataAddress`] (02). The tables
//!    are dense (tested in `layout`), so "inside the table" is "mapped". Writing a read-only
//!    table (discrete inputs, input registers; only reachable through [`Device::write_bits`] /
//!    [`Device::write_registers`], Modbus has no such function) is also 02;
//! 3. value: a write that includes the STEP register while the clock is realtime is
//!    [`Exception::IllegalDataValue`] (03).
//!
//! A refused request changes nothing: every check runs before the first value is stored.
//!
//! # Encoding (input registers)
//! Levels 0.01 %, weight g, speeds rpm, power 0.1 W (u16, rounded to nearest); energies 0.1 J,
//! volumes mL, plant time ms (u32, rounded, wrapping modulo 2^32 like a real meter, high word
//! at the lower address). A value that is not finite or does not fit its register never
//! panics: NaN reads 0, negative reads 0, a too large u16 reads 65535 (a u32 counter wraps);
//! the refresh that clamped anything sets [`status::VALUE_CLAMPED`] in the status word.
//! The bank is refreshed after every [`Device::advance`] and every write, so a read always
//! returns one consistent snapshot (two separate requests may straddle a step).
//!
//! # Watchdog
//! With a watchdog time `T` (default [`DEFAULT_WATCHDOG_MS`] in realtime, off in lockstep), the
//! device trips when the HEARTBEAT holding register has not changed for `T` of plant time
//! (checked after every integration step). On the trip all actuators go off
//! (`plant.set_commands(Commands::default())`), the coils and the belt setpoint are reset to 0
//! (so reads show the fail-safe state, and nothing restarts unexpectedly: compare the
//! restart rule of IEC 60204-1 section 7.5), and the WATCHDOG_TRIPPED discrete input and the
//! status bit are set. Outputs written while tripped are stored but not applied. The first
//! heartbeat write with a *different* value releases the trip and applies the outputs
//! commanded at that moment; the runtime writes its whole output image before the heartbeat
//! every scan, so it resumes within one scan.
//!
//! # Lockstep
//! Writing N to the STEP holding register advances exactly N integration steps before the
//! write returns (values written in the same FC 16 request at lower addresses, e.g. setpoint
//! and heartbeat, apply first). STEP always reads 0.
//!
//! # Panics
//! None: every index is derived from a range checked against the table length.

use std::str::FromStr;
use std::sync::{Arc, Mutex};

use crate::layout::{
    self, Table, coil, discrete_input as di, holding_register as hr, input_register as ir, status,
};
use crate::plant::{Commands, Plant};
use crate::scenario::Scenario;

/// Largest quantity of one read of coils or discrete inputs (spec 6.1, 6.2: 0x07D0).
pub const MAX_READ_BITS: u16 = 2000;
/// Largest quantity of one read of holding or input registers (spec 6.3, 6.4: 0x007D).
pub const MAX_READ_REGISTERS: u16 = 125;
/// Largest quantity of one Write Multiple Coils (spec 6.11: 0x07B0).
pub const MAX_WRITE_COILS: u16 = 1968;
/// Largest quantity of one Write Multiple Registers (spec 6.12: 0x007B).
pub const MAX_WRITE_REGISTERS: u16 = 123;
/// Default heartbeat watchdog time in realtime mode, ms of plant time.
pub const DEFAULT_WATCHDOG_MS: u32 = 500;

const COILS: usize = coil::COUNT as usize;
const DISCRETE_INPUTS: usize = di::COUNT as usize;
const INPUT_REGISTERS: usize = ir::COUNT as usize;
const HOLDING_REGISTERS: usize = hr::COUNT as usize;

/// A Modbus exception response (spec section 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Exception {
    /// 01: the function code is not supported.
    #[error("illegal function (exception 01)")]
    IllegalFunction,
    /// 02: an address of the requested range is not mapped or not writable.
    #[error("illegal data address (exception 02)")]
    IllegalDataAddress,
    /// 03: the quantity is 0 or over the limit, or a value is not allowed now.
    #[error("illegal data value (exception 03)")]
    IllegalDataValue,
    /// 04: the device could not perform the request (e.g. its state lock was poisoned).
    #[error("server device failure (exception 04)")]
    ServerDeviceFailure,
}

impl Exception {
    /// The exception code on the wire.
    pub const fn code(self) -> u8 {
        match self {
            Exception::IllegalFunction => 0x01,
            Exception::IllegalDataAddress => 0x02,
            Exception::IllegalDataValue => 0x03,
            Exception::ServerDeviceFailure => 0x04,
        }
    }
}

/// How plant time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Plant time = speed × wall time; the plant steps on its own thread
    /// ([`crate::clock::RealtimeClock`]). The STEP register is refused.
    Realtime,
    /// Plant time advances only when a client writes the STEP register (or the in-process
    /// owner calls [`Device::advance`]); reproducible bit for bit.
    Lockstep,
}

impl ClockMode {
    /// The name used on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        }
    }
}

/// An unknown clock mode name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown clock mode {0:?}: expected \"realtime\" or \"lockstep\"")]
pub struct UnknownClockMode(pub String);

impl FromStr for ClockMode {
    type Err = UnknownClockMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(ClockMode::Realtime),
            "lockstep" => Ok(ClockMode::Lockstep),
            other => Err(UnknownClockMode(other.to_string())),
        }
    }
}

/// Device configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceConfig {
    /// Clock mode.
    pub clock: ClockMode,
    /// Heartbeat watchdog time in ms of plant time; `None` = off.
    pub watchdog_ms: Option<u32>,
}

impl DeviceConfig {
    /// The defaults for a clock mode: watchdog [`DEFAULT_WATCHDOG_MS`] in realtime, off in
    /// lockstep.
    pub const fn for_clock(clock: ClockMode) -> DeviceConfig {
        let watchdog_ms = match clock {
            ClockMode::Realtime => Some(DEFAULT_WATCHDOG_MS),
            ClockMode::Lockstep => None,
        };
        DeviceConfig { clock, watchdog_ms }
    }
}

/// The device shared between the server's connections and the realtime clock thread.
/// Hold the lock only for one request; never across an `.await`.
pub type SharedDevice = Arc<Mutex<Device>>;

/// The plant with its register bank, watchdog and clock mode. See the module docs.
#[derive(Debug)]
pub struct Device {
    plant: Plant,
    clock: ClockMode,
    watchdog_s: Option<f64>,
    count_air: bool,
    coils: [bool; COILS],
    discrete_inputs: [bool; DISCRETE_INPUTS],
    input_registers: [u16; INPUT_REGISTERS],
    holding_registers: [u16; HOLDING_REGISTERS],
    last_heartbeat_s: f64,
    tripped: bool,
    trips: u64,
    steps: u64,
}

/// Plant-time tolerance of the watchdog comparison, far below any integration step.
const WATCHDOG_EPS_S: f64 = 1e-9;

impl Device {
    /// A device running a fresh plant of `scenario`.
    pub fn new(scenario: &Scenario, config: DeviceConfig) -> Device {
        let plant = Plant::new(scenario);
        let mut device = Device {
            last_heartbeat_s: plant.time_s(),
            plant,
            clock: config.clock,
            watchdog_s: config.watchdog_ms.map(|ms| f64::from(ms) / 1000.0),
            count_air: scenario.count_air,
            coils: [false; COILS],
            discrete_inputs: [false; DISCRETE_INPUTS],
            input_registers: [0; INPUT_REGISTERS],
            holding_registers: [0; HOLDING_REGISTERS],
            tripped: false,
            trips: 0,
            steps: 0,
        };
        device.apply_commands();
        device.refresh();
        device
    }

    /// Wrap in the [`SharedDevice`] the server and the realtime clock take.
    pub fn into_shared(self) -> SharedDevice {
        Arc::new(Mutex::new(self))
    }

    /// The simulated plant (read-only: commands reach it only through the registers).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The clock mode.
    pub const fn clock(&self) -> ClockMode {
        self.clock
    }

    /// Whether the heartbeat watchdog is tripped now.
    pub const fn watchdog_tripped(&self) -> bool {
        self.tripped
    }

    /// How often the watchdog has tripped since the device started.
    pub const fn watchdog_trips(&self) -> u64 {
        self.trips
    }

    /// Integration steps done since the device started.
    pub const fn steps(&self) -> u64 {
        self.steps
    }

    /// Advance the plant `steps` integration steps, evaluating the watchdog after each, then
    /// refresh the register bank. This is the clocks' entry point in every mode (the realtime
    /// thread and the STEP register both end here).
    pub fn advance(&mut self, steps: u32) {
        for _ in 0..steps {
            self.plant.step();
            self.steps = self.steps.wrapping_add(1);
            if let Some(limit) = self.watchdog_s
                && !self.tripped
                && self.plant.time_s() - self.last_heartbeat_s + WATCHDOG_EPS_S >= limit
            {
                self.trip();
            }
        }
        self.refresh();
    }

    // ----- reads (FC 1, 2, 3, 4) -----

    /// Read Coils (FC 1): `out.len()` coils from `address`.
    pub fn read_coils(&self, address: u16, out: &mut [bool]) -> Result<(), Exception> {
        let r = checked_range(Table::Coil, address, out.len(), MAX_READ_BITS)?;
        out.copy_from_slice(&self.coils[r]);
        Ok(())
    }

    /// Read Discrete Inputs (FC 2).
    pub fn read_discrete_inputs(&self, address: u16, out: &mut [bool]) -> Result<(), Exception> {
        let r = checked_range(Table::DiscreteInput, address, out.len(), MAX_READ_BITS)?;
        out.copy_from_slice(&self.discrete_inputs[r]);
        Ok(())
    }

    /// Read Holding Registers (FC 3).
    pub fn read_holding_registers(&self, address: u16, out: &mut [u16]) -> Result<(), Exception> {
        let r = checked_range(
            Table::HoldingRegister,
            address,
            out.len(),
            MAX_READ_REGISTERS,
        )?;
        out.copy_from_slice(&self.holding_registers[r]);
        Ok(())
    }

    /// Read Input Registers (FC 4).
    pub fn read_input_registers(&self, address: u16, out: &mut [u16]) -> Result<(), Exception> {
        let r = checked_range(Table::InputRegister, address, out.len(), MAX_READ_REGISTERS)?;
        out.copy_from_slice(&self.input_registers[r]);
        Ok(())
    }

    // ----- writes (FC 5, 6, 15, 16) -----

    /// Write Single Coil (FC 5).
    pub fn write_single_coil(&mut self, address: u16, value: bool) -> Result<(), Exception> {
        self.write_coils_checked(address, &[value], 1)
    }

    /// Write Multiple Coils (FC 15).
    pub fn write_multiple_coils(&mut self, address: u16, values: &[bool]) -> Result<(), Exception> {
        self.write_coils_checked(address, values, MAX_WRITE_COILS)
    }

    /// Write Single Register (FC 6). Writing N to STEP advances N steps before returning.
    pub fn write_single_register(&mut self, address: u16, value: u16) -> Result<(), Exception> {
        self.write_registers_checked(address, &[value], 1)
    }

    /// Write Multiple Registers (FC 16). Values apply in address order; a STEP value in the
    /// range advances the plant after all of them are stored.
    pub fn write_multiple_registers(
        &mut self,
        address: u16,
        values: &[u16],
    ) -> Result<(), Exception> {
        self.write_registers_checked(address, values, MAX_WRITE_REGISTERS)
    }

    // ----- table-generic forms (for a block transport keyed by table) -----

    /// Read bits of a bit table; register tables are [`Exception::IllegalFunction`].
    pub fn read_bits(&self, table: Table, address: u16, out: &mut [bool]) -> Result<(), Exception> {
        match table {
            Table::Coil => self.read_coils(address, out),
            Table::DiscreteInput => self.read_discrete_inputs(address, out),
            Table::InputRegister | Table::HoldingRegister => Err(Exception::IllegalFunction),
        }
    }

    /// Read registers of a register table; bit tables are [`Exception::IllegalFunction`].
    pub fn read_registers(
        &self,
        table: Table,
        address: u16,
        out: &mut [u16],
    ) -> Result<(), Exception> {
        match table {
            Table::InputRegister => self.read_input_registers(address, out),
            Table::HoldingRegister => self.read_holding_registers(address, out),
            Table::Coil | Table::DiscreteInput => Err(Exception::IllegalFunction),
        }
    }

    /// Write bits: coils as FC 15; discrete inputs are read-only ([`Exception::IllegalDataAddress`]
    /// after the quantity check); register tables are [`Exception::IllegalFunction`].
    pub fn write_bits(
        &mut self,
        table: Table,
        address: u16,
        values: &[bool],
    ) -> Result<(), Exception> {
        match table {
            Table::Coil => self.write_multiple_coils(address, values),
            Table::DiscreteInput => {
                checked_quantity(values.len(), MAX_WRITE_COILS)?;
                Err(Exception::IllegalDataAddress)
            }
            Table::InputRegister | Table::HoldingRegister => Err(Exception::IllegalFunction),
        }
    }

    /// Write registers: holding registers as FC 16; input registers are read-only
    /// ([`Exception::IllegalDataAddress`] after the quantity check); bit tables are
    /// [`Exception::IllegalFunction`].
    pub fn write_registers(
        &mut self,
        table: Table,
        address: u16,
        values: &[u16],
    ) -> Result<(), Exception> {
        match table {
            Table::HoldingRegister => self.write_multiple_registers(address, values),
            Table::InputRegister => {
                checked_quantity(values.len(), MAX_WRITE_REGISTERS)?;
                Err(Exception::IllegalDataAddress)
            }
            Table::Coil | Table::DiscreteInput => Err(Exception::IllegalFunction),
        }
    }

    // ----- internals -----

    fn write_coils_checked(
        &mut self,
        address: u16,
        values: &[bool],
        max: u16,
    ) -> Result<(), Exception> {
        let r = checked_range(Table::Coil, address, values.len(), max)?;
        self.coils[r].copy_from_slice(values);
        self.apply_commands();
        self.refresh();
        Ok(())
    }

    fn write_registers_checked(
        &mut self,
        address: u16,
        values: &[u16],
        max: u16,
    ) -> Result<(), Exception> {
        let r = checked_range(Table::HoldingRegister, address, values.len(), max)?;
        let step_index = usize::from(hr::STEP);
        let steps = if r.contains(&step_index) {
            if self.clock == ClockMode::Realtime {
                return Err(Exception::IllegalDataValue);
            }
            values.get(step_index - r.start).copied()
        } else {
            None
        };
        for (index, &value) in r.zip(values) {
            match u16::try_from(index) {
                Ok(hr::BELT_CONVEYOR_SPEED_SETPOINT) => {
                    self.holding_registers[index] = value;
                }
                Ok(hr::HEARTBEAT) if self.holding_registers[index] != value => {
                    self.holding_registers[index] = value;
                    self.last_heartbeat_s = self.plant.time_s();
                    self.tripped = false;
                }
                // An unchanged heartbeat is no heartbeat; STEP reads 0 (its value is
                // consumed below).
                _ => {}
            }
        }
        self.apply_commands();
        match steps {
            Some(n) => self.advance(u32::from(n)),
            None => self.refresh(),
        }
        Ok(())
    }

    fn commanded(&self) -> Commands {
        Commands {
            belt_conveyor_rpm: f64::from(
                self.holding_registers[usize::from(hr::BELT_CONVEYOR_SPEED_SETPOINT)],
            ),
            vacuum_pump_1_on: self.coils[usize::from(coil::VACUUM_PUMP_1_ON)],
            vibration_conveyor_on: self.coils[usize::from(coil::VIBRATION_CONVEYOR_ON)],
            vacuum_pump_2_on: self.coils[usize::from(coil::VACUUM_PUMP_2_ON)],
        }
    }

    fn apply_commands(&mut self) {
        let commands = if self.tripped {
            Commands::default()
        } else {
            self.commanded()
        };
        self.plant.set_commands(commands);
    }

    fn trip(&mut self) {
        self.tripped = true;
        self.trips = self.trips.wrapping_add(1);
        self.coils = [false; COILS];
        self.holding_registers[usize::from(hr::BELT_CONVEYOR_SPEED_SETPOINT)] = 0;
        self.plant.set_commands(Commands::default());
    }

    /// Recompute the discrete inputs and input registers from the plant.
    fn refresh(&mut self) {
        let r = self.plant.readings();
        let m = self.plant.meters();
        let mut clamped = false;

        let d = &mut self.discrete_inputs;
        d[usize::from(di::BUFFER_1_EMPTY)] = r.buffer_1_empty;
        d[usize::from(di::BUFFER_1_FULL)] = r.buffer_1_full;
        d[usize::from(di::BUFFER_2_EMPTY)] = r.buffer_2_empty;
        d[usize::from(di::BUFFER_2_FULL)] = r.buffer_2_full;
        d[usize::from(di::BUFFER_3_EMPTY)] = r.buffer_3_empty;
        d[usize::from(di::BUFFER_3_FULL)] = r.buffer_3_full;
        d[usize::from(di::MINI_HOPPER_1_OVERFLOW)] = r.mini_hopper_1_overflow;
        d[usize::from(di::MINI_HOPPER_2_OVERFLOW)] = r.mini_hopper_2_overflow;
        d[usize::from(di::WATCHDOG_TRIPPED)] = self.tripped;
        d[usize::from(di::BELT_CONVEYOR_RUNNING)] = r.belt_conveyor_running;
        d[usize::from(di::VACUUM_PUMP_1_RUNNING)] = r.vacuum_pump_1_running;
        d[usize::from(di::VIBRATION_CONVEYOR_RUNNING)] = r.vibration_conveyor_running;
        d[usize::from(di::VACUUM_PUMP_2_RUNNING)] = r.vacuum_pump_2_running;

        let u16s = [
            (ir::MINI_HOPPER_1_LEVEL, r.mini_hopper_1_level_pct, 0.01),
            (ir::MINI_HOPPER_2_LEVEL, r.mini_hopper_2_level_pct, 0.01),
            (ir::BUFFER_1_LEVEL, r.buffer_1_level_pct, 0.01),
            (ir::BUFFER_2_LEVEL, r.buffer_2_level_pct, 0.01),
            (ir::BUFFER_3_WEIGHT, r.buffer_3_weight_kg, 0.001),
            (ir::BELT_CONVEYOR_SPEED, r.belt_conveyor_rpm, 1.0),
            (ir::ROTARY_FEEDER_SPEED, r.rotary_feeder_rpm, 1.0),
            (ir::BELT_CONVEYOR_POWER, r.power_w.belt_conveyor, 0.1),
            (
                ir::VIBRATION_CONVEYOR_POWER,
                r.power_w.vibration_conveyor,
                0.1,
            ),
            (ir::VACUUM_PUMP_1_POWER, r.power_w.vacuum_pump_1, 0.1),
            (ir::VACUUM_PUMP_2_POWER, r.power_w.vacuum_pump_2, 0.1),
            (ir::ROTARY_FEEDER_POWER, r.power_w.rotary_feeder, 0.1),
            (ir::BUFFER_3_LEVEL, r.buffer_3_level_pct, 0.01),
        ];
        for (address, value, scale) in u16s {
            self.input_registers[usize::from(address)] = encode_u16(value / scale, &mut clamped);
        }
        let now_s = self.plant.time_s();
        let modules = m.electrical_j.per_module();
        let u32s = [
            (ir::PLANT_TIME, now_s, 0.001),
            (ir::ENERGY_BELT_CONVEYOR, m.electrical_j.belt_conveyor, 0.1),
            (
                ir::ENERGY_VIBRATION_CONVEYOR,
                m.electrical_j.vibration_conveyor,
                0.1,
            ),
            (ir::ENERGY_VACUUM_PUMP_1, m.electrical_j.vacuum_pump_1, 0.1),
            (ir::ENERGY_VACUUM_PUMP_2, m.electrical_j.vacuum_pump_2, 0.1),
            (ir::ENERGY_ROTARY_FEEDER, m.electrical_j.rotary_feeder, 0.1),
            (
                ir::AIR_ENERGY_VIBRATION_CONVEYOR,
                m.air_j.vibration_conveyor,
                0.1,
            ),
            (ir::AIR_ENERGY_VACUUM_PUMP_1, m.air_j.vacuum_pump_1, 0.1),
            (ir::AIR_ENERGY_VACUUM_PUMP_2, m.air_j.vacuum_pump_2, 0.1),
            (ir::ENERGY_TOTAL, m.total_j(self.count_air), 0.1),
            (ir::VOLUME_DELIVERED, m.delivered_l, 0.001),
            (ir::VOLUME_SPILLED, m.spilled_total_l(), 0.001),
            (ir::VOLUME_SHORTFALL, m.shortfall_l, 0.001),
            (ir::VOLUME_SUPPLIED, m.supplied_l, 0.001),
            (ir::ENERGY_MODULE_1, modules[0], 0.1),
            (ir::ENERGY_MODULE_2, modules[1], 0.1),
            (ir::ENERGY_MODULE_3, modules[2], 0.1),
        ];
        for (address, value, scale) in u32s {
            let raw = encode_u32_wrapping(value / scale, &mut clamped);
            let [hi, lo] = split_u32(raw);
            let a = usize::from(address);
            self.input_registers[a] = hi;
            self.input_registers[a + 1] = lo;
        }
        let mut ignore = false;
        self.input_registers[usize::from(ir::HEARTBEAT_AGE)] =
            encode_u16((now_s - self.last_heartbeat_s) * 1000.0, &mut ignore);

        let mut word = 0;
        if self.tripped {
            word |= status::WATCHDOG_TRIPPED;
        }
        if self.clock == ClockMode::Lockstep {
            word |= status::LOCKSTEP;
        }
        if self.count_air {
            word |= status::AIR_COUNTED;
        }
        if clamped {
            word |= status::VALUE_CLAMPED;
        }
        self.input_registers[usize::from(ir::STATUS)] = word;
    }
}

/// Check a quantity against 1..=max (spec: otherwise exception 03).
pub(crate) fn checked_quantity(quantity: usize, max: u16) -> Result<u16, Exception> {
    match u16::try_from(quantity) {
        Ok(q) if q != 0 && q <= max => Ok(q),
        _ => Err(Exception::IllegalDataValue),
    }
}

/// Quantity check (03), then the range `address .. address + quantity` within the table (02).
fn checked_range(
    table: Table,
    address: u16,
    quantity: usize,
    max: u16,
) -> Result<core::ops::Range<usize>, Exception> {
    let quantity = checked_quantity(quantity, max)?;
    let end = address
        .checked_add(quantity)
        .ok_or(Exception::IllegalDataAddress)?;
    if end > layout::table_len(table) {
        return Err(Exception::IllegalDataAddress);
    }
    Ok(usize::from(address)..usize::from(end))
}

/// Round to the nearest u16; NaN and negatives read 0, too large reads 65535; `clamped` is set
/// when the value did not fit (a rounding to -0 is not a clamp).
fn encode_u16(raw: f64, clamped: &mut bool) -> u16 {
    let r = raw.round();
    if r.is_nan() || r < 0.0 {
        *clamped = true;
        0
    } else if r > f64::from(u16::MAX) {
        *clamped = true;
        u16::MAX
    } else {
        // In range and integral: the cast is exact.
        r as u16
    }
}

/// Round to the nearest integer modulo 2^32 (meter counters wrap); NaN, infinities and
/// negatives read 0 and set `clamped`.
fn encode_u32_wrapping(raw: f64, clamped: &mut bool) -> u32 {
    let r = raw.round();
    if !r.is_finite() || r < 0.0 {
        *clamped = true;
        0
    } else {
        // rem_euclid of an integral f64 by 2^32 is exact and in 0..2^32.
        r.rem_euclid(4_294_967_296.0) as u32
    }
}

/// High word first (the layout's [`layout::WordOrder::Big`]).
const fn split_u32(v: u32) -> [u16; 2] {
    [(v >> 16) as u16, v as u16]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn u16_encoding_rounds_and_clamps() {
        let cases = [
            (0.0, 0u16, false),
            (1234.4, 1234, false),
            (1234.5, 1235, false),
            (-0.4, 0, false),
            (-3.0, 0, true),
            (65535.4, 65535, false),
            (70000.0, 65535, true),
            (f64::NAN, 0, true),
            (f64::INFINITY, 65535, true),
            (f64::NEG_INFINITY, 0, true),
        ];
        for (raw, expected, flag) in cases {
            let mut clamped = false;
            assert_eq!(encode_u16(raw, &mut clamped), expected, "{raw}");
            assert_eq!(clamped, flag, "{raw}");
        }
    }

    #[test]
    fn u32_encoding_wraps_like_a_meter() {
        let cases = [
            (0.0, 0u32, false),
            (12_345.6, 12_346, false),
            (4_294_967_295.0, u32::MAX, false),
            (4_294_967_296.0, 0, false),
            (4_294_967_296.0 + 10.0, 10, false),
            (1e300, (1e300f64).rem_euclid(4_294_967_296.0) as u32, false),
            (-1.0, 0, true),
            (f64::NAN, 0, true),
            (f64::INFINITY, 0, true),
        ];
        for (raw, expected, flag) in cases {
            let mut clamped = false;
            assert_eq!(encode_u32_wrapping(raw, &mut clamped), expected, "{raw}");
            assert_eq!(clamped, flag, "{raw}");
        }
        assert_eq!(split_u32(0x1234_5678), [0x1234, 0x5678]);
    }

    #[test]
    fn ranges_check_quantity_before_address() {
        let cases = [
            // (table, address, quantity, max, expected)
            (Table::Coil, 0, 3, MAX_READ_BITS, Ok(0..3)),
            (
                Table::Coil,
                0,
                0,
                MAX_READ_BITS,
                Err(Exception::IllegalDataValue),
            ),
            (
                Table::Coil,
                999,
                0,
                MAX_READ_BITS,
                Err(Exception::IllegalDataValue),
            ),
            (
                Table::Coil,
                0,
                2001,
                MAX_READ_BITS,
                Err(Exception::IllegalDataValue),
            ),
            (
                Table::Coil,
                0,
                2000,
                MAX_READ_BITS,
                Err(Exception::IllegalDataAddress),
            ),
            (
                Table::Coil,
                2,
                2,
                MAX_READ_BITS,
                Err(Exception::IllegalDataAddress),
            ),
            (
                Table::Coil,
                u16::MAX,
                1,
                MAX_READ_BITS,
                Err(Exception::IllegalDataAddress),
            ),
            (Table::InputRegister, 0, 49, MAX_READ_REGISTERS, Ok(0..49)),
            (
                Table::InputRegister,
                48,
                2,
                MAX_READ_REGISTERS,
                Err(Exception::IllegalDataAddress),
            ),
            (
                Table::InputRegister,
                0,
                126,
                MAX_READ_REGISTERS,
                Err(Exception::IllegalDataValue),
            ),
            (
                Table::HoldingRegister,
                0,
                124,
                MAX_WRITE_REGISTERS,
                Err(Exception::IllegalDataValue),
            ),
            (
                Table::HoldingRegister,
                0,
                70_000,
                MAX_WRITE_REGISTERS,
                Err(Exception::IllegalDataValue),
            ),
        ];
        for (table, address, quantity, max, expected) in cases {
            assert_eq!(
                checked_range(table, address, quantity, max),
                expected,
                "{table:?} {address} {quantity}"
            );
        }
    }
}
