//! Misbehaving Modbus TCP devices against the scanner (the repository's io_map.toml, the real
//! [`ModbusTcp`] client on loopback): a slow device, one that answers exceptions, one that
//! closes the connection after every request, and ones that answer with a wrong transaction
//! or unit identifier.
//!
//! The device is a small tokio server in this file speaking raw MBAP frames (Modbus
//! Messaging on TCP/IP Implementation Guide V1.0b, section 3.1.3), so each fault is exactly
//! the one named. It binds before its address is handed on; nothing waits for it. The
//! controller wants every actuator on, so "safe" (every output off) is visible.
//!
//! Expected behaviour, per fault (each test states its numbers):
//!
//! | fault | tags (scan 1 / scan 2 of the fault) | scan's outputs | counters | recovery |
//! |---|---|---|---|---|
//! | slow (answer after 1.5 s, timeout 150 ms) | first request's tags Stale, the rest CommLost / all CommLost | off from scan 1 | `timeouts`, `disconnects` | Good within the reconnect cap |
//! | exception 0x04 | all Bad / all Bad | off from scan 1 | `exceptions` = requests, no disconnect | Good at the next scan, no reconnect |
//! | close after each request | the first read's tags Good, the rest CommLost | off from scan 1 | `io_errors`, one reconnect per scan | Good at the next scan |
//! | wrong transaction id | Stale + CommLost / all CommLost | off from scan 1 | `io_errors` (protocol), `disconnects` | Good within the reconnect cap |
//! | wrong unit id | as wrong transaction id | off | as above | as above |
//!
//! tokio-modbus 0.17's client compares the whole MBAP header (transaction id, protocol id,
//! unit id) of the answer with the request's and reports a mismatch as a protocol error; the
//! runtime then drops the connection. The wrong-id tests prove that such an answer is never
//! taken as good: the wrong device's registers hold values that would decode as *good* and
//! different from the right ones, and no tag ever takes them.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use runtime::control::{Action, Commands, Controller, PeriodOutcome, ProcessInputs};
use runtime::image::Quality;
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, ScanOutcome, Scanner};
use runtime::transport::{ModbusTcp, TcpConfig, Transport, TransportCounters};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

const CYCLE_NS: u64 = 10_000_000;
const TIMEOUT: Duration = Duration::from_millis(150);
const SLOW_DELAY: Duration = Duration::from_millis(1500);
const RECONNECT_BASE: Duration = Duration::from_millis(10);
const RECONNECT_CAP: Duration = Duration::from_millis(80);

// ----- the misbehaving device -----

/// How the device answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum Mode {
    Normal = 0,
    Slow = 1,
    Exception = 2,
    CloseAfterEach = 3,
    WrongTransaction = 4,
    WrongUnit = 5,
}

impl Mode {
    fn from_u8(v: u8) -> Mode {
        match v {
            1 => Mode::Slow,
            2 => Mode::Exception,
            3 => Mode::CloseAfterEach,
            4 => Mode::WrongTransaction,
            5 => Mode::WrongUnit,
            _ => Mode::Normal,
        }
    }
}

const COILS: usize = 3;
const DISCRETE_INPUTS: usize = 13;
const INPUT_REGISTERS: usize = 49;
const HOLDING_REGISTERS: usize = 3;
/// Mini hopper 1 level register of the map (0.01 %).
const MINI_HOPPER_1_LEVEL: usize = 0;
/// The right device reads 12.34 %; an answer meant for another request or unit would carry
/// 56.78 %, also a good value, so taking it would be visible.
const RIGHT_LEVEL: u16 = 1234;
const WRONG_LEVEL: u16 = 5678;

#[derive(Debug, Default)]
struct DeviceState {
    coils: [bool; COILS],
    holding_registers: [u16; HOLDING_REGISTERS],
    /// Writes that reached the device.
    writes: u64,
}

