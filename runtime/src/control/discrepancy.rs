//! Feedback monitoring: actuators that do not obey their command.
//!
//! An actuator with a mapped running feedback (the process image's `*_running` signals,
//! optional; unmapped, or demoted for never being good ([`crate::process::Fallback`]): not
//! monitored) is compared every scan with the command written the
//! scan before (the feedback read now is the answer to that command). A disagreement — a
//! commanded-off actuator that runs ([`Disagreement::RunsWhenOff`]) or a commanded-on one
//! that does not ([`Disagreement::StoppedWhenOn`]) — that lasts the discrepancy time
//! (`[plant] discrepancy_s`, counted in scans of the cycle: the alarm comes at the scan whose
//! disagreement has lasted `ceil(discrepancy_s / cycle_s)` scans) raises the actuator's
//! discrepancy alarm, counted per actuator ([`DiscrepancyAlarms`]). The alarm stays while the
//! disagreement lasts and clears at the first scan with the feedback agreeing; a feedback
//! that is not good (stale, bad, comm lost) restarts the timer, since it says nothing, and
//! leaves a raised alarm standing (a comm loss neither clears it nor raises it again).
//!
//! What the interlocks do with an alarm is [`super::interlock`]'s (its module header).
//!
//! Guarantees: no allocation, no panic, no clock (time is scans × cycle).

use serde::Serialize;

use super::{Commands, ProcessInputs, Signal};

/// The monitored actuators, in the order the good flows through them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Actuator {
    /// Belt conveyor: buffer 1 → mini hopper 1.
    BeltConveyor,
    /// Vacuum pump 1: mini hopper 1 → buffer 2.
    VacuumPump1,
    /// Vibration conveyor: buffer 2 → mini hopper 2.
    VibrationConveyor,
    /// Vacuum pump 2: mini hopper 2 → dosing buffer 3.
    VacuumPump2,
}

impl Actuator {
    /// The number of monitored actuators.
    pub const COUNT: usize = 4;

    /// Every actuator, in flow order (upstream first).
    pub const ALL: [Actuator; Actuator::COUNT] = [
        Actuator::BeltConveyor,
        Actuator::VacuumPump1,
        Actuator::VibrationConveyor,
        Actuator::VacuumPump2,
    ];

    /// The actuator's name in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Actuator::BeltConveyor => "belt_conveyor",
            Actuator::VacuumPump1 => "vacuum_pump_1",
            Actuator::VibrationConveyor => "vibration_conveyor",
            Actuator::VacuumPump2 => "vacuum_pump_2",
        }
    }

    /// Its position in flow order.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Whether `commands` command it on (the belt: a speed above 0).
    fn commanded(self, commands: &Commands) -> bool {
        match self {
            Actuator::BeltConveyor => commands.belt_conveyor_rpm > 0.0,
            Actuator::VacuumPump1 => commands.vacuum_pump_1_on,
            Actuator::VibrationConveyor => commands.vibration_conveyor_on,
            Actuator::VacuumPump2 => commands.vacuum_pump_2_on,
        }
    }

    /// Its running feedback in `inputs`.
    fn feedback(self, inputs: &ProcessInputs) -> Signal<Option<bool>> {
        match self {
            Actuator::BeltConveyor => inputs.belt_conveyor_running,
            Actuator::VacuumPump1 => inputs.vacuum_pump_1_running,
            Actuator::VibrationConveyor => inputs.vibration_conveyor_running,
            Actuator::VacuumPump2 => inputs.vacuum_pump_2_running,
        }
    }
}

/// How an actuator disagrees with its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Disagreement {
    /// Commanded off, the feedback says it runs (it cannot be stopped).
    RunsWhenOff,
    /// Commanded on, the feedback says it does not run.
    StoppedWhenOn,
}

impl Disagreement {
    /// Its text in events.
    pub const fn describe(self) -> &'static str {
        match self {
            Disagreement::RunsWhenOff => "runs although commanded off",
            Disagreement::StoppedWhenOn => "does not run although commanded on",
        }
    }
}

/// A count per actuator. Serialized as an object of actuator name to count, in
/// [`Actuator::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActuatorCounts([u64; Actuator::COUNT]);

