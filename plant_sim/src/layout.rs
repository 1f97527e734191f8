//! The device manual: the simulator's fixed Modbus register layout.
//!
//! Like a real device, the simulator owns this layout; the runtime only knows it through
//! `io_map.toml`, which a test proves agrees with [`LAYOUT`]. Addresses are the 0-based
//! protocol addresses of the Modbus Application Protocol Specification V1.1b3 (section 4.4);
//! the 1-based "0xxxx/1xxxx/3xxxx/4xxxx" notation is derived by [`notation`].
//!
//! 32-bit values occupy two consecutive registers, high word first ([`WordOrder::Big`]).
//! Energy and volume counters are unsigned and wrap modulo 2^32 like real energy meters:
//! readers compute differences with `wrapping_sub`.
//!
//! Guarantees (tested below): addresses within a table never overlap, every table is dense
//! (every address below [`table_len`] belongs to an entry, so the device may treat "inside the
//! table" as "mapped"), every entry's span fits in the 16-bit address space, and only coils
//! and holding registers are writable. [`device_manual_table`] prints this layout; the repo's
//! `io_map.toml` is proved to agree with it by the root package's `tests/io_map_agrees.rs`.
//!
//! Encoding notes: the status word's bits are in [`status`]; `heartbeat_age` (IR 13) is the
//! plant time since the HEARTBEAT holding register last changed, so a client can see how close
//! the watchdog is to tripping.

/// A Modbus data table (Modbus spec section 4.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Table {
    /// Single-bit, read-write (FC 1, 5, 15).
    Coil,
    /// Single-bit, read-only (FC 2).
    DiscreteInput,
    /// 16-bit, read-only (FC 4).
    InputRegister,
    /// 16-bit, read-write (FC 3, 6, 16).
    HoldingRegister,
}

impl Table {
    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            Table::Coil => "coil",
            Table::DiscreteInput => "discrete_input",
            Table::InputRegister => "input_register",
            Table::HoldingRegister => "holding_register",
        }
    }

    /// The leading digit of the 1-based notation (0xxxx, 1xxxx, 3xxxx, 4xxxx).
    pub const fn notation_prefix(self) -> u32 {
        match self {
            Table::Coil => 0,
            Table::DiscreteInput => 1,
            Table::InputRegister => 3,
            Table::HoldingRegister => 4,
        }
    }

    /// Whether a Modbus client may write this table.
    pub const fn writable(self) -> bool {
        matches!(self, Table::Coil | Table::HoldingRegister)
    }

    /// Access as printed in the device manual: `R` or `R/W`.
    pub const fn access(self) -> &'static str {
        if self.writable() { "R/W" } else { "R" }
    }

    /// All four tables, in notation order.
    pub const ALL: [Table; 4] = [
        Table::Coil,
        Table::DiscreteInput,
        Table::InputRegister,
        Table::HoldingRegister,
    ];
}

/// The 1-based notation of a 0-based address, as PLC manuals print it: the table's digit,
/// then address + 1 (spec section 4.4: "element X is addressed X-1") in four digits, or in
/// five once address + 1 no longer fits in four (addresses above 9998: `410000`, never the
/// `50000` of digit × 10000 + address + 1, which would read as a fifth table).
pub fn notation(table: Table, address: u16) -> String {
    let number = u32::from(address) + 1;
    let width = if number > 9_999 { 5 } else { 4 };
    format!("{}{number:0width$}", table.notation_prefix())
}

/// The data type of a register entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    /// One bit (coils, discrete inputs).
    Bool,
    /// One unsigned 16-bit register.
    U16,
    /// Two registers, unsigned 32-bit.
    U32,
}

impl DataType {
    /// The name used in `io_map.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            DataType::Bool => "bool",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
        }
    }

    /// How many table entries (bits or 16-bit registers) a value occupies.
    pub const fn width(self) -> u16 {
        match self {
            DataType::Bool | DataType::U16 => 1,
            DataType::U32 => 2,
        }
    }
}

/// Word order of 32-bit values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WordOrder {
    /// High word at the lower address (the simulator's only order).
    Big,
}