struct FakeDevice {
    mode: AtomicU8,
    state: Mutex<DeviceState>,
    requests: AtomicU64,
    connections: AtomicU64,
}

impl FakeDevice {
    fn mode(&self) -> Mode {
        Mode::from_u8(self.mode.load(Ordering::SeqCst))
    }
    fn set_mode(&self, mode: Mode) {
        self.mode.store(mode as u8, Ordering::SeqCst);
    }
    fn coils(&self) -> [bool; COILS] {
        self.state.lock().unwrap().coils
    }
    fn writes(&self) -> u64 {
        self.state.lock().unwrap().writes
    }
}

/// The device's own answer (exception PDUs for requests outside its tables).
fn answer(device: &FakeDevice, pdu: &[u8], level: u16) -> Vec<u8> {
    let fc = pdu[0];
    let word = |i: usize| u16::from_be_bytes([pdu[i], pdu[i + 1]]);
    let exception = |code: u8| vec![fc | 0x80, code];
    if pdu.len() < 5 {
        return exception(3);
    }
    let (address, quantity) = (usize::from(word(1)), usize::from(word(3)));
    let fits = |len: usize| quantity >= 1 && address + quantity <= len;
    let mut state = device.state.lock().unwrap();
    match fc {
        0x01 | 0x02 => {
            let len = if fc == 1 { COILS } else { DISCRETE_INPUTS };
            if !fits(len) {
                return exception(2);
            }
            let mut bytes = vec![0u8; quantity.div_ceil(8)];
            for i in 0..quantity {
                let on = fc == 1 && state.coils[address + i];
                bytes[i / 8] |= u8::from(on) << (i % 8);
            }
            let mut out = vec![fc, bytes.len() as u8];
            out.extend_from_slice(&bytes);
            out
        }
        0x03 | 0x04 => {
            let len = if fc == 3 {
                HOLDING_REGISTERS
            } else {
                INPUT_REGISTERS
            };
            if !fits(len) {
                return exception(2);
            }
            let mut out = vec![fc, (2 * quantity) as u8];
            for a in address..address + quantity {
                let v = match (fc, a) {
                    (3, a) => state.holding_registers[a],
                    (_, MINI_HOPPER_1_LEVEL) => level,
                    _ => 0,
                };
                out.extend_from_slice(&v.to_be_bytes());
            }
            out
        }
        0x0F => {
            if !fits(COILS) || pdu.len() < 6 + quantity.div_ceil(8) {
                return exception(2);
            }
            for i in 0..quantity {
                state.coils[address + i] = pdu[6 + i / 8] >> (i % 8) & 1 == 1;
            }
            state.writes += 1;
            pdu[..5].to_vec()
        }
        0x10 => {
            if !fits(HOLDING_REGISTERS) || pdu.len() < 6 + 2 * quantity {
                return exception(2);
            }
            for i in 0..quantity {
                state.holding_registers[address + i] = word(6 + 2 * i);
            }
            state.writes += 1;
            pdu[..5].to_vec()
        }
        _ => exception(1),
    }
}

