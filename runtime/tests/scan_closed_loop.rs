//! The scan loop closed around a tiny plant model written here (not the simulator: the
//! runtime must not depend on it), on the in-memory register bank with the virtual clock.
//!
//! The model follows the device manual of the default `io_map.toml` (addresses looked up by
//! signal name) and the published figures: belt 0.01/60 L/s per rpm, pumps evacuate then
//! convey at a constant rate into a container discharged at switch-off, vibration conveyor
//! 0.40 L/s, demand 0.1 L/s from the dosing buffer, 17.42 L buffers, 9.1 L mini hoppers.
//! It steps when the runtime writes the `step` register, as the simulator does in lockstep, and
//! serves the running feedback of actuators that obey.

use core::sync::atomic::AtomicBool;
use std::sync::Arc;

use runtime::control::{
    Commands, InterlockId, PaperBaseline, PaperBaselineConfig, Rule, RuleConfig,
};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, SafeState, SafeStateError, ScanConfig, Scanner};
use runtime::snapshot::{Snapshot, SnapshotView};
use runtime::transport::{
    BitTable, Link, MemoryBank, RegisterTable, Transport, TransportCounters, TransportError,
};

fn map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    match IoMap::load(&path, required_signals(false)) {
        Ok(m) => m,
        Err(e) => panic!("io_map.toml: {e}"),
    }
}

const DT: f64 = 0.01;
const BUFFER_L: f64 = 17.42;
const HOPPER_L: f64 = 9.1;
const DENSITY: f64 = 0.6;

#[derive(Default, Clone, Copy)]
struct Pump {
    on_s: f64,
    content_l: f64,
}

impl Pump {
    /// One step; returns (drawn from the source, discharged downstream).
    fn step(&mut self, on: bool, evac_s: f64, rate: f64, cap: f64, source_l: f64) -> (f64, f64) {
        if !on {
            let d = self.content_l;
            *self = Pump::default();
            return (0.0, d);
        }
        self.on_s += DT;
        if self.on_s <= evac_s {
            return (0.0, 0.0);
        }
        let moved = (rate * DT).min(cap - self.content_l).min(source_l).max(0.0);
        self.content_l += moved;
        (moved, 0.0)
    }
}

/// Energies in 0.1 J and volumes in mL start near 2^32 so the runtime's counters wrap.
const COUNTER_START: u32 = u32::MAX - 200_000;

struct TinyPlant {
    bank: MemoryBank,
    addr: std::collections::HashMap<&'static str, u16>,
    buffer_1: f64,
    hopper_1: f64,
    buffer_2: f64,
    hopper_2: f64,
    buffer_3: f64,
    pump_1: Pump,
    pump_2: Pump,
    energy_j: [f64; 5], // belt, vibration, pump 1, pump 2, rotary feeder
    delivered_l: f64,
    spilled_l: f64,
    short_l: f64,
    steps: u64,
    /// When Some(n): the link drops after n steps.
    drop_after: Option<u64>,
    /// When Some((every, down)): the link is down for `down` of every `every` scans.
    flaky: Option<(u64, u64)>,
    /// Scans seen (cyclic output writes).
    polls: u64,
}

