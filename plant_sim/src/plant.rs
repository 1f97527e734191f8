//! The plant: modules 1–3 of the bulk-good testbed (paper section 5.2).
//!
//! Flow path: supply → buffer 1 → belt conveyor → mini hopper 1 → vacuum pump 1 → buffer 2 →
//! vibration conveyor → mini hopper 2 → vacuum pump 2 → dosing buffer 3 → rotary feeder →
//! demand. Each storage element obeys its mass balance (eq. 25–30) in volume (litres; mass is
//! `ρ·V` with [`Params::bulk_density_kg_per_l`], constant, so volume balances are mass
//! balances). Energy per actuator follows eq. 31–34: electrical power per actuator, plus
//! instrument air for the vacuum pumps and the vibration conveyor (the E_p terms).
//!
//! ## Integration
//!
//! Fixed step `dt` ([`Params::step_s`]). Commands set by [`Plant::set_commands`] hold for the
//! whole next step, so powers are piecewise constant and the meters are exact integrals
//! (`P·dt`). A step first handles the events at its start (a vacuum pump switched off
//! discharges its container), then the continuous flows downstream first (rotary feeder,
//! vacuum pump 2, vibration conveyor, vacuum pump 1, belt conveyor, supply): every outflow is limited
//! by what its source held at the start of the step (explicit Euler on eq. 25), every
//! transfer subtracts exactly what it adds, and any inflow beyond a capacity spills and is
//! counted. Hence conservation — initial + supplied = stored + in pumps + delivered +
//! spilled — holds up to floating-point rounding (tested to 1e-9 relative over 10⁶ steps).
//! The vacuum pumps' curve is integrated in closed form ([`PumpCurve`]), so steps of 0.5 s
//! and 10 ms give the same volumes and energies for on-times aligned to both.
//!
//! ## Element models
//!
//! * Supply (assumed): an upstream refill at [`Params::supply_l_per_s`] while buffer 1 is
//!   below [`Params::supply_stop_pct`]; it tops up exactly to that level and never beyond.
//! * Belt conveyor: `q = α_bc·n` (eq. 26), `n` = 0 (off) or clamped to its speed range;
//!   power linear in `n`.
//! * Vibration conveyor: on/off, constant flow and power, air while on.
//! * Vacuum pumps: see [`vacuum_pump`]; power and air in every phase while on. The scenario's
//!   [`PumpModel`] chooses the kind: `container` (a container discharged at switch-off) or
//!   `direct` (a constant rate straight into the buffer below while on, what does not fit
//!   spills, counted like every overflow).
//! * Rotary feeder: its speed follows the demand, `n = q_d/α_rot`, clamped to its range; below
//!   the minimum speed it runs intermittently at the minimum speed (power scaled by the duty
//!   cycle); above the maximum it delivers its maximum. It turns (and draws power) whenever
//!   there is demand, even when buffer 3 is empty. Shortfall = demanded − delivered volume.
//! * Sensors: buffer empty switch (< 20 %), full switch (≥ 80 %), mini hopper overflow switch
//!   (≥ 95 %), continuous levels, dosing buffer weight `ρ·V`. Optional Gaussian noise (seeded
//!   xoshiro256++) on the continuous readings only, clamped to the sensor range; the physics
//!   and the switches never see it.
//! * Scenario changes apply at the start of the first step beginning at or after their time;
//!   a capacity reduced below the content spills the excess.
//!
//! Guarantees: [`Plant::step`] does not allocate, lock, log or read a clock, and never
//! panics for a scenario that passed [`Scenario::validate`] (other scenarios give garbage
//! numbers, never a panic). Non-finite or negative commands mean "off".

pub mod limit;
pub mod vacuum_pump;

pub use limit::{
    Cut, EnergyLimit, StageLimit, direct_cycle_max_l, energy_limit, energy_limit_for,
    energy_limit_j_per_l, energy_limit_with_peak,
};
pub use vacuum_pump::{PumpCurve, PumpModel, VacuumPump};

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

use crate::params::{Params, ParamsPatch};
use crate::scenario::{Demand, DemandPoint, Noise, Scenario};

