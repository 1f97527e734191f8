//! The register table handed to a PLC programmer, as text and as CSV.

use runtime::io_map::{IoMap, Table, notation, register_table, register_table_csv};

const MAP: &str = r#"[device]
host = "127.0.0.1"
port = 5020
unit_id = 1
timeout_ms = 3

[[signal]]
name = "mini_hopper_1_level"
table = "input_register"
address = 0
type = "u16"
scale = 0.01
unit = "%"
min = 0.0
max = 100.0

[[signal]]
name = "buffer_2_empty"
table = "discrete_input"
address = 2
type = "bool"
description = "buffer 2 below the empty switch (20 %)"

[[signal]]
name = "energy_total"
table = "input_register"
address = 32
type = "u32"
scale = 0.1
unit = "J"

[[signal]]
name = "vacuum_pump_1_on"
table = "coil"
address = 0
type = "bool"

[[signal]]
name = "belt_conveyor_speed_setpoint"
table = "holding_register"
address = 0
type = "u16"
unit = "rpm"
description = "speed, 0 = off"
"#;

fn map() -> IoMap {
    IoMap::parse("table.toml", MAP, &[]).expect("map")
}

#[test]
fn notation_is_one_based_with_the_tables_digit() {
    let cases = [
        (Table::Coil, 0, "00001"),
        (Table::DiscreteInput, 2, "10003"),
        (Table::InputRegister, 32, "30033"),
        (Table::HoldingRegister, 0, "40001"),
        (Table::HoldingRegister, 9_998, "49999"),
        (Table::HoldingRegister, 9_999, "410000"),
        (Table::InputRegister, 65_535, "365536"),
    ];
    for (table, address, expected) in cases {
        assert_eq!(notation(table, address), expected, "{table} {address}");
    }
}

#[test]
fn text_table() {
    let got = register_table(&map());
    let expected = concat!(
        "name                          table             address  notation  openplc  type  words    scale  offset  unit  access  fc    range   description\n",
        "----------------------------  ----------------  -------  --------  -------  ----  -------  -----  ------  ----  ------  ----  ------  --------------------------------------\n",
        "vacuum_pump_1_on              coil                    0     00001  %QX0.0   bool  1                             RW      1 15\n",
        "buffer_2_empty                discrete_input          2     10003  %IX0.2   bool  1                             R       2             buffer 2 below the empty switch (20 %)\n",
        "mini_hopper_1_level           input_register          0     30001  %IW0     u16   1         0.01       0  %     R       4     0..100\n",
        "energy_total                  input_register         32     30033  %IW32    u32   2 (big)    0.1       0  J     R       4\n",
        "belt_conveyor_speed_setpoint  holding_register        0     40001  %QW0     u16   1            1       0  rpm   RW      3 16          speed, 0 = off\n",
    );
    assert_eq!(got, expected);
}

#[test]
fn csv_table() {
    let got = register_table_csv(&map());
    // RFC 4180: CRLF line ends, the field with a comma quoted. Function codes: what ecoscan
    // sends (the table's read; FC 15 / 16 for an output), never FC 5 / 6.
    let expected = concat!(
        "name,table,address,notation,openplc,type,words,scale,offset,unit,access,fc,range,description,iec_type\r\n",
        "vacuum_pump_1_on,coil,0,00001,%QX0.0,bool,1,,,,RW,1 15,,,BOOL\r\n",
        "buffer_2_empty,discrete_input,2,10003,%IX0.2,bool,1,,,,R,2,,buffer 2 below the empty switch (20 %),BOOL\r\n",
        "mini_hopper_1_level,input_register,0,30001,%IW0,u16,1,0.01,0,%,R,4,0..100,,UINT\r\n",
        "energy_total,input_register,32,30033,%IW32,u32,2 (big),0.1,0,J,R,4,,,UDINT\r\n",
        "belt_conveyor_speed_setpoint,holding_register,0,40001,%QW0,u16,1,1,0,rpm,RW,3 16,,\"speed, 0 = off\",UINT\r\n",
    );
    assert_eq!(got, expected);
}

