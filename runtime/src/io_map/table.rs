//! The register table an engineer hands to a PLC programmer: aligned text
//! ([`register_table`]) and CSV ([`register_table_csv`]), one row per signal in table and
//! address order. Nothing here panics; both allocate (they are for the CLI, not the scan).

use super::{Access, DataType, IoMap, Signal};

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

/// The signals in table and address order: the order of every register table.
fn in_table_order(map: &IoMap) -> Vec<&Signal> {
    let mut order: Vec<&Signal> = map.signals().iter().collect();
    order.sort_by_key(|s| (s.table, s.address));
    order
}

/// The cells of [`TABLE_HEADER`] for each of `signals`.
fn table_rows(signals: &[&Signal]) -> Vec<[String; 12]> {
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
    let rows = table_rows(&in_table_order(map));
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
    let order = in_table_order(map);
    for (r, s) in table_rows(&order).iter().zip(order) {
        let functions: Vec<String> = s
            .table
            .functions()
            .iter()
            .map(|f| f.code().to_string())
            .collect();
        let functions = functions.join(" ");
        let mut cells: Vec<&str> = r.iter().map(String::as_str).collect();
        cells.push(iec_type(s.data_type));
        cells.push(&functions);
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
