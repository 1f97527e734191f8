//! The plant as one Modbus TCP device per module, as the testbed has one PLC per module:
//! module 1 the belt conveyor, buffer 1 and mini hopper 1; module 2 vacuum pump 1, buffer 2,
//! the vibration conveyor and mini hopper 2; module 3 vacuum pump 2, the dosing buffer 3
//! and the rotary feeder; each drive's energy meter with its drive.
//!
//! One shared plant ([`crate::device::SharedDevice`]) behind one listener per module, each
//! on its own port (`ecoscan sim --per-module`). Ports, not unit ids on one port: losing a
//! module's PLC closes its TCP connections and refuses new ones, which a unit id behind one
//! shared listener (a gateway) cannot show.
//!
//! Each module's device answers only requests whose every address belongs to its module
//! ([`module_of`]); any other request gets exception 02 (IllegalDataAddress, Modbus
//! Application Protocol Specification V1.1b3 section 7), as a PLC answers for an address it
//! does not have. The plant-wide registers (the status word, the heartbeat and its watchdog,
//! the plant clock, the step register, the total energy and the simulator's truth counters)
//! and any register not listed here belong to module 1, whose device keeps the one
//! heartbeat watchdog: the simulator's watchdog is fed by module 1's heartbeat alone, and
//! a lost module 2 or 3 device keeps its outputs as last written.
//!
//! [`ModuleGate`] takes a module's device down and up, as a PLC that loses power and comes
//! back: down closes its listener, makes every connection it accepted fail at its next
//! request and de-energizes the module's outputs (its coils off; module 1's belt setpoint
//! 0); up binds the same port again, with the outputs off until a client writes them.
//! Nothing here panics.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use tokio::net::TcpListener;
use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;

use crate::device::SharedDevice;
use crate::layout::{
    Table, coil, discrete_input as di, holding_register as hr, input_register as ir,
};
use crate::server::{
    ModuleAccess, ServerConfig, ServerError, SimConfig, SimError, prepare, serve_module,
    server_config, start_clock,
};

/// The modules, in flow order.
pub const MODULES: [u8; 3] = [1, 2, 3];

/// The device name of module `m` in the shipped per-module map, e.g. `module_2`.
pub fn device_name(module: u8) -> String {
    format!("module_{module}")
}

/// The module whose device answers `address` of `table` (1, 2 or 3). See the module
/// documentation: plant-wide and unlisted registers are module 1's.
pub fn module_of(table: Table, address: u16) -> u8 {
    let module_2: &[u16] = match table {
        Table::Coil => &[coil::VACUUM_PUMP_1_ON, coil::VIBRATION_CONVEYOR_ON],
        Table::DiscreteInput => &[
            di::BUFFER_2_EMPTY,
            di::BUFFER_2_FULL,
            di::MINI_HOPPER_2_OVERFLOW,
            di::VACUUM_PUMP_1_RUNNING,
            di::VIBRATION_CONVEYOR_RUNNING,
        ],
        Table::InputRegister => &[
            ir::MINI_HOPPER_2_LEVEL,
            ir::BUFFER_2_LEVEL,
            ir::VIBRATION_CONVEYOR_POWER,
            ir::VACUUM_PUMP_1_POWER,
        ],
        // Every holding register (setpoint, heartbeat, step) is module 1's.
        Table::HoldingRegister => &[],
    };
    let module_3: &[u16] = match table {
        Table::Coil => &[coil::VACUUM_PUMP_2_ON],
        Table::DiscreteInput => &[
            di::BUFFER_3_EMPTY,
            di::BUFFER_3_FULL,
            di::VACUUM_PUMP_2_RUNNING,
        ],
        Table::InputRegister => &[
            ir::BUFFER_3_WEIGHT,
            ir::ROTARY_FEEDER_SPEED,
            ir::VACUUM_PUMP_2_POWER,
            ir::ROTARY_FEEDER_POWER,
            ir::BUFFER_3_LEVEL,
        ],
        Table::HoldingRegister => &[],
    };
    // 32-bit counters: both words belong to the module of the first.
    let counters_2: &[u16] = match table {
        Table::InputRegister => &[
            ir::ENERGY_VIBRATION_CONVEYOR,
            ir::ENERGY_VACUUM_PUMP_1,
            ir::AIR_ENERGY_VIBRATION_CONVEYOR,
            ir::AIR_ENERGY_VACUUM_PUMP_1,
            ir::ENERGY_MODULE_2,
        ],
        _ => &[],
    };
    let counters_3: &[u16] = match table {
        Table::InputRegister => &[
            ir::ENERGY_VACUUM_PUMP_2,
            ir::ENERGY_ROTARY_FEEDER,
            ir::AIR_ENERGY_VACUUM_PUMP_2,
            ir::ENERGY_MODULE_3,
        ],
        _ => &[],
    };
    let in_counter = |starts: &[u16]| {
        starts
            .iter()
            .any(|&s| address == s || address == s.wrapping_add(1))
    };
    if module_2.contains(&address) || in_counter(counters_2) {
        2
    } else if module_3.contains(&address) || in_counter(counters_3) {
        3
    } else {
        1
    }
}