/// What the control system commands (coils and the belt speed setpoint).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Commands {
    /// Belt conveyor speed (rpm): 0 = off, otherwise clamped to its speed range.
    pub belt_conveyor_rpm: f64,
    /// Vacuum pump 1 on.
    pub vacuum_pump_1_on: bool,
    /// Vibration conveyor on.
    pub vibration_conveyor_on: bool,
    /// Vacuum pump 2 on.
    pub vacuum_pump_2_on: bool,
}

/// A value per actuator.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActuatorValues {
    /// Belt conveyor.
    pub belt_conveyor: f64,
    /// Vibration conveyor.
    pub vibration_conveyor: f64,
    /// Vacuum pump 1.
    pub vacuum_pump_1: f64,
    /// Vacuum pump 2.
    pub vacuum_pump_2: f64,
    /// Rotary feeder.
    pub rotary_feeder: f64,
}

impl ActuatorValues {
    /// Sum over the actuators.
    pub fn sum(&self) -> f64 {
        self.belt_conveyor
            + self.vibration_conveyor
            + self.vacuum_pump_1
            + self.vacuum_pump_2
            + self.rotary_feeder
    }

    /// The sums per module of the testbed (paper section 5.1), as a meter per module reads
    /// them: module 1 the belt conveyor, module 2 vacuum pump 1 and the vibration conveyor,
    /// module 3 vacuum pump 2 and the rotary feeder.
    pub fn per_module(&self) -> [f64; 3] {
        [
            self.belt_conveyor,
            self.vacuum_pump_1 + self.vibration_conveyor,
            self.vacuum_pump_2 + self.rotary_feeder,
        ]
    }

    #[inline]
    fn add_scaled(&mut self, v: &ActuatorValues, k: f64) {
        self.belt_conveyor += v.belt_conveyor * k;
        self.vibration_conveyor += v.vibration_conveyor * k;
        self.vacuum_pump_1 += v.vacuum_pump_1 * k;
        self.vacuum_pump_2 += v.vacuum_pump_2 * k;
        self.rotary_feeder += v.rotary_feeder * k;
    }
}

/// A value per storage element.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpillValues {
    /// Buffer 1 (the container).
    pub buffer_1: f64,
    /// Mini hopper 1.
    pub mini_hopper_1: f64,
    /// Buffer 2 (overfilled by vacuum pump 1's discharge).
    pub buffer_2: f64,
    /// Mini hopper 2.
    pub mini_hopper_2: f64,
    /// Dosing buffer 3 (overfilled by vacuum pump 2's discharge).
    pub buffer_3: f64,
}

impl SpillValues {
    /// Sum over the elements.
    pub fn sum(&self) -> f64 {
        self.buffer_1 + self.mini_hopper_1 + self.buffer_2 + self.mini_hopper_2 + self.buffer_3
    }
}

/// Exact integrals since plant time 0.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Meters {
    /// Electrical energy per actuator (J).
    pub electrical_j: ActuatorValues,
    /// Instrument air per actuator, electrical equivalent (J); 0 where an actuator uses none.
    pub air_j: ActuatorValues,
    /// Instrument air per actuator (Nm³).
    pub air_nm3: ActuatorValues,
    /// Volume delivered to the demand by the rotary feeder (L).
    pub delivered_l: f64,
    /// Demanded volume not delivered (L).
    pub shortfall_l: f64,
    /// Volume the supply put into buffer 1 (L).
    pub supplied_l: f64,
    /// Spilled volume per storage element (L).
    pub spilled_l: SpillValues,
    /// Litres vacuum pump 1 and 2 drew from their source mini hoppers (L): what the pump
    /// cycles moved, whatever the pump model (a truth for evaluation, no device register).
    pub pumped_l: [f64; 2],
}

impl Meters {
    /// Total energy (J): electrical plus, if `count_air`, instrument air (eq. 34).
    pub fn total_j(&self, count_air: bool) -> f64 {
        self.electrical_j.sum() + if count_air { self.air_j.sum() } else { 0.0 }
    }

    /// Total spilled volume (L).
    pub fn spilled_total_l(&self) -> f64 {
        self.spilled_l.sum()
    }
}

