//! Scenarios: a parameter set, initial levels, demand, noise, seed and timed changes.
//!
//! A scenario is what an experiment varies; the physics ([`crate::plant`]) is fixed. A TOML
//! scenario file overrides any [`Params`] field by name and any scenario field; everything it
//! leaves out keeps the nominal value of [`Scenario::nominal`]. Unknown keys are errors.
//!
//! ```toml
//! seed = 7
//! count_air = true            # eq. 31–33 E_p terms; false = the lab's electrical-only model
//! pump_model = "container"    # or "direct": constant-rate pumps into the buffer below
//! [params]
//! step_s = 0.5
//! [initial]                   # levels in % of each element's capacity
//! buffer_1_pct = 80.0
//! [demand]
//! l_per_s = 0.1               # or: schedule = [{ from_s = 0.0, l_per_s = 0.1 }, ...]
//! [noise]
//! level_pct_sd = 0.5          # Gaussian, readings only
//! [faults]                   # for tests of a controller's feedback monitoring
//! belt_conveyor_cannot_stop = false
//! [[change]]
//! at_s = 6750.0
//! [change.params]
//! vacuum_pump_1_flow_factor = 1.3
//! ```
//!
//! Guarantees: [`Scenario::from_toml_str`] either returns a scenario that passes
//! [`Scenario::validate`] or an error naming the file, the 1-based line and the key
//! (`table.key`); it never panics on any input. `[[change]]` entries apply cumulatively in
//! time order and may not change `step_s`.

use std::path::Path;

use serde::Deserialize;

use crate::params::{Params, ParamsPatch};
use crate::plant::PumpModel;

/// Plant time at which [`Scenario::drift`] changes the plant: 450 episodes of 15 s (the
/// paper's learning had settled by episode 450, section 6).
pub const DRIFT_AT_S: f64 = 450.0 * 15.0;

/// Initial content of each storage element, in % of its capacity. Vacuum pumps start empty
/// and off.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialLevels {
    /// Buffer 1 (the container), %.
    pub buffer_1_pct: f64,
    /// Mini hopper 1, %.
    pub mini_hopper_1_pct: f64,
    /// Buffer 2, %.
    pub buffer_2_pct: f64,
    /// Mini hopper 2, %.
    pub mini_hopper_2_pct: f64,
    /// Dosing buffer 3, %.
    pub buffer_3_pct: f64,
}

impl InitialLevels {
    /// Every level with its key in a scenario file's `[initial]`, in flow order.
    pub fn entries(&self) -> [(&'static str, f64); 5] {
        [
            ("buffer_1_pct", self.buffer_1_pct),
            ("mini_hopper_1_pct", self.mini_hopper_1_pct),
            ("buffer_2_pct", self.buffer_2_pct),
            ("mini_hopper_2_pct", self.mini_hopper_2_pct),
            ("buffer_3_pct", self.buffer_3_pct),
        ]
    }
}

impl Default for InitialLevels {
    /// Buffer 1 at its full switch (as the supply leaves it), everything else half full.
    fn default() -> Self {
        InitialLevels {
            buffer_1_pct: 80.0,
            mini_hopper_1_pct: 50.0,
            buffer_2_pct: 50.0,
            mini_hopper_2_pct: 50.0,
            buffer_3_pct: 50.0,
        }
    }
}

/// One point of a demand schedule: from `from_s` on, the demand is `l_per_s`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemandPoint {
    /// Plant time (s) from which this demand holds.
    pub from_s: f64,
    /// Demand (L/s) drawn by the rotary feeder from dosing buffer 3.
    pub l_per_s: f64,
}

/// The demand the rotary feeder delivers out of dosing buffer 3 (eq. 30's ṁ_out,bf3), before
/// [`Params::demand_factor`].
#[derive(Debug, Clone, PartialEq)]
pub enum Demand {
    /// A constant demand (L/s); the paper's is about 0.1 L/s.
    Constant(f64),
    /// Piecewise constant in plant time; zero before the first point. Points in
    /// non-decreasing `from_s`.
    Schedule(Vec<DemandPoint>),
}

impl Demand {
    /// The demand (L/s) at plant time `t_s`, before [`Params::demand_factor`].
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            Demand::Constant(q) => *q,
            Demand::Schedule(points) => points
                .iter()
                .take_while(|p| p.from_s <= t_s)
                .last()
                .map_or(0.0, |p| p.l_per_s),
        }
    }
}

