//! The device over Modbus TCP with a real tokio-modbus 0.17 client on 127.0.0.1, port 0: every
//! table and function code, every documented exception on the wire, the unit id check, the
//! allow-list, several clients at once, and lockstep stepping reproducible bit for bit.
//! The listener is bound before the server task starts, so no test waits for a server.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use plant_sim::device::{ClockMode, Device, DeviceConfig, SharedDevice};
use plant_sim::layout::{holding_register as hr, input_register as ir};
use plant_sim::scenario::Scenario;
use plant_sim::server::{GUARD_FUNCTION_CODE, ServerConfig, serve};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio_modbus::client::{Context, Reader, Writer, tcp};
use tokio_modbus::prelude::*;

struct Running {
    addr: SocketAddr,
    device: SharedDevice,
    stop: Option<oneshot::Sender<()>>,
    task: JoinHandle<Result<(), plant_sim::server::ServerError>>,
}

impl Running {
    async fn shutdown(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        self.task.await.unwrap().unwrap();
    }
}

async fn start_with(device: Device, config: ServerConfig) -> Running {
    let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).await.unwrap();
    let addr = listener.local_addr().unwrap();
    let device = device.into_shared();
    let (stop, stopped) = oneshot::channel::<()>();
    let task = tokio::spawn(serve(listener, device.clone(), config, async move {
        let _ = stopped.await;
    }));
    Running {
        addr,
        device,
        stop: Some(stop),
        task,
    }
}

async fn start(clock: ClockMode) -> Running {
    start_with(
        Device::new(&Scenario::nominal(), DeviceConfig::for_clock(clock)),
        ServerConfig::default(),
    )
    .await
}

async fn client(addr: SocketAddr, unit: u8) -> Context {
    tcp::connect_slave(addr, Slave(unit)).await.unwrap()
}

const IR_COUNT: usize = ir::COUNT as usize;

fn u32_at(regs: &[u16], address: u16) -> u32 {
    let a = usize::from(address);
    (u32::from(regs[a]) << 16) | u32::from(regs[a + 1])
}

#[tokio::test]
async fn every_table_reads_over_tcp_exactly_as_in_process() {
    let server = start(ClockMode::Lockstep).await;
    let mut ctx = client(server.addr, 1).await;
    ctx.write_multiple_coils(0, &[true, false, true])
        .await
        .unwrap()
        .unwrap();
    ctx.write_multiple_registers(0, &[1400, 3, 300])
        .await
        .unwrap()
        .unwrap();

    let coils = ctx.read_coils(0, 3).await.unwrap().unwrap();
    let inputs = ctx.read_discrete_inputs(0, 13).await.unwrap().unwrap();
    let registers = ctx
        .read_input_registers(0, ir::COUNT)
        .await
        .unwrap()
        .unwrap();
    let holding = ctx.read_holding_registers(0, 3).await.unwrap().unwrap();

    let mut want_bits = [false; 13];
    let mut want_regs = [0u16; IR_COUNT];
    let mut want_coils = [false; 3];
    {
        let d = server.device.lock().unwrap();
        d.read_coils(0, &mut want_coils).unwrap();
        d.read_discrete_inputs(0, &mut want_bits).unwrap();
        d.read_input_registers(0, &mut want_regs).unwrap();
    }
    assert_eq!(coils, want_coils);
    assert_eq!(coils, [true, false, true]);
    assert_eq!(inputs, want_bits);
    assert_eq!(registers, want_regs);
    assert_eq!(
        u32_at(&registers, ir::PLANT_TIME),
        3_000,
        "300 steps of 10 ms"
    );
    assert_eq!(registers[usize::from(ir::BELT_CONVEYOR_SPEED)], 1400);
    assert_eq!(holding, [1400, 3, 0]);
    // A partial read of a 32-bit value is allowed (both words are mapped).
    let low = ctx
        .read_input_registers(ir::PLANT_TIME + 1, 1)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(low, [registers[usize::from(ir::PLANT_TIME) + 1]]);
    server.shutdown().await;
}

