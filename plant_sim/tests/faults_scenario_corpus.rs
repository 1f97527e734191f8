//! Malformed scenario files (`tests/data/*.toml`), each with the exact error: file, 1-based
//! line, the key (qualified by its table) and what is wrong. Together with the 35 malformed
//! io_map files of `runtime/tests/data` (tested in `runtime/tests/io_map_errors.rs`), this is
//! the project's bad-input corpus: syntax errors, wrong types, unknown keys, duplicates,
//! out-of-range and absurd values, NaN and infinities, missing keys, inconsistent tables.

use std::path::Path;

use plant_sim::scenario::Scenario;

fn load(file: &str) -> Result<Scenario, String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data");
    let text = std::fs::read_to_string(dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
    Scenario::from_toml_str(&text, file).map_err(|e| e.to_string())
}

/// (file, the exact error). A `[[change]]` key is named `change.<key>` with the line of the
/// offending change; a schedule problem is reported at the `schedule` key's line.
const CASES: &[(&str, &str)] = &[
    (
        "capacity_absurd.toml",
        r#"capacity_absurd.toml:2: key `params.buffer_1_capacity_l`: 1000000000000 is outside the allowed range 0.000000001..=1000000"#,
    ),
    (
        "change_backwards.toml",
        r#"change_backwards.toml:7: key `change.at_s`: 50 is before the previous change's time"#,
    ),
    (
        "change_factor_negative.toml",
        r#"change_factor_negative.toml:4: key `change.params.vacuum_pump_1_flow_factor`: -1 is outside the allowed range 0..=100"#,
    ),
    (
        "change_missing_at.toml",
        r#"change_missing_at.toml:1: key `change`: missing field `at_s`"#,
    ),
    (
        "change_step.toml",
        r#"change_step.toml:4: key `change.params.step_s`: the integration step cannot change during a run"#,
    ),
    (
        "change_unknown_param.toml",
        r#"change_unknown_param.toml:4: key `change.params.vacuum_pump_3_flow_factor`: unknown field `vacuum_pump_3_flow_factor`, expected one of `step_s`, `bulk_density_kg_per_l`, `buffer_1_capacity_l`, `buffer_2_capacity_l`, `buffer_3_capacity_l`, `mini_hopper_1_capacity_l`, `mini_hopper_2_capacity_l`, `buffer_empty_switch_pct`, `buffer_full_switch_pct`, `mini_hopper_overflow_switch_pct`, `supply_l_per_s`, `supply_stop_pct`, `belt_conveyor_min_rpm`, `belt_conveyor_max_rpm`, `belt_conveyor_l_per_s_per_rpm`, `belt_conveyor_min_power_w`, `belt_conveyor_max_power_w`, `vibration_conveyor_l_per_s`, `vibration_conveyor_power_w`, `vibration_conveyor_air_nm3_per_h`, `vacuum_pump_1_power_w`, `vacuum_pump_1_evacuation_s`, `vacuum_pump_1_average_flow_l_per_s`, `vacuum_pump_1_full_after_s`, `vacuum_pump_1_flow_factor`, `vacuum_pump_1_air_nm3_per_h`, `vacuum_pump_2_power_w`, `vacuum_pump_2_evacuation_s`, `vacuum_pump_2_average_flow_l_per_s`, `vacuum_pump_2_full_after_s`, `vacuum_pump_2_flow_factor`, `vacuum_pump_2_air_nm3_per_h`, `vacuum_pump_flow_start_ratio`, `rotary_feeder_min_rpm`, `rotary_feeder_max_rpm`, `rotary_feeder_l_per_s_per_rpm`, `rotary_feeder_min_power_w`, `rotary_feeder_max_power_w`, `demand_factor`, `air_kwh_per_nm3`"#,
    ),
    (
        "count_air_number.toml",
        r#"count_air_number.toml:2: key `count_air`: invalid type: integer `1`, expected a boolean"#,
    ),
    (
        "demand_both.toml",
        r#"demand_both.toml:2: key `demand.l_per_s`: give exactly one of `l_per_s` and `schedule`"#,
    ),
    (
        "demand_nan.toml",
        r#"demand_nan.toml:2: key `demand.l_per_s`: NaN must be a finite number >= 0"#,
    ),
    (
        "demand_schedule_backwards.toml",
        r#"demand_schedule_backwards.toml:2: key `demand.schedule`: from_s 50 is before the previous point's"#,
    ),
    (
        "demand_schedule_empty.toml",
        r#"demand_schedule_empty.toml:2: key `demand.schedule`: is empty"#,
    ),
    (
        "density_infinite.toml",
        r#"density_infinite.toml:2: key `params.bulk_density_kg_per_l`: must be a finite number, got inf"#,
    ),
    (
        "duplicate_key.toml",
        r#"duplicate_key.toml:3: key `params.step_s`: duplicate key"#,
    ),
    (
        "full_below_empty.toml",
        r#"full_below_empty.toml:3: key `params.buffer_full_switch_pct`: buffer_full_switch_pct (80) must be greater than buffer_empty_switch_pct (90)"#,
    ),
    (
        "initial_negative.toml",
        r#"initial_negative.toml:2: key `initial.buffer_1_pct`: -5 is not in 0..=100 %"#,
    ),
    (
        "initial_over_full.toml",
        r#"initial_over_full.toml:2: key `initial.mini_hopper_2_pct`: 100.5 is not in 0..=100 %"#,
    ),
    (
        "noise_negative.toml",
        r#"noise_negative.toml:2: key `noise.level_pct_sd`: -0.5 must be a finite number >= 0"#,
    ),
    (
        "params_not_table.toml",
        r#"params_not_table.toml:1: key `params`: invalid type: integer `3`, expected struct Params"#,
    ),
    (
        "pump_model_number.toml",
        r#"pump_model_number.toml:1: key `pump_model`: wanted string or table"#,
    ),
    (
        "pump_model_unknown.toml",
        r#"pump_model_unknown.toml:2: key `pump_model`: unknown variant `pipe`, expected `container` or `direct`"#,
    ),
    (
        "seed_string.toml",
        r#"seed_string.toml:1: key `seed`: invalid type: string "forty-two", expected u64"#,
    ),
    (
        "step_nan.toml",
        r#"step_nan.toml:2: key `params.step_s`: must be a finite number, got NaN"#,
    ),
    (
        "step_zero.toml",
        r#"step_zero.toml:2: key `params.step_s`: 0 is outside the allowed range 0.00001..=10"#,
    ),
    (
        "switch_out_of_range.toml",
        r#"switch_out_of_range.toml:2: key `params.buffer_full_switch_pct`: 180 is outside the allowed range 0..=100"#,
    ),
    (
        "syntax.toml",
        r#"syntax.toml:2: key `demand`: unclosed table, expected `]`"#,
    ),
    (
        "unknown_param.toml",
        r#"unknown_param.toml:3: key `params.belt_speed`: unknown field `belt_speed`, expected one of `step_s`, `bulk_density_kg_per_l`, `buffer_1_capacity_l`, `buffer_2_capacity_l`, `buffer_3_capacity_l`, `mini_hopper_1_capacity_l`, `mini_hopper_2_capacity_l`, `buffer_empty_switch_pct`, `buffer_full_switch_pct`, `mini_hopper_overflow_switch_pct`, `supply_l_per_s`, `supply_stop_pct`, `belt_conveyor_min_rpm`, `belt_conveyor_max_rpm`, `belt_conveyor_l_per_s_per_rpm`, `belt_conveyor_min_power_w`, `belt_conveyor_max_power_w`, `vibration_conveyor_l_per_s`, `vibration_conveyor_power_w`, `vibration_conveyor_air_nm3_per_h`, `vacuum_pump_1_power_w`, `vacuum_pump_1_evacuation_s`, `vacuum_pump_1_average_flow_l_per_s`, `vacuum_pump_1_full_after_s`, `vacuum_pump_1_flow_factor`, `vacuum_pump_1_air_nm3_per_h`, `vacuum_pump_2_power_w`, `vacuum_pump_2_evacuation_s`, `vacuum_pump_2_average_flow_l_per_s`, `vacuum_pump_2_full_after_s`, `vacuum_pump_2_flow_factor`, `vacuum_pump_2_air_nm3_per_h`, `vacuum_pump_flow_start_ratio`, `rotary_feeder_min_rpm`, `rotary_feeder_max_rpm`, `rotary_feeder_l_per_s_per_rpm`, `rotary_feeder_min_power_w`, `rotary_feeder_max_power_w`, `demand_factor`, `air_kwh_per_nm3`"#,
    ),
    (
        "unknown_top_key.toml",
        r#"unknown_top_key.toml:2: key `speed`: unknown field `speed`, expected one of `params`, `seed`, `initial`, `demand`, `change`, `noise`, `count_air`, `faults`, `pump_model`"#,
    ),
];

