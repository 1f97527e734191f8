//! End to end over several devices: a real `ecoscan sim --per-module` process (one Modbus
//! TCP device per plant module, lockstep) and a real `ecoscan run` of the shipped
//! per-module map. Mid-run, module 2's device goes down (`down 2` on the simulator's
//! stdin: its listener closed, its connections failing, its outputs de-energized) for a
//! minute of plant time, and comes back (`up 2`, the same port).
//!
//! First `probe` of the shipped map reads every signal, each device's on its own
//! connection, and the single-device map against module 2's device is refused the other
//! modules' addresses. Then, asserted from the run's JSON report: module 2's device alone lost scans (at least the
//! outage), reconnected and confirmed the safe state; only the actuators that depend on it
//! (vacuum pump 1 and the vibration conveyor: their commands and their interlock inputs
//! sit there) were counted not commanded, for every lost scan; the belt conveyor and
//! vacuum pump 2 were commanded and not interlocked for a lost input in every scan their
//! own devices answered (all but at most 1 % of them); the device log named the loss and the restoration; the belt conveyor
//! ran during the outage (its running feedback, read from module 1's device) and the
//! rotary feeder turned (its speed, from module 3's); episodes after the restart are good again; the exit code is 0 (every device
//! had good scans and confirmed the safe state).
//!
//! Waiting is on the processes' output lines and on the plant clock read over Modbus
//! (polled every 5 ms); nothing sleeps to wait for a server.

mod common;

use std::io::{BufRead, BufReader, Write as _};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use runtime::image::decode_registers;
use runtime::io_map::{IoMap, Signal};
use runtime::transport::{BitTable, ModbusTcp, RegisterTable, TcpConfig, Transport};

/// A child process killed and reaped on drop.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The simulator's per-module map with each device's reconnect backoff capped at 50 ms. The
/// backoff counts wall time while this run's plant goes 100 times faster, so with the map's
/// 2 s cap a loaded host could leave module 2's device unreconnected for up to 200 plant
/// seconds after its restart (once measured: 2098 lost scans for a 1200-scan outage); this
/// test is about what the outage stops, not about the backoff.
fn per_module_map() -> PathBuf {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(|| {
        let source =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("plant_sim/maps/per_module.toml");
        let text = std::fs::read_to_string(&source).expect("the per-module map");
        let line = "timeout_ms = 50\n";
        assert_eq!(text.matches(line).count(), 3, "a {line:?} line per device");
        let dir = std::env::temp_dir().join(format!("ecoscan-per-module-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let copy = dir.join("per_module.toml");
        std::fs::write(
            &copy,
            text.replace(line, "timeout_ms = 50\nreconnect_cap_ms = 50\n"),
        )
        .expect("write the map copy");
        copy
    })
    .clone()
}

/// The next line of the simulator's stdout (panics at end of file).
fn next_line(out: &mut BufReader<ChildStdout>) -> String {
    let mut line = String::new();
    let n = out
        .read_line(&mut line)
        .expect("read the simulator's stdout");
    assert!(n > 0, "the simulator ended");
    line.trim().to_owned()
}

/// A client on one module's device reading signals of the map.
struct Reader<'a> {
    map: &'a IoMap,
    client: ModbusTcp,
}

impl<'a> Reader<'a> {
    fn new(map: &'a IoMap, addr: SocketAddr) -> Self {
        let config = TcpConfig {
            addr,
            unit_id: 1,
            timeout: Duration::from_millis(500),
            reconnect_base: Duration::from_millis(1),
            reconnect_cap: Duration::from_millis(1),
        };
        Reader {
            map,
            client: ModbusTcp::new(config).expect("client"),
        }
    }

    fn signal(&self, name: &str) -> &'a Signal {
        let id = self.map.signal(name).unwrap_or_else(|| panic!("{name}"));
        &self.map[id]
    }

    fn value(&mut self, name: &str) -> Option<f64> {
        let s = self.signal(name);
        self.client.poll_reconnect(0);
        let mut words = [0u16; 2];
        let words = &mut words[..usize::from(s.data_type.width())];
        self.client
            .read_registers(RegisterTable::InputRegister, s.address, words)
            .ok()?;
        Some(decode_registers(s, words).value)
    }

    fn bit(&mut self, name: &str) -> Option<bool> {
        let s = self.signal(name);
        self.client.poll_reconnect(0);
        let mut bit = [false];
        self.client
            .read_bits(BitTable::DiscreteInput, s.address, &mut bit)
            .ok()?;
        Some(bit[0])
    }
}