/// Where the material is (L), for conservation checks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inventory {
    /// In the five storage elements.
    pub stored_l: f64,
    /// In the vacuum pumps' internal containers (0 for the direct model).
    pub in_pumps_l: f64,
    /// Buffer 1.
    pub buffer_1_l: f64,
    /// Mini hopper 1.
    pub mini_hopper_1_l: f64,
    /// Buffer 2.
    pub buffer_2_l: f64,
    /// Mini hopper 2.
    pub mini_hopper_2_l: f64,
    /// Dosing buffer 3.
    pub buffer_3_l: f64,
    /// Vacuum pump 1's container.
    pub vacuum_pump_1_l: f64,
    /// Vacuum pump 2's container.
    pub vacuum_pump_2_l: f64,
}

/// What the sensors show, and the actuators' feedback during the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readings {
    /// Buffer 1 below its empty switch.
    pub buffer_1_empty: bool,
    /// Buffer 1 at or above its full switch.
    pub buffer_1_full: bool,
    /// Buffer 2 below its empty switch.
    pub buffer_2_empty: bool,
    /// Buffer 2 at or above its full switch.
    pub buffer_2_full: bool,
    /// Dosing buffer 3 below its empty switch.
    pub buffer_3_empty: bool,
    /// Dosing buffer 3 at or above its full switch.
    pub buffer_3_full: bool,
    /// Mini hopper 1 at or above its overflow switch.
    pub mini_hopper_1_overflow: bool,
    /// Mini hopper 2 at or above its overflow switch.
    pub mini_hopper_2_overflow: bool,
    /// Mini hopper 1 level (%), with noise if enabled.
    pub mini_hopper_1_level_pct: f64,
    /// Mini hopper 2 level (%), with noise if enabled.
    pub mini_hopper_2_level_pct: f64,
    /// Buffer 1 level (%), with noise if enabled.
    pub buffer_1_level_pct: f64,
    /// Buffer 2 level (%), with noise if enabled.
    pub buffer_2_level_pct: f64,
    /// Dosing buffer 3 weight (kg), with noise if enabled.
    pub buffer_3_weight_kg: f64,
    /// Dosing buffer 3 level (%), derived from the weight reading (noise included).
    pub buffer_3_level_pct: f64,
    /// Belt conveyor speed during the last step (rpm).
    pub belt_conveyor_rpm: f64,
    /// Rotary feeder speed during the last step (rpm).
    pub rotary_feeder_rpm: f64,
    /// Belt conveyor ran during the last step.
    pub belt_conveyor_running: bool,
    /// Vacuum pump 1 ran during the last step.
    pub vacuum_pump_1_running: bool,
    /// Vibration conveyor ran during the last step.
    pub vibration_conveyor_running: bool,
    /// Vacuum pump 2 ran during the last step.
    pub vacuum_pump_2_running: bool,
    /// Electrical power per actuator during the last step (W).
    pub power_w: ActuatorValues,
}

/// The simulated plant.
#[derive(Debug, Clone)]
pub struct Plant {
    params: Params,
    curve_1: PumpCurve,
    curve_2: PumpCurve,
    pump_model: PumpModel,
    step_s: f64,
    steps: u64,
    commands: Commands,

    demand: Demand,
    schedule_next: usize,
    demand_now: f64,
    /// (first step index at which it applies, patch)
    changes: Vec<(u64, ParamsPatch)>,
    next_change: usize,

    noise: Noise,
    rng: Xoshiro256PlusPlus,
    /// Noise offsets of the current readings: buffer 1, mini hopper 1, buffer 2,
    /// mini hopper 2 (percentage points), buffer 3 weight (kg).
    noise_now: [f64; 5],

    buffer_1_l: f64,
    mini_hopper_1_l: f64,
    buffer_2_l: f64,
    mini_hopper_2_l: f64,
    buffer_3_l: f64,
    pump_1: VacuumPump,
    pump_2: VacuumPump,

    belt_rpm_now: f64,
    rotary_rpm_now: f64,
    power_now: ActuatorValues,
    vibration_on_now: bool,