/// One entry of the device manual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Register {
    /// Signal name, as in `io_map.toml`.
    pub name: &'static str,
    /// Table the entry lives in.
    pub table: Table,
    /// 0-based protocol address of the first (or only) entry.
    pub address: u16,
    /// Data type.
    pub data_type: DataType,
    /// Engineering value = raw × scale (offset is 0 for every simulator register).
    pub scale: f64,
    /// Engineering unit.
    pub unit: &'static str,
    /// What it is, in the plant's words.
    pub description: &'static str,
}

impl Register {
    /// The 1-based notation of the first entry, e.g. `40001` for holding register 0.
    pub fn notation(&self) -> String {
        notation(self.table, self.address)
    }

    /// Whether a Modbus client may write this entry.
    pub const fn writable(&self) -> bool {
        self.table.writable()
    }

    /// The 0-based protocol address of the entry's last table element (equal to
    /// [`Register::address`] for 1-element entries).
    pub const fn last_address(&self) -> u16 {
        // Cannot overflow: the layout test proves every span ends within its table.
        self.address + (self.data_type.width() - 1)
    }
}

macro_rules! reg {
    ($name:literal, $table:ident, $addr:literal, $ty:ident, $scale:expr, $unit:literal, $desc:literal) => {
        Register {
            name: $name,
            table: Table::$table,
            address: $addr,
            data_type: DataType::$ty,
            scale: $scale,
            unit: $unit,
            description: $desc,
        }
    };
}

/// Coil addresses (FC 1/5/15).
pub mod coil {
    /// Vacuum pump 1 on (mini hopper 1 -> buffer 2).
    pub const VACUUM_PUMP_1_ON: u16 = 0;
    /// Vibration conveyor on (buffer 2 -> mini hopper 2).
    pub const VIBRATION_CONVEYOR_ON: u16 = 1;
    /// Vacuum pump 2 on (mini hopper 2 -> dosing buffer 3).
    pub const VACUUM_PUMP_2_ON: u16 = 2;
    /// Number of coils.
    pub const COUNT: u16 = 3;
}

/// Discrete input addresses (FC 2).
pub mod discrete_input {
    /// Buffer 1 (container) level below the empty switch (20 %).
    pub const BUFFER_1_EMPTY: u16 = 0;
    /// Buffer 1 level at or above the full switch (80 %).
    pub const BUFFER_1_FULL: u16 = 1;
    /// Buffer 2 below the empty switch.
    pub const BUFFER_2_EMPTY: u16 = 2;
    /// Buffer 2 at or above the full switch.
    pub const BUFFER_2_FULL: u16 = 3;
    /// Dosing buffer 3 below the empty switch.
    pub const BUFFER_3_EMPTY: u16 = 4;
    /// Dosing buffer 3 at or above the full switch.
    pub const BUFFER_3_FULL: u16 = 5;
    /// Mini hopper 1 overflow switch.
    pub const MINI_HOPPER_1_OVERFLOW: u16 = 6;
    /// Mini hopper 2 overflow switch.
    pub const MINI_HOPPER_2_OVERFLOW: u16 = 7;
    /// Heartbeat watchdog tripped: all actuators forced off.
    pub const WATCHDOG_TRIPPED: u16 = 8;
    /// Belt conveyor running (feedback).
    pub const BELT_CONVEYOR_RUNNING: u16 = 9;
    /// Vacuum pump 1 running (feedback).
    pub const VACUUM_PUMP_1_RUNNING: u16 = 10;
    /// Vibration conveyor running (feedback).
    pub const VIBRATION_CONVEYOR_RUNNING: u16 = 11;
    /// Vacuum pump 2 running (feedback).
    pub const VACUUM_PUMP_2_RUNNING: u16 = 12;
    /// Number of discrete inputs.
    pub const COUNT: u16 = 13;
}