impl TinyPlant {
    fn new(map: &IoMap) -> TinyPlant {
        let mut addr = std::collections::HashMap::new();
        for name in [
            "vacuum_pump_1_on",
            "vibration_conveyor_on",
            "vacuum_pump_2_on",
            "buffer_1_empty",
            "buffer_1_full",
            "buffer_2_empty",
            "buffer_2_full",
            "buffer_3_empty",
            "buffer_3_full",
            "mini_hopper_1_overflow",
            "mini_hopper_2_overflow",
            "belt_conveyor_running",
            "vacuum_pump_1_running",
            "vibration_conveyor_running",
            "vacuum_pump_2_running",
            "mini_hopper_1_level",
            "mini_hopper_2_level",
            "buffer_1_level",
            "buffer_2_level",
            "buffer_3_weight",
            "rotary_feeder_speed",
            "energy_belt_conveyor",
            "energy_vibration_conveyor",
            "energy_vacuum_pump_1",
            "energy_vacuum_pump_2",
            "energy_rotary_feeder",
            "air_energy_vibration_conveyor",
            "air_energy_vacuum_pump_1",
            "air_energy_vacuum_pump_2",
            "energy_total",
            "volume_delivered",
            "volume_spilled",
            "volume_shortfall",
            "volume_supplied",
            "belt_conveyor_speed_setpoint",
            "step",
            "heartbeat",
        ] {
            let id = map
                .signal(name)
                .unwrap_or_else(|| panic!("{name} not in the map"));
            addr.insert(name, map[id].address);
        }
        let mut p = TinyPlant {
            bank: MemoryBank::for_map(map),
            addr,
            buffer_1: 0.6 * BUFFER_L,
            hopper_1: 0.3 * HOPPER_L,
            buffer_2: 0.5 * BUFFER_L,
            hopper_2: 0.5 * HOPPER_L,
            buffer_3: 0.5 * BUFFER_L,
            pump_1: Pump::default(),
            pump_2: Pump::default(),
            energy_j: [0.0; 5],
            delivered_l: 0.0,
            spilled_l: 0.0,
            short_l: 0.0,
            steps: 0,
            drop_after: None,
            flaky: None,
            polls: 0,
        };
        p.publish();
        p
    }

    fn commands(&self) -> Commands {
        let coil = |n| self.bank.coils()[usize::from(self.addr[n])];
        Commands {
            belt_conveyor_rpm: f64::from(
                self.bank.holding_registers()
                    [usize::from(self.addr["belt_conveyor_speed_setpoint"])],
            ),
            vacuum_pump_1_on: coil("vacuum_pump_1_on"),
            vibration_conveyor_on: coil("vibration_conveyor_on"),
            vacuum_pump_2_on: coil("vacuum_pump_2_on"),
        }
    }

    fn step(&mut self) {
        let c = self.commands();
        let rpm = if c.belt_conveyor_rpm >= 450.0 {
            c.belt_conveyor_rpm.min(1850.0)
        } else {
            0.0
        };
        // Supply keeps buffer 1 topped up to 80 %.
        self.buffer_1 = (self.buffer_1 + 1.0 * DT)
            .min(0.8 * BUFFER_L)
            .max(self.buffer_1);
        let belt = (rpm * 0.01 / 60.0 * DT).min(self.buffer_1);
        self.buffer_1 -= belt;
        self.hopper_1 += belt;
        let (d1, out1) = self
            .pump_1
            .step(c.vacuum_pump_1_on, 0.567, 0.53, 2.124, self.hopper_1);
        self.hopper_1 -= d1;
        self.buffer_2 += out1;
        let vib = if c.vibration_conveyor_on {
            (0.4 * DT).min(self.buffer_2)
        } else {
            0.0
        };
        self.buffer_2 -= vib;
        self.hopper_2 += vib;
        let (d2, out2) = self
            .pump_2
            .step(c.vacuum_pump_2_on, 0.979, 0.373, 3.178, self.hopper_2);
        self.hopper_2 -= d2;
        self.buffer_3 += out2;
        let demand = 0.1 * DT;
        let fed = demand.min(self.buffer_3);
        self.buffer_3 -= fed;
        self.delivered_l += fed;
        self.short_l += demand - fed;
        for (v, cap) in [
            (&mut self.hopper_1, HOPPER_L),
            (&mut self.buffer_2, BUFFER_L),
            (&mut self.hopper_2, HOPPER_L),
            (&mut self.buffer_3, BUFFER_L),
        ] {
            if *v > cap {
                self.spilled_l += *v - cap;
                *v = cap;
            }
        }
        let belt_w = if rpm > 0.0 {
            40.0 + 10.5 * (rpm - 450.0) / 1400.0
        } else {
            0.0
        };
        let powers = [
            belt_w,
            if c.vibration_conveyor_on { 26.9 } else { 0.0 },
            if c.vacuum_pump_1_on { 305.0 } else { 0.0 },
            if c.vacuum_pump_2_on { 456.0 } else { 0.0 },
            200.0,
        ];
        for (e, p) in self.energy_j.iter_mut().zip(powers) {
            *e += p * DT;
        }
        self.steps += 1;
    }