#[tokio::test]
async fn every_write_function_reaches_the_plant() {
    let server = start(ClockMode::Lockstep).await;
    let mut ctx = client(server.addr, 1).await;
    // FC 5
    ctx.write_single_coil(1, true).await.unwrap().unwrap();
    // FC 15
    ctx.write_multiple_coils(0, &[true]).await.unwrap().unwrap();
    // FC 6
    ctx.write_single_register(hr::BELT_CONVEYOR_SPEED_SETPOINT, 1100)
        .await
        .unwrap()
        .unwrap();
    // FC 16
    ctx.write_multiple_registers(hr::HEARTBEAT, &[42, 2])
        .await
        .unwrap()
        .unwrap();
    {
        let d = server.device.lock().unwrap();
        let c = d.plant().commands();
        assert!(c.vacuum_pump_1_on && c.vibration_conveyor_on && !c.vacuum_pump_2_on);
        assert_eq!(c.belt_conveyor_rpm, 1100.0);
        assert_eq!(d.plant().steps(), 2);
    }
    assert_eq!(
        ctx.read_coils(0, 3).await.unwrap().unwrap(),
        [true, true, false]
    );
    assert_eq!(
        ctx.read_holding_registers(0, 3).await.unwrap().unwrap(),
        [1100, 42, 0]
    );
    ctx.write_single_coil(1, false).await.unwrap().unwrap();
    assert!(
        !server
            .device
            .lock()
            .unwrap()
            .plant()
            .commands()
            .vibration_conveyor_on
    );
    server.shutdown().await;
}

#[tokio::test]
async fn documented_exceptions_come_out_on_the_wire() {
    use tokio_modbus::ExceptionCode::*;
    let server = start(ClockMode::Realtime).await;
    let mut ctx = client(server.addr, 1).await;
    let coils_1969 = vec![false; 1969];
    let cases: Vec<(&str, Request<'static>, ExceptionCode)> = vec![
        ("FC1 quantity 0", Request::ReadCoils(0, 0), IllegalDataValue),
        (
            "FC1 quantity 2001",
            Request::ReadCoils(0, 2001),
            IllegalDataValue,
        ),
        (
            "FC1 unmapped coil 3",
            Request::ReadCoils(3, 1),
            IllegalDataAddress,
        ),
        (
            "FC1 range past the end",
            Request::ReadCoils(0, 4),
            IllegalDataAddress,
        ),
        (
            "FC1 address overflow",
            Request::ReadCoils(u16::MAX, 2),
            IllegalDataAddress,
        ),
        (
            "FC2 quantity 0",
            Request::ReadDiscreteInputs(0, 0),
            IllegalDataValue,
        ),
        (
            "FC2 unmapped 13",
            Request::ReadDiscreteInputs(13, 1),
            IllegalDataAddress,
        ),
        (
            "FC3 quantity 126",
            Request::ReadHoldingRegisters(0, 126),
            IllegalDataValue,
        ),
        (
            "FC3 unmapped 3",
            Request::ReadHoldingRegisters(3, 1),
            IllegalDataAddress,
        ),
        (
            "FC4 quantity 0",
            Request::ReadInputRegisters(0, 0),
            IllegalDataValue,
        ),
        (
            "FC4 quantity 126",
            Request::ReadInputRegisters(0, 126),
            IllegalDataValue,
        ),
        (
            "FC4 range past the end",
            Request::ReadInputRegisters(47, 3),
            IllegalDataAddress,
        ),
        (
            "FC5 unmapped coil",
            Request::WriteSingleCoil(3, true),
            IllegalDataAddress,
        ),
        (
            "FC6 unmapped register",
            Request::WriteSingleRegister(3, 1),
            IllegalDataAddress,
        ),
        (
            "FC6 STEP in realtime",
            Request::WriteSingleRegister(hr::STEP, 1),
            IllegalDataValue,
        ),
        (
            "FC15 range past the end",
            Request::WriteMultipleCoils(1, vec![true; 3].into()),
            IllegalDataAddress,
        ),
        (
            "FC15 quantity 1969",
            Request::WriteMultipleCoils(0, coils_1969.into()),
            IllegalDataValue,
        ),
        (
            "FC15 quantity 0",
            Request::WriteMultipleCoils(0, vec![].into()),
            IllegalDataValue,
        ),
        (
            "FC16 range past the end",
            Request::WriteMultipleRegisters(2, vec![1, 2].into()),
            IllegalDataAddress,
        ),
        (
            "FC16 quantity 0",
            Request::WriteMultipleRegisters(0, vec![].into()),
            IllegalDataValue,
        ),
        (
            "FC16 STEP in realtime",
            Request::WriteMultipleRegisters(0, vec![1, 2, 3].into()),
            IllegalDataValue,
        ),
        (
            "FC17 report server id",
            Request::ReportServerId,
            IllegalFunction,
        ),
        (
            "FC22 mask write",
            Request::MaskWriteRegister(0, 0xFF, 0),
            IllegalFunction,
        ),
        (
            "FC23 read/write registers",
            Request::ReadWriteMultipleRegisters(0, 1, 0, vec![1].into()),
            IllegalFunction,
        ),
        (
            "FC43 read device identification",
            Request::ReadDeviceIdentification(ReadCode::Basic, 0),
            IllegalFunction,
        ),
        (
            "user-defined FC 100",
            Request::Custom(100, vec![1, 2].into()),
            IllegalFunction,
        ),
        (
            "a forged guard marker",
            Request::Custom(GUARD_FUNCTION_CODE, vec![0x03, 0x02].into()),
            IllegalFunction,
        ),
    ];
    for (what, request, want) in cases {
        let got = ctx
            .call(request)
            .await
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(got, Err(want), "{what}");
    }
    // Nothing of the refused writes was applied, and the connection is still good.
    assert_eq!(
        ctx.read_holding_registers(0, 3).await.unwrap().unwrap(),
        [0, 0, 0]
    );
    assert_eq!(ctx.read_coils(0, 3).await.unwrap().unwrap(), [false; 3]);
    assert_eq!(server.device.lock().unwrap().plant().steps(), 0);
    server.shutdown().await;
}