/// Whether every address of `address..address + quantity` of `table` is `module`'s.
pub fn owns(module: u8, table: Table, address: u16, quantity: u16) -> bool {
    (0..quantity).all(|k| {
        address
            .checked_add(k)
            .is_some_and(|a| module_of(table, a) == module)
    })
}

/// Takes one module's device down and up: its connections carry the generation they were
/// accepted in and fail at their next request once it has moved on.
#[derive(Debug, Default)]
pub struct ModuleGate {
    generation: AtomicU64,
}

impl ModuleGate {
    /// A gate, open.
    pub fn new() -> Arc<ModuleGate> {
        Arc::new(ModuleGate::default())
    }

    /// The current generation (a connection accepted now carries it).
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::Acquire)
    }

    /// Close every connection accepted so far (at its next request).
    pub fn drop_connections(&self) {
        self.generation.fetch_add(1, Ordering::AcqRel);
    }
}

/// A module's PLC without power: its coils off and, for module 1, the belt setpoint 0.
fn de_energize(device: &SharedDevice, module: u8) {
    let Ok(mut d) = device.lock() else {
        tracing::error!(
            module,
            "the device lock is poisoned; outputs not de-energized"
        );
        return;
    };
    for address in (0..coil::COUNT).filter(|&a| module_of(Table::Coil, a) == module) {
        if let Err(e) = d.write_single_coil(address, false) {
            tracing::error!(module, address, ?e, "coil not de-energized");
        }
    }
    if module_of(Table::HoldingRegister, hr::BELT_CONVEYOR_SPEED_SETPOINT) == module
        && let Err(e) = d.write_single_register(hr::BELT_CONVEYOR_SPEED_SETPOINT, 0)
    {
        tracing::error!(module, ?e, "belt setpoint not de-energized");
    }
}

/// A command to the per-module simulator (`down 2` / `up 2` on its standard input).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModuleCommand {
    /// Take the module's device down: close its listener, fail its connections.
    Down(u8),
    /// Bring it up again on the same address.
    Up(u8),
}

impl core::str::FromStr for ModuleCommand {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut words = s.split_whitespace();
        let (Some(verb), Some(n), None) = (words.next(), words.next(), words.next()) else {
            return Err(format!("{s:?}: expected `down N` or `up N`"));
        };
        let module: u8 = n
            .parse()
            .ok()
            .filter(|m| MODULES.contains(m))
            .ok_or_else(|| format!("{s:?}: no module {n} (modules are 1, 2, 3)"))?;
        match verb {
            "down" => Ok(ModuleCommand::Down(module)),
            "up" => Ok(ModuleCommand::Up(module)),
            _ => Err(format!("{s:?}: expected `down N` or `up N`")),
        }
    }
}

/// A change of the per-module simulator, for its caller to print.
#[derive(Debug)]
pub enum ModuleEvent {
    /// The module's device listens on `addr` (at start and after `up`).
    Listening {
        /// The module.
        module: u8,
        /// Its address.
        addr: SocketAddr,
    },
    /// The module's device is down: its listener closed, its connections failing.
    Down {
        /// The module.
        module: u8,
        /// Its address (free now).
        addr: SocketAddr,
    },
    /// A command that could not be carried out (already down or up, the port taken).
    Refused {
        /// The module.
        module: u8,
        /// Why.
        why: String,
    },
}

/// One module's device while it is up.
struct Serving {
    stop: oneshot::Sender<()>,
    task: JoinHandle<Result<(), ServerError>>,
}

/// One module's device: its address, gate and server while up.
struct ModuleDevice {
    module: u8,
    addr: SocketAddr,
    gate: Arc<ModuleGate>,
    serving: Option<Serving>,
}

impl ModuleDevice {
    /// Serve `listener` as this module's device until taken down.
    fn serve(&mut self, listener: TcpListener, device: &SharedDevice, config: &ServerConfig) {
        let (stop, stopped) = oneshot::channel();
        let access = ModuleAccess {
            module: self.module,
            gate: Arc::clone(&self.gate),
        };
        let task = tokio::spawn(serve_module(
            listener,
            Arc::clone(device),
            config.clone(),
            Some(access),
            async {
                // A dropped sender stops the server too.
                let _ = stopped.await;
            },
        ));
        self.serving = Some(Serving { stop, task });
    }

    /// Close the listener and fail every connection.
    async fn take_down(&mut self) -> Option<()> {
        let serving = self.serving.take()?;
        // The server may have ended already; then there is nothing to stop.
        let _ = serving.stop.send(());
        match serving.task.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing::warn!(module = self.module, %e, "module server ended"),
            Err(e) => tracing::warn!(module = self.module, %e, "module server task failed"),
        }
        self.gate.drop_connections();
        Some(())
    }
}