    initial_l: f64,
    meters: Meters,
    /// Energy (J, as the scenario counts it) each vacuum pump has drawn since switch-on.
    pump_cycle_j: [f64; 2],
    /// Litres spilled below each vacuum pump since its switch-on.
    pump_cycle_spilled_l: [f64; 2],
    count_air: bool,
    belt_cannot_stop: bool,
}

/// Add `amount` to `content` with capacity `cap`; the excess goes to `spilled`.
#[inline]
fn fill(content: &mut f64, amount: f64, cap: f64, spilled: &mut f64) {
    let new = *content + amount;
    if new > cap {
        *spilled += new - cap;
        *content = cap;
    } else {
        *content = new;
    }
}

/// One step of a vacuum pump commanded on, drawing from `source`: a container pump fills
/// its container; a direct pump puts what it draws into `below` = (content, capacity,
/// spill counter), the excess spilling. What it drew is added to `pumped`.
#[inline]
fn convey(
    model: PumpModel,
    pump: &mut VacuumPump,
    curve: &PumpCurve,
    dt: f64,
    source: &mut f64,
    below: (&mut f64, f64, &mut f64),
    pumped: &mut f64,
) {
    let moved = match model {
        PumpModel::Container => pump.step(curve, true, dt, *source).0,
        PumpModel::Direct => {
            let moved = pump.step_direct(curve, true, dt, *source);
            let (content, cap, spilled) = below;
            fill(content, moved, cap, spilled);
            moved
        }
    };
    *source -= moved;
    *pumped += moved;
}

/// Standard normal deviate (Box–Muller) from two uniform draws.
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    // 53-bit uniforms in (0, 1] and [0, 1).
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
    let u2 = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

impl Plant {
    /// A plant in the scenario's initial state at plant time 0, all actuators off.
    pub fn new(scenario: &Scenario) -> Plant {
        let p = scenario.params;
        let i = &scenario.initial;
        let level = |pct: f64, cap: f64| (pct / 100.0).clamp(0.0, 1.0) * cap;
        let step_s = p.step_s;
        let changes = scenario
            .changes
            .iter()
            .map(|c| {
                let k = (c.at_s / step_s - 1e-9).ceil().max(0.0);
                (k as u64, c.params)
            })
            .collect();
        let mut plant = Plant {
            params: p,
            curve_1: PumpCurve::vacuum_pump_1(&p),
            curve_2: PumpCurve::vacuum_pump_2(&p),
            pump_model: scenario.pump_model,
            step_s,
            steps: 0,
            commands: Commands::default(),
            demand: scenario.demand.clone(),
            schedule_next: 0,
            demand_now: 0.0,
            changes,
            next_change: 0,
            noise: scenario.noise,
            rng: Xoshiro256PlusPlus::seed_from_u64(scenario.seed),
            noise_now: [0.0; 5],
            buffer_1_l: level(i.buffer_1_pct, p.buffer_1_capacity_l),
            mini_hopper_1_l: level(i.mini_hopper_1_pct, p.mini_hopper_1_capacity_l),
            buffer_2_l: level(i.buffer_2_pct, p.buffer_2_capacity_l),
            mini_hopper_2_l: level(i.mini_hopper_2_pct, p.mini_hopper_2_capacity_l),
            buffer_3_l: level(i.buffer_3_pct, p.buffer_3_capacity_l),
            pump_1: VacuumPump::default(),
            pump_2: VacuumPump::default(),
            belt_rpm_now: 0.0,
            rotary_rpm_now: 0.0,
            power_now: ActuatorValues::default(),
            vibration_on_now: false,
            initial_l: 0.0,
            meters: Meters::default(),
            pump_cycle_j: [0.0; 2],
            pump_cycle_spilled_l: [0.0; 2],
            count_air: scenario.count_air,
            belt_cannot_stop: scenario.faults.belt_conveyor_cannot_stop,
        };
        plant.initial_l = plant.inventory().stored_l;
        plant.draw_noise();
        plant
    }