/// Optional Gaussian measurement noise, applied to the continuous readings only, never to
/// the physics; seeded from [`Scenario::seed`]. Zero (off) by default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// Standard deviation of the level readings (percentage points).
    pub level_pct_sd: f64,
    /// Standard deviation of the dosing buffer's weight reading (kg).
    pub weight_kg_sd: f64,
}

/// Actuator faults, off by default: what a test of a controller's feedback monitoring needs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// Once the belt conveyor has run it cannot be stopped (a welded contactor): a setpoint
    /// of 0, the watchdog's too, keeps it at its last running speed; other setpoints apply.
    pub belt_conveyor_cannot_stop: bool,
}

/// A change of parameters at a plant time (drift, wear, a new product).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Change {
    /// Plant time (s) from which the change holds: it applies at the start of the first step
    /// beginning at or after this time.
    pub at_s: f64,
    /// The parameters it sets (on top of all earlier changes).
    #[serde(default)]
    pub params: ParamsPatch,
}

/// Everything an experiment chooses about the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Physical parameters at plant time 0.
    pub params: Params,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Initial levels.
    pub initial: InitialLevels,
    /// Demand on the rotary feeder.
    pub demand: Demand,
    /// Parameter changes, in non-decreasing `at_s`.
    pub changes: Vec<Change>,
    /// Measurement noise.
    pub noise: Noise,
    /// Count instrument air (eq. 31–33 E_p terms) in [`crate::plant::Meters::total_j`]'s
    /// default use; `false` mirrors the lab's electrical-only model.
    pub count_air: bool,
    /// Actuator faults (none by default).
    pub faults: Faults,
    /// The kind of both vacuum pumps ([`PumpModel::Container`] by default); fixed for the
    /// run (a `[[change]]` cannot switch it). Energy limits of a scenario must use it:
    /// [`crate::plant::energy_limit_for`].
    pub pump_model: PumpModel,
}

/// A scenario that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read scenario: {source}")]
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a value of the wrong type, or a value
    /// fails validation.
    #[error("{file}:{line}: key `{key}`: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// 1-based line (0 when the problem has no line, e.g. a missing table).
        line: usize,
        /// The key, qualified by its table (`params.step_s`).
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// The file's shape, for serde.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default)]
    params: Params,
    seed: Option<u64>,
    #[serde(default)]
    initial: InitialLevels,
    demand: Option<DemandFile>,
    #[serde(default)]
    change: Vec<Change>,
    #[serde(default)]
    noise: Noise,
    count_air: Option<bool>,
    #[serde(default)]
    faults: Faults,
    #[serde(default)]
    pump_model: PumpModel,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DemandFile {
    l_per_s: Option<f64>,
    schedule: Option<Vec<DemandPoint>>,
}

/// A validation failure before it is placed in a file: (table path, array index, key, message).
struct Problem {
    table: &'static str,
    index: Option<usize>,
    key: String,
    message: String,
    /// Another key the problem concerns, named instead of `key` if only it is in the file.
    related: Option<&'static str>,
}

impl Scenario {
    /// The nominal lab plant: default parameters, constant demand 0.1 L/s, no noise, air
    /// counted, no changes, seed 0, container pumps.
    pub fn nominal() -> Scenario {
        Scenario {
            params: Params::default(),
            seed: 0,
            initial: InitialLevels::default(),
            demand: Demand::Constant(0.1),
            changes: Vec::new(),
            noise: Noise::default(),
            count_air: true,
            faults: Faults::default(),
            pump_model: PumpModel::Container,
        }
    }

    /// The drift scenario: nominal until [`DRIFT_AT_S`], then vacuum pump 1
    /// conveys 30 % faster, vacuum pump 2 30 % slower and the demand is 20 % higher.
    pub fn drift() -> Scenario {
        Scenario::drift_at(DRIFT_AT_S)
    }