/// Discrepancy alarms raised per actuator (rising edges).
pub type DiscrepancyAlarms = ActuatorCounts;

impl ActuatorCounts {
    /// Count one for `actuator`.
    pub fn add(&mut self, actuator: Actuator) {
        self.0[actuator.index()] += 1;
    }

    /// The count of one actuator.
    pub fn get(&self, actuator: Actuator) -> u64 {
        self.0[actuator.index()]
    }

    /// Sum over all actuators.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
}

impl Serialize for ActuatorCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap as _;
        let mut map = s.serialize_map(Some(Actuator::COUNT))?;
        for a in Actuator::ALL {
            map.serialize_entry(a.name(), &self.get(a))?;
        }
        map.end()
    }
}

/// The feedback monitor of every actuator. See the module header.
#[derive(Debug, Clone)]
pub struct Discrepancies {
    limit_scans: u32,
    commanded: [bool; Actuator::COUNT],
    timers: [u32; Actuator::COUNT],
    alarms: [Option<Disagreement>; Actuator::COUNT],
    counts: DiscrepancyAlarms,
}

impl Discrepancies {
    /// A monitor raising an alarm after `discrepancy_s` of disagreement, for a scan of
    /// `cycle_s` (a non-finite or non-positive cycle counts every scan as the whole time).
    pub fn new(discrepancy_s: f64, cycle_s: f64) -> Self {
        // The tolerance keeps a quotient like 2.0 / 0.1 from rounding up a scan.
        let scans = (discrepancy_s / cycle_s - 1e-9).ceil();
        let limit_scans = if scans.is_finite() && scans >= 1.0 {
            scans.min(f64::from(u32::MAX)) as u32
        } else {
            1
        };
        Discrepancies {
            limit_scans,
            commanded: [false; Actuator::COUNT],
            timers: [0; Actuator::COUNT],
            alarms: [None; Actuator::COUNT],
            counts: DiscrepancyAlarms::default(),
        }
    }

    /// Scans of disagreement that raise the alarm.
    pub fn limit_scans(&self) -> u32 {
        self.limit_scans
    }

    /// Compare this scan's feedback with the commands written the scan before.
    pub fn observe(&mut self, inputs: &ProcessInputs) {
        for a in Actuator::ALL {
            let i = a.index();
            let commanded = self.commanded[i];
            let Some(feedback) = a.feedback(inputs).get() else {
                // Not good: it says nothing. The timer restarts, a raised alarm stands (a
                // comm loss is no agreement, and must not raise the alarm a second time).
                self.timers[i] = 0;
                continue;
            };
            let disagreement = match feedback {
                Some(true) if !commanded => Some(Disagreement::RunsWhenOff),
                Some(false) if commanded => Some(Disagreement::StoppedWhenOn),
                _ => None,
            };
            match disagreement {
                None => {
                    self.timers[i] = 0;
                    self.alarms[i] = None;
                }
                Some(d) => {
                    self.timers[i] = self.timers[i].saturating_add(1);
                    if self.timers[i] >= self.limit_scans && self.alarms[i].is_none() {
                        self.alarms[i] = Some(d);
                        self.counts.add(a);
                    }
                }
            }
        }
    }

    /// The commands written this scan, which the next scan's feedback answers.
    pub fn written(&mut self, commands: &Commands) {
        for a in Actuator::ALL {
            self.commanded[a.index()] = a.commanded(commands);
        }
    }

    /// The actuator's alarm, if raised.
    pub fn alarm(&self, actuator: Actuator) -> Option<Disagreement> {
        self.alarms[actuator.index()]
    }

    /// Whether an actuator downstream of `actuator` runs although commanded off.
    pub fn runaway_downstream_of(&self, actuator: Actuator) -> bool {
        self.alarms[actuator.index() + 1..].contains(&Some(Disagreement::RunsWhenOff))
    }