    fn publish(&mut self) {
        let a = self.addr.clone();
        let c = self.commands();
        let di = self.bank.discrete_inputs_mut();
        // The running feedback: every actuator obeys its command.
        di[usize::from(a["belt_conveyor_running"])] = c.belt_conveyor_rpm >= 450.0;
        di[usize::from(a["vacuum_pump_1_running"])] = c.vacuum_pump_1_on;
        di[usize::from(a["vibration_conveyor_running"])] = c.vibration_conveyor_on;
        di[usize::from(a["vacuum_pump_2_running"])] = c.vacuum_pump_2_on;
        let pct = |v: f64, cap: f64| 100.0 * v / cap;
        di[usize::from(a["buffer_1_empty"])] = pct(self.buffer_1, BUFFER_L) < 20.0;
        di[usize::from(a["buffer_1_full"])] = pct(self.buffer_1, BUFFER_L) >= 80.0;
        di[usize::from(a["buffer_2_empty"])] = pct(self.buffer_2, BUFFER_L) < 20.0;
        di[usize::from(a["buffer_2_full"])] = pct(self.buffer_2, BUFFER_L) >= 80.0;
        di[usize::from(a["buffer_3_empty"])] = pct(self.buffer_3, BUFFER_L) < 20.0;
        di[usize::from(a["buffer_3_full"])] = pct(self.buffer_3, BUFFER_L) >= 80.0;
        di[usize::from(a["mini_hopper_1_overflow"])] = pct(self.hopper_1, HOPPER_L) >= 95.0;
        di[usize::from(a["mini_hopper_2_overflow"])] = pct(self.hopper_2, HOPPER_L) >= 95.0;
        let ir = self.bank.input_registers_mut();
        let level = |v: f64, cap: f64| (100.0 * pct(v, cap)).round() as u16;
        ir[usize::from(a["mini_hopper_1_level"])] = level(self.hopper_1, HOPPER_L);
        ir[usize::from(a["mini_hopper_2_level"])] = level(self.hopper_2, HOPPER_L);
        ir[usize::from(a["buffer_1_level"])] = level(self.buffer_1, BUFFER_L);
        ir[usize::from(a["buffer_2_level"])] = level(self.buffer_2, BUFFER_L);
        ir[usize::from(a["buffer_3_weight"])] = (self.buffer_3 * DENSITY * 1000.0).round() as u16;
        // The feeder turns for the constant demand (0.1 L/s at the lab feeder's 0.01249 L/min
        // per rpm: 480 rpm), buffer 3 empty or not.
        ir[usize::from(a["rotary_feeder_speed"])] = 480;
        let mut u32_at = |name: &str, v: u32| {
            let i = usize::from(a[name]);
            ir[i] = (v >> 16) as u16;
            ir[i + 1] = v as u16;
        };
        let tenth_j = |j: f64| COUNTER_START.wrapping_add((j * 10.0).round() as u32);
        let ml = |l: f64| COUNTER_START.wrapping_add((l * 1000.0).round() as u32);
        let e = self.energy_j;
        u32_at("energy_belt_conveyor", tenth_j(e[0]));
        u32_at("energy_vibration_conveyor", tenth_j(e[1]));
        u32_at("energy_vacuum_pump_1", tenth_j(e[2]));
        u32_at("energy_vacuum_pump_2", tenth_j(e[3]));
        u32_at("energy_rotary_feeder", tenth_j(e[4]));
        u32_at("air_energy_vibration_conveyor", COUNTER_START);
        u32_at("air_energy_vacuum_pump_1", COUNTER_START);
        u32_at("air_energy_vacuum_pump_2", COUNTER_START);
        u32_at("energy_total", tenth_j(e.iter().sum()));
        u32_at("volume_delivered", ml(self.delivered_l));
        u32_at("volume_spilled", ml(self.spilled_l));
        u32_at("volume_shortfall", ml(self.short_l));
        u32_at("volume_supplied", COUNTER_START);
    }
}

