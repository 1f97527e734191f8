//! `ecoscan probe` against a real `ecoscan sim` process and against a dead port.
//!
//! What must hold: every mapped signal, outputs included, is read with good quality
//! and the raw value the device holds (checked against the simulator's in-process device in
//! the same initial state); a signal the device refuses is named and only it fails; against a
//! port where nothing listens the command exits non-zero naming every signal.

mod common;

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::{Command, Output};

use common::{SimProcess, io_map_path};
use ecoscan::cosim::InProcess;
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::image::decode_registers;
use runtime::io_map::{IoMap, Table};
use runtime::transport::{BitTable, RegisterTable, Transport};
use serde_json::Value;

fn probe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .arg("probe")
        .args(args)
        .output()
        .expect("run ecoscan probe")
}

/// The probe's `--json` pass, by signal name.
fn signals(out: &Output) -> HashMap<String, Value> {
    let text = String::from_utf8_lossy(&out.stdout);
    let pass: Value = serde_json::from_str(text.trim()).expect("probe --json prints one object");
    pass["signals"]
        .as_array()
        .expect("signals array")
        .iter()
        .map(|s| (s["name"].as_str().expect("name").to_owned(), s.clone()))
        .collect()
}

/// The raw value of every signal as the simulator's device holds it before any step.
fn expected_raw(map: &IoMap) -> HashMap<String, u32> {
    let device = Device::new(
        &Scenario::nominal(),
        DeviceConfig::for_clock(ClockMode::Lockstep),
    );
    let mut t = InProcess::new(device);
    map.signals()
        .iter()
        .map(|s| {
            let raw = match s.table {
                Table::Coil | Table::DiscreteInput => {
                    let table = if s.table == Table::Coil {
                        BitTable::Coil
                    } else {
                        BitTable::DiscreteInput
                    };
                    let mut b = [false];
                    t.read_bits(table, s.address, &mut b)
                        .expect("in-process read");
                    u32::from(b[0])
                }
                Table::InputRegister | Table::HoldingRegister => {
                    let table = if s.table == Table::InputRegister {
                        RegisterTable::InputRegister
                    } else {
                        RegisterTable::HoldingRegister
                    };
                    let mut w = vec![0u16; usize::from(s.data_type.width())];
                    t.read_registers(table, s.address, &mut w)
                        .expect("in-process read");
                    decode_registers(s, &w).raw
                }
            };
            (s.name.clone(), raw)
        })
        .collect()
}

fn repo_map() -> IoMap {
    IoMap::load(io_map_path(), &[]).expect("the repository's io_map.toml is valid")
}