/// Input register addresses (FC 4).
pub mod input_register {
    /// Mini hopper 1 level, 0.01 %.
    pub const MINI_HOPPER_1_LEVEL: u16 = 0;
    /// Mini hopper 2 level, 0.01 %.
    pub const MINI_HOPPER_2_LEVEL: u16 = 1;
    /// Buffer 1 level, 0.01 %.
    pub const BUFFER_1_LEVEL: u16 = 2;
    /// Buffer 2 level, 0.01 %.
    pub const BUFFER_2_LEVEL: u16 = 3;
    /// Dosing buffer 3 weight, g.
    pub const BUFFER_3_WEIGHT: u16 = 4;
    /// Belt conveyor actual speed, rpm.
    pub const BELT_CONVEYOR_SPEED: u16 = 5;
    /// Rotary feeder actual speed, rpm.
    pub const ROTARY_FEEDER_SPEED: u16 = 6;
    /// Belt conveyor electrical power, 0.1 W.
    pub const BELT_CONVEYOR_POWER: u16 = 7;
    /// Vibration conveyor electrical power, 0.1 W.
    pub const VIBRATION_CONVEYOR_POWER: u16 = 8;
    /// Vacuum pump 1 electrical power, 0.1 W.
    pub const VACUUM_PUMP_1_POWER: u16 = 9;
    /// Vacuum pump 2 electrical power, 0.1 W.
    pub const VACUUM_PUMP_2_POWER: u16 = 10;
    /// Rotary feeder electrical power, 0.1 W.
    pub const ROTARY_FEEDER_POWER: u16 = 11;
    /// Status word, see [`status`](super::status) for the bits.
    pub const STATUS: u16 = 12;
    /// Plant time since the heartbeat register last changed, ms, saturating at 65535.
    pub const HEARTBEAT_AGE: u16 = 13;
    /// Plant time, ms (u32, 2 registers).
    pub const PLANT_TIME: u16 = 14;
    /// Belt conveyor electrical energy, 0.1 J (u32).
    pub const ENERGY_BELT_CONVEYOR: u16 = 16;
    /// Vibration conveyor electrical energy, 0.1 J (u32).
    pub const ENERGY_VIBRATION_CONVEYOR: u16 = 18;
    /// Vacuum pump 1 electrical energy, 0.1 J (u32).
    pub const ENERGY_VACUUM_PUMP_1: u16 = 20;
    /// Vacuum pump 2 electrical energy, 0.1 J (u32).
    pub const ENERGY_VACUUM_PUMP_2: u16 = 22;
    /// Rotary feeder electrical energy, 0.1 J (u32).
    pub const ENERGY_ROTARY_FEEDER: u16 = 24;
    /// Vibration conveyor instrument air, electrical-equivalent, 0.1 J (u32).
    pub const AIR_ENERGY_VIBRATION_CONVEYOR: u16 = 26;
    /// Vacuum pump 1 instrument air, electrical-equivalent, 0.1 J (u32).
    pub const AIR_ENERGY_VACUUM_PUMP_1: u16 = 28;
    /// Vacuum pump 2 instrument air, electrical-equivalent, 0.1 J (u32).
    pub const AIR_ENERGY_VACUUM_PUMP_2: u16 = 30;
    /// Total counted energy (electrical + air when counted), 0.1 J (u32).
    pub const ENERGY_TOTAL: u16 = 32;
    /// Volume delivered by the rotary feeder, mL (u32).
    pub const VOLUME_DELIVERED: u16 = 34;
    /// Volume spilled, all elements, mL (u32).
    pub const VOLUME_SPILLED: u16 = 36;
    /// Demand shortfall, mL (u32).
    pub const VOLUME_SHORTFALL: u16 = 38;
    /// Volume supplied into buffer 1, mL (u32).
    pub const VOLUME_SUPPLIED: u16 = 40;
    /// Dosing buffer 3 level, 0.01 % (from the weighing, like the lab's level display).
    pub const BUFFER_3_LEVEL: u16 = 42;
    /// Module 1 electrical energy (belt conveyor), 0.1 J (u32): a plant metered per module
    /// reads these three instead of the per-drive counters.
    pub const ENERGY_MODULE_1: u16 = 43;
    /// Module 2 electrical energy (vacuum pump 1 + vibration conveyor), 0.1 J (u32).
    pub const ENERGY_MODULE_2: u16 = 45;
    /// Module 3 electrical energy (vacuum pump 2 + rotary feeder), 0.1 J (u32).
    pub const ENERGY_MODULE_3: u16 = 47;
    /// Number of input registers.
    pub const COUNT: u16 = 49;
}