impl Transport for TinyPlant {
    fn read_bits(&mut self, t: BitTable, a: u16, out: &mut [bool]) -> Result<(), TransportError> {
        self.bank.read_bits(t, a, out)
    }
    fn read_registers(
        &mut self,
        t: RegisterTable,
        a: u16,
        out: &mut [u16],
    ) -> Result<(), TransportError> {
        self.bank.read_registers(t, a, out)
    }
    fn write_coils(&mut self, a: u16, v: &[bool]) -> Result<(), TransportError> {
        self.bank.write_coils(a, v)
    }
    fn write_registers(&mut self, a: u16, v: &[u16]) -> Result<(), TransportError> {
        // The cyclic output write (it carries the heartbeat) comes once per scan, last, even
        // while the link is down: it sets the link state of the next scan.
        let hb = self.addr["heartbeat"];
        let cyclic = a <= hb && usize::from(hb - a) < v.len();
        let result = self.bank.write_registers(a, v);
        if let (true, Some((every, down))) = (cyclic, self.flaky) {
            self.polls += 1;
            self.bank.set_connected(self.polls % every >= down);
        }
        result?;
        let step = self.addr["step"];
        if let Some(&n) = usize::from(step)
            .checked_sub(usize::from(a))
            .and_then(|i| v.get(i))
        {
            for _ in 0..n {
                self.step();
            }
            self.publish();
            if self.drop_after.is_some_and(|k| self.steps >= k) {
                self.bank.set_connected(false);
            }
        }
        Ok(())
    }
    fn is_connected(&self) -> bool {
        self.bank.is_connected()
    }
    fn poll_reconnect(&mut self, now_ns: u64) -> Link {
        self.bank.poll_reconnect(now_ns)
    }
    fn counters(&self) -> TransportCounters {
        self.bank.counters()
    }
}

fn config(duration_s: f64) -> ScanConfig {
    ScanConfig {
        clock: Clock::Virtual,
        duration_s: Some(duration_s),
        ..ScanConfig::default()
    }
}

fn run_rule(duration_s: f64) -> (RunReport, TinyPlant) {
    let map = map();
    let mut plant = TinyPlant::new(&map);
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config(duration_s))
        .unwrap_or_else(|e| panic!("{e}"));
    let r = s.run(&mut plant, &AtomicBool::new(false));
    (r, plant)
}

