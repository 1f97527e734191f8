//! The control program: controllers, pump sequences and interlocks, as pure logic over typed
//! process inputs.
//!
//! One scan of the control program ([`ControlProgram::scan`], steps 4–5 of the scan in
//! [`crate::scan`]):
//!
//! 1. every `K` scans (the decision period, in plant time) the [`Controller`] maps the input
//!    image to an [`Action`] — the paper's actions of Table 1: vacuum pump 1 and 2 priming
//!    (on) times, belt conveyor speed, vibration conveyor on/off. At the same boundary it is
//!    told the [`PeriodOutcome`] of the period that just ended: the action actually applied
//!    after the interlocks, the pump cycles completed in it and whether every input of every
//!    scan in it was good (a learner must not learn from a period that was not; it computes
//!    its own reward from the inputs, with [`crate::episode::eq35`]);
//! 2. every scan the [`sequence`] turns the action into actuator [`Commands`] (a vacuum-pump
//!    cycle is on for its priming time, then off while its flap discharges);
//! 3. every scan the [`interlock`]s have the last word, whatever the controller
//!    (paper section 5.1: "interlocks to avoid buffer overflows are implemented at the basic
//!    PLC level"); the sequence is told what was applied;
//! 4. every scan each pump's cycle is measured ([`PumpCycle`]: on-time, energy, litres),
//!    and the volume terms of eq. 35 are estimated from the sensors ([`volumes`]: delivered,
//!    unmet demand, overflow), for the reward and the episode account.
//!
//! Modules: the controllers [`paper_baseline`], [`rule`] and [`learned`] (with [`retained`],
//! its weights kept on disk); [`sequence`]; [`interlock`], with [`discrepancy`] (actuators
//! whose running feedback disagrees with their command); the plant's constants
//! ([`PlantConstants`]) and the pump-cycle measurement ([`PumpCycle`]) in private modules
//! re-exported here.
//!
//! Guarantees: nothing here reads a clock (plant time is passed in), allocates, logs or
//! panics; a non-finite or out-of-range action is sanitised before it reaches the sequence.
//! The plant is known only through [`PlantConstants`] (the runtime does not depend on the
//! simulator): the map's `[plant]` section, whose defaults are the lab plant's published
//! figures (paper section 5 and Table 1; the assumed ones are marked where they are set).
//!
//! Controllers are named by [`ControllerKind`] (`paper-baseline`, `rule`, `learner`), parsed
//! once where a name comes in and built with [`ControllerKind::build`].

pub mod discrepancy;
pub mod interlock;
pub mod learned;
pub mod paper_baseline;
mod plant;
mod pump_cycle;
pub mod retained;
pub mod rule;
pub mod sequence;
pub mod volumes;

use serde::{Deserialize, Serialize};

use crate::episode::{ActuatorEnergy, Meters, RewardWeights, VolumeEstimates};
pub use crate::process::{ProcessInputs, Signal};
pub use discrepancy::{Actuator, ActuatorCounts, Disagreement, Discrepancies, DiscrepancyAlarms};
pub use interlock::{InterlockConfig, InterlockId, InterlockTrips, Interlocks};
pub use paper_baseline::{PaperBaseline, PaperBaselineConfig};
pub use plant::{BeltConstants, DIRECT_RESTART_LOADS, PlantConstants, PumpConstants, PumpKind};
use pump_cycle::CycleMeter;
pub use pump_cycle::{PumpCycle, PumpCycleTotals};
pub use rule::{Rule, RuleConfig};
pub use sequence::{PumpPhase, Sequence};
pub use volumes::VolumeEstimator;

/// A decision: the paper's actions (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Action {
    /// Vacuum pump 1 priming (on) time of its next cycle (s); 0 = do not start a cycle.
    pub vacuum_pump_1_priming_s: f64,
    /// Vacuum pump 2 priming (on) time of its next cycle (s); 0 = do not start a cycle.
    pub vacuum_pump_2_priming_s: f64,
    /// Belt conveyor speed (rpm); 0 = off, otherwise within the belt's speed range.
    pub belt_conveyor_rpm: f64,
    /// Vibration conveyor on.
    pub vibration_conveyor_on: bool,
}