/// The simulator as one device per module ([`MODULES`]), on one shared plant, until
/// `shutdown` completes: module `m` listens on `config.bind` with port `p + m - 1` (each
/// on a port of its own the kernel picks when `p` is 0); `commands` take modules down and
/// up; `on_event` hears every listener change (the CLI prints them). A closed `commands`
/// channel leaves the modules as they are.
pub async fn run_modules_async<F, L>(
    config: SimConfig,
    mut commands: mpsc::Receiver<ModuleCommand>,
    shutdown: F,
    mut on_event: L,
) -> Result<(), SimError>
where
    F: Future<Output = ()>,
    L: FnMut(ModuleEvent),
{
    let (scenario, device) = prepare(&config)?;
    let server = server_config(&config);
    let mut modules = Vec::with_capacity(MODULES.len());
    for module in MODULES {
        let mut addr = config.bind;
        if addr.port() != 0 {
            addr.set_port(addr.port().saturating_add(u16::from(module - 1)));
        }
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| SimError::Bind { addr, source })?;
        let addr = listener.local_addr().unwrap_or(addr);
        let mut m = ModuleDevice {
            module,
            addr,
            gate: ModuleGate::new(),
            serving: None,
        };
        m.serve(listener, &device, &server);
        modules.push(m);
    }
    let clock = start_clock(&config, &device)?;
    tracing::info!(
        clock = config.clock.name(),
        speed = config.speed,
        unit_id = config.unit_id,
        seed = scenario.seed,
        "plant simulator listening, one device per module"
    );
    for m in &modules {
        on_event(ModuleEvent::Listening {
            module: m.module,
            addr: m.addr,
        });
    }
    tokio::pin!(shutdown);
    let mut commands_open = true;
    loop {
        let command = tokio::select! {
            () = &mut shutdown => break,
            c = commands.recv(), if commands_open => c,
        };
        let Some(command) = command else {
            commands_open = false;
            continue;
        };
        let (ModuleCommand::Down(n) | ModuleCommand::Up(n)) = command;
        let Some(m) = modules.iter_mut().find(|m| m.module == n) else {
            continue; // commands parse only modules of MODULES
        };
        match command {
            ModuleCommand::Down(_) => match m.take_down().await {
                Some(()) => {
                    de_energize(&device, n);
                    on_event(ModuleEvent::Down {
                        module: n,
                        addr: m.addr,
                    });
                }
                None => on_event(ModuleEvent::Refused {
                    module: n,
                    why: "already down".to_owned(),
                }),
            },
            ModuleCommand::Up(_) if m.serving.is_some() => on_event(ModuleEvent::Refused {
                module: n,
                why: "already up".to_owned(),
            }),
            ModuleCommand::Up(_) => match TcpListener::bind(m.addr).await {
                Ok(listener) => {
                    m.serve(listener, &device, &server);
                    on_event(ModuleEvent::Listening {
                        module: n,
                        addr: m.addr,
                    });
                }
                Err(e) => on_event(ModuleEvent::Refused {
                    module: n,
                    why: format!("cannot bind {}: {e}", m.addr),
                }),
            },
        }
    }
    for m in &mut modules {
        let _ = m.take_down().await;
    }
    if let Some(clock) = clock {
        clock.stop();
    }
    tracing::info!("plant simulator stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::LAYOUT;

    #[test]
    fn every_register_has_one_module_and_32_bit_values_stay_whole() {
        // (register, module) for the registers the paper places outside module 1.
        let cases = [
            ("vacuum_pump_1_on", 2),
            ("vibration_conveyor_on", 2),
            ("vacuum_pump_2_on", 3),
            ("mini_hopper_2_level", 2),
            ("buffer_3_weight", 3),
            ("energy_vacuum_pump_1", 2),
            ("energy_rotary_feeder", 3),
            ("belt_conveyor_speed_setpoint", 1),
            ("heartbeat", 1),
            ("status", 1),
        ];
        for (name, module) in cases {
            let r = LAYOUT
                .iter()
                .find(|r| r.name == name)
                .unwrap_or_else(|| panic!("{name} not in the layout"));
            assert_eq!(module_of(r.table, r.address), module, "{name}");
        }
        for r in LAYOUT {
            let m = module_of(r.table, r.address);
            assert!(
                owns(m, r.table, r.address, r.data_type.width()),
                "{} spans two modules",
                r.name
            );
        }
        assert!(
            !owns(1, Table::Coil, 0, 3),
            "a read across modules is refused"
        );
    }

    #[test]
    fn commands_parse_or_say_why() {
        let cases: [(&str, Result<ModuleCommand, &str>); 5] = [
            ("down 2", Ok(ModuleCommand::Down(2))),
            (" up 3 ", Ok(ModuleCommand::Up(3))),
            ("down 4", Err("no module 4")),
            ("halt 1", Err("expected `down N` or `up N`")),
            ("down", Err("expected `down N` or `up N`")),
        ];
        for (line, expected) in cases {
            match (line.parse::<ModuleCommand>(), expected) {
                (Ok(c), Ok(e)) => assert_eq!(c, e, "{line}"),
                (Err(why), Err(part)) => assert!(why.contains(part), "{line}: {why}"),
                (got, _) => panic!("{line}: {got:?}"),
            }
        }
    }
}
