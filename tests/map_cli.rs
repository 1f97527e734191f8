//! `ecoscan map check`: a valid map prints the plant the control program will know (every
//! `[plant]` key with its unit, defaults filled in); an invalid one exits non-zero with every
//! error, an unknown key among them. `ecoscan map signals` is what README lists.

use std::process::Command;

fn ecoscan(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("ecoscan runs")
}

#[test]
fn map_check_prints_the_plant_with_units() {
    let out = ecoscan(&["map", "check", "io_map.toml"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    for line in [
        "io_map.toml: ok, 51 signals, device 127.0.0.1:5020",
        "[plant]",
        "buffer_volume_l = 17.42                  # L",
        "[plant.belt_conveyor]",
        "l_per_min_per_rpm = 0.01                 # L/min per rpm",
        "[plant.vacuum_pump_2]",
        "full_after_s = 9.5                       # s",
    ] {
        assert!(
            stdout.lines().any(|l| l == line),
            "{line:?} not in\n{stdout}"
        );
    }
}

/// An absolute f32 counter: `map check` states its resolution at full scale, and warns when
/// one f32 step there is coarser than one count (an f32 meter in J past 2^24 J).
#[test]
fn map_check_states_an_absolute_float_counters_resolution() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/io_map.toml"))
        .expect("io_map.toml");
    let block = |max: &str| {
        text.replacen(
            "name = \"energy_total\"\ntable = \"input_register\"\naddress = 32\ntype = \"u32\"\nscale = 0.1\n",
            &format!(
                "name = \"energy_total\"\ntable = \"input_register\"\naddress = 32\ntype = \"f32\"\nscale = 1.0\ncounter = \"absolute\"\nmax = {max}\n"
            ),
            1,
        )
    };
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    // (full scale J, the line map check prints)
    let cases = [
        (
            "1000000.0",
            "signal \"energy_total\": absolute f32 counter: resolution 0.0625 J at full scale 1000000 J",
        ),
        (
            "100000000.0",
            "warning: signal \"energy_total\": absolute f32 counter: resolution 8 J at full scale 100000000 J, coarser than one count (1 J): an f32 holds every count only up to 2^24 counts (16777216 J); rescale the meter or map it as an integer counter",
        ),
    ];
    for (i, (max, line)) in cases.into_iter().enumerate() {
        let edited = block(max);
        assert_ne!(edited, text, "the energy_total block moved");
        let path = dir.join(format!("absolute_{i}.toml"));
        std::fs::write(&path, edited).expect("write the map");
        let out = ecoscan(&["map", "check", &path.display().to_string()]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            stdout.lines().any(|l| l == line),
            "{line:?} not in\n{stdout}"
        );
    }
}

#[test]
fn map_check_reports_every_error_an_unknown_key_included() {
    let dir = std::env::temp_dir().join(format!("ecoscan-map-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml"),
    )
    .expect("map");
    let bad = text
        .replace("timeout_ms = 5\n", "timeout_ms = 5\nbaud = 9600\n")
        .replace("max_rpm = 1850.0\n", "max_rpm = 400.0\n");
    let file = dir.join("bad.toml");
    std::fs::write(&file, bad).expect("write");
    let out = ecoscan(&["map", "check", file.to_str().expect("utf-8 path")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("key \"baud\": unknown key"), "{stderr}");
    assert!(
        stderr.contains("[plant.belt_conveyor]: key \"max_rpm\": 400 is not above min_rpm 450"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).expect("remove the temp dir");
}

/// README's "The signals the control program knows" is `ecoscan map signals` to the letter,
/// and its table of the simulator's status bits names each bit as `plant_sim` defines it.
#[test]
fn readme_lists_the_control_programs_signals_and_the_status_bits() {
    let out = ecoscan(&["map", "signals"]);
    assert!(out.status.success());
    let listed = String::from_utf8_lossy(&out.stdout);
    for name in ["buffer_1_empty", "watchdog_tripped", "step"] {
        assert!(listed.contains(name), "{listed}");
    }
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let block = readme
        .split_once("<!-- ecoscan map signals -->\n```text\n")
        .and_then(|(_, rest)| rest.split_once("```\n<!-- end ecoscan map signals -->"))
        .map(|(block, _)| block)
        .expect("README has the map signals block");
    assert_eq!(
        block, listed,
        "README's signal list is stale: paste `ecoscan map signals`"
    );
    use plant_sim::layout::status;
    for (mask, name) in [
        (status::WATCHDOG_TRIPPED, "WATCHDOG_TRIPPED"),
        (status::LOCKSTEP, "LOCKSTEP"),
        (status::AIR_COUNTED, "AIR_COUNTED"),
        (status::VALUE_CLAMPED, "VALUE_CLAMPED"),
    ] {
        let row = format!("| {} | `{name}` |", mask.trailing_zeros());
        assert!(readme.contains(&row), "README lacks {row}");
    }
}

/// `map check` prints the control program's signals by class for the map it checks: every
/// optional signal mapped with what it adds, or not mapped with what the program does
/// without it; and a map without a required signal is refused naming it and its class.
#[test]
fn map_check_tells_what_each_optional_signal_adds_and_what_is_done_without_it() {
    let out = ecoscan(&["map", "check", "io_map.toml"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let full = stdout
        .split_once("optional, mapped (what each adds):\n")
        .and_then(|(_, rest)| rest.split_once("optional, not mapped"))
        .map(|(mapped, _)| mapped)
        .unwrap_or_else(|| panic!("no optional section in\n{stdout}"));
    assert!(
        full.lines()
            .any(|l| l.starts_with("  belt_conveyor_running ")
                && l.ends_with("Mapped, it adds the actuator's discrepancy monitor.")),
        "{full}"
    );
    assert!(
        stdout.contains("optional, not mapped (what the program does without it):\n  none\n"),
        "{stdout}"
    );
    let required = runtime::process::SIGNALS
        .iter()
        .filter(|s| s.class == runtime::process::Class::Required)
        .count();
    let line = format!("required: {required} of {required} mapped (a map without one is refused)");
    assert!(
        stdout.lines().any(|l| l == line),
        "{line:?} not in\n{stdout}"
    );

    let dir = std::env::temp_dir().join(format!("ecoscan-map-classes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml"),
    )
    .expect("map");
    let without = |text: &str, name: &str| {
        let start = text
            .find(&format!("[[signal]]\nname = \"{name}\"\n"))
            .unwrap_or_else(|| panic!("{name}"));
        let end = start + 1 + text[start + 1..].find("[[signal]]").expect("next");
        format!("{}{}", &text[..start], &text[end..])
    };
    let no_feedback = without(&text, "belt_conveyor_running");
    let file = dir.join("no_feedback.toml");
    std::fs::write(&file, &no_feedback).expect("write");
    let out = ecoscan(&["map", "check", file.to_str().expect("utf-8 path")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let (mapped, unmapped) = stdout
        .split_once("optional, not mapped (what the program does without it):\n")
        .expect("the unmapped section");
    assert!(!mapped.contains("belt_conveyor_running"), "{mapped}");
    assert!(
        unmapped
            .lines()
            .any(|l| l.starts_with("  belt_conveyor_running ")
                && l.ends_with("no feedback, not monitored.")),
        "{unmapped}"
    );

    let no_switch = without(&text, "buffer_2_full");
    let file = dir.join("no_switch.toml");
    std::fs::write(&file, &no_switch).expect("write");
    let out = ecoscan(&["map", "check", file.to_str().expect("utf-8 path")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(
            "signal \"buffer_2_full\": not in the map (class required); the control program needs a bit it reads"
        ),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).expect("remove the temp dir");
}

/// A map with two devices, the shipped map's plant PLC and a separate energy meter holding
/// `energy_total`: `map check` lists each device with its signals, `map table` heads each
/// device's rows, and the CSV names each row's device.
#[test]
fn map_check_and_table_show_each_device() {
    let shipped = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/io_map.toml"))
        .expect("io_map.toml");
    let meter = "[[device]]\nname = \"meter\"\nhost = \"127.0.0.1\"\nport = 5030\nunit_id = 7\ntimeout_ms = 20\n\n[[device]]\nname = \"plc\"\n";
    let text = shipped
        .replacen("[device]\n", meter, 1)
        .replace("[[signal]]\n", "[[signal]]\ndevice = \"plc\"\n")
        .replacen(
            "device = \"plc\"\nname = \"energy_total\"",
            "device = \"meter\"\nname = \"energy_total\"",
            1,
        );
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("two_devices.toml");
    std::fs::write(&path, text).expect("write the map");
    let file = path.display().to_string();
    let out = ecoscan(&["map", "check", &file]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for line in [
        format!("{file}: ok, 51 signals, 2 devices"),
        "device \"meter\": 127.0.0.1:5030 unit 7, 1 signals".to_owned(),
        "device \"plc\": 127.0.0.1:5020 unit 1, 50 signals".to_owned(),
    ] {
        assert!(
            stdout.lines().any(|l| l == line),
            "{line:?} not in\n{stdout}"
        );
    }
    let out = ecoscan(&["map", "table", &file]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{table}");
    // (line index, how it starts): header, rule, then each device's heading and rows.
    let lines: Vec<&str> = table.lines().collect();
    for (i, start) in [
        (2, "device \"meter\": 127.0.0.1:5030 unit 7"),
        (3, "energy_total "),
        (4, "device \"plc\": 127.0.0.1:5020 unit 1"),
        (5, "vacuum_pump_1_on "),
    ] {
        assert!(
            lines.get(i).is_some_and(|l| l.starts_with(start)),
            "line {i}: {start:?} in\n{table}"
        );
    }
    assert_eq!(lines.len(), 2 + 2 + 51, "{table}");
    let out = ecoscan(&["map", "table", "--csv", &file]);
    let csv = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[0].ends_with(",iec_type,device"), "{csv}");
    assert!(
        rows[1].starts_with("energy_total,") && rows[1].ends_with(",meter"),
        "{csv}"
    );
    assert!(rows[2..].iter().all(|r| r.ends_with(",plc")), "{csv}");
    // A run exchanges with each device on its own connection and fails naming each device
    // that never answered (nothing listens on either port here).
    let free = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
    };
    let (meter, plc) = (format!("meter={}", free()), format!("plc={}", free()));
    let out = ecoscan(&[
        "run",
        "--map",
        &file,
        "--device",
        &meter,
        "--device",
        &plc,
        "--clock",
        "lockstep",
        "--duration",
        "0.1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    for needle in [
        "device meter: link lost at scan 0",
        "device plc: link lost at scan 0",
        "device meter: no scan was good (0 of 10; 10 lost communication)",
        "device plc: no scan was good (0 of 10; 10 lost communication)",
        "device plc: safe state NOT confirmed",
    ] {
        assert!(stderr.contains(needle), "{needle:?} not in\n{stderr}");
    }
    // A nameless --device is only for a map of one device.
    let out = ecoscan(&["run", "--map", &file, "--device", "127.0.0.1:1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("declares 2 devices; name one"), "{stderr}");
}

#[test]
fn demo_and_train_refuse_a_map_of_several_devices() {
    let map =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("plant_sim/maps/per_module.toml");
    let map = map.to_string_lossy().into_owned();
    let out_dir = std::env::temp_dir().join(format!("map_cli_refuse_{}", std::process::id()));
    let out_dir = out_dir.to_string_lossy().into_owned();
    for command in ["demo", "train"] {
        let out = ecoscan(&[command, "--map", &map, "--out", &out_dir]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{command}");
        assert!(
            stderr.contains(&format!(
                "the map declares 3 devices; `ecoscan {command}` drives the simulator it starts as one device"
            )),
            "{command}: {stderr}"
        );
        assert!(
            !std::path::Path::new(&out_dir).exists(),
            "{command} refused before writing"
        );
    }
}
