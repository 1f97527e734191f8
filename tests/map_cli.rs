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
        "io_map.toml: ok, 48 signals, device 127.0.0.1:5020",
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
    assert!(
        stdout
            .lines()
            .any(|l| l == "required: 25 of 25 mapped (a map without one is refused)"),
        "{stdout}"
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