fn run_baseline(duration_s: f64) -> (RunReport, TinyPlant) {
    let map = map();
    let mut plant = TinyPlant::new(&map);
    let mut s = Scanner::new(
        &map,
        PaperBaseline::new(PaperBaselineConfig::default()),
        config(duration_s),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let r = s.run(&mut plant, &AtomicBool::new(false));
    (r, plant)
}

#[test]
fn both_controllers_supply_the_demand_without_spilling() {
    // 20 episodes of 15 s = 300 s of plant time, 30 000 scans each.
    for (name, (r, plant)) in [
        ("rule", run_rule(300.0)),
        ("paper-baseline", run_baseline(300.0)),
    ] {
        assert_eq!(r.cycles, 30_000, "{name}");
        assert_eq!(
            r.episodes, 19,
            "{name}: episodes end at 15, 30, ..., 285 s (+ partial)"
        );
        assert_eq!(r.good_episodes, 19, "{name}");
        assert_eq!(plant.spilled_l, 0.0, "{name}: the plant spilled");
        assert_eq!(r.spill_l, 0.0, "{name}");
        assert!(plant.short_l < 1e-9, "{name}: short {} L", plant.short_l);
        // 0.1 L/s for 300 s; the device's counters, as reported, agree with the plant's own
        // to 1 mL; the runtime's own measurement (loss in weight) to 0.1 %.
        assert!((plant.delivered_l - 30.0).abs() < 1e-6, "{name}");
        let device = r.device.expect("the device's volume counters are mapped");
        assert!(
            (device.volume_l - plant.delivered_l).abs() < 2e-3,
            "{name}: {}",
            device.volume_l
        );
        assert!(
            (r.volume_l - plant.delivered_l).abs() < 1e-3 * plant.delivered_l,
            "{name}: {}",
            r.volume_l
        );
        let supply_kj = plant.energy_j[..4].iter().sum::<f64>() / 1000.0;
        assert!(
            (r.energy_kj - supply_kj).abs() < 1e-3,
            "{name}: {} vs {supply_kj}",
            r.energy_kj
        );
        assert_eq!(r.comm_lost_cycles, 0);
        // One read per input table, one write per output table, plus the step write.
        assert!(
            (r.requests_per_cycle - 5.0).abs() < 1e-9,
            "{name}: {}",
            r.requests_per_cycle
        );
    }
}

#[test]
fn rule_uses_less_energy_per_litre_than_the_paper_baseline() {
    let (rule, _) = run_rule(300.0);
    let (base, _) = run_baseline(300.0);
    let rule_per_l = rule.energy_kj / rule.volume_l;
    let base_per_l = base.energy_kj / base.volume_l;
    eprintln!(
        "rule {rule_per_l:.4} kJ/L ({:?}), baseline {base_per_l:.4} kJ/L ({:?})",
        rule.energy_by_actuator_kj, base.energy_by_actuator_kj
    );
    // The tiny model moves full pump loads in both cases; the baseline's surplus is the
    // conveyors' running and the pumps' partial loads when the source hopper runs low.
    assert!(
        rule_per_l < base_per_l,
        "rule {rule_per_l:.3} kJ/L vs baseline {base_per_l:.3} kJ/L"
    );
    // And neither is absurd: between the belt-alone figure and 10 kJ/L.
    for (n, v) in [("rule", rule_per_l), ("baseline", base_per_l)] {
        assert!((0.2..10.0).contains(&v), "{n}: {v} kJ/L");
    }
}

#[test]
fn the_same_run_gives_the_same_numbers() {
    let (a, _) = run_rule(60.0);
    let (b, _) = run_rule(60.0);
    assert_eq!(a.episode_records, b.episode_records);
    assert_eq!(a.energy_kj.to_bits(), b.energy_kj.to_bits());
    assert_eq!(a.interlock_trips, b.interlock_trips);
}

#[test]
fn comm_loss_makes_outputs_safe_within_two_scans_and_the_loop_resumes() {
    let map = map();
    let mut plant = TinyPlant::new(&map);
    let mut s = Scanner::new(
        &map,
        PaperBaseline::new(PaperBaselineConfig::default()),
        config(1e9),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    for k in 0..500u64 {
        let o = s.scan(&mut plant, k);
        assert!(!o.comm_lost);
    }
    // The baseline runs the conveyors continuously: something is on.
    assert!(s.scan(&mut plant, 0).commands != Commands::OFF);
    plant.bank.set_connected(false);
    let first = s.scan(&mut plant, 0);
    let second = s.scan(&mut plant, 0);
    assert!(first.comm_lost && second.comm_lost);
    assert_eq!(
        second.commands,
        Commands::OFF,
        "outputs safe by the second scan"
    );
    assert!(!second.inputs_good);
    let lost_cycles_before = s.cycle();
    for _ in 0..100 {
        assert_eq!(s.scan(&mut plant, 0).commands, Commands::OFF);
    }
    assert_eq!(
        s.cycle(),
        lost_cycles_before + 100,
        "the loop keeps its cadence"
    );
    plant.bank.set_connected(true);
    // Back: the first good read brings the outputs back.
    let mut resumed = None;
    for k in 0..5 {
        if s.scan(&mut plant, 0).commands != Commands::OFF {
            resumed = Some(k);
            break;
        }
    }
    assert_eq!(
        resumed,
        Some(0),
        "resumes on the first scan with good inputs"
    );
    let r = s.report(&plant, Default::default());
    assert_eq!(r.comm_lost_cycles, 102);
    assert_eq!(r.spill_l, 0.0);
}

#[test]
fn the_paced_lockstep_loop_runs_every_cycle_and_records_each_wake_up() {
    // Lockstep paced at 100× plant speed: 10 ms plant cycles every 100 µs of wall time.
    // (No timing is asserted here: lateness figures live in the benchmarks.)
    let map = map();
    let mut plant = TinyPlant::new(&map);
    let config = ScanConfig {
        clock: Clock::Lockstep { speed: 100.0 },
        duration_s: Some(5.0),
        ..ScanConfig::default()
    };
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config)
        .unwrap_or_else(|e| panic!("{e}"));
    let r = s.run(&mut plant, &AtomicBool::new(false));
    assert_eq!(r.cycles, 500);
    assert_eq!(r.clock, "lockstep");
    assert_eq!(s.stats().lateness.count(), 500);
    assert_eq!(s.stats().exec.count(), 500);
    // The plant advanced exactly one 10 ms step per scan, whatever the wall clock did.
    assert_eq!(plant.steps, 500);
    assert!((r.plant_time_s - 5.0).abs() < 1e-9);
    // The loop ended by writing the safe state.
    assert_eq!(plant.commands(), Commands::OFF);
    // The report serialises to the JSON fields `ecoscan run --report` promises.
    let json = serde_json::to_value(&r).unwrap_or_default();
    for key in [
        "cycles",
        "overruns",
        "lateness_us",
        "exec_us",
        "requests_per_cycle",
        "comm_lost_cycles",
        "reconnects",
        "interlock_trips",
        "energy_kj",
        "volume_l",
        "spill_l",
        "shortfall_l",
        "episodes",
        "safe_state",
    ] {
        assert!(json.get(key).is_some(), "report lacks {key}");
    }
    assert_eq!(json["safe_state"], "confirmed");
    for key in ["p50", "p99", "p999", "max"] {
        assert!(
            json["lateness_us"].get(key).is_some(),
            "lateness_us lacks {key}"
        );
    }
}

#[test]
fn the_report_says_whether_the_device_confirmed_the_safe_state() {
    let map = map();
    let config = ScanConfig {
        clock: Clock::Virtual,
        duration_s: Some(0.1),
        ..ScanConfig::default()
    };
    let mut bank = MemoryBank::for_map(&map);
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config.clone())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.safe_state(), SafeState::NotWritten);
    s.scan(&mut bank, 1);
    assert_eq!(s.write_safe_state(&mut bank, 2), Ok(()));
    assert!(s.safe_state().is_confirmed());
    // The link is down when the run ends: written, not confirmed, and the report says why.
    bank.set_connected(false);
    let e = s.write_safe_state(&mut bank, 3).expect_err("not confirmed");
    assert!(
        matches!(
            e,
            SafeStateError::Write(TransportError::Disconnected { .. })
        ),
        "{e:?}"
    );
    let r = s.report(&bank, Default::default());
    assert_eq!(r.safe_state, SafeState::NotConfirmed(e));
    let json = serde_json::to_value(&r).unwrap_or_default();
    assert_eq!(json["safe_state"]["not_confirmed"], e.to_string());
    // The loop reports it too.
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config)
        .unwrap_or_else(|e| panic!("{e}"));
    let r = s.run(&mut bank, &AtomicBool::new(false));
    assert_eq!(r.cycles, 10);
    assert!(!r.safe_state.is_confirmed(), "{}", r.safe_state);
    bank.set_connected(true);
    let r = s.run(&mut bank, &AtomicBool::new(false));
    assert!(r.safe_state.is_confirmed(), "{}", r.safe_state);
    assert_eq!(bank.coils(), [false; 3]);
}