/// Serve one connection: read MBAP frames, answer according to the current mode.
async fn connection(device: Arc<FakeDevice>, mut stream: tokio::net::TcpStream) {
    let _ = stream.set_nodelay(true);
    loop {
        let mut header = [0u8; 7];
        if stream.read_exact(&mut header).await.is_err() {
            return;
        }
        let length = usize::from(u16::from_be_bytes([header[4], header[5]]));
        if length < 2 {
            return;
        }
        let mut pdu = vec![0u8; length - 1];
        if stream.read_exact(&mut pdu).await.is_err() {
            return;
        }
        device.requests.fetch_add(1, Ordering::SeqCst);
        let mode = device.mode();
        let mut transaction = u16::from_be_bytes([header[0], header[1]]);
        let mut unit = header[6];
        let mut level = RIGHT_LEVEL;
        let response = match mode {
            Mode::Exception => vec![pdu[0] | 0x80, 0x04], // ServerDeviceFailure
            _ => {
                if mode == Mode::WrongTransaction {
                    transaction = transaction.wrapping_add(1);
                    level = WRONG_LEVEL;
                }
                if mode == Mode::WrongUnit {
                    unit = unit.wrapping_add(1);
                    level = WRONG_LEVEL;
                }
                answer(&device, &pdu, level)
            }
        };
        if mode == Mode::Slow {
            tokio::time::sleep(SLOW_DELAY).await;
        }
        let mut frame = Vec::with_capacity(7 + response.len());
        frame.extend_from_slice(&transaction.to_be_bytes());
        frame.extend_from_slice(&[0, 0]);
        frame.extend_from_slice(&((response.len() + 1) as u16).to_be_bytes());
        frame.push(unit);
        frame.extend_from_slice(&response);
        if stream.write_all(&frame).await.is_err() {
            return;
        }
        if mode == Mode::CloseAfterEach {
            return;
        }
    }
}

/// The device on its own thread and runtime; bound before `start` returns.
struct Server {
    addr: SocketAddr,
    device: Arc<FakeDevice>,
    _stop: tokio::sync::oneshot::Sender<()>,
}

impl Server {
    fn start(mode: Mode) -> Server {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind loopback");
        listener.set_nonblocking(true).expect("non-blocking");
        let addr = listener.local_addr().expect("local addr");
        let device = Arc::new(FakeDevice {
            mode: AtomicU8::new(mode as u8),
            state: Mutex::new(DeviceState::default()),
            requests: AtomicU64::new(0),
            connections: AtomicU64::new(0),
        });
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let d = Arc::clone(&device);
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("server runtime");
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(listener).expect("listener");
                let accept = async {
                    while let Ok((stream, _)) = listener.accept().await {
                        d.connections.fetch_add(1, Ordering::SeqCst);
                        tokio::spawn(connection(Arc::clone(&d), stream));
                    }
                };
                tokio::select! {
                    () = accept => {}
                    _ = stopped => {}
                }
            });
        });
        Server {
            addr,
            device,
            _stop: stop,
        }
    }
}

// ----- the scanner side -----

/// Wants every actuator on, always; counts the periods it was told were good / not good.
#[derive(Debug, Default)]
struct AllOn {
    good_periods: u64,
    bad_periods: u64,
}

impl Controller for AllOn {
    fn name(&self) -> &'static str {
        "all-on"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, previous: Option<&PeriodOutcome>) -> Action {
        match previous {
            Some(p) if p.inputs_good => self.good_periods += 1,
            Some(_) => self.bad_periods += 1,
            None => {}
        }
        Action {
            vacuum_pump_1_priming_s: 5.0,
            vacuum_pump_2_priming_s: 5.0,
            belt_conveyor_rpm: 1000.0,
            vibration_conveyor_on: true,
        }
    }
}

fn all_on(c: &Commands) -> bool {
    c.belt_conveyor_rpm > 0.0 && c.vibration_conveyor_on && c.vacuum_pump_1_on && c.vacuum_pump_2_on
}

fn all_off(c: &Commands) -> bool {
    c.belt_conveyor_rpm == 0.0
        && !c.vibration_conveyor_on
        && !c.vacuum_pump_1_on
        && !c.vacuum_pump_2_on
}

struct Harness {
    map: IoMap,
    scanner: Scanner<AllOn>,
    transport: ModbusTcp,
    now_ns: u64,
}

impl Harness {
    fn new(server: &Server) -> Harness {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
        let mut map = IoMap::load(&path, required_signals(false)).expect("repository map");
        map.set_device_addr(server.addr);
        let config = ScanConfig {
            clock: Clock::Realtime { speed: 1.0 },
            ..ScanConfig::default()
        };
        let scanner = Scanner::new(&map, AllOn::default(), config).expect("scanner");
        let mut tcp = TcpConfig::from_device(map.device());
        tcp.timeout = TIMEOUT;
        tcp.reconnect_base = RECONNECT_BASE;
        tcp.reconnect_cap = RECONNECT_CAP;
        Harness {
            map,
            scanner,
            transport: ModbusTcp::new(tcp).expect("client runtime"),
            now_ns: 1,
        }
    }

