//! One co-simulated run: a controller on the simulator's in-process device, virtual clock.
//!
//! The run goes through the runtime's own [`Scanner`] (decoding, control program, interlocks,
//! episode accounting) with [`InProcess`] as the transport, exactly as `ecoscan run` does
//! over Modbus TCP; only the transport and the clock differ. At every episode end and every
//! change of the plant or the demand the plant's ground truth (stock, cycles in progress,
//! litres delivered; not a PLC input) is sampled into a [`Ledger`], so the evaluation can account for material drawn from or left in the
//! buffers and for the limit of each episode's litres as the plant and the demand change.

use anyhow::Context as _;
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::Controller;
use runtime::episode::EpisodeRecord;
use runtime::io_map::IoMap;
use runtime::scan::{ScanConfig, Scanner};
use runtime::transport::Transport;

use crate::cosim::InProcess;
use crate::eval::{EpisodeAccount, Ledger, Sample, Segment, Stock};

/// One episode with its account against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRow {
    /// The runtime's record of the episode.
    pub record: EpisodeRecord,
    /// Stock correction and limit of the episode (zero where the truth cannot be seen).
    pub account: EpisodeAccount,
    /// Per vacuum pump: cycles ended and their summed on-time (s) since the run began.
    pub pump_cycles_end: [(u64, f64); 2],
    /// Per vacuum pump: cycles measured to the end of their discharge time, and of them cut
    /// short by an interlock, since the run began ([`runtime::control::PumpCycleTotals`]).
    pub pump_measured_end: [(u64, u64); 2],
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRows {
    /// One row per finished episode.
    pub episodes: Vec<EpisodeRow>,
    /// Interlock trips over the run.
    pub interlock_trips: u64,
}

/// Run `controller` on a fresh in-process device of `scenario` for `episodes` episodes.
/// `on_episode` is called after each episode with its number (1-based) and the controller
/// (e.g. to persist weights or advance a progress bar); returning `false` stops the run.
pub fn run_episodes<C: Controller>(
    map: &IoMap,
    scenario: &Scenario,
    controller: C,
    config: &ScanConfig,
    episodes: u32,
    on_episode: impl FnMut(u32, &mut C) -> bool,
) -> anyhow::Result<RunRows> {
    let device = Device::new(scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    let mut transport = InProcess::new(device);
    let sample = |t: &InProcess| {
        let plant = t.device().plant();
        Sample {
            time_s: plant.time_s(),
            stock: Stock::of_plant(plant),
            delivered_l: plant.meters().delivered_l,
        }
    };
    let truth = Truth {
        ledger: Ledger::new(
            &Segment::of(scenario),
            scenario.count_air,
            sample(&transport),
        ),
        time_s: |t: &InProcess| t.device().plant().time_s(),
        sample,
    };
    run_on(
        map,
        &mut transport,
        Some(truth),
        controller,
        config,
        episodes,
        on_episode,
    )
}

/// The ground truth of a run where the caller can see it: the account, the plant time, and
/// a sample of the truth (taken only at episode ends and segment boundaries).
pub struct Truth<T> {
    /// The run's account.
    pub ledger: Ledger,
    /// The plant's time (s).
    pub time_s: fn(&T) -> f64,
    /// The truth now.
    pub sample: fn(&T) -> Sample,
}

/// [`run_episodes`] on any transport whose device steps on the scan's `step` writes (the
/// in-process device, or `ecoscan sim --clock lockstep` over Modbus TCP). `truth` is the
/// account and the sampler of the ground truth where the caller can see it (the TCP path
/// cannot: `None`, and every episode's account is zero).
///
/// # Errors
/// The scanner cannot be built for `map`, or the device did not confirm the safe state
/// written at the end of the run.
pub fn run_on<C: Controller, T: Transport>(
    map: &IoMap,
    transport: &mut T,
    mut truth: Option<Truth<T>>,
    controller: C,
    config: &ScanConfig,
    episodes: u32,
    mut on_episode: impl FnMut(u32, &mut C) -> bool,
) -> anyhow::Result<RunRows> {
    let mut config = config.clone();
    config.duration_s = None;
    config.max_episode_records = 0;
    let mut scanner = Scanner::new(map, controller, config)?;
    let mut rows = Vec::with_capacity(episodes as usize);
    let mut first = true;
    while rows.len() < episodes as usize {
        let outcome = scanner.scan(transport, runtime::timing::now_ns());
        let mut account = EpisodeAccount::default();
        if let Some(t) = &mut truth {
            if first {
                t.ledger.restart((t.sample)(transport));
            } else if outcome.episode.is_some() {
                account = t.ledger.episode_end((t.sample)(transport));
            } else if t.ledger.due((t.time_s)(transport)) {
                t.ledger.observe((t.sample)(transport));
            }
        }
        first = false;
        if let Some(record) = outcome.episode {
            let seq = scanner.program().sequence();
            let ended = |p: &runtime::control::sequence::PumpSequence| {
                // `cycles` counts started cycles; one still on has not ended.
                let running = u64::from(p.on_time_s(0.0).is_some());
                (p.cycles().saturating_sub(running), p.on_time_total_s())
            };
            rows.push(EpisodeRow {
                record,
                account,
                pump_cycles_end: [ended(&seq.vacuum_pump_1), ended(&seq.vacuum_pump_2)],
                pump_measured_end: scanner
                    .program()
                    .pump_cycle_totals()
                    .map(|t| (t.cycles, t.cut_short)),
            });
            if !on_episode(rows.len() as u32, scanner.controller_mut()) {
                break;
            }
        }
    }
    scanner
        .write_safe_state(transport, runtime::timing::now_ns())
        .context("the device did not confirm the safe state at the end of the run")?;
    // What makes `ecoscan run` fail makes a training run fail: its figures cannot be right.
    let report = scanner.report(transport, runtime::timing::RtReport::default());
    let mut why: Vec<String> = report.problems().iter().map(ToString::to_string).collect();
    why.extend(report.counter_faults.iter().map(ToString::to_string));
    if !why.is_empty() {
        anyhow::bail!("the run's figures cannot be trusted: {}", why.join("; "));
    }
    Ok(RunRows {
        episodes: rows,
        interlock_trips: scanner.program().trips().total(),
    })
}