#[test]
fn a_scanner_refuses_a_map_or_config_it_cannot_run() {
    let map = map();
    let bad_steps = ScanConfig {
        plant_cycle_s: 0.015,
        device_step_s: 0.010,
        ..ScanConfig::default()
    };
    match Scanner::new(&map, Rule::new(RuleConfig::default()), bad_steps) {
        Err(e) => assert_eq!(
            e.to_string(),
            "scan configuration: plant_cycle_s 0.015 is not a whole number (1..=65535) of device steps of 0.01 s"
        ),
        Ok(_) => panic!("accepted 1.5 steps per scan"),
    }
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml"),
    )
    .unwrap_or_default();
    // Drop the heartbeat from the map: the scanner needs it.
    let without = text.replace("name = \"heartbeat\"", "name = \"heartbeat_unused\"");
    let small = IoMap::parse("no_heartbeat.toml", &without, &[]).unwrap_or_else(|e| panic!("{e}"));
    match Scanner::new(
        &small,
        Rule::new(RuleConfig::default()),
        ScanConfig::default(),
    ) {
        Err(e) => assert_eq!(
            e.to_string(),
            "no_heartbeat.toml: signal \"heartbeat\" (class required) is required by the control program but not in the map"
        ),
        Ok(_) => panic!("accepted a map without heartbeat"),
    }
}