/// One raw MBAP frame.
fn frame(transaction: u16, unit: u8, pdu: &[u8]) -> Vec<u8> {
    let mut f = transaction.to_be_bytes().to_vec();
    f.extend_from_slice(&[0, 0]);
    f.extend_from_slice(&(pdu.len() as u16 + 1).to_be_bytes());
    f.push(unit);
    f.extend_from_slice(pdu);
    f
}

#[tokio::test]
async fn requests_the_codec_cannot_decode_get_the_spec_exception() {
    let server = start(ClockMode::Lockstep).await;
    let mut fc16_124 = vec![0x10, 0, 0, 0, 124, 248];
    fc16_124.extend_from_slice(&[0; 248]);
    // (pdu, expected response pdu)
    let cases: Vec<(Vec<u8>, Vec<u8>)> = vec![
        (fc16_124, vec![0x90, 0x03]),
        (vec![0x05, 0, 0, 0x12, 0x34], vec![0x85, 0x03]),
        (vec![0x0F, 0, 0, 0, 9, 1, 0xFF], vec![0x8F, 0x03]),
        (vec![0x0F, 0, 0, 0, 2, 1], vec![0x8F, 0x03]),
        (vec![0x10, 0, 0, 0, 1, 4, 0, 1, 0, 2], vec![0x90, 0x03]),
        (vec![0x03, 0, 0, 0, 1, 0xAA], vec![0x83, 0x03]),
        (vec![0x2B, 0x0D, 0, 0], vec![0xAB, 0x01]),
        (vec![0x08, 0, 0, 0x12, 0x34], vec![0x88, 0x01]),
        (vec![0x81, 0x00], vec![0x81, 0x01]),
        (vec![0x04, 0, 0, 0, 2], vec![0x04, 4, 0, 0, 0, 0]),
    ];
    let mut stream = TcpStream::connect(server.addr).await.unwrap();
    // All frames in one write: the guard must split, check and keep their order.
    let mut burst = Vec::new();
    for (k, (pdu, _)) in cases.iter().enumerate() {
        burst.extend_from_slice(&frame(0x100 + k as u16, 1, pdu));
    }
    stream.write_all(&burst).await.unwrap();
    for (k, (pdu, want)) in cases.iter().enumerate() {
        let mut header = [0u8; 7];
        stream.read_exact(&mut header).await.unwrap();
        let len = usize::from(u16::from_be_bytes([header[4], header[5]])) - 1;
        let mut body = vec![0u8; len];
        stream.read_exact(&mut body).await.unwrap();
        assert_eq!(
            u16::from_be_bytes([header[0], header[1]]),
            0x100 + k as u16,
            "transaction id of {pdu:02X?}"
        );
        assert_eq!(header[6], 1, "unit id");
        if k + 1 == cases.len() {
            // A good request after the refused ones: mini hopper levels follow.
            assert_eq!(&body[..2], &want[..2], "{pdu:02X?}");
        } else {
            assert_eq!(&body, want, "{pdu:02X?}");
        }
    }
    let mut holding = [0u16; 3];
    server
        .device
        .lock()
        .unwrap()
        .read_holding_registers(0, &mut holding)
        .unwrap();
    assert_eq!(holding, [0, 0, 0], "refused FC 16 frames stored nothing");
    server.shutdown().await;
}