/// Holding register addresses (FC 3/6/16).
pub mod holding_register {
    /// Belt conveyor speed setpoint, rpm (0 = off; otherwise clamped to the belt's range).
    pub const BELT_CONVEYOR_SPEED_SETPOINT: u16 = 0;
    /// Runtime heartbeat: any change within the watchdog time keeps the actuators enabled.
    pub const HEARTBEAT: u16 = 1;
    /// Lockstep step request: writing N advances the plant exactly N integration steps;
    /// the write is answered when they are done. Reads 0. Refused (IllegalDataValue) when the
    /// clock is realtime.
    pub const STEP: u16 = 2;
    /// Number of holding registers.
    pub const COUNT: u16 = 3;
}

/// Bits of the status input register ([`input_register::STATUS`]).
pub mod status {
    /// The heartbeat watchdog has tripped; all actuators are forced off.
    pub const WATCHDOG_TRIPPED: u16 = 1 << 0;
    /// The device runs the lockstep clock (plant time advances only through the STEP register).
    pub const LOCKSTEP: u16 = 1 << 1;
    /// Instrument air is counted in `energy_total` (paper eq. 31-33).
    pub const AIR_COUNTED: u16 = 1 << 2;
    /// At the last refresh at least one value was not finite or outside its register's range
    /// and was clamped (NaN reads as 0, negative as 0, too large as the register's maximum).
    pub const VALUE_CLAMPED: u16 = 1 << 3;
}