#[test]
fn occasional_comm_loss_costs_no_spill_and_no_shortfall() {
    // The link is down for 3 scans every 20 s. Each outage forces every output off (a pump
    // cycle in progress is cut and discharges); both controllers still spill nothing, keep
    // the demand supplied, and pick up where they were (the rule's two-point latches survive
    // the lost decision). A loss every second would starve the dosing buffer: pump 2 needs
    // 9.5 s of uninterrupted on-time for a full load.
    for name in ["rule", "paper-baseline"] {
        let map = map();
        let mut plant = TinyPlant::new(&map);
        plant.flaky = Some((2000, 3));
        let config = config(300.0);
        let r = if name == "rule" {
            Scanner::new(&map, Rule::new(RuleConfig::default()), config)
                .unwrap_or_else(|e| panic!("{e}"))
                .run(&mut plant, &AtomicBool::new(false))
        } else {
            Scanner::new(
                &map,
                PaperBaseline::new(PaperBaselineConfig::default()),
                config,
            )
            .unwrap_or_else(|e| panic!("{e}"))
            .run(&mut plant, &AtomicBool::new(false))
        };
        // Scans 1–2, then 3 of every 2000 from scan 2000 on: 2 + 14 × 3.
        assert_eq!(r.comm_lost_cycles, 44, "{name}");
        // The plant only advances on successful step writes.
        assert_eq!(plant.steps, 30_000 - 44, "{name}");
        assert_eq!(plant.spilled_l, 0.0, "{name}");
        assert!(plant.short_l < 1e-9, "{name}: short {} L", plant.short_l);
        let e = r.energy_by_actuator_kj;
        assert!(
            e.vacuum_pump_1 > 10.0 && e.vacuum_pump_2 > 10.0,
            "{name}: {e:?}"
        );
        // Interlocks on lost inputs tripped once per outage and actuator that was wanted on.
        assert!(
            r.interlock_trips[InterlockId::VacuumPump2InputNotGood] <= 15,
            "{name}"
        );
        assert!(
            r.good_episodes < r.episodes,
            "{name}: episodes with lost scans are not good"
        );
    }
}