#[tokio::test]
async fn a_malformed_mbap_header_closes_only_that_connection() {
    let server = start(ClockMode::Lockstep).await;
    let mut bad = TcpStream::connect(server.addr).await.unwrap();
    // protocol identifier 1 is not Modbus
    bad.write_all(&[0, 1, 0, 1, 0, 6, 1, 3, 0, 0, 0, 1])
        .await
        .unwrap();
    let mut buf = [0u8; 16];
    let n = bad.read(&mut buf).await.unwrap_or(0);
    assert_eq!(n, 0, "closed without an answer");
    let mut ctx = client(server.addr, 1).await;
    assert!(
        ctx.read_coils(0, 1).await.unwrap().is_ok(),
        "others unaffected"
    );
    server.shutdown().await;
}

#[tokio::test]
async fn the_unit_id_is_checked() {
    let server = start_with(
        Device::new(
            &Scenario::nominal(),
            DeviceConfig::for_clock(ClockMode::Lockstep),
        ),
        ServerConfig {
            unit_id: 7,
            allowed_clients: None,
            ..ServerConfig::default()
        },
    )
    .await;
    // (unit, expected)
    let cases = [
        (7u8, Ok(())),
        (1, Err(ExceptionCode::GatewayTargetDevice)),
        (0, Err(ExceptionCode::GatewayTargetDevice)),
        (255, Err(ExceptionCode::GatewayTargetDevice)),
    ];
    for (unit, want) in cases {
        let mut ctx = client(server.addr, unit).await;
        let got = ctx.read_coils(0, 3).await.unwrap().map(|_| ());
        assert_eq!(got, want, "unit {unit}");
        let got = ctx.write_single_coil(0, true).await.unwrap();
        assert_eq!(got, want, "write as unit {unit}");
    }
    // Only unit 7's write landed.
    assert!(
        server
            .device
            .lock()
            .unwrap()
            .plant()
            .commands()
            .vacuum_pump_1_on
    );
    let mut other = client(server.addr, 1).await;
    assert_eq!(
        other.write_single_coil(0, false).await.unwrap(),
        Err(ExceptionCode::GatewayTargetDevice)
    );
    assert!(
        server
            .device
            .lock()
            .unwrap()
            .plant()
            .commands()
            .vacuum_pump_1_on
    );
    server.shutdown().await;
}

#[tokio::test]
async fn the_allow_list_refuses_other_clients() {
    let allowed = start_with(
        Device::new(
            &Scenario::nominal(),
            DeviceConfig::for_clock(ClockMode::Lockstep),
        ),
        ServerConfig {
            unit_id: 1,
            allowed_clients: Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]),
            ..ServerConfig::default()
        },
    )
    .await;
    let mut ctx = client(allowed.addr, 1).await;
    assert!(ctx.read_coils(0, 3).await.unwrap().is_ok());
    allowed.shutdown().await;

    let refused = start_with(
        Device::new(
            &Scenario::nominal(),
            DeviceConfig::for_clock(ClockMode::Lockstep),
        ),
        ServerConfig {
            unit_id: 1,
            allowed_clients: Some(vec![IpAddr::V4(Ipv4Addr::new(127, 0, 0, 2))]),
            ..ServerConfig::default()
        },
    )
    .await;
    let mut ctx = client(refused.addr, 1).await;
    assert!(
        ctx.read_coils(0, 3).await.is_err(),
        "connection closed, no answer"
    );
    refused.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn several_clients_at_once() {
    let server = start(ClockMode::Lockstep).await;
    let mut tasks = Vec::new();
    for k in 0u16..4 {
        let addr = server.addr;
        tasks.push(tokio::spawn(async move {
            let mut ctx = client(addr, 1).await;
            let mut last_time = 0;
            for i in 0u16..50 {
                // Each client steps the plant once per cycle and reads it back.
                ctx.write_multiple_registers(hr::HEARTBEAT, &[k * 1000 + i, 1])
                    .await
                    .unwrap()
                    .unwrap();
                let regs = ctx
                    .read_input_registers(0, ir::COUNT)
                    .await
                    .unwrap()
                    .unwrap();
                let t = u32_at(&regs, ir::PLANT_TIME);
                assert!(t > last_time, "plant time moves forward for every client");
                last_time = t;
            }
        }));
    }
    for task in tasks {
        task.await.unwrap();
    }
    assert_eq!(
        server.device.lock().unwrap().plant().steps(),
        200,
        "4 clients x 50 steps, none lost"
    );
    server.shutdown().await;
}