    /// Set the commands; they hold from the next step on.
    pub fn set_commands(&mut self, mut c: Commands) {
        // A belt that cannot be stopped ([`crate::scenario::Faults`]) keeps its last speed.
        if self.belt_cannot_stop && (c.belt_conveyor_rpm.is_nan() || c.belt_conveyor_rpm <= 0.0) {
            c.belt_conveyor_rpm = self.commands.belt_conveyor_rpm;
        }
        self.commands = c;
    }

    /// The commands currently set.
    pub fn commands(&self) -> Commands {
        self.commands
    }

    /// Plant time (s): steps taken × step.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.step_s
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Integration step (s).
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// The parameters in force (after any changes applied so far).
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Vacuum pump 1's and 2's curves in force.
    pub fn pump_curves(&self) -> (PumpCurve, PumpCurve) {
        (self.curve_1, self.curve_2)
    }

    /// The kind of vacuum pump both pumps are.
    pub fn pump_model(&self) -> PumpModel {
        self.pump_model
    }

    /// Vacuum pump 1's and 2's states.
    pub fn pumps(&self) -> (VacuumPump, VacuumPump) {
        (self.pump_1, self.pump_2)
    }

    /// Whether the scenario counts instrument air.
    pub fn count_air(&self) -> bool {
        self.count_air
    }

    /// Total energy (J) as the scenario counts it ([`Meters::total_j`] with its `count_air`).
    pub fn total_j(&self) -> f64 {
        self.meters.total_j(self.count_air)
    }

    /// Energy (J, electrical plus air when the scenario counts it) each vacuum pump has drawn
    /// since it was switched on; 0 for a pump that is off. With [`VacuumPump::cycle_conveyed_l`]
    /// it is the cycle in progress: evaluation only (an energy account valuing it at cost).
    pub fn pump_cycle_energy_j(&self) -> [f64; 2] {
        self.pump_cycle_j
    }

    /// Litres spilled anywhere below each vacuum pump (the storages it feeds, directly or
    /// through the stages after it: buffer 2, mini hopper 2 and dosing buffer 3 for pump 1,
    /// dosing buffer 3 for pump 2) since it was switched on; 0 for a pump that is off.
    /// Evaluation only: [`VacuumPump::cycle_conveyed_l`] less this is what a cycle has moved
    /// that a bound on delivered litres may count (a spilled litre is never delivered).
    pub fn pump_cycle_spilled_below_l(&self) -> [f64; 2] {
        self.pump_cycle_spilled_l
    }

    /// Material in the plant at time 0 (L).
    pub fn initial_l(&self) -> f64 {
        self.initial_l
    }

    /// The demand (L/s) during the last step, after the demand factor.
    pub fn demand_l_per_s(&self) -> f64 {
        self.demand_now
    }

    /// The exact integrals since time 0.
    pub fn meters(&self) -> &Meters {
        &self.meters
    }

    /// Where the material is.
    pub fn inventory(&self) -> Inventory {
        let stored_l = self.buffer_1_l
            + self.mini_hopper_1_l
            + self.buffer_2_l
            + self.mini_hopper_2_l
            + self.buffer_3_l;
        Inventory {
            stored_l,
            in_pumps_l: self.pump_1.content_l + self.pump_2.content_l,
            buffer_1_l: self.buffer_1_l,
            mini_hopper_1_l: self.mini_hopper_1_l,
            buffer_2_l: self.buffer_2_l,
            mini_hopper_2_l: self.mini_hopper_2_l,
            buffer_3_l: self.buffer_3_l,
            vacuum_pump_1_l: self.pump_1.content_l,
            vacuum_pump_2_l: self.pump_2.content_l,
        }
    }