    fn scan(&mut self) -> ScanOutcome {
        let outcome = self.scanner.scan(&mut self.transport, self.now_ns);
        self.now_ns += CYCLE_NS;
        outcome
    }

    fn quality(&self, name: &str) -> Quality {
        self.scanner
            .image()
            .quality(self.map.signal(name).expect("signal in map"))
    }

    fn level(&self) -> Option<f64> {
        self.scanner
            .image()
            .value(self.map.signal("mini_hopper_1_level").expect("in map"))
    }

    fn counters(&self) -> TransportCounters {
        self.transport.counters()
    }

    /// Scans with a good device until every output is on (the controller's wish).
    fn run_good(&mut self, scans: u32) {
        for i in 0..scans {
            let o = self.scan();
            assert!(o.inputs_good && !o.comm_lost, "good scan {i}: {o:?}");
            assert!(all_on(&o.commands), "good scan {i}: {:?}", o.commands);
        }
        assert_eq!(self.quality("mini_hopper_1_level"), Quality::Good);
        assert_eq!(self.level(), Some(f64::from(RIGHT_LEVEL) * 0.01));
    }

    /// Within one decision period (50 scans) every output is on again.
    fn pumps_restart_at_next_decision(&mut self) {
        for _ in 0..50 {
            let o = self.scan();
            assert!(o.inputs_good, "{o:?}");
            if all_on(&o.commands) {
                return;
            }
        }
        panic!("the pumps did not restart at the next decision");
    }

    /// After the device is fixed: scans until inputs are good again; returns how many.
    fn recover(&mut self, max_scans: u32) -> u32 {
        for n in 1..=max_scans {
            let o = self.scan();
            if o.inputs_good {
                // The conveyors follow the action at once; a pump cycle the interlocks cut
                // short is not resumed, the next decision starts a new one.
                let c = o.commands;
                assert!(
                    c.belt_conveyor_rpm > 0.0 && c.vibration_conveyor_on,
                    "recovered scan: {c:?}"
                );
                self.pumps_restart_at_next_decision();
                return n;
            }
            assert!(
                all_off(&o.commands),
                "scan {n} before recovery: {:?}",
                o.commands
            );
        }
        panic!("no recovery within {max_scans} scans");
    }
}

/// Scans that fit in the reconnect cap, plus the scan that reconnects and one to spare.
fn cap_scans() -> u32 {
    (RECONNECT_CAP.as_nanos() as u64 / CYCLE_NS) as u32 + 2
}

#[test]
fn slow_device_times_out_goes_stale_then_comm_lost_outputs_off_and_recovers() {
    let server = Server::start(Mode::Normal);
    let mut h = Harness::new(&server);
    h.run_good(3);
    server.device.set_mode(Mode::Slow);

    let o = h.scan();
    assert!(o.comm_lost && !o.inputs_good);
    assert!(all_off(&o.commands), "{:?}", o.commands);
    // The first read (discrete inputs) timed out: its tags keep their value, Stale; the link
    // is then down, so the input registers are CommLost at once.
    assert_eq!(h.quality("buffer_2_full"), Quality::Stale);
    assert_eq!(h.quality("mini_hopper_1_level"), Quality::CommLost);
    assert_eq!(h.counters().timeouts, 1);
    assert_eq!(h.counters().disconnects, 1);

    let o = h.scan();
    assert!(o.comm_lost && all_off(&o.commands));
    assert_eq!(h.quality("buffer_2_full"), Quality::CommLost);
    assert_eq!(h.quality("mini_hopper_1_level"), Quality::CommLost);
    for _ in 0..3 {
        let o = h.scan();
        assert!(o.comm_lost && all_off(&o.commands), "{o:?}");
    }
    let c = h.counters();
    // Every timed-out attempt dropped the link; between attempts requests fail at once.
    assert!(c.timeouts >= 2 && c.disconnects == c.timeouts, "{c:?}");

    server.device.set_mode(Mode::Normal);
    let n = h.recover(cap_scans());
    assert!(n <= cap_scans(), "recovered after {n} scans");
    assert_eq!(h.quality("mini_hopper_1_level"), Quality::Good);
    assert_eq!(h.level(), Some(12.34));
    assert!(h.counters().reconnects >= 1);
    let report = h.scanner.report(&h.transport, Default::default());
    assert!(report.comm_lost_cycles >= 5, "{}", report.comm_lost_cycles);
    assert!(
        report.interlock_trips_total >= 4,
        "{:?}",
        report.interlock_trips
    );
}