/// Drive a lockstep device over TCP with a fixed command script; return every full read.
async fn scripted_run(seed: u64) -> (Vec<Vec<u16>>, SharedDevice) {
    let mut scenario = Scenario::nominal();
    scenario.seed = seed;
    scenario.noise.level_pct_sd = 0.5;
    let server = start_with(
        Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep)),
        ServerConfig::default(),
    )
    .await;
    let mut ctx = client(server.addr, 1).await;
    let mut reads = Vec::new();
    for k in 0u16..150 {
        ctx.write_multiple_coils(0, &[k % 50 < 15, k % 4 != 0, k % 70 < 30])
            .await
            .unwrap()
            .unwrap();
        ctx.write_multiple_registers(0, &[800 + 7 * k, k, 4])
            .await
            .unwrap()
            .unwrap();
        reads.push(
            ctx.read_input_registers(0, ir::COUNT)
                .await
                .unwrap()
                .unwrap(),
        );
    }
    let device = server.device.clone();
    server.shutdown().await;
    (reads, device)
}

#[tokio::test]
async fn lockstep_over_tcp_is_reproducible_and_matches_in_process() {
    let (a, device) = scripted_run(11).await;
    let (b, _) = scripted_run(11).await;
    assert_eq!(a, b, "two TCP runs with one seed are identical");
    let (c, _) = scripted_run(12).await;
    assert_ne!(a, c, "another seed gives other noise");
    for (k, regs) in a.iter().enumerate() {
        assert_eq!(
            u32_at(regs, ir::PLANT_TIME),
            40 * (k as u32 + 1),
            "cycle {k}: 4 x 10 ms"
        );
    }
    assert_eq!(device.lock().unwrap().plant().steps(), 600);

    // The same script in process gives the same registers.
    let mut scenario = Scenario::nominal();
    scenario.seed = 11;
    scenario.noise.level_pct_sd = 0.5;
    let mut d = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    for (k, want) in (0u16..150).zip(&a) {
        d.write_multiple_coils(0, &[k % 50 < 15, k % 4 != 0, k % 70 < 30])
            .unwrap();
        d.write_multiple_registers(0, &[800 + 7 * k, k, 4]).unwrap();
        let mut regs = [0u16; IR_COUNT];
        d.read_input_registers(0, &mut regs).unwrap();
        assert_eq!(&regs[..], &want[..], "cycle {k}");
    }
}

#[tokio::test]
async fn shutdown_closes_the_listener_and_every_connection() {
    let server = start(ClockMode::Lockstep).await;
    let addr = server.addr;
    let mut ctx = client(addr, 1).await;
    assert!(ctx.read_coils(0, 1).await.unwrap().is_ok());
    let mut idle = TcpStream::connect(addr).await.unwrap();
    server.shutdown().await;
    // The listener is gone with the server: a new connection is refused.
    assert!(TcpStream::connect(addr).await.is_err());
    // An idle connection is closed by the server (end of stream or reset, no data).
    let mut buf = [0u8; 8];
    assert_eq!(idle.read(&mut buf).await.unwrap_or(0), 0);
}