    /// What the sensors show now.
    pub fn readings(&self) -> Readings {
        let p = &self.params;
        let pct = |v: f64, cap: f64| 100.0 * v / cap;
        let b1 = pct(self.buffer_1_l, p.buffer_1_capacity_l);
        let b2 = pct(self.buffer_2_l, p.buffer_2_capacity_l);
        let b3 = pct(self.buffer_3_l, p.buffer_3_capacity_l);
        let h1 = pct(self.mini_hopper_1_l, p.mini_hopper_1_capacity_l);
        let h2 = pct(self.mini_hopper_2_l, p.mini_hopper_2_capacity_l);
        let n = &self.noise_now;
        let noisy = |v: f64, e: f64| (v + e).clamp(0.0, 100.0);
        let weight_kg = (self.buffer_3_l * p.bulk_density_kg_per_l + n[4]).max(0.0);
        Readings {
            buffer_1_empty: b1 < p.buffer_empty_switch_pct,
            buffer_1_full: b1 >= p.buffer_full_switch_pct,
            buffer_2_empty: b2 < p.buffer_empty_switch_pct,
            buffer_2_full: b2 >= p.buffer_full_switch_pct,
            buffer_3_empty: b3 < p.buffer_empty_switch_pct,
            buffer_3_full: b3 >= p.buffer_full_switch_pct,
            mini_hopper_1_overflow: h1 >= p.mini_hopper_overflow_switch_pct,
            mini_hopper_2_overflow: h2 >= p.mini_hopper_overflow_switch_pct,
            mini_hopper_1_level_pct: noisy(h1, n[1]),
            mini_hopper_2_level_pct: noisy(h2, n[3]),
            buffer_1_level_pct: noisy(b1, n[0]),
            buffer_2_level_pct: noisy(b2, n[2]),
            buffer_3_weight_kg: weight_kg,
            buffer_3_level_pct: (100.0 * weight_kg
                / (p.bulk_density_kg_per_l * p.buffer_3_capacity_l))
                .clamp(0.0, 100.0),
            belt_conveyor_rpm: self.belt_rpm_now,
            rotary_feeder_rpm: self.rotary_rpm_now,
            belt_conveyor_running: self.belt_rpm_now > 0.0,
            vacuum_pump_1_running: self.pump_1.on,
            vibration_conveyor_running: self.vibration_on_now,
            vacuum_pump_2_running: self.pump_2.on,
            power_w: self.power_now,
        }
    }

    fn draw_noise(&mut self) {
        let Noise {
            level_pct_sd,
            weight_kg_sd,
        } = self.noise;
        if level_pct_sd > 0.0 || weight_kg_sd > 0.0 {
            for k in 0..4 {
                self.noise_now[k] = level_pct_sd * gaussian(&mut self.rng);
            }
            self.noise_now[4] = weight_kg_sd * gaussian(&mut self.rng);
        }
    }

    fn apply_due_changes(&mut self) {
        while let Some(&(at, patch)) = self.changes.get(self.next_change) {
            if at > self.steps {
                break;
            }
            self.next_change += 1;
            let step_s = self.params.step_s;
            patch.apply(&mut self.params);
            self.params.step_s = step_s;
            self.curve_1 = PumpCurve::vacuum_pump_1(&self.params);
            self.curve_2 = PumpCurve::vacuum_pump_2(&self.params);
            // A container that shrank below its content spills the excess.
            let p = self.params;
            let s = &mut self.meters.spilled_l;
            fill(
                &mut self.buffer_1_l,
                0.0,
                p.buffer_1_capacity_l,
                &mut s.buffer_1,
            );
            fill(
                &mut self.mini_hopper_1_l,
                0.0,
                p.mini_hopper_1_capacity_l,
                &mut s.mini_hopper_1,
            );
            fill(
                &mut self.buffer_2_l,
                0.0,
                p.buffer_2_capacity_l,
                &mut s.buffer_2,
            );
            fill(
                &mut self.mini_hopper_2_l,
                0.0,
                p.mini_hopper_2_capacity_l,
                &mut s.mini_hopper_2,
            );
            fill(
                &mut self.buffer_3_l,
                0.0,
                p.buffer_3_capacity_l,
                &mut s.buffer_3,
            );
            for (pump, curve, spill) in [
                (&mut self.pump_1, &self.curve_1, &mut s.buffer_2),
                (&mut self.pump_2, &self.curve_2, &mut s.buffer_3),
            ] {
                if pump.content_l >= curve.capacity_l {
                    *spill += pump.content_l - curve.capacity_l;
                    pump.content_l = curve.capacity_l;
                    pump.full = pump.on;
                }
            }
        }
    }