#[test]
fn exception_device_marks_tags_bad_keeps_the_link_outputs_off_and_recovers() {
    let server = Server::start(Mode::Normal);
    let mut h = Harness::new(&server);
    h.run_good(3);
    let before = h.counters();
    let writes_before = server.device.writes();
    server.device.set_mode(Mode::Exception);

    for scan in 1..=4 {
        let o = h.scan();
        // The device is there and answers: not a comm loss, but nothing is usable.
        assert!(!o.comm_lost && !o.inputs_good, "scan {scan}: {o:?}");
        assert!(all_off(&o.commands), "scan {scan}: {:?}", o.commands);
        for name in ["buffer_2_full", "mini_hopper_1_level", "energy_total"] {
            assert_eq!(h.quality(name), Quality::Bad, "scan {scan}: {name}");
        }
        // A Bad tag's value is not offered for use.
        assert_eq!(h.level(), None);
    }
    let c = h.counters();
    // 2 reads + 2 writes per scan, each answered with an exception; the link stays up.
    assert_eq!(c.exceptions - before.exceptions, 4 * 4, "{c:?}");
    assert_eq!(c.disconnects, before.disconnects);
    assert_eq!(c.timeouts, 0);
    assert_eq!(
        server.device.writes(),
        writes_before,
        "a refused write was applied"
    );

    server.device.set_mode(Mode::Normal);
    assert_eq!(h.recover(1), 1, "recovers at the next scan");
    assert_eq!(h.counters().reconnects, 0);
    assert_eq!(server.device.coils(), [true, true, true]);
}

#[test]
fn device_closing_after_each_request_never_yields_a_good_scan_and_recovers() {
    let server = Server::start(Mode::Normal);
    let mut h = Harness::new(&server);
    h.run_good(3);
    let connections_before = server.device.connections.load(Ordering::SeqCst);
    server.device.set_mode(Mode::CloseAfterEach);

    let scans: u32 = 6;
    for scan in 1..=scans {
        let o = h.scan();
        assert!(o.comm_lost && !o.inputs_good, "scan {scan}: {o:?}");
        assert!(all_off(&o.commands), "scan {scan}: {:?}", o.commands);
        // The discrete inputs are answered on each new connection (Good, but not trusted in
        // a comm-lost scan); the input registers fail: Stale once, then CommLost.
        let expected = if scan == 1 {
            Quality::Stale
        } else {
            Quality::CommLost
        };
        assert_eq!(h.quality("mini_hopper_1_level"), expected, "scan {scan}");
    }
    let c = h.counters();
    // Each connection carries exactly one answered request, then the next one fails.
    assert!(c.io_errors >= u64::from(scans) / 2, "{c:?}");
    let connections = server.device.connections.load(Ordering::SeqCst) - connections_before;
    assert!(
        (u64::from(scans) / 2..=u64::from(scans)).contains(&connections),
        "{connections} connections in {scans} scans ({c:?})"
    );

    server.device.set_mode(Mode::Normal);
    let n = h.recover(cap_scans());
    assert!(n <= 2, "recovered after {n} scans");
    assert_eq!(h.level(), Some(12.34));
}

