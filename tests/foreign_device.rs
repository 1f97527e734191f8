//! A foreign device: `ecoscan map check`, `probe` and `run` (the real binary) against a
//! device that is not the simulator's layout — a small Modbus TCP server in this test with an
//! OpenPLC-style layout (`tests/data/openplc_map.toml`): measurements in %MW (holding
//! registers 1024+), the meters in %MD (holding registers 2048+, 32-bit, two of them low word
//! first), the actuators at %QX, the level switches at %IX with a gap, and a status word whose
//! bits are mapped with `bit = N`. The device refuses any read that touches an unmapped
//! address (IllegalDataAddress), so the map sets `max_gap = 0`; it has no step register, so
//! `run` uses `--clock realtime`.
//!
//! The device has no physics: it holds the values the test sets and records what the soft-PLC
//! writes. What must hold: the map checks; `probe` reads every signal good with the values the
//! test set (the little-word-order counter and the packed bits decoded right); `run` makes
//! only good scans with the planned number of requests, counts the meters' increases exactly
//! (a carry into the high word of a low-word-first counter included), writes the device's
//! coils and registers every scan and leaves it in a confirmed safe state, exit code 0.

use std::collections::HashMap;
use std::future::Future;
use std::net::SocketAddr;
use std::ops::Range;
use std::path::PathBuf;
use std::pin::Pin;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::sync::oneshot;
use tokio_modbus::server::Service;
use tokio_modbus::server::tcp::Server;
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

// The device's manual: what it holds, 0-based.
const COILS: Range<u16> = 0..3; // %QX0.0..%QX0.2
const DISCRETE_INPUTS: &[Range<u16>] = &[0..4, 8..10]; // %IX0.0..%IX0.3, %IX1.0, %IX1.1
const HOLDING: &[Range<u16>] = &[0..2, 1024..1029, 1030..1031, 2048..2074]; // %QW0-1, %MW0-4, %MW6, %MD0-12
/// Holding registers a client may write (%QW0 setpoint, %QW1 heartbeat).
const HOLDING_WRITABLE: Range<u16> = 0..2;

const STATUS: usize = 1024;
const MH1_LEVEL: usize = 1025;
const MH2_LEVEL: usize = 1026;
const B1_LEVEL: usize = 1027;
const B2_LEVEL: usize = 1028;
const B3_WEIGHT: usize = 1030;
/// %MD0, big word order (high word first).
const ENERGY_BELT: usize = 2048;
/// %MD8, little word order (low word first).
const ENERGY_TOTAL: usize = 2064;
/// %MD9, little word order.
const VOLUME_DELIVERED: usize = 2066;

/// The device's memory and what it saw.
#[derive(Debug, Default)]
struct Device {
    coils: Vec<bool>,
    discrete_inputs: Vec<bool>,
    holding: Vec<u16>,
    requests: u64,
    refused: u64,
    coil_writes: u64,
    register_writes: u64,
    /// Per coil: was it ever written on.
    coil_ever_on: [bool; 3],
    /// Largest belt setpoint written (rpm).
    max_setpoint: u16,
    /// Heartbeat values written, distinct consecutive.
    heartbeats: u64,
}

impl Device {
    fn new() -> Device {
        Device {
            coils: vec![false; 3],
            discrete_inputs: vec![false; 10],
            holding: vec![0; 2074],
            ..Device::default()
        }
    }

    fn set_u32_little(&mut self, at: usize, v: u32) {
        self.holding[at] = v as u16;
        self.holding[at + 1] = (v >> 16) as u16;
    }

    fn set_u32_big(&mut self, at: usize, v: u32) {
        self.holding[at] = (v >> 16) as u16;
        self.holding[at + 1] = v as u16;
    }
}

/// `address..address + quantity` when every address of it is in `mapped`.
fn mapped(
    mapped: &[Range<u16>],
    address: u16,
    quantity: usize,
) -> Result<Range<usize>, ExceptionCode> {
    let start = usize::from(address);
    let end = start + quantity;
    let inside = mapped
        .iter()
        .any(|r| usize::from(r.start) <= start && end <= usize::from(r.end));
    if quantity > 0 && inside {
        Ok(start..end)
    } else {
        Err(ExceptionCode::IllegalDataAddress)
    }
}