#[tokio::test]
async fn a_long_step_write_is_answered_after_all_its_steps() {
    let server = start(ClockMode::Lockstep).await;
    let mut ctx = client(server.addr, 1).await;
    // (request, steps done after its answer): long ones run on the blocking pool.
    let cases: [(Request<'static>, u64); 3] = [
        (Request::WriteSingleRegister(hr::STEP, 5_000), 5_000),
        (
            Request::WriteMultipleRegisters(0, vec![900, 1, 20_000].into()),
            25_000,
        ),
        (
            Request::WriteMultipleRegisters(hr::STEP, vec![3].into()),
            25_003,
        ),
    ];
    for (request, steps) in cases {
        ctx.call(request).await.unwrap().unwrap();
        assert_eq!(server.device.lock().unwrap().plant().steps(), steps);
        let regs = ctx
            .read_input_registers(0, ir::COUNT)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(u64::from(u32_at(&regs, ir::PLANT_TIME)), steps * 10);
    }
    server.shutdown().await;

    let realtime = start(ClockMode::Realtime).await;
    let mut ctx = client(realtime.addr, 1).await;
    assert_eq!(
        ctx.write_single_register(hr::STEP, 5_000).await.unwrap(),
        Err(ExceptionCode::IllegalDataValue)
    );
    realtime.shutdown().await;
}

#[tokio::test]
async fn watchdog_trips_and_recovers_over_tcp() {
    use plant_sim::layout::{discrete_input as di, status};
    // Lockstep with the watchdog on, so the test, not the wall clock, drives plant time.
    let server = start_with(
        Device::new(
            &Scenario::nominal(),
            DeviceConfig {
                clock: ClockMode::Lockstep,
                watchdog_ms: Some(500),
            },
        ),
        ServerConfig::default(),
    )
    .await;
    let mut ctx = client(server.addr, 1).await;
    ctx.write_multiple_coils(0, &[true, true, true])
        .await
        .unwrap()
        .unwrap();
    // setpoint, heartbeat, STEP: (steps, tripped afterwards)
    let mut heartbeat_steps = 0;
    for (steps, tripped) in [(49u16, false), (1, true), (30, true)] {
        ctx.write_multiple_registers(0, &[1000, 1, steps])
            .await
            .unwrap()
            .unwrap();
        heartbeat_steps += steps;
        let bits = ctx.read_discrete_inputs(0, 13).await.unwrap().unwrap();
        let regs = ctx
            .read_input_registers(0, ir::COUNT)
            .await
            .unwrap()
            .unwrap();
        let coils = ctx.read_coils(0, 3).await.unwrap().unwrap();
        assert_eq!(
            bits[usize::from(di::WATCHDOG_TRIPPED)],
            tripped,
            "after {heartbeat_steps}"
        );
        assert_eq!(
            regs[usize::from(ir::STATUS)] & status::WATCHDOG_TRIPPED != 0,
            tripped
        );
        assert_eq!(regs[usize::from(ir::HEARTBEAT_AGE)], heartbeat_steps * 10);
        assert_eq!(coils, if tripped { [false; 3] } else { [true; 3] });
    }
    assert_eq!(
        server.device.lock().unwrap().plant().commands(),
        plant_sim::plant::Commands::default(),
        "actuators off while tripped"
    );
    // Recovery: outputs, then a new heartbeat, then a step.
    ctx.write_multiple_coils(0, &[false, true, false])
        .await
        .unwrap()
        .unwrap();
    ctx.write_multiple_registers(0, &[1000, 2, 1])
        .await
        .unwrap()
        .unwrap();
    let bits = ctx.read_discrete_inputs(0, 13).await.unwrap().unwrap();
    assert!(!bits[usize::from(di::WATCHDOG_TRIPPED)]);
    assert!(bits[usize::from(di::VIBRATION_CONVEYOR_RUNNING)]);
    assert!(bits[usize::from(di::BELT_CONVEYOR_RUNNING)]);
    assert!(!bits[usize::from(di::VACUUM_PUMP_1_RUNNING)]);
    server.shutdown().await;
}

#[tokio::test]
async fn connections_beyond_the_limit_are_closed() {
    let server = start_with(
        Device::new(
            &Scenario::nominal(),
            DeviceConfig::for_clock(ClockMode::Lockstep),
        ),
        ServerConfig {
            max_connections: 2,
            ..ServerConfig::default()
        },
    )
    .await;
    let mut first = client(server.addr, 1).await;
    let mut second = client(server.addr, 1).await;
    // A request on each makes sure both were accepted before the third connects.
    assert!(first.read_coils(0, 1).await.unwrap().is_ok());
    assert!(second.read_coils(0, 1).await.unwrap().is_ok());
    let mut third = client(server.addr, 1).await;
    assert!(third.read_coils(0, 1).await.is_err(), "closed on accept");
    assert!(
        first.read_coils(0, 1).await.unwrap().is_ok(),
        "the others keep working"
    );
    assert!(second.read_coils(0, 1).await.unwrap().is_ok());
    server.shutdown().await;
}