#[test]
fn probe_reads_every_signal_outputs_included_with_good_quality_and_the_devices_raw_value() {
    let sim = SimProcess::lockstep(&[]);
    let addr = sim.addr.to_string();
    let map_path = io_map_path();
    // 1 s per exchange: the machine is shared; the map's 5 ms is the scan's budget.
    let out = probe(&[
        "--map",
        map_path.to_str().expect("utf-8 path"),
        "--device",
        &addr,
        "--timeout-ms",
        "1000",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "probe failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = signals(&out);
    let map = repo_map();
    assert_eq!(got.len(), map.len());
    let want = expected_raw(&map);
    let mut outputs = 0;
    for s in map.signals() {
        let g = &got[&s.name];
        assert_eq!(g["quality"], "good", "{}", s.name);
        assert_eq!(g["table"], s.table.name(), "{}", s.name);
        assert_eq!(g["address"], u64::from(s.address), "{}", s.name);
        assert_eq!(g["notation"], s.notation(), "{}", s.name);
        assert_eq!(g["raw"], u64::from(want[&s.name]), "{}", s.name);
        // Engineering value = raw x scale + offset (bits: 0/1), to f64 rounding.
        let value = g["value"].as_f64().expect("a number");
        let expected = if s.table.is_bit() {
            f64::from(want[&s.name])
        } else {
            f64::from(want[&s.name]) * s.scale + s.offset
        };
        assert!(
            (value - expected).abs() <= 1e-9 * expected.abs().max(1.0),
            "{}",
            s.name
        );
        outputs += usize::from(s.access.name() == "write");
    }
    // Coils and holding registers (the outputs) were read too.
    assert!(outputs >= 5, "{outputs} outputs");
    assert_eq!(got["vacuum_pump_1_on"]["table"], "coil");
    assert_eq!(got["heartbeat"]["table"], "holding_register");
    assert_eq!(got["mini_hopper_1_level"]["notation"], "30001");
    assert_eq!(got["belt_conveyor_speed_setpoint"]["notation"], "40001");
}

#[test]
fn probe_text_table_lists_every_signal_as_good() {
    let sim = SimProcess::lockstep(&[]);
    let addr = sim.addr.to_string();
    let map_path = io_map_path();
    let out = probe(&[
        "--map",
        map_path.to_str().expect("utf-8 path"),
        "--device",
        &addr,
        "--timeout-ms",
        "1000",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let map = repo_map();
    for s in map.signals() {
        let row = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(s.name.as_str()))
            .unwrap_or_else(|| panic!("no row for {}", s.name));
        assert!(row.contains(" good "), "{row}");
        assert!(row.contains(&s.notation()), "{row}");
    }
    assert!(text.contains("coalesced read requests answered"), "{text}");
}

/// A copy of the repository's map with one more signal, at an address the device lacks.
fn map_with_unmapped_signal() -> PathBuf {
    let text = std::fs::read_to_string(io_map_path()).expect("read io_map.toml");
    let extra = "\n[[signal]]\nname = \"not_on_the_device\"\ntable = \"input_register\"\naddress = 900\ntype = \"u16\"\n";
    let dir = std::env::temp_dir().join(format!("ecoscan-probe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("io_map.toml");
    std::fs::write(&path, text + extra).expect("write map");
    path
}

#[test]
fn probe_names_the_one_signal_the_device_refuses() {
    let sim = SimProcess::lockstep(&[]);
    let addr = sim.addr.to_string();
    let map = map_with_unmapped_signal();
    let out = probe(&[
        "--map",
        map.to_str().expect("utf-8 path"),
        "--device",
        &addr,
        "--timeout-ms",
        "1000",
        "--json",
    ]);
    assert!(!out.status.success());
    let got = signals(&out);
    let bad: Vec<&String> = got
        .iter()
        .filter(|(_, v)| v["quality"] != "good")
        .map(|(k, _)| k)
        .collect();
    assert_eq!(bad, ["not_on_the_device"]);
    assert_eq!(got["not_on_the_device"]["quality"], "bad");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("1 of 52 signals cannot be read")
            && stderr.contains("not_on_the_device (input_register 900, 30901)")
            && stderr.contains("IllegalDataAddress"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(map.parent().expect("temp dir"));
}

#[test]
fn probe_against_a_dead_port_exits_non_zero_naming_every_signal() {
    // A port that was free a moment ago: bound, then closed, so nothing listens on it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("bind port 0")
        .port();
    let map_path = io_map_path();
    let out = probe(&[
        "--map",
        map_path.to_str().expect("utf-8 path"),
        "--device",
        &format!("127.0.0.1:{port}"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let map = repo_map();
    assert!(
        stderr.contains(&format!("{0} of {0} signals cannot be read", map.len())),
        "{stderr}"
    );
    for s in map.signals() {
        let line = stderr
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{} (", s.name)))
            .unwrap_or_else(|| panic!("{} not named in: {stderr}", s.name));
        assert!(line.contains("Connection refused"), "{line}");
    }
}

#[test]
fn probe_watch_refreshes_until_sigint_and_then_exits_cleanly() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let sim = SimProcess::lockstep(&[]);
    let map_path = io_map_path();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .arg("probe")
        .args(["--map", map_path.to_str().expect("utf-8 path")])
        .args(["--device", &sim.addr.to_string()])
        .args([
            "--timeout-ms",
            "1000",
            "--watch",
            "--interval-ms",
            "50",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start ecoscan probe --watch");
    let stdout = child.stdout.take().expect("piped stdout");
    let mut lines = BufReader::new(stdout).lines();
    // Three passes, each a whole JSON object with every signal good.
    for pass in 0..3 {
        let line = lines
            .next()
            .expect("a pass before the watch ended")
            .expect("read stdout");
        let v: Value = serde_json::from_str(&line).expect("one JSON object per pass");
        let signals = v["signals"].as_array().expect("signals");
        assert_eq!(signals.len(), repo_map().len(), "pass {pass}");
        assert!(
            signals.iter().all(|s| s["quality"] == "good"),
            "pass {pass}"
        );
    }
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .expect("signal the probe");
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        assert!(
            start.elapsed() < std::time::Duration::from_secs(10),
            "probe --watch did not stop on SIGINT"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
}