impl Action {
    /// Everything off: the safe state.
    pub const OFF: Action = Action {
        vacuum_pump_1_priming_s: 0.0,
        vacuum_pump_2_priming_s: 0.0,
        belt_conveyor_rpm: 0.0,
        vibration_conveyor_on: false,
    };

    /// The action clamped to what the plant can do: priming times to `0..=max_on_s` of each
    /// pump, belt speed to 0 (below the minimum running speed) or the running range;
    /// any non-finite number becomes 0 (off).
    pub fn sanitized(&self, plant: &PlantConstants) -> Action {
        let time = |t: f64, max: f64| {
            if t.is_finite() {
                t.clamp(0.0, max)
            } else {
                0.0
            }
        };
        Action {
            vacuum_pump_1_priming_s: time(
                self.vacuum_pump_1_priming_s,
                plant.vacuum_pump_1.max_on_s,
            ),
            vacuum_pump_2_priming_s: time(
                self.vacuum_pump_2_priming_s,
                plant.vacuum_pump_2.max_on_s,
            ),
            belt_conveyor_rpm: plant.belt_conveyor.command_rpm(self.belt_conveyor_rpm),
            vibration_conveyor_on: self.vibration_conveyor_on,
        }
    }
}

/// Actuator commands of one scan (what is written to the outputs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Commands {
    /// Belt conveyor speed setpoint (rpm); 0 = off.
    pub belt_conveyor_rpm: f64,
    /// Vacuum pump 1 on.
    pub vacuum_pump_1_on: bool,
    /// Vibration conveyor on.
    pub vibration_conveyor_on: bool,
    /// Vacuum pump 2 on.
    pub vacuum_pump_2_on: bool,
}

impl Commands {
    /// All actuators off: the safe state.
    pub const OFF: Commands = Commands {
        belt_conveyor_rpm: 0.0,
        vacuum_pump_1_on: false,
        vibration_conveyor_on: false,
        vacuum_pump_2_on: false,
    };
}

/// Which actuators an interlock overrode at least once in a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Overrides {
    /// Belt conveyor.
    pub belt_conveyor: bool,
    /// Vibration conveyor.
    pub vibration_conveyor: bool,
    /// Vacuum pump 1.
    pub vacuum_pump_1: bool,
    /// Vacuum pump 2.
    pub vacuum_pump_2: bool,
}

impl Overrides {
    /// Any actuator was overridden.
    pub fn any(&self) -> bool {
        self.belt_conveyor || self.vibration_conveyor || self.vacuum_pump_1 || self.vacuum_pump_2
    }
}

/// The action actually applied over a decision period, after the interlocks.
///
/// Where no interlock overrode an actuator, its applied value is the decided one. Where one
/// did: the belt speed is the mean applied setpoint over the period's scans, the vibration
/// conveyor is on if it was applied on in at least half of them, and a pump's priming time is
/// the on-time its cycle actually got (0 if its start was refused).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct AppliedAction {
    /// The applied action.
    pub action: Action,
    /// Which actuators were overridden.
    pub overridden: Overrides,
    /// Per vacuum pump (1, 2): its priming time of this period took effect, i.e. a cycle
    /// started in the period and latched it, or the pump was ready to start and the decision
    /// kept it off. False when the pump was on or discharging for the whole period (the
    /// decided priming time was never read) or its start was refused by an interlock.
    pub priming_took_effect: [bool; 2],
}

/// What a controller is told about the decision period that just ended.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeriodOutcome {
    /// The action actually applied (post-interlock).
    pub applied: AppliedAction,
    /// Every input of every scan of the period was good; if false, do not learn from it.
    pub inputs_good: bool,
    /// Length of the period in plant time (s).
    pub period_s: f64,
    /// Scans in the period.
    pub scans: u32,
    /// Per vacuum pump (1, 2): the cycle whose discharge completed in the period, if any
    /// (the last one, should a decision period be longer than a pump's shortest cycle).
    pub pump_cycles: [Option<PumpCycle>; 2],
    /// The volume terms of eq. 35 over the period, as the control program estimated them
    /// from its sensors ([`volumes`]).
    pub volumes: VolumeEstimates,
}

