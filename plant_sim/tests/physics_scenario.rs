//! Scenario files: every field overridable, and errors naming file, line and key.

use plant_sim::params::Params;
use plant_sim::scenario::{Demand, DemandPoint, Scenario, ScenarioError};

fn err(text: &str) -> String {
    match Scenario::from_toml_str(text, "plant.toml") {
        Ok(s) => panic!("accepted: {s:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn parse_errors_name_file_line_and_key() {
    // (scenario text, exact message)
    let cases = [
        (
            "seed = 1\n[params]\nstep_s = \"fast\"\n",
            "plant.toml:3: key `params.step_s`: invalid type: string \"fast\", expected f64",
        ),
        (
            "seed = 1\nbogus = 3\n",
            "plant.toml:2: key `bogus`: unknown field `bogus`, expected one of `params`, \
             `seed`, `initial`, `demand`, `change`, `noise`, `count_air`, `faults`, `pump_model`",
        ),
        (
            "[initial]\nbuffer_2_pct = 50.0\nbuffer_1_pct = 120.0\n",
            "plant.toml:3: key `initial.buffer_1_pct`: 120 is not in 0..=100 %",
        ),
        (
            "# comment\n[params]\nbelt_conveyor_min_rpm = 2000.0\n",
            "plant.toml:3: key `params.belt_conveyor_min_rpm`: belt_conveyor_max_rpm (1850) \
             must be greater than belt_conveyor_min_rpm (2000)",
        ),
        (
            "[[change]]\nat_s = 5.0\n[change.params]\nvacuum_pump_1_flow_factor = 1.3\n\
             [[change]]\nat_s = 9.0\n[change.params]\nstep_s = 0.5\n",
            "plant.toml:8: key `change.params.step_s`: the integration step cannot change \
             during a run",
        ),
        (
            "[[change]]\nat_s = 5.0\n[change.params]\nvacuum_pump_2_flow_factor = -0.7\n",
            "plant.toml:4: key `change.params.vacuum_pump_2_flow_factor`: -0.7 is outside the \
             allowed range 0..=100",
        ),
        (
            "[[change]]\nat_s = 9.0\n[[change]]\nat_s = 5.0\n",
            "plant.toml:4: key `change.at_s`: 5 is before the previous change's time",
        ),
        (
            "[demand]\nl_per_s = 0.1\nschedule = [{ from_s = 0.0, l_per_s = 0.2 }]\n",
            "plant.toml:2: key `demand.l_per_s`: give exactly one of `l_per_s` and `schedule`",
        ),
        (
            "[demand]\nschedule = [{ from_s = 0.0, l_per_s = 0.2, x = 1 }]\n",
            "plant.toml:2: key `demand.schedule.x`: unknown field `x`, expected `from_s` or \
             `l_per_s`",
        ),
        (
            "seed = -1\n",
            "plant.toml:1: key `seed`: invalid value: integer `-1`, expected u64",
        ),
        (
            "seed = 1\n[params\n",
            "plant.toml:2: key `params`: unclosed table, expected `]`",
        ),
        (
            "[[change]]\n[change.params]\ndemand_factor = 1.2\n",
            "plant.toml:1: key `change`: missing field `at_s`",
        ),
        (
            "[noise]\nlevel_pct_sd = -1.0\n",
            "plant.toml:2: key `noise.level_pct_sd`: -1 must be a finite number >= 0",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(err(text), expected, "for:\n{text}");
    }
    // An unknown parameter names the misspelt key (the list of valid keys follows).
    let e = err("seed = 1\n[params]\nvacum_pump_1_power_w = 3.0\n");
    assert!(
        e.starts_with(
            "plant.toml:3: key `params.vacum_pump_1_power_w`: unknown field \
             `vacum_pump_1_power_w`, expected one of `step_s`,"
        ),
        "{e}"
    );
}

#[test]
fn every_field_can_be_overridden() {
    let text = r#"
seed = 99
count_air = false
[params]
step_s = 0.5
vacuum_pump_1_power_w = 300
air_kwh_per_nm3 = 0.12
[initial]
buffer_1_pct = 10.0
mini_hopper_1_pct = 11.0
buffer_2_pct = 12.0
mini_hopper_2_pct = 13.0
buffer_3_pct = 14.0
[demand]
schedule = [{ from_s = 0.0, l_per_s = 0.1 }, { from_s = 60.0, l_per_s = 0.2 }]
[noise]
level_pct_sd = 0.5
weight_kg_sd = 0.01
"#;
    let s = Scenario::from_toml_str(text, "plant.toml").expect("valid");
    assert_eq!(s.seed, 99);
    assert!(!s.count_air);
    assert_eq!(
        s.params,
        Params {
            step_s: 0.5,
            vacuum_pump_1_power_w: 300.0,
            air_kwh_per_nm3: 0.12,
            ..Params::default()
        }
    );
    let i = s.initial;
    assert_eq!(
        [
            i.buffer_1_pct,
            i.mini_hopper_1_pct,
            i.buffer_2_pct,
            i.mini_hopper_2_pct,
            i.buffer_3_pct
        ],
        [10.0, 11.0, 12.0, 13.0, 14.0]
    );
    assert_eq!(
        s.demand,
        Demand::Schedule(vec![
            DemandPoint {
                from_s: 0.0,
                l_per_s: 0.1
            },
            DemandPoint {
                from_s: 60.0,
                l_per_s: 0.2
            },
        ])
    );
    assert_eq!((s.noise.level_pct_sd, s.noise.weight_kg_sd), (0.5, 0.01));
    // An empty file is the nominal scenario.
    assert_eq!(
        Scenario::from_toml_str("", "empty.toml").expect("valid"),
        Scenario::nominal()
    );
}

#[test]
fn drift_file_equals_the_built_in_drift_scenario() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("physics_drift_scenario.toml");
    let s = Scenario::load(&path).expect("valid");
    assert_eq!(s, Scenario::drift());
}

#[test]
fn a_missing_file_is_a_read_error_naming_it() {
    let e = Scenario::load(std::path::Path::new("no/such/scenario.toml")).unwrap_err();
    assert!(matches!(e, ScenarioError::Read { .. }));
    assert!(
        e.to_string()
            .starts_with("no/such/scenario.toml: cannot read scenario:"),
        "{e}"
    );
}