    /// [`Scenario::drift`] with the change at plant time `at_s`.
    pub fn drift_at(at_s: f64) -> Scenario {
        Scenario {
            changes: vec![Change {
                at_s,
                params: ParamsPatch {
                    vacuum_pump_1_flow_factor: Some(1.3),
                    vacuum_pump_2_flow_factor: Some(0.7),
                    demand_factor: Some(1.2),
                    ..ParamsPatch::default()
                },
            }],
            ..Scenario::nominal()
        }
    }

    /// Read a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            file: file.clone(),
            source,
        })?;
        Scenario::from_toml_str(&text, &file)
    }

    /// Parse a scenario from TOML text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let parsed: ScenarioFile = toml::from_str(text).map_err(|e| {
            let start = e.span().map_or(0, |s| s.start);
            let (line, key) = locate(text, start, e.message());
            ScenarioError::Invalid {
                file: file.to_owned(),
                line,
                key,
                message: first_line(e.message()).to_owned(),
            }
        })?;
        let invalid = |p: Problem| {
            let mut key = p.key;
            let mut line = find_key_line(text, p.table, p.index, &key);
            if let Some(other) = p.related.filter(|_| line == 0) {
                let other_line = find_key_line(text, p.table, p.index, other);
                if other_line != 0 {
                    line = other_line;
                    other.clone_into(&mut key);
                }
            }
            ScenarioError::Invalid {
                file: file.to_owned(),
                line,
                key: if p.table.is_empty() {
                    key
                } else {
                    format!("{}.{key}", p.table)
                },
                message: p.message,
            }
        };
        let demand = match parsed.demand {
            None => Demand::Constant(0.1),
            Some(DemandFile {
                l_per_s: Some(q),
                schedule: None,
            }) => Demand::Constant(q),
            Some(DemandFile {
                l_per_s: None,
                schedule: Some(points),
            }) => Demand::Schedule(points),
            Some(DemandFile { l_per_s, .. }) => {
                return Err(invalid(Problem {
                    table: "demand",
                    index: None,
                    key: if l_per_s.is_some() {
                        "l_per_s"
                    } else {
                        "schedule"
                    }
                    .to_owned(),
                    message: "give exactly one of `l_per_s` and `schedule`".to_owned(),
                    related: None,
                }));
            }
        };
        let scenario = Scenario {
            params: parsed.params,
            seed: parsed.seed.unwrap_or(0),
            initial: parsed.initial,
            demand,
            changes: parsed.change,
            noise: parsed.noise,
            count_air: parsed.count_air.unwrap_or(true),
            faults: parsed.faults,
            pump_model: parsed.pump_model,
        };
        scenario.check().map_err(invalid)?;
        Ok(scenario)
    }

    /// The scenario as a scenario file that [`Scenario::from_toml_str`] reads back to an
    /// equal scenario: every parameter, initial level, noise and fault that differs from
    /// [`Scenario::nominal`], the demand, the changes, `count_air` and `pump_model`. Numbers
    /// are written in Rust's shortest round-trip form, so nothing is rounded.
    pub fn to_toml(&self) -> String {
        use std::fmt::Write as _;
        let nominal = Scenario::nominal();
        let mut t = String::new();
        let _ = writeln!(t, "seed = {}", self.seed);
        let _ = writeln!(t, "count_air = {}", self.count_air);
        let model = match self.pump_model {
            PumpModel::Container => "container",
            PumpModel::Direct => "direct",
        };
        let _ = writeln!(t, "pump_model = \"{model}\"");
        let num = |v: f64| format!("{v:?}");
        t.push_str("\n[params]\n");
        for ((key, v), (_, v0)) in self.params.values().zip(nominal.params.values()) {
            if v.to_bits() != v0.to_bits() {
                let _ = writeln!(t, "{key} = {}", num(v));
            }
        }
        t.push_str("\n[initial]\n");
        for (key, v) in self.initial.entries() {
            let _ = writeln!(t, "{key} = {}", num(v));
        }
        t.push_str("\n[demand]\n");
        match &self.demand {
            Demand::Constant(q) => {
                let _ = writeln!(t, "l_per_s = {}", num(*q));
            }
            Demand::Schedule(points) => {
                let p: Vec<String> = points
                    .iter()
                    .map(|p| {
                        format!(
                            "{{ from_s = {}, l_per_s = {} }}",
                            num(p.from_s),
                            num(p.l_per_s)
                        )
                    })
                    .collect();
                let _ = writeln!(t, "schedule = [{}]", p.join(", "));
            }
        }
        let _ = writeln!(
            t,
            "\n[noise]\nlevel_pct_sd = {}\nweight_kg_sd = {}",
            num(self.noise.level_pct_sd),
            num(self.noise.weight_kg_sd)
        );
        if self.faults.belt_conveyor_cannot_stop {
            t.push_str("\n[faults]\nbelt_conveyor_cannot_stop = true\n");
        }
        for c in &self.changes {
            let mut set = Params::default();
            c.params.apply(&mut set);
            let _ = writeln!(t, "\n[[change]]\nat_s = {}\n[change.params]", num(c.at_s));
            for key in c.params.keys() {
                if let Some((_, v)) = set.values().find(|(k, _)| *k == key) {
                    let _ = writeln!(t, "{key} = {}", num(v));
                }
            }
        }
        t
    }

    /// Check every value: parameters (also after each change), initial levels in 0..=100 %,
    /// demand and noise finite and non-negative, changes in time order and not touching
    /// `step_s`. Returns `(key, message)` of the first problem.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.check().map_err(|p| {
            let key = match (p.table, p.index) {
                ("", _) => p.key,
                (t, Some(i)) => format!("{t}[{i}].{}", p.key),
                (t, None) => format!("{t}.{}", p.key),
            };
            (key, p.message)
        })
    }

    fn check(&self) -> Result<(), Problem> {
        let prob = |table, index, key: &str, message: String| Problem {
            table,
            index,
            key: key.to_owned(),
            message,
            related: None,
        };
        let param = |table, index, e: crate::params::InvalidParam| Problem {
            related: e.related,
            ..prob(table, index, e.key, e.message)
        };
        self.params
            .validate()
            .map_err(|e| param("params", None, e))?;
        for (key, v) in self.initial.entries() {
            if !(0.0..=100.0).contains(&v) {
                return Err(prob(
                    "initial",
                    None,
                    key,
                    format!("{v} is not in 0..=100 %"),
                ));
            }
        }
        match &self.demand {
            Demand::Constant(q) => {
                non_negative(*q).map_err(|m| prob("demand", None, "l_per_s", m))?
            }
            Demand::Schedule(points) => {
                if points.is_empty() {
                    return Err(prob("demand", None, "schedule", "is empty".to_owned()));
                }
                let mut last = 0.0;
                for p in points {
                    non_negative(p.l_per_s).map_err(|m| prob("demand", None, "schedule", m))?;
                    non_negative(p.from_s).map_err(|m| prob("demand", None, "schedule", m))?;
                    if p.from_s < last {
                        return Err(prob(
                            "demand",
                            None,
                            "schedule",
                            format!("from_s {} is before the previous point's", p.from_s),
                        ));
                    }
                    last = p.from_s;
                }
            }
        }
        non_negative(self.noise.level_pct_sd)
            .map_err(|m| prob("noise", None, "level_pct_sd", m))?;
        non_negative(self.noise.weight_kg_sd)
            .map_err(|m| prob("noise", None, "weight_kg_sd", m))?;
        let mut params = self.params;
        let mut last = 0.0;
        for (n, c) in self.changes.iter().enumerate() {
            non_negative(c.at_s).map_err(|m| prob("change", Some(n), "at_s", m))?;
            if c.at_s < last {
                return Err(prob(
                    "change",
                    Some(n),
                    "at_s",
                    format!("{} is before the previous change's time", c.at_s),
                ));
            }
            last = c.at_s;
            if c.params.step_s.is_some() {
                return Err(prob(
                    "change.params",
                    Some(n),
                    "step_s",
                    "the integration step cannot change during a run".to_owned(),
                ));
            }
            c.params.apply(&mut params);
            params
                .validate()
                .map_err(|e| param("change.params", Some(n), e))?;
        }
        Ok(())
    }
}