/// A control strategy: maps the input image to decisions every decision period.
///
/// Implementations must not allocate, block or panic in [`Controller::decide`]: it runs
/// inside the scan.
pub trait Controller {
    /// The controller's name in reports: its [`ControllerKind::name`] for the built-in ones.
    fn name(&self) -> &'static str;

    /// The optional signals (io_map names) this controller's setting reads: a scanner is
    /// refused for a map that lacks one ([`crate::scan::ScanError::ControllerNeeds`]), so
    /// that no controller acts on a signal that reads "unavailable". Default: none.
    fn needs(&self) -> &'static [&'static str] {
        &[]
    }

    /// Decide the action for the next decision period.
    ///
    /// `previous` is the outcome of the period that just ended (None for the first
    /// decision): the applied action, its pump cycles and whether its inputs were all good.
    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        now_s: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action;

    /// An episode ended (called at the first decision boundary at or after the episode end;
    /// e.g. to decay a learning rate or persist weights). Default: nothing.
    fn episode_end(&mut self, _episode: &crate::episode::EpisodeRecord) {}

    /// The width of the controller's exploration now, for a live display: a learner's σ of
    /// its continuous actions as a fraction of each action's range (its own normalized
    /// action units, 0..1 spanning the range). None (the default) for a controller that
    /// does not explore.
    fn exploration_sigma(&self) -> Option<f64> {
        None
    }
}

impl<C: Controller + ?Sized> Controller for Box<C> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn needs(&self) -> &'static [&'static str] {
        (**self).needs()
    }
    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        now_s: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action {
        (**self).decide(inputs, now_s, previous)
    }
    fn episode_end(&mut self, episode: &crate::episode::EpisodeRecord) {
        (**self).episode_end(episode)
    }
    fn exploration_sigma(&self) -> Option<f64> {
        (**self).exploration_sigma()
    }
}

/// Timing of the control program in scans (from plant-time periods).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Decision period in plant time (s); rounded to a whole number of scans (at least 1).
    pub decision_period_s: f64,
    /// Reward weights of eq. 35.
    pub reward: RewardWeights,
    /// Interlock settings.
    pub interlocks: InterlockConfig,
    /// The plant as the runtime knows it.
    pub plant: PlantConstants,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            decision_period_s: 0.5,
            reward: RewardWeights::default(),
            interlocks: InterlockConfig::default(),
            plant: PlantConstants::default(),
        }
    }
}

/// Scans per period: `period_s / cycle_s` rounded, at least 1 (non-finite input gives 1).
pub fn scans_per_period(period_s: f64, cycle_s: f64) -> u32 {
    let n = (period_s / cycle_s).round();
    if n.is_finite() && n >= 1.0 {
        if n > f64::from(u32::MAX) {
            u32::MAX
        } else {
            n as u32
        }
    } else {
        1
    }
}

/// Collects, scan by scan, what was applied during a decision period.
#[derive(Debug, Clone, Copy, Default)]
struct PeriodAccumulator {
    scans: u32,
    all_good: bool,
    belt_rpm_sum: f64,
    vibration_on_scans: u32,
    overridden: Overrides,
    pump_1_on_s: Option<f64>,
    pump_2_on_s: Option<f64>,
    /// Per pump: ready to start (idle) in at least one scan of the period.
    pump_ready: [bool; 2],
    /// Per pump: a cycle started in the period.
    pump_started: [bool; 2],
    /// Per pump: the cycle measured to completion in the period.
    pump_cycles: [Option<PumpCycle>; 2],
    /// The meters were good at the period's start.
    start_meters_good: bool,
    start_s: f64,
    /// The volume estimates at the period's start.
    start_volumes: VolumeEstimates,
}

