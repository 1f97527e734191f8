//! The simulator's heartbeat watchdog against a frozen runtime: `ecoscan run` (realtime
//! clock, `rule`) as a child process against `ecoscan sim` (realtime, watchdog 300 ms), the
//! runtime frozen with SIGSTOP and resumed with SIGCONT, observed by a third party: a Modbus
//! client reading `watchdog_tripped` (discrete input 8), `heartbeat_age` (input register 13,
//! ms) and the outputs (coils 0–2, holding register 0).
//!
//! Expected: while the runtime runs, the heartbeat is younger than the watchdog time and the
//! watchdog is clear; frozen, the watchdog trips once the heartbeat is 300 ms old and the
//! device shows every output off; resumed, the next scan's heartbeat clears it. Plant time
//! must pass for the watchdog, so the test polls with deadlines (never a fixed sleep).

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{SimProcess, relaxed_map_path};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use runtime::transport::{BitTable, Link, ModbusTcp, RegisterTable, TcpConfig, Transport};

const WATCHDOG_MS: u16 = 300;

/// `ecoscan run` as a child; SIGKILLed on drop if still running.
struct RunProcess(Child);

impl Drop for RunProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Observation {
    tripped: bool,
    /// The heartbeat register (holding register 1) as the runtime last wrote it.
    heartbeat: u16,
    heartbeat_age_ms: u16,
    outputs_off: bool,
}

fn observe(client: &mut ModbusTcp) -> Option<Observation> {
    client.poll_reconnect(0);
    let mut tripped = [false];
    client
        .read_bits(BitTable::DiscreteInput, 8, &mut tripped)
        .ok()?;
    let mut age = [0u16];
    client
        .read_registers(RegisterTable::InputRegister, 13, &mut age)
        .ok()?;
    let mut coils = [true; 3];
    client.read_bits(BitTable::Coil, 0, &mut coils).ok()?;
    let mut holding = [1u16; 2];
    client
        .read_registers(RegisterTable::HoldingRegister, 0, &mut holding)
        .ok()?;
    Some(Observation {
        tripped: tripped[0],
        heartbeat: holding[1],
        heartbeat_age_ms: age[0],
        outputs_off: coils == [false; 3] && holding[0] == 0,
    })
}

/// Poll until `want` holds (deadline 10 s of wall time); returns the observation.
fn wait_for(
    client: &mut ModbusTcp,
    what: &str,
    want: impl Fn(&Observation) -> bool,
) -> Observation {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(o) = observe(client)
            && want(&o)
        {
            return o;
        }
        assert!(Instant::now() < deadline, "timed out waiting for: {what}");
        // Poll every 5 ms: often enough to see each state, without crowding the runtime's
        // own exchanges on a busy machine.
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn watchdog_trips_when_the_runtime_is_frozen_and_clears_when_it_resumes() {
    let watchdog = WATCHDOG_MS.to_string();
    let sim = SimProcess::spawn_at(
        "127.0.0.1:0",
        &["--clock", "realtime", "--watchdog-ms", &watchdog],
    );
    // The relaxed map: this test is about the device's watchdog against a frozen runtime,
    // not about request timeouts on a loaded test machine.
    let map = relaxed_map_path();
    let run = RunProcess(
        Command::new(env!("CARGO_BIN_EXE_ecoscan"))
            .arg("run")
            .arg("--map")
            .arg(&map)
            .args(["--device", &sim.addr.to_string()])
            .args(["--clock", "realtime", "--controller", "rule"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start ecoscan run"),
    );
    let pid = Pid::from_raw(i32::try_from(run.0.id()).expect("pid fits"));
    let mut client = ModbusTcp::new(TcpConfig {
        addr: sim.addr,
        unit_id: 1,
        timeout: Duration::from_secs(2),
        reconnect_base: Duration::from_millis(10),
        reconnect_cap: Duration::from_millis(50),
    })
    .expect("client");
    assert_eq!(client.poll_reconnect(0), Link::Reconnected);

    // Running: the runtime's heartbeat arrives (the register counts scans; the simulator
    // starts it at 0) and is fresh, the watchdog clear.
    let first = wait_for(&mut client, "the runtime's heartbeat", |o| {
        !o.tripped && o.heartbeat > 0 && o.heartbeat_age_ms < 100
    });
    let o = wait_for(&mut client, "the heartbeat to change", |o| {
        o.heartbeat != first.heartbeat
    });
    assert!(!o.tripped, "tripped with a running runtime");

    // Frozen.
    kill(pid, Signal::SIGSTOP).expect("SIGSTOP");
    let o = wait_for(&mut client, "the watchdog to trip", |o| o.tripped);
    assert!(
        o.heartbeat_age_ms >= WATCHDOG_MS,
        "tripped at heartbeat age {} ms",
        o.heartbeat_age_ms
    );
    assert!(o.outputs_off, "a tripped device must show every output off");
    // It stays tripped while the runtime stays frozen.
    let o = wait_for(&mut client, "an older heartbeat", |o| {
        o.heartbeat_age_ms >= WATCHDOG_MS + 100
    });
    assert!(o.tripped && o.outputs_off);
    let frozen_at = o.heartbeat;

    // Resumed: the next scan's heartbeat clears the trip.
    kill(pid, Signal::SIGCONT).expect("SIGCONT");
    let o = wait_for(&mut client, "the watchdog to clear", |o| !o.tripped);
    assert!(
        o.heartbeat_age_ms < WATCHDOG_MS,
        "{} ms",
        o.heartbeat_age_ms
    );
    assert_ne!(o.heartbeat, frozen_at, "cleared without a new heartbeat");
    let o = wait_for(&mut client, "a fresh heartbeat", |o| {
        o.heartbeat_age_ms < 100 && o.heartbeat != frozen_at
    });
    assert!(!o.tripped);

    // The runtime survived the freeze: SIGTERM ends it cleanly (safe state, report).
    let mut run = run;
    kill(pid, Signal::SIGTERM).expect("SIGTERM");
    let status = run.0.wait().expect("wait for ecoscan run");
    assert!(status.success(), "ecoscan run exited with {status}");
    let _ = std::fs::remove_file(&map);
}