#[test]
fn the_snapshot_holds_each_scan_as_the_scanner_and_its_report_have_it() {
    // 60 s of plant time (4 episodes) with the link down 3 scans in every 2000: interlocks
    // trip on the lost inputs, the episodes end, and after every scan the snapshot is that
    // scan: its tags are the image's, its counters the report's.
    let map = map();
    let mut plant = TinyPlant::new(&map);
    plant.flaky = Some((2000, 3));
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config(1e9))
        .unwrap_or_else(|e| panic!("{e}"));
    let snapshot = Arc::new(Snapshot::new(&map));
    s.attach_snapshot(Arc::clone(&snapshot))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut view = SnapshotView::new(&snapshot);
    assert!(
        !snapshot.read_into(&mut view),
        "nothing published before a scan"
    );
    const SCANS: u64 = 6000;
    for k in 1..=SCANS {
        let o = s.scan(&mut plant, k * 10_000_000);
        assert!(snapshot.read_into(&mut view), "scan {k}");
        assert_eq!(view.sequence, 2 * k);
        assert_eq!(view.scan.scans, k);
        assert_eq!(view.tags, s.image().tags(), "scan {k}");
        assert_eq!(view.controller.plant_time_s, o.plant_time_s);
        assert_eq!(view.controller.action, *s.program().current_action());
        for (id, live) in InterlockId::ALL.into_iter().zip(&view.interlocks) {
            assert_eq!(live.active, s.program().interlock_active(id), "{id:?}");
        }
    }
    let r = s.report(&plant, Default::default());
    assert_eq!(view.scan.scans, r.cycles);
    assert_eq!(view.scan.comm_lost_cycles, r.comm_lost_cycles);
    assert!(r.comm_lost_cycles > 0);
    assert_eq!(view.controller.episode, r.episodes);
    assert_eq!(
        r.episodes, 3,
        "episodes of 15 s ended in 60 s (the 4th ends at the next)"
    );
    assert_eq!(view.controller.energy_kj, r.energy_kj);
    let trips: Vec<u64> = view.interlocks.iter().map(|l| l.trips).collect();
    let want: Vec<u64> = InterlockId::ALL
        .into_iter()
        .map(|id| r.interlock_trips[id])
        .collect();
    assert_eq!(trips, want);
    assert!(
        r.interlock_trips_total > 0,
        "the outages tripped interlocks"
    );
    assert_eq!(view.devices.len(), 1);
    assert_eq!(
        view.devices[0].failed_requests,
        r.devices[0].failed_requests
    );
    assert_eq!(view.devices[0].reconnects, r.reconnects);
    // The rule does not explore; its energy per litre is measured.
    assert!(view.controller.exploration_sigma.is_nan());
    let e = view.controller.episode_energy_per_litre_j;
    assert!(e.is_finite() && e > 0.0, "energy per litre {e} J/L");
    // Detached, the snapshot keeps the last publish.
    assert!(s.detach_snapshot().is_some());
    s.scan(&mut plant, 0);
    assert!(snapshot.read_into(&mut view));
    assert_eq!(view.scan.scans, SCANS);
}

#[test]
fn the_paced_loop_publishes_every_scan_and_the_lateness_every_hundred() {
    // Lockstep at 1000× real time, 1001 scans: the run's last publish (scan 1001) recomputed
    // the lateness from the whole histogram, so it is the report's.
    let map = map();
    let mut plant = TinyPlant::new(&map);
    let config = ScanConfig {
        clock: Clock::Lockstep { speed: 1000.0 },
        duration_s: Some(10.01),
        ..ScanConfig::default()
    };
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config)
        .unwrap_or_else(|e| panic!("{e}"));
    let snapshot = Arc::new(Snapshot::new(&map));
    s.attach_snapshot(Arc::clone(&snapshot))
        .unwrap_or_else(|e| panic!("{e}"));
    let r = s.run(&mut plant, &AtomicBool::new(false));
    let mut view = SnapshotView::new(&snapshot);
    assert!(snapshot.read_into(&mut view));
    assert_eq!(r.cycles, 1001);
    assert_eq!(view.scan.scans, r.cycles);
    assert_eq!(snapshot.sequence(), 2 * r.cycles);
    assert_eq!(view.scan.overruns, r.overruns);
    assert_eq!(view.scan.missed_cycles, r.missed_cycles);
    let got = [
        view.scan.lateness_p50_us,
        view.scan.lateness_p99_us,
        view.scan.lateness_max_us,
    ];
    let want = [r.lateness_us.p50, r.lateness_us.p99, r.lateness_us.max];
    assert_eq!(got, want);
    assert!(want[2] > 0.0, "a paced loop records its wake-ups");
    assert!(view.scan.exec_last_us > 0.0);
    assert!(view.scan.exec_last_us <= r.exec_us.max);
}