    #[inline]
    fn demand_at(&mut self, t: f64) -> f64 {
        match &self.demand {
            Demand::Constant(q) => *q,
            Demand::Schedule(points) => {
                while let Some(DemandPoint { from_s, .. }) = points.get(self.schedule_next) {
                    if *from_s > t {
                        break;
                    }
                    self.schedule_next += 1;
                }
                match self
                    .schedule_next
                    .checked_sub(1)
                    .and_then(|i| points.get(i))
                {
                    Some(pt) => pt.l_per_s,
                    None => 0.0,
                }
            }
        }
    }

    /// Advance the plant by one integration step with the commands set.
    pub fn step(&mut self) {
        let spilled_before = self.meters.spilled_l;
        if self.next_change < self.changes.len() {
            self.apply_due_changes();
        }
        let dt = self.step_s;
        let t = self.time_s();
        let c = self.commands;
        let p = self.params;
        let mut power = ActuatorValues::default();
        let mut air_nm3_per_h = ActuatorValues::default();

        // Events at the start of the step: a pump switched off discharges its container
        // through the flap into the downstream buffer (what does not fit spills); a direct
        // model's pump holds nothing, so it only resets.
        if !c.vacuum_pump_2_on {
            let (_, discharged) = self.pump_2.step(&self.curve_2, false, dt, 0.0);
            fill(
                &mut self.buffer_3_l,
                discharged,
                p.buffer_3_capacity_l,
                &mut self.meters.spilled_l.buffer_3,
            );
        }
        if !c.vacuum_pump_1_on {
            let (_, discharged) = self.pump_1.step(&self.curve_1, false, dt, 0.0);
            fill(
                &mut self.buffer_2_l,
                discharged,
                p.buffer_2_capacity_l,
                &mut self.meters.spilled_l.buffer_2,
            );
        }

        // Rotary feeder out of dosing buffer 3 (eq. 30's ṁ_out,bf3).
        let demand = (self.demand_at(t) * p.demand_factor).max(0.0);
        self.demand_now = demand;
        self.rotary_rpm_now = 0.0;
        if demand > 0.0 {
            let alpha = p.rotary_feeder_l_per_s_per_rpm;
            let rpm = demand / alpha;
            let (rpm, flow, duty) = if rpm < p.rotary_feeder_min_rpm {
                (
                    p.rotary_feeder_min_rpm,
                    demand,
                    rpm / p.rotary_feeder_min_rpm,
                )
            } else if rpm > p.rotary_feeder_max_rpm {
                (
                    p.rotary_feeder_max_rpm,
                    p.rotary_feeder_max_rpm * alpha,
                    1.0,
                )
            } else {
                (rpm, demand, 1.0)
            };
            self.rotary_rpm_now = rpm;
            power.rotary_feeder = p.rotary_feeder_power_w(rpm) * duty;
            let out = (flow * dt).min(self.buffer_3_l);
            self.buffer_3_l -= out;
            self.meters.delivered_l += out;
            self.meters.shortfall_l += demand * dt - out;
        }

        // Vacuum pump 2 conveying: mini hopper 2 -> its container, or straight into dosing
        // buffer 3 for the direct model (eq. 29–30).
        if c.vacuum_pump_2_on {
            convey(
                self.pump_model,
                &mut self.pump_2,
                &self.curve_2,
                dt,
                &mut self.mini_hopper_2_l,
                (
                    &mut self.buffer_3_l,
                    p.buffer_3_capacity_l,
                    &mut self.meters.spilled_l.buffer_3,
                ),
                &mut self.meters.pumped_l[1],
            );
            power.vacuum_pump_2 = p.vacuum_pump_2_power_w;
            air_nm3_per_h.vacuum_pump_2 = p.vacuum_pump_2_air_nm3_per_h;
        }

        // Vibration conveyor: buffer 2 -> mini hopper 2 (eq. 28–29).
        self.vibration_on_now = c.vibration_conveyor_on;
        if c.vibration_conveyor_on {
            let q = (p.vibration_conveyor_l_per_s * dt).min(self.buffer_2_l);
            self.buffer_2_l -= q;
            fill(
                &mut self.mini_hopper_2_l,
                q,
                p.mini_hopper_2_capacity_l,
                &mut self.meters.spilled_l.mini_hopper_2,
            );
            power.vibration_conveyor = p.vibration_conveyor_power_w;
            air_nm3_per_h.vibration_conveyor = p.vibration_conveyor_air_nm3_per_h;
        }

        // Vacuum pump 1 conveying: mini hopper 1 -> its container, or straight into buffer 2
        // for the direct model (eq. 27–28).
        if c.vacuum_pump_1_on {
            convey(
                self.pump_model,
                &mut self.pump_1,
                &self.curve_1,
                dt,
                &mut self.mini_hopper_1_l,
                (
                    &mut self.buffer_2_l,
                    p.buffer_2_capacity_l,
                    &mut self.meters.spilled_l.buffer_2,
                ),
                &mut self.meters.pumped_l[0],
            );
            power.vacuum_pump_1 = p.vacuum_pump_1_power_w;
            air_nm3_per_h.vacuum_pump_1 = p.vacuum_pump_1_air_nm3_per_h;
        }

        // Belt conveyor: buffer 1 -> mini hopper 1 (eq. 26–27).
        let rpm = c.belt_conveyor_rpm;
        let rpm = if rpm > 0.0 && rpm.is_finite() {
            rpm.clamp(p.belt_conveyor_min_rpm, p.belt_conveyor_max_rpm)
        } else {
            0.0
        };
        self.belt_rpm_now = rpm;
        if rpm > 0.0 {
            let q = (p.belt_conveyor_flow_l_per_s(rpm) * dt).min(self.buffer_1_l);
            self.buffer_1_l -= q;
            fill(
                &mut self.mini_hopper_1_l,
                q,
                p.mini_hopper_1_capacity_l,
                &mut self.meters.spilled_l.mini_hopper_1,
            );
            power.belt_conveyor = p.belt_conveyor_power_w(rpm);
        }

        // Supply into buffer 1 (eq. 26's ṁ_in,bf1): tops up to the stop level, never beyond.
        let stop_l = p.supply_stop_pct / 100.0 * p.buffer_1_capacity_l;
        if self.buffer_1_l < stop_l {
            let q = (p.supply_l_per_s * dt).min(stop_l - self.buffer_1_l);
            self.buffer_1_l += q;
            self.meters.supplied_l += q;
        }

        // Energy (eq. 31–34): powers are constant over the step, so P·dt is exact.
        self.meters.electrical_j.add_scaled(&power, dt);
        self.meters.air_nm3.add_scaled(&air_nm3_per_h, dt / 3600.0);
        self.meters
            .air_j
            .add_scaled(&air_nm3_per_h, dt / 3600.0 * p.air_j_per_nm3());
        self.power_now = power;
        let count_air = self.count_air;
        let air_w = |nm3_per_h: f64| {
            if count_air {
                nm3_per_h / 3600.0 * p.air_j_per_nm3()
            } else {
                0.0
            }
        };
        for (k, on, w, air) in [
            (
                0,
                c.vacuum_pump_1_on,
                power.vacuum_pump_1,
                air_nm3_per_h.vacuum_pump_1,
            ),
            (
                1,
                c.vacuum_pump_2_on,
                power.vacuum_pump_2,
                air_nm3_per_h.vacuum_pump_2,
            ),
        ] {
            let j = &mut self.pump_cycle_j[k];
            *j = if on { *j + (w + air_w(air)) * dt } else { 0.0 };
        }
        let (s0, s1) = (&spilled_before, &self.meters.spilled_l);
        let below = [
            (s1.buffer_2 - s0.buffer_2)
                + (s1.mini_hopper_2 - s0.mini_hopper_2)
                + (s1.buffer_3 - s0.buffer_3),
            s1.buffer_3 - s0.buffer_3,
        ];
        for ((spilled, on), below) in self
            .pump_cycle_spilled_l
            .iter_mut()
            .zip([c.vacuum_pump_1_on, c.vacuum_pump_2_on])
            .zip(below)
        {
            *spilled = if on { *spilled + below } else { 0.0 };
        }

        self.steps += 1;
        self.draw_noise();
    }
}