/// Poll the plant clock on module 1's device until it reaches `at_s` (deadline 60 s wall),
/// calling `each` on every poll; returns the plant time seen.
fn wait_plant_time(clock: &mut Reader<'_>, at_s: f64, mut each: impl FnMut()) -> f64 {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        each();
        if let Some(t) = clock.value("plant_time")
            && t >= at_s
        {
            return t;
        }
        assert!(
            Instant::now() < deadline,
            "plant time never reached {at_s} s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn send(stdin: &mut ChildStdin, line: &str) {
    writeln!(stdin, "{line}").expect("write to the simulator");
    stdin.flush().expect("flush");
}

#[test]
fn losing_module_2s_device_stops_only_what_depends_on_it() {
    let map = IoMap::load(per_module_map(), &[]).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Proc(
        Command::new(env!("CARGO_BIN_EXE_ecoscan"))
            .args(["sim", "--per-module", "--bind", "127.0.0.1:0"])
            .args(["--clock", "lockstep", "--exit-on-stdin-eof"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start ecoscan sim --per-module"),
    );
    let mut stdin = sim.0.stdin.take().expect("stdin");
    let mut out = BufReader::new(sim.0.stdout.take().expect("stdout"));
    let mut addrs = Vec::new();
    for module in 1..=3 {
        let line = next_line(&mut out);
        let prefix = format!("listening module_{module} ");
        let addr: SocketAddr = line
            .strip_prefix(&prefix)
            .and_then(|a| a.parse().ok())
            .unwrap_or_else(|| panic!("unexpected line {line:?}"));
        addrs.push(addr);
    }
    // `probe` reads each device's signals on its own connection: all good.
    let devices: Vec<String> = (1..=3)
        .map(|m| format!("module_{m}={}", addrs[m - 1]))
        .collect();
    let probe = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["probe", "--map"])
        .arg(per_module_map())
        .args(devices.iter().flat_map(|d| ["--device", d.as_str()]))
        .output()
        .expect("ecoscan probe");
    let table = String::from_utf8_lossy(&probe.stdout);
    assert!(
        probe.status.success(),
        "{table}{}",
        String::from_utf8_lossy(&probe.stderr)
    );
    for (module, signals) in [(1, 22), (2, 16), (3, 13)] {
        let head = format!("device module_{module} {} unit 1", addrs[module - 1]);
        let line = table
            .lines()
            .find(|l| l.contains(&head))
            .unwrap_or_else(|| panic!("{head:?} not in\n{table}"));
        assert!(line.ends_with(&format!("{signals} signals")), "{line}");
    }
    // Module 2's device is not the whole plant: the single-device map's reads of the other
    // modules' addresses are refused (exception 02), naming the signals. On the relaxed
    // map: a request timed out on a busy machine would add signals to the count.
    let probe = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["probe", "--map"])
        .arg(common::relaxed_map_path())
        .args(["--device", &addrs[1].to_string()])
        .output()
        .expect("ecoscan probe");
    let stderr = String::from_utf8_lossy(&probe.stderr);
    assert!(!probe.status.success());
    assert!(
        stderr.contains("35 of 51 signals cannot be read") && stderr.contains("IllegalDataAddress"),
        "{stderr}"
    );

    let report = std::env::temp_dir().join(format!("per_module_{}.json", std::process::id()));
    let log = std::env::temp_dir().join(format!("per_module_{}.log", std::process::id()));
    let run = Proc(
        Command::new(env!("CARGO_BIN_EXE_ecoscan"))
            .args(["run", "--quiet", "--map"])
            .arg(per_module_map())
            .args(["--device", &format!("module_1={}", addrs[0])])
            .args(["--device", &format!("module_2={}", addrs[1])])
            .args(["--device", &format!("module_3={}", addrs[2])])
            .args(["--controller", "rule", "--clock", "auto"])
            .args(["--cycle-ms", "50", "--duration", "200", "--speed", "100"])
            .arg("--report")
            .arg(&report)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("start ecoscan run"),
    );
    let mut clock = Reader::new(&map, addrs[0]);
    let mut belt = Reader::new(&map, addrs[0]);
    let mut module_3 = Reader::new(&map, addrs[2]);

    // A minute of plant time, then module 2's device goes down.
    wait_plant_time(&mut clock, 60.0, || {});
    send(&mut stdin, "down 2");
    let line = next_line(&mut out);
    assert_eq!(line, format!("module_2 down {}", addrs[1]));
    let down_s = clock.value("plant_time").expect("plant time");
    // Another minute, watching the stages that do not depend on module 2.
    let (mut belt_ran, mut feeder_ran) = (false, false);
    wait_plant_time(&mut clock, down_s + 60.0, || {
        belt_ran |= belt.bit("belt_conveyor_running") == Some(true);
        feeder_ran |= module_3
            .value("rotary_feeder_speed")
            .is_some_and(|v| v > 0.0);
    });
    send(&mut stdin, "up 2");
    let line = next_line(&mut out);
    assert_eq!(line, format!("listening module_2 {}", addrs[1]));
    let up_s = clock.value("plant_time").expect("plant time");

    let mut run = run;
    let status = run.0.wait().expect("wait for ecoscan run");
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(status.success(), "exit {status:?}\n{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    let devices = r["devices"].as_array().expect("devices");
    let lost: Vec<u64> = devices
        .iter()
        .map(|d| d["comm_lost_scans"].as_u64().expect("comm_lost_scans"))
        .collect();
    let cycle_s = 0.05;
    let outage_scans = ((up_s - down_s) / cycle_s).floor() as u64;
    let scans = r["cycles"].as_u64().expect("cycles");
    eprintln!(
        "scans {scans}, outage {down_s:.2}..{up_s:.2} s ({outage_scans} scans), comm-lost per device {lost:?}, uncommanded {}, trips {}",
        r["uncommanded_scans"], r["interlock_trips"]
    );
    assert_eq!(scans, 4000, "200 s of 50 ms scans");
    // Only module 2's device was lost, for at least the outage (less the scan in flight);
    // modules 1 and 3 at most in a stray scan whose request timed out on a loaded host
    // (≤ 1 % of the scans), never for the outage.
    assert!(
        lost[0] <= scans / 100 && lost[2] <= scans / 100,
        "modules 1 and 3 lost {} and {} scans",
        lost[0],
        lost[2]
    );
    assert!(
        lost[1] + 2 >= outage_scans && lost[1] < scans / 2,
        "module 2 lost {} scans for an outage of {outage_scans}",
        lost[1]
    );
    assert!(devices[1]["reconnects"].as_u64().expect("reconnects") >= 1);
    for d in devices {
        assert_eq!(d["safe_state"], "confirmed", "{}", d["name"]);
        assert!(
            d["good_scans"].as_u64().expect("good_scans") > scans / 2,
            "{d}"
        );
    }
    // Only the actuators depending on module 2 were interlocked and not commanded.
    let trips = &r["interlock_trips"];
    let uncommanded = &r["uncommanded_scans"];
    for a in ["vacuum_pump_1", "vibration_conveyor"] {
        // Forced off for as long as their inputs are lost: an interlock's trips count
        // the scans it overrode a wanted command (rising edges), and the controller does
        // not ask for an actuator whose inputs are not good, so at most the loss itself.
        assert!(
            trips[format!("{a}_input_not_good")].as_u64() <= Some(1),
            "{a}: {trips}"
        );
        let n = uncommanded[a].as_u64().expect("uncommanded");
        assert!(
            n >= lost[1] && n <= lost[1] + 2,
            "{a}: {n} against {}",
            lost[1]
        );
    }
    // The belt (module 1) and vacuum pump 2 (module 3) depend on devices that stayed up:
    // at most a scan in which their own device missed a request (a timeout on a loaded
    // machine) counts against them, and such scans are rare.
    for (a, device) in [("belt_conveyor", 0), ("vacuum_pump_2", 2)] {
        let good = devices[device]["good_scans"].as_u64().expect("good_scans");
        let missed = scans - good;
        assert!(
            missed <= scans / 100,
            "{a}: its device missed {missed} scans"
        );
        let n = uncommanded[a].as_u64().expect("uncommanded");
        let tripped = trips[format!("{a}_input_not_good")]
            .as_u64()
            .expect("trips");
        assert!(
            n <= missed && tripped <= missed,
            "{a}: not commanded {n}, input trips {tripped}, its device missed {missed} scans"
        );
    }
    assert!(
        belt_ran && feeder_ran,
        "during the outage: belt ran {belt_ran}, rotary feeder ran {feeder_ran}"
    );
    // The log named the device.
    for needle in [
        "device module_2: link lost",
        "device module_2: link restored",
        "vacuum_pump_1 is not commanded",
        "vacuum_pump_1 commanded again",
    ] {
        assert!(text.contains(needle), "{needle:?} not in the log:\n{text}");
    }
    // After the restart the plant runs under control again: good episodes after it.
    let episodes = r["episode_records"].as_array().expect("episodes");
    let good_after = episodes
        .iter()
        .filter(|e| e["good"] == true && e["start_s"].as_f64() > Some(up_s + 1.0))
        .count();
    assert!(
        good_after >= 2,
        "good episodes after the restart: {good_after}"
    );
    let _ = std::fs::remove_file(&report);
    let _ = std::fs::remove_file(&log);
}