/// The control program: controller every `K` scans, sequence and interlocks every scan.
#[derive(Debug)]
pub struct ControlProgram<C> {
    controller: C,
    plant: PlantConstants,
    sequence: Sequence,
    interlocks: Interlocks,
    scans_per_decision: u32,
    scan_in_period: u32,
    decisions: u64,
    current: Action,
    period: PeriodAccumulator,
    last_outcome: Option<PeriodOutcome>,
    cycle_meters: [CycleMeter; 2],
    /// The commands applied in the last scan (what fed the pumps' sources since).
    applied_last_scan: Commands,
    cycle_totals: [PumpCycleTotals; 2],
    volumes: VolumeEstimator,
}

impl<C: Controller> ControlProgram<C> {
    /// A control program around `controller` for a scan of `cycle_s` plant seconds.
    pub fn new(controller: C, config: &ControlConfig, cycle_s: f64) -> Self {
        ControlProgram {
            controller,
            plant: config.plant,
            sequence: Sequence::new(config.plant.discharge_s),
            interlocks: Interlocks::new(config.interlocks, config.plant, cycle_s),
            scans_per_decision: scans_per_period(config.decision_period_s, cycle_s),
            scan_in_period: 0,
            decisions: 0,
            current: Action::OFF,
            period: PeriodAccumulator::default(),
            last_outcome: None,
            cycle_meters: [CycleMeter::default(); 2],
            applied_last_scan: Commands::OFF,
            cycle_totals: [PumpCycleTotals::default(); 2],
            volumes: VolumeEstimator::new(&config.plant),
        }
    }

    /// One scan at plant time `now_s`: returns the commands to write (post-interlock).
    pub fn scan(&mut self, now_s: f64, inputs: &ProcessInputs) -> Commands {
        self.volumes.scan(now_s, inputs);
        if self.scan_in_period == 0 {
            let outcome = self.close_period(inputs, now_s);
            self.current = self
                .controller
                .decide(inputs, now_s, outcome.as_ref())
                .sanitized(&self.plant);
            self.last_outcome = outcome;
            self.decisions += 1;
            self.period = PeriodAccumulator {
                all_good: true,
                start_meters_good: inputs.meters.good,
                start_s: now_s,
                start_volumes: *self.volumes.totals(),
                ..PeriodAccumulator::default()
            };
        }
        let wanted = self.sequence.commands(now_s, &self.current);
        let ready = self.sequence.ready();
        let on_times = self.sequence.on_times(now_s);
        let applied = self.interlocks.apply(inputs, &wanted, on_times);
        let ended = self.sequence.confirm(now_s, &applied);
        let started = [
            ready[0] && applied.vacuum_pump_1_on,
            ready[1] && applied.vacuum_pump_2_on,
        ];
        for i in 0..2 {
            self.period.pump_ready[i] |= ready[i];
            self.period.pump_started[i] |= started[i];
        }
        let forced = [
            wanted.vacuum_pump_1_on && !applied.vacuum_pump_1_on,
            wanted.vacuum_pump_2_on && !applied.vacuum_pump_2_on,
        ];
        self.measure_cycles(now_s, inputs, started, ended, forced);
        self.applied_last_scan = applied;
        self.volumes.applied(now_s, &applied);
        self.record(inputs, &wanted, &applied, ended);
        self.scan_in_period += 1;
        if self.scan_in_period >= self.scans_per_decision {
            self.scan_in_period = 0;
        }
        applied
    }

    fn measure_cycles(
        &mut self,
        now_s: f64,
        inputs: &ProcessInputs,
        started: [bool; 2],
        ended: [Option<f64>; 2],
        forced: [bool; 2],
    ) {
        let meters = inputs.meters.get();
        let plant = &self.plant;
        let hopper = |s: &Signal<f64>| s.get().map(|pct| plant.mini_hopper_l(pct));
        // The sources' feeders as applied over the scan that just ended (their nominal flow).
        let applied = &self.applied_last_scan;
        let inflow = [
            applied.belt_conveyor_rpm * plant.belt_conveyor.l_per_s_per_rpm(),
            if applied.vibration_conveyor_on {
                plant.vibration_conveyor_l_per_s
            } else {
                0.0
            },
        ];
        let discharge_s = plant.discharge_s;
        let done = [
            self.cycle_meters[0].scan(
                now_s,
                started[0],
                ended[0],
                forced[0],
                discharge_s,
                meters,
                hopper(&inputs.mini_hopper_1_level_pct),
                inflow[0],
                |a, b| pump_energy(a.since(b), |e| e.vacuum_pump_1),
            ),
            self.cycle_meters[1].scan(
                now_s,
                started[1],
                ended[1],
                forced[1],
                discharge_s,
                meters,
                hopper(&inputs.mini_hopper_2_level_pct),
                inflow[1],
                |a, b| pump_energy(a.since(b), |e| e.vacuum_pump_2),
            ),
        ];
        for ((slot, total), d) in self
            .period
            .pump_cycles
            .iter_mut()
            .zip(&mut self.cycle_totals)
            .zip(done)
        {
            if let Some(c) = d {
                total.add(&c);
                *slot = d;
            }
        }
    }