/// Wrong transaction id or wrong unit id: never good, never the wrong value.
fn wrong_id(mode: Mode) {
    let server = Server::start(Mode::Normal);
    let mut h = Harness::new(&server);
    h.run_good(3);
    server.device.set_mode(mode);

    let o = h.scan();
    assert!(
        o.comm_lost && !o.inputs_good && all_off(&o.commands),
        "{o:?}"
    );
    assert_eq!(h.quality("buffer_2_full"), Quality::Stale);
    assert_eq!(h.quality("mini_hopper_1_level"), Quality::CommLost);
    for scan in 2..=8 {
        let o = h.scan();
        assert!(
            o.comm_lost && all_off(&o.commands),
            "{mode:?} scan {scan}: {o:?}"
        );
        assert_eq!(h.quality("mini_hopper_1_level"), Quality::CommLost);
        // The last good value is kept (not offered: CommLost), never the wrong device's.
        assert_ne!(
            h.scanner
                .image()
                .tag(h.map.signal("mini_hopper_1_level").unwrap())
                .unwrap()
                .raw,
            u32::from(WRONG_LEVEL)
        );
    }
    let c = h.counters();
    assert!(c.io_errors >= 2 && c.disconnects >= 2, "{mode:?}: {c:?}");
    assert_eq!(
        c.timeouts, 0,
        "{mode:?}: the mismatch is seen at once, not by timeout"
    );

    server.device.set_mode(Mode::Normal);
    let n = h.recover(cap_scans());
    assert!(n <= cap_scans(), "recovered after {n} scans");
    assert_eq!(h.level(), Some(12.34));
}

#[test]
fn wrong_transaction_id_is_a_protocol_error_never_a_good_answer() {
    wrong_id(Mode::WrongTransaction);
}

#[test]
fn wrong_unit_id_is_a_protocol_error_never_a_good_answer() {
    wrong_id(Mode::WrongUnit);
}

#[test]
fn learning_is_told_every_faulty_period_is_not_good() {
    // Decision periods of 50 scans: an exception burst at scans 120..125, inside the third.
    let server = Server::start(Mode::Normal);
    let mut h = Harness::new(&server);
    for _ in 0..120 {
        h.scan();
    }
    server.device.set_mode(Mode::Exception);
    for _ in 0..5 {
        h.scan();
    }
    server.device.set_mode(Mode::Normal);
    for _ in 0..(175 + 1) {
        h.scan();
    }
    // Periods closed: [0,50), [50,100) good; [100,150) had the burst; [150,200), [200,250)
    // good; the scan at 300 closes [250,300). (A burst at a boundary also makes the period
    // it closes not good: its end reading is not good, so no reward can be computed.)
    let c = h.scanner.program().controller();
    assert_eq!(
        c.bad_periods, 1,
        "good {} bad {}",
        c.good_periods, c.bad_periods
    );
    assert_eq!(c.good_periods, 5);
}

#[test]
fn a_device_restart_resets_counters_without_a_bogus_wrap() {
    use runtime::episode::Counter;
    let c = |raw: u32| Counter::counts(raw, 0.001);
    // (earlier, now, expected increase in L)
    let cases: [(u32, u32, f64); 5] = [
        (1_000, 1_500, 0.5),               // plain increase
        (u32::MAX - 99, 400, 0.5),         // a real wrap of the 32-bit meter
        (2_000_000, 300, 0.3),             // the device restarted: counted from zero
        (5, 5, 0.0),                       // no change
        (0, (1 << 31) - 1, 2_147_483.647), // the largest increase taken as one
    ];
    for (earlier, now, expected) in cases {
        let got = c(now).since(&c(earlier));
        assert!(
            (got - expected).abs() < 1e-9,
            "{earlier} -> {now}: {got}, expected {expected}"
        );
    }
}