fn answer(d: &mut Device, request: Request<'static>) -> Result<Response, ExceptionCode> {
    match request {
        Request::ReadCoils(a, q) => {
            let r = mapped(std::slice::from_ref(&COILS), a, usize::from(q))?;
            Ok(Response::ReadCoils(d.coils[r].to_vec()))
        }
        Request::ReadDiscreteInputs(a, q) => {
            let r = mapped(DISCRETE_INPUTS, a, usize::from(q))?;
            Ok(Response::ReadDiscreteInputs(d.discrete_inputs[r].to_vec()))
        }
        Request::ReadHoldingRegisters(a, q) => {
            let r = mapped(HOLDING, a, usize::from(q))?;
            Ok(Response::ReadHoldingRegisters(d.holding[r].to_vec()))
        }
        Request::WriteMultipleCoils(a, values) => {
            let r = mapped(std::slice::from_ref(&COILS), a, values.len())?;
            for (i, &on) in r.clone().zip(values.iter()) {
                d.coil_ever_on[i] |= on;
            }
            d.coils[r].copy_from_slice(&values);
            d.coil_writes += 1;
            Ok(Response::WriteMultipleCoils(a, values.len() as u16))
        }
        Request::WriteMultipleRegisters(a, values) => {
            let r = mapped(std::slice::from_ref(&HOLDING_WRITABLE), a, values.len())?;
            for (i, &v) in r.clone().zip(values.iter()) {
                if i == 0 {
                    d.max_setpoint = d.max_setpoint.max(v);
                }
                if i == 1 && d.holding[1] != v {
                    d.heartbeats += 1;
                }
            }
            d.holding[r].copy_from_slice(&values);
            d.register_writes += 1;
            Ok(Response::WriteMultipleRegisters(a, values.len() as u16))
        }
        // No input registers, and no single-write function codes: ecoscan uses neither.
        _ => Err(ExceptionCode::IllegalFunction),
    }
}

struct OpenPlcService(Arc<Mutex<Device>>);

type ServiceFuture = Pin<Box<dyn Future<Output = Result<Response, ExceptionCode>> + Send>>;

impl Service for OpenPlcService {
    type Request = SlaveRequest<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = ServiceFuture;

    fn call(&self, req: Self::Request) -> Self::Future {
        let device = Arc::clone(&self.0);
        Box::pin(async move {
            let mut d = device
                .lock()
                .map_err(|_| ExceptionCode::ServerDeviceFailure)?;
            d.requests += 1;
            if req.slave != 1 {
                return Err(ExceptionCode::GatewayTargetDevice);
            }
            let out = answer(&mut d, req.request);
            if out.is_err() {
                d.refused += 1;
            }
            out
        })
    }
}

/// The device on 127.0.0.1, a port the OS chose; stopped (listener and connections closed)
/// when dropped.
struct OpenPlcServer {
    addr: SocketAddr,
    device: Arc<Mutex<Device>>,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl OpenPlcServer {
    fn start(device: Device) -> OpenPlcServer {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
        let addr = listener.local_addr().expect("local addr");
        listener.set_nonblocking(true).expect("nonblocking");
        let device = Arc::new(Mutex::new(device));
        let state = Arc::clone(&device);
        let (stop, stopped) = oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("server runtime");
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(listener).expect("listener");
                let server = Server::new(listener);
                let on_connected = |stream: tokio::net::TcpStream, _peer: SocketAddr| {
                    let service = OpenPlcService(Arc::clone(&state));
                    async move {
                        stream.set_nodelay(true)?;
                        Ok(Some((service, stream)))
                    }
                };
                tokio::select! {
                    _ = server.serve(&on_connected, |_err| {}) => {}
                    _ = stopped => {}
                }
            });
        });
        OpenPlcServer {
            addr,
            device,
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    fn with<T>(&self, f: impl FnOnce(&mut Device) -> T) -> T {
        let mut d = self.device.lock().expect("device lock");
        f(&mut d)
    }
}

impl Drop for OpenPlcServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn map_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join("openplc_map.toml")
}