    fn record(
        &mut self,
        inputs: &ProcessInputs,
        wanted: &Commands,
        applied: &Commands,
        ended: [Option<f64>; 2],
    ) {
        let p = &mut self.period;
        p.scans += 1;
        p.all_good &= inputs.all_good();
        p.belt_rpm_sum += applied.belt_conveyor_rpm;
        p.vibration_on_scans += u32::from(applied.vibration_conveyor_on);
        p.overridden.belt_conveyor |= wanted.belt_conveyor_rpm != applied.belt_conveyor_rpm;
        p.overridden.vibration_conveyor |=
            wanted.vibration_conveyor_on != applied.vibration_conveyor_on;
        // A pump the sequence wanted on but the interlocks kept off: either its start was
        // refused (no cycle ended) or its running cycle was cut short (ended with an on-time).
        let pump = |wanted: bool, applied: bool, ended: Option<f64>, cut: &mut Option<f64>| {
            if wanted && !applied {
                *cut = Some(ended.unwrap_or(0.0));
                true
            } else {
                false
            }
        };
        p.overridden.vacuum_pump_1 |= pump(
            wanted.vacuum_pump_1_on,
            applied.vacuum_pump_1_on,
            ended[0],
            &mut p.pump_1_on_s,
        );
        p.overridden.vacuum_pump_2 |= pump(
            wanted.vacuum_pump_2_on,
            applied.vacuum_pump_2_on,
            ended[1],
            &mut p.pump_2_on_s,
        );
    }