    /// Alarms raised so far, per actuator.
    pub fn counts(&self) -> &DiscrepancyAlarms {
        &self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn belt_feedback(running: bool) -> ProcessInputs {
        ProcessInputs {
            belt_conveyor_running: Signal::good(Some(running)),
            ..ProcessInputs::good_default()
        }
    }

    /// Scans of "belt runs while commanded off" until the alarm, for discrepancy times and
    /// cycles: the alarm comes exactly at ceil(time / cycle) scans, never before.
    #[test]
    fn the_alarm_comes_after_the_discrepancy_time_and_not_before() {
        for (discrepancy_s, cycle_s, scans) in [
            (2.0, 0.1, 20),
            (2.0, 0.01, 200),
            (0.5, 0.1, 5),
            (2.05, 0.1, 21),
            (0.01, 0.1, 1),
        ] {
            let mut d = Discrepancies::new(discrepancy_s, cycle_s);
            d.written(&Commands::OFF);
            for n in 1..=scans {
                d.observe(&belt_feedback(true));
                let alarm = d.alarm(Actuator::BeltConveyor);
                if n < scans {
                    assert_eq!(alarm, None, "{discrepancy_s} s / {cycle_s} s at scan {n}");
                } else {
                    assert_eq!(alarm, Some(Disagreement::RunsWhenOff), "{discrepancy_s} s");
                }
            }
            assert_eq!(d.counts().get(Actuator::BeltConveyor), 1);
        }
    }

    #[test]
    fn agreement_or_a_bad_or_absent_feedback_restarts_the_timer() {
        let mut d = Discrepancies::new(1.0, 0.1);
        d.written(&Commands::OFF);
        for _ in 0..9 {
            d.observe(&belt_feedback(true));
        }
        d.observe(&belt_feedback(false));
        for _ in 0..9 {
            d.observe(&belt_feedback(true));
        }
        let mut bad = belt_feedback(true);
        bad.belt_conveyor_running.good = false;
        d.observe(&bad);
        for _ in 0..9 {
            d.observe(&belt_feedback(true));
        }
        // Unmapped: no feedback, never an alarm.
        for _ in 0..100 {
            d.observe(&ProcessInputs::good_default());
        }
        assert_eq!(d.counts().total(), 0);
    }

    /// A raised alarm stands through feedback that is not good (a comm loss): it is neither
    /// cleared nor raised again, and clears only at a good, agreeing reading.
    #[test]
    fn a_raised_alarm_stands_through_a_bad_feedback() {
        let mut d = Discrepancies::new(0.3, 0.1);
        d.written(&Commands::OFF);
        let mut bad = belt_feedback(true);
        bad.belt_conveyor_running.good = false;
        // (scan, feedback, alarm raised after it, alarms counted)
        let table = [
            (0, belt_feedback(true), false, 0),
            (1, belt_feedback(true), false, 0),
            (2, belt_feedback(true), true, 1),
            (3, bad, true, 1),
            (4, bad, true, 1),
            (5, belt_feedback(true), true, 1),
            (6, belt_feedback(true), true, 1),
            (7, belt_feedback(true), true, 1),
            (8, belt_feedback(false), false, 1),
        ];
        for (scan, inputs, raised, count) in table {
            d.observe(&inputs);
            assert_eq!(
                d.alarm(Actuator::BeltConveyor).is_some(),
                raised,
                "scan {scan}"
            );
            assert_eq!(d.counts().get(Actuator::BeltConveyor), count, "scan {scan}");
        }
    }

    #[test]
    fn a_commanded_actuator_that_does_not_run_raises_its_alarm_which_clears_on_agreement() {
        let mut d = Discrepancies::new(0.3, 0.1);
        let on = Commands {
            vacuum_pump_1_on: true,
            ..Commands::OFF
        };
        let stopped = ProcessInputs {
            vacuum_pump_1_running: Signal::good(Some(false)),
            ..ProcessInputs::good_default()
        };
        d.written(&on);
        for _ in 0..3 {
            d.observe(&stopped);
        }
        assert_eq!(
            d.alarm(Actuator::VacuumPump1),
            Some(Disagreement::StoppedWhenOn)
        );
        assert!(!d.runaway_downstream_of(Actuator::BeltConveyor));
        d.written(&Commands::OFF);
        d.observe(&stopped);
        assert_eq!(d.alarm(Actuator::VacuumPump1), None);
        assert_eq!(d.counts().get(Actuator::VacuumPump1), 1);
    }
}