#[test]
fn the_openplc_column_follows_openplcs_address_ranges() {
    // (table, address, type, access, located variable): README, "OpenPLC".
    let cases = [
        ("coil", 0, "bool", "write", "%QX0.0"),
        ("coil", 1599, "bool", "write", "%QX199.7"),
        ("coil", 1600, "bool", "write", ""),
        ("discrete_input", 803, "bool", "read", "%IX100.3"),
        ("discrete_input", 1600, "bool", "read", ""),
        ("input_register", 1023, "u16", "read", "%IW1023"),
        ("input_register", 1024, "u16", "read", ""),
        ("holding_register", 1023, "u16", "write", "%QW1023"),
        ("holding_register", 1024, "u16", "read", "%MW0"),
        ("holding_register", 2047, "u16", "read", "%MW1023"),
        ("holding_register", 2048, "u32", "read", "%MD0"),
        ("holding_register", 2050, "u32", "read", "%MD1"),
        ("holding_register", 4094, "f32", "read", "%MD1023"),
        // Half of a %MD, a %MD across two, and %ML (ecoscan has no 64-bit types).
        ("holding_register", 2052, "u16", "read", ""),
        ("holding_register", 2053, "u32", "read", ""),
        ("holding_register", 4096, "u32", "read", ""),
    ];
    for (table, address, data_type, access, expected) in cases {
        let text = format!(
            "[device]\nhost = \"127.0.0.1\"\nport = 502\nunit_id = 1\ntimeout_ms = 3\n\n[[signal]]\nname = \"s\"\ntable = \"{table}\"\naddress = {address}\ntype = \"{data_type}\"\naccess = \"{access}\"\n"
        );
        let map = IoMap::parse("openplc.toml", &text, &[]).expect("valid");
        let csv = register_table_csv(&map);
        let row = csv.split("\r\n").nth(1).expect("a row");
        let got = row.split(',').nth(4).expect("openplc column");
        assert_eq!(got, expected, "{table} {address} {data_type}");
    }
}

#[test]
fn the_default_map_lists_every_signal_once() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("io_map.toml");
    let map = IoMap::load(path, &[]).expect("default map");
    let csv = register_table_csv(&map);
    let rows: Vec<&str> = csv.split("\r\n").filter(|l| !l.is_empty()).collect();
    assert_eq!(rows.len(), map.len() + 1);
    let step = rows
        .iter()
        .find(|r| r.starts_with("step,"))
        .expect("step row");
    assert_eq!(
        *step,
        "step,holding_register,2,40003,%QW2,u16,1,1,0,steps,RW,3 16,,,UINT"
    );
    let text = register_table(&map);
    assert_eq!(text.lines().count(), map.len() + 2);
}

#[test]
fn values_print_at_the_signals_resolution() {
    let map = map();
    let shown = |name: &str, value: f64| map[map.signal(name).expect(name)].display_value(value);
    // 2917 counts of 0.001 are 2.9170000000000003 in f64: shown as the device counts them.
    assert_eq!(shown("mini_hopper_1_level", 2917.0 * 0.01), "29.17");
    assert_eq!(shown("energy_total", 32768.0 * 0.1), "3276.8");
    assert_eq!(shown("belt_conveyor_speed_setpoint", 1850.0), "1850");
    let f32_map = IoMap::parse(
        "f32.toml",
        "[device]\nhost = \"127.0.0.1\"\nport = 502\nunit_id = 1\ntimeout_ms = 3\n\n[[signal]]\nname = \"level\"\ntable = \"input_register\"\naddress = 0\ntype = \"f32\"\n",
        &[],
    )
    .expect("valid");
    // An f32 at single precision: 0.1f32 is 0.10000000149011612 as an f64.
    let level = f32_map.signal("level").expect("level");
    assert_eq!(f32_map[level].display_value(f64::from(0.1f32)), "0.1");
}