fn non_negative(v: f64) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{v} must be a finite number >= 0"))
    }
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("").trim()
}

/// 1-based line of byte offset `at`, and the qualified key written on that line (or named
/// by an "unknown field" message).
fn locate(text: &str, at: usize, message: &str) -> (usize, String) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or("");
    let line_no = before.matches('\n').count() + 1;
    let mut table = String::new();
    for l in before.lines() {
        if let Some(h) = header(l) {
            table = h.to_owned();
        }
    }
    let line = text.lines().nth(line_no - 1).unwrap_or("");
    let named = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next());
    let left = line.split_once('=').map(|(k, _)| k.trim());
    let key = match (named, header(line)) {
        // A key inside an inline table: qualify it with the line's own key.
        (Some(k), None) => match left {
            Some(l) if l != k.trim() => format!("{l}.{}", k.trim()),
            _ => k.trim().to_owned(),
        },
        (Some(k), Some(_)) => k.trim().to_owned(),
        (None, Some(h)) => return (line_no, h.to_owned()),
        (None, None) => left
            .unwrap_or_else(|| line.trim().trim_matches(|c| c == '[' || c == ']'))
            .to_owned(),
    };
    // A key on a header line ("[params]" then unknown-field span on the header) is the table.
    let table = match header(line) {
        Some(h) if named.is_some() => h.to_owned(),
        _ => table,
    };
    if table.is_empty() {
        (line_no, key)
    } else {
        (line_no, format!("{table}.{key}"))
    }
}

