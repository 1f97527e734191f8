//! The register table an engineer hands to a PLC programmer: aligned text
//! ([`register_table`]) and CSV ([`register_table_csv`]), one row per signal in device, table
//! and address order (a map with several devices: a heading per device in the text, a
//! `device` column in the CSV), with the OpenPLC located variable at the signal's address and the function
//! codes ecoscan sends for it. Nothing here panics; both allocate (they are for the CLI, not
//! the scan).

use super::{Access, DataType, IoMap, Signal, Table};
use crate::modbus::FunctionCode;

const COLUMNS: usize = 14;

const TABLE_HEADER: [&str; COLUMNS] = [
    "name",
    "table",
    "address",
    "notation",
    "openplc",
    "type",
    "words",
    "scale",
    "offset",
    "unit",
    "access",
    "fc",
    "range",
    "description",
];

/// The function codes ecoscan sends for a signal (Modbus spec section 6): its table's read
/// (every input each scan; `probe` reads outputs too) and, for an output, the write-multiple
/// code (FC 15 / FC 16; never FC 5 / FC 6).
fn functions_used(s: &Signal) -> Vec<FunctionCode> {
    let write = match s.access {
        Access::Write => FunctionCode::write_multiple(s.table),
        Access::Read => None,
    };
    std::iter::once(FunctionCode::read(s.table))
        .chain(write)
        .collect()
}

/// The OpenPLC located variable at a signal's address (README, "OpenPLC"): `%QXn.b` and
/// `%IXn.b` for the first 1600 bits (8·n + b), `%IWn` and `%QWn` for input and holding
/// registers 0..1024, `%MWn` for holding registers 1024..2048 and `%MDn` for a 32-bit value
/// at 2048 + 2n (..4096). Empty outside those ranges, and for a value that does not fill its
/// variable (16 bits in a `%MD`, which holds two registers).
fn openplc(s: &Signal) -> String {
    let a = u32::from(s.address);
    match s.table {
        Table::Coil if a < 1600 => format!("%QX{}.{}", a / 8, a % 8),
        Table::DiscreteInput if a < 1600 => format!("%IX{}.{}", a / 8, a % 8),
        Table::InputRegister if a < 1024 => format!("%IW{a}"),
        Table::HoldingRegister if a < 1024 => format!("%QW{a}"),
        Table::HoldingRegister if a < 2048 => format!("%MW{}", a - 1024),
        Table::HoldingRegister if a < 4096 && s.data_type.width() == 2 && a % 2 == 0 => {
            format!("%MD{}", (a - 2048) / 2)
        }
        _ => String::new(),
    }
}

/// The signals in device, table and address order: the order of every register table.
fn in_table_order(map: &IoMap) -> Vec<&Signal> {
    let mut order: Vec<&Signal> = map.signals().iter().collect();
    order.sort_by_key(|s| (s.device, s.table, s.address));
    order
}

/// The heading of a device's rows in a map with several devices: its name, address and unit.
fn device_heading(map: &IoMap, s: &Signal) -> Option<String> {
    let d = map
        .device_by_id(s.device)
        .filter(|_| map.devices().len() > 1)?;
    Some(format!(
        "device \"{}\": {} unit {}",
        d.name,
        d.socket_addr(),
        d.unit_id
    ))
}

/// The cells of [`TABLE_HEADER`] for each of `signals`.
fn table_rows(signals: &[&Signal]) -> Vec<[String; COLUMNS]> {
    signals
        .iter()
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
            let functions: Vec<String> = functions_used(s)
                .iter()
                .map(|f| f.code().to_string())
                .collect();
            [
                s.name.clone(),
                s.table.name().to_string(),
                s.address.to_string(),
                s.notation(),
                openplc(s),
                s.data_type.name().to_string(),
                words,
                scale,
                offset,
                s.unit.clone(),
                match s.access {
                    Access::Read => "R".to_string(),
                    Access::Write => "RW".to_string(),
                },
                functions.join(" "),
                range,
                s.description.clone(),
            ]
        })
        .collect()
}

/// The register table as aligned text, one signal per line in table and address order:
/// name, table, 0-based address, 1-based notation, OpenPLC located variable, type,
/// registers (and word order), scale, offset, unit, access (R = read by the soft-PLC,
/// RW = written), the function codes ecoscan sends, range, description.
pub fn register_table(map: &IoMap) -> String {
    let order = in_table_order(map);
    let rows = table_rows(&order);
    let mut widths = TABLE_HEADER.map(str::len);
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let numeric = [
        false, false, true, true, false, false, false, true, true, false, false, false, false,
        false,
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
    let mut device = None;
    for (row, s) in rows.iter().zip(&order) {
        if device != Some(s.device)
            && let Some(heading) = device_heading(map, s)
        {
            line(&[heading.as_str()]);
        }
        device = Some(s.device);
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
    // type of the raw value.
    // With several devices, each row also names its device (last, so that a single-device
    // table keeps its columns).
    let several = map.devices().len() > 1;
    let mut header = TABLE_HEADER.to_vec();
    header.push("iec_type");
    if several {
        header.push("device");
    }
    row(&header);
    let order = in_table_order(map);
    for (r, s) in table_rows(&order).iter().zip(order) {
        let mut cells: Vec<&str> = r.iter().map(String::as_str).collect();
        cells.push(iec_type(s.data_type));
        if several {
            cells.push(map.device_by_id(s.device).map_or("", |d| d.name.as_str()));
        }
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