#[test]
fn each_malformed_scenario_fails_with_its_exact_error() {
    for (file, expected) in CASES {
        match load(file) {
            Ok(_) => panic!("{file}: accepted"),
            Err(message) => assert_eq!(&message, expected, "{file}"),
        }
    }
}

#[test]
fn the_corpus_is_complete_and_each_line_holds_its_key() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("tests/data")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    let mut listed: Vec<String> = CASES.iter().map(|(f, _)| (*f).to_owned()).collect();
    listed.sort();
    assert_eq!(
        files, listed,
        "every file in tests/data has a case, and no more"
    );
    assert!(CASES.len() >= 25);
    for (file, expected) in CASES {
        // "<file>:<line>: key `<table>.<key>`: ..."
        let rest = &expected[file.len() + 1..];
        let (line, rest) = rest.split_once(": key `").expect("line and key");
        let line: usize = line.parse().expect("a line number");
        let key = rest.split('`').next().expect("key");
        let leaf = key.rsplit('.').next().expect("leaf key");
        let text = std::fs::read_to_string(dir.join(file)).expect("read");
        let at = text.lines().nth(line - 1).expect("the line exists");
        assert!(
            at.contains(leaf),
            "{file}:{line}: {at:?} does not hold `{leaf}`"
        );
    }
}

#[test]
fn the_nominal_and_drift_files_still_load() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/physics_drift_scenario.toml");
    let s = Scenario::load(&file).expect("the drift scenario file is valid");
    assert_eq!(s.changes.len(), 1);
}