/// The table name of a `[table]` or `[[table]]` header line.
fn header(line: &str) -> Option<&str> {
    let t = line.trim();
    let t = t.split('#').next().unwrap_or("").trim();
    let inner = t.strip_prefix("[[").and_then(|r| r.strip_suffix("]]"));
    let inner = inner.or_else(|| t.strip_prefix('[').and_then(|r| r.strip_suffix(']')));
    inner.map(str::trim)
}

/// 1-based line where `key` is set inside `table` (its `index`-th occurrence for array
/// tables such as `[[change]]`), or 0 if it is not written in the file.
fn find_key_line(text: &str, table: &str, index: Option<usize>, key: &str) -> usize {
    // Sub-tables of an array table ("change.params") belong to its latest element.
    let array = table.split('.').next().unwrap_or("");
    let mut current = String::new();
    let mut element: Option<usize> = None;
    let mut seen = 0usize;
    for (n, line) in text.lines().enumerate() {
        if let Some(h) = header(line) {
            current = h.to_owned();
            if line.trim_start().starts_with("[[") && h == array {
                element = Some(seen);
                seen += 1;
            }
            continue;
        }
        let in_table = current == table && (index.is_none() || element == index);
        if !in_table {
            continue;
        }
        if let Some((k, _)) = line.split_once('=')
            && k.trim() == key
        {
            return n + 1;
        }
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_is_piecewise_constant() {
        let d = Demand::Schedule(vec![
            DemandPoint {
                from_s: 10.0,
                l_per_s: 0.1,
            },
            DemandPoint {
                from_s: 20.0,
                l_per_s: 0.2,
            },
        ]);
        for (t, q) in [
            (0.0, 0.0),
            (9.99, 0.0),
            (10.0, 0.1),
            (19.9, 0.1),
            (25.0, 0.2),
        ] {
            assert_eq!(d.at(t), q, "t = {t}");
        }
    }

    #[test]
    fn a_printed_scenario_reads_back_equal() {
        let mut s = Scenario::drift_at(607.3);
        s.seed = 9;
        s.count_air = false;
        s.pump_model = PumpModel::Direct;
        s.params.vacuum_pump_1_power_w = 321.123_456_789;
        s.params.vacuum_pump_flow_start_ratio = 0.1;
        s.initial.buffer_2_pct = 33.3;
        s.noise.level_pct_sd = 0.7;
        s.demand = Demand::Schedule(vec![
            DemandPoint {
                from_s: 0.0,
                l_per_s: 0.06,
            },
            DemandPoint {
                from_s: 150.0,
                l_per_s: 0.13,
            },
        ]);
        s.faults.belt_conveyor_cannot_stop = true;
        for scenario in [s, Scenario::nominal(), Scenario::drift()] {
            let text = scenario.to_toml();
            let back = Scenario::from_toml_str(&text, "printed").expect("reads back");
            assert_eq!(back, scenario, "{text}");
        }
    }

    #[test]
    fn nominal_and_drift_are_valid() {
        assert!(Scenario::nominal().validate().is_ok());
        let d = Scenario::drift();
        assert!(d.validate().is_ok());
        assert_eq!(d.changes[0].at_s, 6750.0);
    }
}