/// The whole device manual, in table and address order.
pub const LAYOUT: &[Register] = &[
    reg!(
        "vacuum_pump_1_on",
        Coil,
        0,
        Bool,
        1.0,
        "",
        "vacuum pump 1 on: mini hopper 1 -> buffer 2"
    ),
    reg!(
        "vibration_conveyor_on",
        Coil,
        1,
        Bool,
        1.0,
        "",
        "vibration conveyor on: buffer 2 -> mini hopper 2"
    ),
    reg!(
        "vacuum_pump_2_on",
        Coil,
        2,
        Bool,
        1.0,
        "",
        "vacuum pump 2 on: mini hopper 2 -> dosing buffer 3"
    ),
    reg!(
        "buffer_1_empty",
        DiscreteInput,
        0,
        Bool,
        1.0,
        "",
        "buffer 1 (container) below empty switch (20 %)"
    ),
    reg!(
        "buffer_1_full",
        DiscreteInput,
        1,
        Bool,
        1.0,
        "",
        "buffer 1 at or above full switch (80 %)"
    ),
    reg!(
        "buffer_2_empty",
        DiscreteInput,
        2,
        Bool,
        1.0,
        "",
        "buffer 2 below empty switch (20 %)"
    ),
    reg!(
        "buffer_2_full",
        DiscreteInput,
        3,
        Bool,
        1.0,
        "",
        "buffer 2 at or above full switch (80 %)"
    ),
    reg!(
        "buffer_3_empty",
        DiscreteInput,
        4,
        Bool,
        1.0,
        "",
        "dosing buffer 3 below empty switch (20 %)"
    ),
    reg!(
        "buffer_3_full",
        DiscreteInput,
        5,
        Bool,
        1.0,
        "",
        "dosing buffer 3 at or above full switch (80 %)"
    ),
    reg!(
        "mini_hopper_1_overflow",
        DiscreteInput,
        6,
        Bool,
        1.0,
        "",
        "mini hopper 1 overflow switch"
    ),
    reg!(
        "mini_hopper_2_overflow",
        DiscreteInput,
        7,
        Bool,
        1.0,
        "",
        "mini hopper 2 overflow switch"
    ),
    reg!(
        "watchdog_tripped",
        DiscreteInput,
        8,
        Bool,
        1.0,
        "",
        "heartbeat watchdog tripped, actuators forced off"
    ),
    reg!(
        "belt_conveyor_running",
        DiscreteInput,
        9,
        Bool,
        1.0,
        "",
        "belt conveyor running"
    ),
    reg!(
        "vacuum_pump_1_running",
        DiscreteInput,
        10,
        Bool,
        1.0,
        "",
        "vacuum pump 1 running"
    ),
    reg!(
        "vibration_conveyor_running",
        DiscreteInput,
        11,
        Bool,
        1.0,
        "",
        "vibration conveyor running"
    ),
    reg!(
        "vacuum_pump_2_running",
        DiscreteInput,
        12,
        Bool,
        1.0,
        "",
        "vacuum pump 2 running"
    ),
    reg!(
        "mini_hopper_1_level",
        InputRegister,
        0,
        U16,
        0.01,
        "%",
        "mini hopper 1 level"
    ),
    reg!(
        "mini_hopper_2_level",
        InputRegister,
        1,
        U16,
        0.01,
        "%",
        "mini hopper 2 level"
    ),
    reg!(
        "buffer_1_level",
        InputRegister,
        2,
        U16,
        0.01,
        "%",
        "buffer 1 (container) level"
    ),
    reg!(
        "buffer_2_level",
        InputRegister,
        3,
        U16,
        0.01,
        "%",
        "buffer 2 level"
    ),
    reg!(
        "buffer_3_weight",
        InputRegister,
        4,
        U16,
        0.001,
        "kg",
        "dosing buffer 3 weight"
    ),
    reg!(
        "belt_conveyor_speed",
        InputRegister,
        5,
        U16,
        1.0,
        "rpm",
        "belt conveyor actual speed"
    ),
    reg!(
        "rotary_feeder_speed",
        InputRegister,
        6,
        U16,
        1.0,
        "rpm",
        "rotary feeder actual speed"
    ),
    reg!(
        "belt_conveyor_power",
        InputRegister,
        7,
        U16,
        0.1,
        "W",
        "belt conveyor electrical power"
    ),
    reg!(
        "vibration_conveyor_power",
        InputRegister,
        8,
        U16,
        0.1,
        "W",
        "vibration conveyor electrical power"
    ),
    reg!(
        "vacuum_pump_1_power",
        InputRegister,
        9,
        U16,
        0.1,
        "W",
        "vacuum pump 1 electrical power"
    ),
    reg!(
        "vacuum_pump_2_power",
        InputRegister,
        10,
        U16,
        0.1,
        "W",
        "vacuum pump 2 electrical power"
    ),
    reg!(
        "rotary_feeder_power",
        InputRegister,
        11,
        U16,
        0.1,
        "W",
        "rotary feeder electrical power"
    ),
    reg!(
        "status",
        InputRegister,
        12,
        U16,
        1.0,
        "",
        "bit 0 watchdog tripped, bit 1 lockstep, bit 2 air counted, bit 3 value clamped"
    ),
    reg!(
        "heartbeat_age",
        InputRegister,
        13,
        U16,
        0.001,
        "s",
        "plant time since the heartbeat last changed (saturates at 65.535 s)"
    ),
    reg!(
        "plant_time",
        InputRegister,
        14,
        U32,
        0.001,
        "s",
        "plant time"
    ),
    reg!(
        "energy_belt_conveyor",
        InputRegister,
        16,
        U32,
        0.1,
        "J",
        "belt conveyor electrical energy"
    ),
    reg!(
        "energy_vibration_conveyor",
        InputRegister,
        18,
        U32,
        0.1,
        "J",
        "vibration conveyor electrical energy"
    ),
    reg!(
        "energy_vacuum_pump_1",
        InputRegister,
        20,
        U32,
        0.1,
        "J",
        "vacuum pump 1 electrical energy"
    ),
    reg!(
        "energy_vacuum_pump_2",
        InputRegister,
        22,
        U32,
        0.1,
        "J",
        "vacuum pump 2 electrical energy"
    ),
    reg!(
        "energy_rotary_feeder",
        InputRegister,
        24,
        U32,
        0.1,
        "J",
        "rotary feeder electrical energy"
    ),
    reg!(
        "air_energy_vibration_conveyor",
        InputRegister,
        26,
        U32,
        0.1,
        "J",
        "vibration conveyor instrument air, electrical equivalent"
    ),
    reg!(
        "air_energy_vacuum_pump_1",
        InputRegister,
        28,
        U32,
        0.1,
        "J",
        "vacuum pump 1 instrument air, electrical equivalent"
    ),
    reg!(
        "air_energy_vacuum_pump_2",
        InputRegister,
        30,
        U32,
        0.1,
        "J",
        "vacuum pump 2 instrument air, electrical equivalent"
    ),
    reg!(
        "energy_total",
        InputRegister,
        32,
        U32,
        0.1,
        "J",
        "total counted energy (electrical + air if counted)"
    ),
    reg!(
        "volume_delivered",
        InputRegister,
        34,
        U32,
        0.001,
        "L",
        "volume delivered by the rotary feeder"
    ),
    reg!(
        "volume_spilled",
        InputRegister,
        36,
        U32,
        0.001,
        "L",
        "volume spilled, all elements"
    ),
    reg!(
        "volume_shortfall",
        InputRegister,
        38,
        U32,
        0.001,
        "L",
        "demand shortfall"
    ),
    reg!(
        "volume_supplied",
        InputRegister,
        40,
        U32,
        0.001,
        "L",
        "volume supplied into buffer 1"
    ),
    reg!(
        "buffer_3_level",
        InputRegister,
        42,
        U16,
        0.01,
        "%",
        "dosing buffer 3 level (from the weighing)"
    ),
    reg!(
        "energy_module_1",
        InputRegister,
        43,
        U32,
        0.1,
        "J",
        "module 1 electrical energy: belt conveyor"
    ),
    reg!(
        "energy_module_2",
        InputRegister,
        45,
        U32,
        0.1,
        "J",
        "module 2 electrical energy: vacuum pump 1 + vibration conveyor"
    ),
    reg!(
        "energy_module_3",
        InputRegister,
        47,
        U32,
        0.1,
        "J",
        "module 3 electrical energy: vacuum pump 2 + rotary feeder"
    ),
    reg!(
        "belt_conveyor_speed_setpoint",
        HoldingRegister,
        0,
        U16,
        1.0,
        "rpm",
        "belt conveyor speed setpoint, 0 = off"
    ),
    reg!(
        "heartbeat",
        HoldingRegister,
        1,
        U16,
        1.0,
        "",
        "runtime heartbeat (watchdog)"
    ),
    reg!(
        "step",
        HoldingRegister,
        2,
        U16,
        1.0,
        "steps",
        "lockstep: write N to advance N steps, answered when done; reads 0"
    ),
];

