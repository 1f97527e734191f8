//! Every validation error of the map, with its exact message.
//!
//! The corpus lives in `tests/data/`; each file differs from `valid.toml` by one mistake.
//! Messages name the file as given to [`IoMap::parse`], the 1-based line and the key.

use runtime::io_map::{IoMap, MapErrorKind, Required};

fn text(file: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join(file);
    match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

/// The error messages of `file`, loaded with `required`.
fn errors(file: &str, required: &[Required<'_>]) -> Vec<String> {
    match IoMap::parse(file, &text(file), required) {
        Ok(_) => Vec::new(),
        Err(e) => e.0.iter().map(ToString::to_string).collect(),
    }
}

const CASES: &[(&str, &str)] = &[
    (
        "syntax.toml",
        r#"syntax.toml:3: [device]: key "port": TOML syntax error: string values must be quoted, expected literal string"#,
    ),
    (
        "unknown_key.toml",
        r#"unknown_key.toml:12: signal "buffer_2_empty": key "adress": unknown key; expected one of name, table, address, type, scale, offset, unit, word_order, access, min, max, description, max_rate, counter, bit, device"#,
    ),
    (
        "unknown_device_key.toml",
        r#"unknown_device_key.toml:6: [device]: key "baud": unknown key; expected one of name, host, port, unit_id, timeout_ms, max_gap, reconnect_base_ms, reconnect_cap_ms"#,
    ),
    (
        "unknown_top_key.toml",
        r#"unknown_top_key.toml:1: key "version": unknown key; expected one of device, plant, signal"#,
    ),
    (
        "wrong_type.toml",
        r#"wrong_type.toml:10: signal "buffer_2_empty": key "address": wrong type: string "2", expected an integer"#,
    ),
    (
        "duplicate_key.toml",
        r#"duplicate_key.toml:12: signal "buffer_2_empty": key "address": key given twice"#,
    ),
    (
        "missing_device.toml",
        r#"missing_device.toml:1: key "device": missing [device] table"#,
    ),
    (
        "no_signals.toml",
        r#"no_signals.toml:5: key "signal": no [[signal]] tables"#,
    ),
    (
        "missing_key.toml",
        r#"missing_key.toml:7: signal "buffer_2_empty": key "type": required key is missing"#,
    ),
    (
        "host_not_ip.toml",
        r#"host_not_ip.toml:2: [device]: key "host": "plc.local" is not an IP address (name resolution would block; resolve it beforehand)"#,
    ),
    (
        "port_out_of_range.toml",
        r#"port_out_of_range.toml:3: [device]: key "port": 70000 is outside 1..=65535"#,
    ),
    (
        "unit_id_out_of_range.toml",
        r#"unit_id_out_of_range.toml:4: [device]: key "unit_id": 300 is outside 0..=255"#,
    ),
    (
        "timeout_zero.toml",
        r#"timeout_zero.toml:5: [device]: key "timeout_ms": 0 is outside 1..=60000"#,
    ),
    (
        "max_gap_out_of_range.toml",
        r#"max_gap_out_of_range.toml:6: [device]: key "max_gap": 200 is outside 0..=124"#,
    ),
    (
        "backoff_cap_below_base.toml",
        r#"backoff_cap_below_base.toml:7: [device]: key "reconnect_cap_ms": 100 is below reconnect_base_ms 500"#,
    ),
    (
        "invalid_name.toml",
        r#"invalid_name.toml:8: signal #1: key "name": "Buffer-2-empty" is not a valid name (a-z first, then a-z, 0-9 or _; at most 64 bytes)"#,
    ),
    (
        "duplicate_name.toml",
        r#"duplicate_name.toml:28: signal "buffer_2_empty": key "name": duplicate name; first defined at line 7"#,
    ),
    (
        "unknown_table.toml",
        r#"unknown_table.toml:9: signal "vacuum_pump_1_on": key "table": unknown table "coils"; expected coil, discrete_input, input_register or holding_register"#,
    ),
    (
        "unknown_type.toml",
        r#"unknown_type.toml:11: signal "energy_total": key "type": unknown type "u64"; expected bool, u16, i16, u32, i32 or f32"#,
    ),
    (
        "unknown_word_order.toml",
        r#"unknown_word_order.toml:12: signal "energy_total": key "word_order": unknown word order "middle"; expected big or little"#,
    ),
    (
        "unknown_access.toml",
        r#"unknown_access.toml:12: signal "heartbeat": key "access": unknown access "readwrite"; expected read or write"#,
    ),
    (
        "address_out_of_range.toml",
        r#"address_out_of_range.toml:10: signal "heartbeat": key "address": 65536 is outside 0..=65535"#,
    ),
    (
        "address_negative.toml",
        r#"address_negative.toml:10: signal "heartbeat": key "address": -1 is outside 0..=65535"#,
    ),
    (
        "past_end.toml",
        r#"past_end.toml:10: signal "energy_total": key "address": f32 at address 65535 needs 2 entries and runs past the end of the address space (65535)"#,
    ),
    (
        "overlap.toml",
        r#"overlap.toml:16: signal "buffer_2_full": key "address": overlaps signal "buffer_2_empty" (discrete_input 2)"#,
    ),
    (
        "overlap_32bit.toml",
        r#"overlap_32bit.toml:16: signal "status": key "address": overlaps signal "plant_time" (input_register 15)"#,
    ),
    (
        "bool_in_register_table.toml",
        r#"bool_in_register_table.toml:11: signal "vacuum_pump_1_on": key "type": type bool needs a bit table (coil or discrete_input), not holding_register; a bit of a register needs `bit = N`"#,
    ),
    (
        "number_in_bit_table.toml",
        r#"number_in_bit_table.toml:11: signal "mini_hopper_1_level": key "type": type u16 needs a register table (input_register or holding_register), not discrete_input"#,
    ),
    (
        "word_order_on_16bit.toml",
        r#"word_order_on_16bit.toml:12: signal "mini_hopper_1_level": key "word_order": word_order applies to 32-bit types only, not i16"#,
    ),
    (
        "scale_zero.toml",
        r#"scale_zero.toml:12: signal "mini_hopper_1_level": key "scale": must be finite and non-zero, got 0"#,
    ),
    (
        "scale_nan.toml",
        r#"scale_nan.toml:12: signal "mini_hopper_1_level": key "scale": must be finite and non-zero, got NaN"#,
    ),
    (
        "offset_infinite.toml",
        r#"offset_infinite.toml:12: signal "mini_hopper_1_level": key "offset": must be finite, got inf"#,
    ),
    (
        "empty_range.toml",
        r#"empty_range.toml:13: signal "belt_conveyor_speed_setpoint": key "max": 450 is not above min 1850"#,
    ),
    (
        "scale_on_bool.toml",
        r#"scale_on_bool.toml:12: signal "vacuum_pump_1_on": key "scale": does not apply to type bool"#,
    ),
    (
        "write_to_read_only.toml",
        r#"write_to_read_only.toml:12: signal "buffer_2_empty": key "access": discrete_input is read-only (Modbus spec 4.3); access must be "read""#,
    ),
];

/// Each case (what, its one expected message, the messages got) agrees; every mismatch is
/// listed.
fn assert_each_message(cases: impl IntoIterator<Item = (String, String, Vec<String>)>) {
    let wrong: Vec<String> = cases
        .into_iter()
        .filter(|(_, expected, got)| got != std::slice::from_ref(expected))
        .map(|(what, expected, got)| {
            format!("{what}:\n  expected {expected:?}\n  got      {got:?}")
        })
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn each_bad_map_fails_with_its_exact_message() {
    assert_each_message(
        CASES
            .iter()
            .map(|(file, expected)| (file.to_string(), expected.to_string(), errors(file, &[]))),
    );
}

#[test]
fn the_corpus_base_is_valid() {
    assert_eq!(errors("valid.toml", &[]), Vec::<String>::new());
}

#[test]
fn each_error_line_holds_its_key() {
    // Where an error names a key and the key is in the file, the named line carries it (or
    // is the [[signal]] / [device] header when the key is missing).
    for (file, _) in CASES {
        let t = text(file);
        let Err(e) = IoMap::parse(file, &t, &[]) else {
            panic!("{file} loads");
        };
        for err in &e.0 {
            let line = t.lines().nth(err.line - 1).unwrap_or("");
            let holds = line.trim_start().starts_with(&err.key)
                || line.starts_with('[')
                || matches!(
                    err.kind,
                    MapErrorKind::MissingDevice | MapErrorKind::NoSignals
                );
            assert!(holds, "{err}: line {:?}", line);
        }
    }
}

#[test]
fn missing_and_mismatched_required_signals_are_named() {
    let cases: &[(Required<'_>, &str)] = &[
        (
            Required::number_out("belt_conveyor_speed_setpoint"),
            r#"valid.toml: signal "belt_conveyor_speed_setpoint": not in the map (class required); the control program needs a number it writes"#,
        ),
        (
            Required::number_in("buffer_2_empty"),
            r#"valid.toml:11: signal "buffer_2_empty": key "type": the control program needs a number it reads, found type bool"#,
        ),
        (
            Required::bit_in("vacuum_pump_1_on"),
            r#"valid.toml:23: signal "vacuum_pump_1_on": key "table": the control program needs a bit it reads, found access "write""#,
        ),
        (
            Required::bit_out("buffer_2_empty"),
            r#"valid.toml:9: signal "buffer_2_empty": key "table": the control program needs a bit it writes, found access "read""#,
        ),
    ];
    for (need, expected) in cases {
        assert_eq!(errors("valid.toml", &[*need]), vec![expected.to_string()]);
    }
    // The right needs pass.
    let ok = [
        Required::bit_in("buffer_2_empty"),
        Required::number_in("mini_hopper_1_level"),
        Required::bit_out("vacuum_pump_1_on"),
    ];
    assert_eq!(errors("valid.toml", &ok), Vec::<String>::new());
}

#[test]
fn validation_reports_every_error_in_line_order() {
    let t = r#"[device]
host = "localhost"
port = 0
unit_id = 1
timeout_ms = 3

[[signal]]
name = "a"
table = "coil"
address = 0
type = "u16"

[[signal]]
name = "b"
table = "input_register"
address = 0
type = "u32"
word_order = "little"
scale = 0.0
"#;
    let got: Vec<String> = match IoMap::parse("two.toml", t, &[]) {
        Ok(_) => Vec::new(),
        Err(e) => e.0.iter().map(ToString::to_string).collect(),
    };
    assert_eq!(
        got,
        vec![
            r#"two.toml:2: [device]: key "host": "localhost" is not an IP address (name resolution would block; resolve it beforehand)"#,
            r#"two.toml:3: [device]: key "port": 0 is outside 1..=65535"#,
            r#"two.toml:11: signal "a": key "type": type u16 needs a register table (input_register or holding_register), not coil"#,
            r#"two.toml:19: signal "b": key "scale": must be finite and non-zero, got 0"#,
        ]
    );
}

#[test]
fn an_unreadable_file_is_named() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join("does_not_exist.toml");
    let Err(e) = IoMap::load(&path, &[]) else {
        panic!("loaded a missing file");
    };
    // The OS's words for ENOENT (Linux).
    assert_eq!(
        e.to_string(),
        format!(
            "{}: cannot read the file: No such file or directory (os error 2)",
            path.display()
        )
    );
    assert_eq!(e.0.len(), 1);
    assert_eq!(e.0[0].line, 0);
}

/// `valid.toml` with `plant` appended after a blank line: the line of its first line is
/// `valid.toml`'s line count + 2.
fn with_plant(plant: &str) -> (String, usize) {
    let base = text("valid.toml");
    (format!("{base}\n{plant}"), base.lines().count() + 2)
}

#[test]
fn bad_plant_values_are_refused_with_file_line_key() {
    // (the `[plant…]` text, its error's line counted from the text's first line, message
    // after "plant.toml:LINE: ").
    let cases: &[(&str, usize, &str)] = &[
        (
            "[plant]\nbuffer_volume_l = 0.0",
            1,
            r#"[plant]: key "buffer_volume_l": must be finite and above 0, got 0"#,
        ),
        (
            "[plant]\nmini_hopper_volume_l = -9.1",
            1,
            r#"[plant]: key "mini_hopper_volume_l": must be finite and above 0, got -9.1"#,
        ),
        (
            "[plant]\nbulk_density_kg_per_l = nan",
            1,
            r#"[plant]: key "bulk_density_kg_per_l": must be finite and above 0, got NaN"#,
        ),
        (
            "[plant]\nbuffer_full_switch_pct = 100.0",
            1,
            r#"[plant]: key "buffer_full_switch_pct": must be finite and between 0 and 100 %, got 100"#,
        ),
        (
            "[plant]\nbuffer_empty_switch_pct = 85",
            0,
            r#"[plant]: key "buffer_full_switch_pct": 80 is not above buffer_empty_switch_pct 85"#,
        ),
        (
            "[plant]\ndischarge_s = -0.5",
            1,
            r#"[plant]: key "discharge_s": must be finite and at least 0, got -0.5"#,
        ),
        (
            "[plant]\nvibration_conveyor_l_per_s = \"0.4\"",
            1,
            r#"[plant]: key "vibration_conveyor_l_per_s": wrong type: string "0.4", expected a number"#,
        ),
        (
            "[plant]\nbuffer_volume = 17.42",
            1,
            r#"[plant]: key "buffer_volume": unknown key; expected one of buffer_volume_l, buffer_full_switch_pct, buffer_empty_switch_pct, mini_hopper_volume_l, bulk_density_kg_per_l, vibration_conveyor_l_per_s, discharge_s, discrepancy_s, belt_conveyor, vacuum_pump_1, vacuum_pump_2"#,
        ),
        (
            "[plant.belt_conveyor]\nmin_rpm = 450\nmax_rpm = 400",
            2,
            r#"[plant.belt_conveyor]: key "max_rpm": 400 is not above min_rpm 450"#,
        ),
        (
            "[plant.belt_conveyor]\nmax_power_w = inf",
            1,
            r#"[plant.belt_conveyor]: key "max_power_w": must be finite and above 0, got inf"#,
        ),
        (
            "[plant.vacuum_pump_1]\nflow_margin = 0.9",
            1,
            r#"[plant.vacuum_pump_1]: key "flow_margin": must be finite and at least 1, got 0.9"#,
        ),
        (
            "[plant.vacuum_pump_2]\nfull_after_s = 0.5",
            1,
            r#"[plant.vacuum_pump_2]: key "full_after_s": 0.5 is not above evacuation_s 0.979"#,
        ),
        (
            "[plant.vacuum_pump_2]\ncapacity_litres = 3.5",
            1,
            r#"[plant.vacuum_pump_2]: key "capacity_litres": unknown key; expected one of kind, evacuation_s, average_flow_l_per_s, full_after_s, capacity_l, flow_margin, max_on_s"#,
        ),
        (
            "[plant.vacuum_pump_1]\nkind = \"pipe\"",
            1,
            r#"[plant.vacuum_pump_1]: key "kind": unknown vacuum pump kind "pipe"; expected container or direct"#,
        ),
    ];
    assert_each_message(cases.iter().map(|&(plant, offset, expected)| {
        let (t, first) = with_plant(plant);
        let got: Vec<String> = match IoMap::parse("plant.toml", &t, &[]) {
            Ok(_) => Vec::new(),
            Err(e) => e.0.iter().map(ToString::to_string).collect(),
        };
        let expected = format!("plant.toml:{}: {expected}", first + offset);
        (format!("{plant:?}"), expected, got)
    }));
}

#[test]
fn a_plant_section_sets_what_it_names_and_defaults_the_rest() {
    use runtime::io_map::PlantConstants;
    let (t, _) = with_plant(
        "[plant]\nbuffer_volume_l = 30\n[plant.vacuum_pump_2]\nkind = \"direct\"\nmax_on_s = 12.5\n[plant.belt_conveyor]\nl_per_min_per_rpm = 0.02",
    );
    let map = IoMap::parse("plant.toml", &t, &[]).expect("valid");
    let mut want = PlantConstants {
        buffer_volume_l: 30.0,
        ..PlantConstants::default()
    };
    want.vacuum_pump_2.max_on_s = 12.5;
    want.vacuum_pump_2.kind = runtime::io_map::PumpKind::Direct;
    want.belt_conveyor.l_per_min_per_rpm = 0.02;
    assert_eq!(*map.plant(), want);
    let plain = IoMap::parse("valid.toml", &text("valid.toml"), &[]).expect("valid");
    assert_eq!(*plain.plant(), PlantConstants::default());
}

#[test]
fn a_pumps_priming_range_defaults_to_its_kinds() {
    use runtime::io_map::PumpKind;
    // (the pump section's keys, the kind and the range read): the kind's range unless the
    // section sets `max_on_s`, whatever the order of the keys.
    let cases: &[(&str, PumpKind, f64)] = &[
        ("", PumpKind::Container, 15.0),
        ("kind = \"container\"", PumpKind::Container, 15.0),
        ("kind = \"direct\"", PumpKind::Direct, 120.0),
        ("kind = \"direct\"\nmax_on_s = 40.0", PumpKind::Direct, 40.0),
        ("max_on_s = 40.0\nkind = \"direct\"", PumpKind::Direct, 40.0),
        (
            "kind = \"container\"\nmax_on_s = 9.0",
            PumpKind::Container,
            9.0,
        ),
    ];
    for &(keys, kind, max_on_s) in cases {
        let (t, _) = with_plant(&format!("[plant.vacuum_pump_1]\n{keys}"));
        let map = IoMap::parse("plant.toml", &t, &[]).expect("valid");
        let pump = map.plant().vacuum_pump_1;
        assert_eq!((pump.kind, pump.max_on_s), (kind, max_on_s), "{keys:?}");
        assert_eq!(
            map.plant().vacuum_pump_2.max_on_s,
            15.0,
            "{keys:?}: pump 2 untouched"
        );
    }
}

#[test]
fn the_plant_listing_reads_back_as_the_same_plant() {
    use runtime::io_map::{PlantConstants, plant_listing};
    let mut plant = PlantConstants::default();
    plant.vacuum_pump_1.evacuation_s = 0.1 + 0.2;
    plant.vacuum_pump_2.kind = runtime::io_map::PumpKind::Direct;
    plant.belt_conveyor.max_rpm = 1500.0;
    let (t, _) = with_plant(&plant_listing(&plant));
    let map = IoMap::parse("listing.toml", &t, &[]).expect("the listing is a valid [plant]");
    assert_eq!(*map.plant(), plant);
}

#[test]
fn unknown_keys_do_not_hide_the_other_errors() {
    let t = r#"[device]
host = "127.0.0.1"
port = 0
baud = 9600
unit_id = 1
timeout_ms = 3

[[signal]]
name = "a"
table = "coil"
adress = 0
type = "u16"

[[signal]]
name = "b"
table = "input_register"
address = 0
type = "u32"
scale = 0.0
descripton = "ünïcödé = \"x\""

[plant]
buffer_volume_l = -1.0
"#;
    let got: Vec<String> = match IoMap::parse("many.toml", t, &[]) {
        Ok(_) => Vec::new(),
        Err(e) => e.0.iter().map(ToString::to_string).collect(),
    };
    assert_eq!(
        got,
        vec![
            r#"many.toml:3: [device]: key "port": 0 is outside 1..=65535"#,
            r#"many.toml:4: [device]: key "baud": unknown key; expected one of name, host, port, unit_id, timeout_ms, max_gap, reconnect_base_ms, reconnect_cap_ms"#,
            r#"many.toml:8: signal "a": key "address": required key is missing"#,
            r#"many.toml:11: signal "a": key "adress": unknown key; expected one of name, table, address, type, scale, offset, unit, word_order, access, min, max, description, max_rate, counter, bit, device"#,
            r#"many.toml:12: signal "a": key "type": type u16 needs a register table (input_register or holding_register), not coil"#,
            r#"many.toml:19: signal "b": key "scale": must be finite and non-zero, got 0"#,
            r#"many.toml:20: signal "b": key "descripton": unknown key; expected one of name, table, address, type, scale, offset, unit, word_order, access, min, max, description, max_rate, counter, bit, device"#,
            r#"many.toml:23: [plant]: key "buffer_volume_l": must be finite and above 0, got -1"#,
        ]
    );
}