fn ecoscan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(args)
        .output()
        .expect("run ecoscan")
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The plant in a quiet state: buffer 1 half full, buffer 2 and the dosing buffer empty,
/// mini hoppers low; the meters just below a carry into their high word.
fn plant_state(d: &mut Device) {
    d.discrete_inputs[2] = true; // buffer_2_empty
    d.discrete_inputs[8] = true; // buffer_3_empty
    d.holding[MH1_LEVEL] = 1_000; // 10.00 %
    d.holding[MH2_LEVEL] = 1_000;
    d.holding[B1_LEVEL] = 5_000;
    d.holding[B2_LEVEL] = 500;
    d.holding[B3_WEIGHT] = 250; // 0.250 kg
    d.set_u32_big(ENERGY_BELT, 0x0000_FFF0);
    d.set_u32_little(ENERGY_TOTAL, 0x0000_FFF0);
    d.set_u32_little(VOLUME_DELIVERED, 0x0000_FFFE);
}

#[test]
fn map_check_probe_and_run_against_an_openplc_style_device() {
    let map = map_path();
    let map_arg = map.to_str().expect("utf-8 path");

    // map check: the layout is a valid map.
    let out = ecoscan(&["map", "check", map_arg]);
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout
            .lines()
            .next()
            .is_some_and(|l| l.ends_with(": ok, 32 signals, device 127.0.0.1:502")),
        "{}",
        text(&out)
    );

    let mut device = Device::new();
    plant_state(&mut device);
    // For the probe only: two of the status word's bits set (bit 1 and bit 3).
    device.holding[STATUS] = 0b1010;
    let server = OpenPlcServer::start(device);
    let addr = server.addr.to_string();

    // probe: every signal good, with the values the device holds.
    let out = ecoscan(&["probe", "--map", map_arg, "--device", &addr, "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let pass: Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).expect("one JSON object");
    assert_eq!(pass["plan_reads"], 5, "{pass}");
    assert_eq!(pass["plan_error"], Value::Null, "{pass}");
    let signals: HashMap<&str, &Value> = pass["signals"]
        .as_array()
        .expect("signals")
        .iter()
        .map(|s| (s["name"].as_str().expect("name"), s))
        .collect();
    assert_eq!(signals.len(), 32);
    for (name, s) in &signals {
        assert_eq!(s["quality"], "good", "{name}: {s}");
    }
    let value = |name: &str| signals[name]["value"].as_f64().expect("a value");
    let raw = |name: &str| signals[name]["raw"].as_u64().expect("a raw value");
    for (name, expected) in [
        ("mini_hopper_1_overflow", 0.0),
        ("mini_hopper_2_overflow", 1.0),
        ("watchdog_tripped", 1.0),
        ("buffer_2_empty", 1.0),
        ("buffer_3_empty", 1.0),
        ("buffer_1_full", 0.0),
        ("mini_hopper_1_level", 10.0),
        ("buffer_1_level", 50.0),
        ("buffer_2_level", 5.0),
        ("buffer_3_weight", 0.25),
        ("energy_belt_conveyor", 6552.0),
        ("energy_total", 6552.0),
        ("volume_delivered", 65.534),
    ] {
        assert!(
            (value(name) - expected).abs() < 1e-9,
            "{name}: {} != {expected}",
            value(name)
        );
    }
    assert_eq!(raw("energy_total"), 0xFFF0, "low word first");
    assert_eq!(signals["watchdog_tripped"]["notation"], "41025.3");
    assert_eq!(
        server.with(|d| d.refused),
        0,
        "probe read only mapped addresses"
    );

    // The same map with the default max_gap bridges %IX0.4..%IX0.7 and %MW5: the device
    // refuses those reads, and probe says so.
    let bridging =
        std::env::temp_dir().join(format!("ecoscan-foreign-gap-{}.toml", std::process::id()));
    let with_gaps = std::fs::read_to_string(&map)
        .expect("map")
        .replace("max_gap = 0\n", "");
    std::fs::write(&bridging, with_gaps).expect("write map");
    let out = ecoscan(&[
        "probe",
        "--map",
        bridging.to_str().expect("utf-8"),
        "--device",
        &addr,
        "--json",
    ]);
    let _ = std::fs::remove_file(&bridging);
    let pass: Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).expect("one JSON object");
    // One read of %IX0.0..%IX1.1, one of %MW0..%MW6 and one of the %MD counters: the first
    // two touch unmapped addresses.
    assert_eq!(pass["plan_reads"], 3, "{pass}");
    assert_eq!(
        pass["plan_error"], "ReadDiscreteInputs: device exception 0x02 IllegalDataAddress",
        "{pass}"
    );
    assert_eq!(server.with(|d| std::mem::take(&mut d.refused)), 2);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("set [device] max_gap = 0"),
        "{}",
        text(&out)
    );

    // run: the rule controller for 1 s of wall time; while it runs the meters rise, two of
    // them across the carry into the high word of a low-word-first counter.
    server.with(|d| d.holding[STATUS] = 0);
    let dir = std::env::temp_dir().join(format!("ecoscan-foreign-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let report = dir.join("run.json");
    let bump = {
        let device = Arc::clone(&server.device);
        // After about 10 scans of 7 requests.
        let after = server.with(|d| d.requests) + 70;
        std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(10);
            while device.lock().expect("lock").requests < after && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            let mut d = device.lock().expect("lock");
            d.set_u32_big(ENERGY_BELT, 0x0000_FFF0 + 100); // +10.0 J
            d.set_u32_little(ENERGY_TOTAL, 0x0000_FFF0 + 32); // +3.2 J, carry into the high word
            d.set_u32_little(VOLUME_DELIVERED, 0x0000_FFFE + 5); // +0.005 L, carry too
        })
    };
    let out = ecoscan(&[
        "run",
        "--quiet",
        "--map",
        map_arg,
        "--device",
        &addr,
        "--controller",
        "rule",
        "--clock",
        "realtime",
        "--duration",
        "1",
        "--report",
        report.to_str().expect("utf-8 path"),
    ]);
    bump.join().expect("bump thread");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).expect("report"))
        .expect("report JSON");
    let _ = std::fs::remove_dir_all(&dir);
    let cycles = r["cycles"].as_u64().expect("cycles");
    assert!(
        (90..=101).contains(&cycles),
        "1 s at 10 ms: {cycles} scans\n{r}"
    );
    assert_eq!(r["good_scans"].as_u64(), Some(cycles), "{r}");
    assert_eq!(r["failed_requests"], 0, "{r}");
    assert_eq!(r["comm_lost_cycles"], 0, "{r}");
    assert_eq!(r["counter_faults"].as_array().map(Vec::len), Some(0), "{r}");
    // 2 reads of %IX (the gap is not bridged), 3 of the holding registers (%MW0-4, %MW6,
    // %MD0-12), one FC 15 of the coils, one FC 16 of setpoint and heartbeat.
    assert_eq!(r["requests_per_cycle"].as_f64(), Some(7.0), "{r}");
    let kj = |v: &Value| v.as_f64().expect("a number");
    assert!(
        (kj(&r["energy_by_actuator_kj"]["belt_conveyor"]) - 0.010).abs() < 1e-12,
        "{r}"
    );
    assert!((kj(&r["energy_total_kj"]) - 0.0032).abs() < 1e-12, "{r}");
    // The device's volume counter, as it reported it (evaluation only); the runtime's own
    // measurement saw a scale that did not move.
    assert!((kj(&r["device"]["volume_l"]) - 0.005).abs() < 1e-12, "{r}");
    assert_eq!(kj(&r["volume_l"]), 0.0, "{r}");
    assert_eq!(r["safe_state"], "confirmed", "{r}");

    // What the device saw: every request answered, outputs written every scan, the final
    // safe state (every coil off, belt setpoint 0) in its memory.
    server.with(|d| {
        assert_eq!(d.refused, 0);
        assert!(d.coil_writes >= cycles, "{} coil writes", d.coil_writes);
        assert!(
            d.register_writes >= cycles,
            "{} register writes",
            d.register_writes
        );
        assert!(
            d.heartbeats >= cycles - 1,
            "heartbeat changed {} times",
            d.heartbeats
        );
        assert_eq!(d.coils, vec![false; 3]);
        assert_eq!(d.holding[0], 0, "belt setpoint after the safe state");
        // What `rule` made of the inputs it read: mini hopper 1 low, so the belt ran at its
        // most efficient speed (1850 rpm); mini hopper 2 low, so the vibration conveyor ran;
        // the pumps stayed off (nothing to deliver into buffer 2 / the dosing buffer yet).
        assert_eq!(d.max_setpoint, 1850);
        assert_eq!(d.coil_ever_on, [false, true, false]);
    });
}