/// The device manual as a fixed-width text table (what `ecoscan sim --print-registers` prints):
/// 0-based protocol address, 1-based 0xxxx/1xxxx/3xxxx/4xxxx notation, table, name, type,
/// scale, unit, access and description; one line per entry, in table and address order.
pub fn device_manual_table() -> String {
    use core::fmt::Write as _;
    let header = [
        "address",
        "notation",
        "table",
        "name",
        "type",
        "scale",
        "unit",
        "access",
        "description",
    ];
    let rows: Vec<[String; 9]> = LAYOUT
        .iter()
        .map(|r| {
            let (address, one_based) = if r.data_type.width() == 1 {
                (r.address.to_string(), r.notation())
            } else {
                (
                    format!("{}-{}", r.address, r.last_address()),
                    format!("{}-{}", r.notation(), notation(r.table, r.last_address())),
                )
            };
            let ty = match r.data_type {
                DataType::U32 => "u32 (high word first)".to_string(),
                other => other.name().to_string(),
            };
            [
                address,
                one_based,
                r.table.name().to_string(),
                r.name.to_string(),
                ty,
                format!("{}", r.scale),
                if r.unit.is_empty() { "-" } else { r.unit }.to_string(),
                r.table.access().to_string(),
                r.description.to_string(),
            ]
        })
        .collect();
    let mut widths = header.map(str::len);
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row.iter()) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: &[&str]| {
        let mut text = String::new();
        for (i, (cell, w)) in cells.iter().zip(widths.iter()).enumerate() {
            if i + 1 == cells.len() {
                text.push_str(cell);
            } else {
                let _ = write!(text, "{cell:<w$}  ");
            }
        }
        out.push_str(text.trim_end());
        out.push('\n');
    };
    line(&header);
    let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
    line(&rule.iter().map(String::as_str).collect::<Vec<_>>());
    for row in &rows {
        line(&row.iter().map(String::as_str).collect::<Vec<_>>());
    }
    out
}

/// Look a register up by name.
pub fn by_name(name: &str) -> Option<&'static Register> {
    LAYOUT.iter().find(|r| r.name == name)
}