    fn close_period(&mut self, inputs: &ProcessInputs, now_s: f64) -> Option<PeriodOutcome> {
        let p = &self.period;
        if p.scans == 0 {
            return None;
        }
        let mut action = self.current;
        if p.overridden.belt_conveyor {
            action.belt_conveyor_rpm = p.belt_rpm_sum / f64::from(p.scans);
        }
        if p.overridden.vibration_conveyor {
            action.vibration_conveyor_on = 2 * p.vibration_on_scans >= p.scans;
        }
        if let (true, Some(on_s)) = (p.overridden.vacuum_pump_1, p.pump_1_on_s) {
            action.vacuum_pump_1_priming_s = on_s;
        }
        if let (true, Some(on_s)) = (p.overridden.vacuum_pump_2, p.pump_2_on_s) {
            action.vacuum_pump_2_priming_s = on_s;
        }
        Some(PeriodOutcome {
            applied: AppliedAction {
                action,
                overridden: p.overridden,
                priming_took_effect: [
                    p.pump_started[0] || (p.pump_ready[0] && !p.overridden.vacuum_pump_1),
                    p.pump_started[1] || (p.pump_ready[1] && !p.overridden.vacuum_pump_2),
                ],
            },
            inputs_good: p.all_good && inputs.meters.good && p.start_meters_good,
            period_s: (now_s - p.start_s).max(0.0),
            scans: p.scans,
            pump_cycles: p.pump_cycles,
            volumes: self.volumes.totals().since(&p.start_volumes),
        })
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The controller, mutably (e.g. to hand it an episode record).
    pub fn controller_mut(&mut self) -> &mut C {
        &mut self.controller
    }

    /// The action in force (post-sanitising, pre-interlock).
    pub fn current_action(&self) -> &Action {
        &self.current
    }

    /// Vacuum pump 1's and 2's cycles so far.
    pub fn pump_cycle_totals(&self) -> &[PumpCycleTotals; 2] {
        &self.cycle_totals
    }

    /// The volume terms of eq. 35 as estimated so far ([`volumes`]).
    pub fn volumes(&self) -> &VolumeEstimates {
        self.volumes.totals()
    }

    /// The outcome of the last closed decision period.
    pub fn last_outcome(&self) -> Option<&PeriodOutcome> {
        self.last_outcome.as_ref()
    }

    /// Interlock trip counters.
    pub fn trips(&self) -> &InterlockTrips {
        self.interlocks.trips()
    }

    /// The feedback monitor: discrepancy alarms now and raised so far.
    pub fn discrepancies(&self) -> &Discrepancies {
        self.interlocks.discrepancies()
    }

    /// Interlocks that forced an actuator off in the last scan.
    pub fn interlocks_active(&self) -> u32 {
        self.interlocks.active()
    }

    /// Whether interlock `id` forced an actuator off in the last scan.
    pub fn interlock_active(&self, id: InterlockId) -> bool {
        self.interlocks.is_active(id)
    }

    /// The pump sequences.
    pub fn sequence(&self) -> &Sequence {
        &self.sequence
    }

    /// Scans per decision period (`K`).
    pub fn scans_per_decision(&self) -> u32 {
        self.scans_per_decision
    }

    /// Decisions taken so far.
    pub fn decisions(&self) -> u64 {
        self.decisions
    }
}

/// The built-in controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// The conventional PLC program the paper compares against ([`PaperBaseline`]).
    PaperBaseline,
    /// The data-sheet rules of an automation engineer ([`Rule`]).
    Rule,
    /// The on-line actor-critic learner ([`learned::Learned`]).
    Learner,
}

impl ControllerKind {
    /// Every kind, in report order.
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::PaperBaseline,
        ControllerKind::Rule,
        ControllerKind::Learner,
    ];

    /// The name on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            ControllerKind::PaperBaseline => "paper-baseline",
            ControllerKind::Rule => "rule",
            ControllerKind::Learner => "learner",
        }
    }

    /// Build the controller for `plant`: the baselines tuned from it, the learner from
    /// scratch ([`default_learner`] with `seed`).
    pub fn build(
        self,
        plant: &PlantConstants,
        seed: u64,
    ) -> Result<Box<dyn Controller + Send>, learned::LearnedError> {
        Ok(match self {
            ControllerKind::PaperBaseline => {
                Box::new(PaperBaseline::new(PaperBaselineConfig::from_plant(plant)))
            }
            ControllerKind::Rule => Box::new(Rule::new(RuleConfig::from_plant(plant))),
            ControllerKind::Learner => Box::new(default_learner(plant, seed)?),
        })
    }
}

impl core::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a [`ControllerKind`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller `{name}`; expected one of: {}", ControllerKind::ALL.map(ControllerKind::name).join(", "))]
pub struct UnknownController {
    /// The name given.
    pub name: String,
}

impl core::str::FromStr for ControllerKind {
    type Err = UnknownController;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        ControllerKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| UnknownController {
                name: name.to_owned(),
            })
    }
}

/// The learner from scratch for `plant`: the default [`learned::LearnedConfig`] on the
/// plant's signal ranges, exploring with `seed`.
pub fn default_learner(
    plant: &PlantConstants,
    seed: u64,
) -> Result<learned::Learned, learned::LearnedError> {
    learned::Learned::new(
        learned::LearnedConfig {
            ranges: learned::SignalRanges::of(plant),
            ..learned::LearnedConfig::default()
        },
        seed,
    )
}

/// A pump's energy over a cycle from the meters' increase `m` (its own meter, or its share of
/// its module's meter); None when that share could not be estimated ([`Meters::split_blind`]).
fn pump_energy(m: Meters, pump: impl Fn(&ActuatorEnergy) -> f64) -> Option<f64> {
    (!m.split_blind).then(|| pump(&m.energy_kj))
}