/// Number of entries of a table.
pub const fn table_len(table: Table) -> u16 {
    match table {
        Table::Coil => coil::COUNT,
        Table::DiscreteInput => discrete_input::COUNT,
        Table::InputRegister => input_register::COUNT,
        Table::HoldingRegister => holding_register::COUNT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_do_not_overlap_and_fit_their_table() {
        for table in Table::ALL {
            let mut used = vec![false; usize::from(table_len(table))];
            for r in LAYOUT.iter().filter(|r| r.table == table) {
                let end = r
                    .address
                    .checked_add(r.data_type.width())
                    .expect("address overflow");
                assert!(
                    end <= table_len(table),
                    "{} past the end of {}",
                    r.name,
                    table.name()
                );
                for a in r.address..end {
                    assert!(!used[usize::from(a)], "{} overlaps at {}", r.name, a);
                    used[usize::from(a)] = true;
                }
            }
            // Dense tables: the device treats a range as mapped iff it ends within the
            // table, which is only right if there are no gaps.
            let gaps: Vec<usize> = (0..used.len()).filter(|&a| !used[a]).collect();
            assert!(
                gaps.is_empty(),
                "{} has unmapped gaps at {gaps:?}",
                table.name()
            );
        }
    }

    #[test]
    fn manual_table_lists_every_entry_with_both_notations() {
        let text = device_manual_table();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines.len(),
            LAYOUT.len() + 2,
            "header + rule + one line per entry"
        );
        let cases = [
            ("vacuum_pump_1_on", "0", "00001", "R/W"),
            ("watchdog_tripped", "8", "10009", "R"),
            ("plant_time", "14-15", "30015-30016", "R"),
            ("volume_supplied", "40-41", "30041-30042", "R"),
            ("step", "2", "40003", "R/W"),
        ];
        for (name, address, notation, access) in cases {
            let line = lines
                .iter()
                .find(|l| l.split_whitespace().nth(3) == Some(name))
                .unwrap_or_else(|| panic!("{name} missing"));
            let cells: Vec<&str> = line.split_whitespace().collect();
            assert_eq!(cells[0], address, "{name}");
            assert_eq!(cells[1], notation, "{name}");
            assert!(cells.contains(&access), "{name}: {line}");
        }
    }

    #[test]
    fn names_are_unique_and_constants_agree() {
        for (i, a) in LAYOUT.iter().enumerate() {
            assert!(
                LAYOUT[i + 1..].iter().all(|b| b.name != a.name),
                "duplicate {}",
                a.name
            );
        }
        let cases = [
            (
                "vacuum_pump_2_on",
                Table::Coil,
                coil::VACUUM_PUMP_2_ON,
                "00003",
            ),
            (
                "watchdog_tripped",
                Table::DiscreteInput,
                discrete_input::WATCHDOG_TRIPPED,
                "10009",
            ),
            (
                "energy_total",
                Table::InputRegister,
                input_register::ENERGY_TOTAL,
                "30033",
            ),
            (
                "step",
                Table::HoldingRegister,
                holding_register::STEP,
                "40003",
            ),
        ];
        for (name, table, addr, notation) in cases {
            let r = by_name(name).unwrap();
            assert_eq!(
                (r.table, r.address, r.notation().as_str()),
                (table, addr, notation),
                "{name}"
            );
        }
    }

    #[test]
    fn notation_takes_five_digits_then_six_above_address_9998() {
        let cases = [
            (Table::Coil, 0, "00001"),
            (Table::Coil, 9_998, "09999"),
            (Table::Coil, 9_999, "010000"),
            (Table::DiscreteInput, 8, "10009"),
            (Table::DiscreteInput, 65_535, "165536"),
            (Table::InputRegister, 32, "30033"),
            (Table::InputRegister, 9_999, "310000"),
            (Table::HoldingRegister, 0, "40001"),
            (Table::HoldingRegister, 9_998, "49999"),
            (Table::HoldingRegister, 9_999, "410000"),
            (Table::HoldingRegister, 65_535, "465536"),
        ];
        for (table, address, expected) in cases {
            assert_eq!(
                notation(table, address),
                expected,
                "{} {address}",
                table.name()
            );
        }
    }
}
