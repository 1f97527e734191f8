//! The repository's default `io_map.toml`: it loads, and its plan makes exactly one read per
//! input table and one write per output table each scan.

use runtime::io_map::{Access, DataType, IoMap, Required, Table};
use runtime::plan::Plan;
use runtime::transport::FunctionCode;

fn default_map_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("io_map.toml")
}

fn load() -> IoMap {
    match IoMap::load(default_map_path(), &[]) {
        Ok(map) => map,
        Err(e) => panic!("default io_map.toml does not load:\n{e}"),
    }
}

#[test]
fn default_map_loads_with_the_simulators_device() {
    let map = load();
    let d = map.device();
    assert_eq!(d.socket_addr().to_string(), "127.0.0.1:5020");
    assert_eq!(d.unit_id, 1);
    assert!(
        d.timeout_ms > 0 && d.timeout_ms < 10,
        "timeout_ms {}",
        d.timeout_ms
    );
    let step = map.signal("step").expect("step");
    assert_eq!(
        (map[step].table, map[step].address, map[step].access),
        (Table::HoldingRegister, 2, Access::Write)
    );
    let t = map.signal("plant_time").expect("plant_time");
    assert_eq!((map[t].data_type, map[t].address), (DataType::U32, 14));
}

#[test]
fn default_map_needs_one_request_per_table_with_step_on_demand() {
    let map = load();
    let step = map.signal("step").expect("step");
    let plan = Plan::new(&map, &[step]).expect("plan");
    assert_eq!(plan.reads_of(Table::DiscreteInput), 1);
    assert_eq!(plan.reads_of(Table::InputRegister), 1);
    assert_eq!(plan.reads_of(Table::Coil), 0);
    assert_eq!(plan.reads_of(Table::HoldingRegister), 0);
    assert_eq!(plan.writes_of(Table::Coil), 1);
    assert_eq!(plan.writes_of(Table::HoldingRegister), 1);
    assert_eq!(plan.requests_per_scan(), 4);

    let summary: Vec<(FunctionCode, u16, u16)> = plan
        .reads()
        .iter()
        .chain(plan.writes())
        .map(|r| (r.function, r.address, r.quantity))
        .collect();
    let n_di = map
        .signals()
        .iter()
        .filter(|s| s.table == Table::DiscreteInput)
        .count() as u16;
    let ir_end = map
        .signals()
        .iter()
        .filter(|s| s.table == Table::InputRegister)
        .map(|s| s.span().end)
        .max()
        .expect("input registers") as u16;
    assert_eq!(
        summary,
        vec![
            (FunctionCode::ReadDiscreteInputs, 0, n_di),
            (FunctionCode::ReadInputRegisters, 0, ir_end),
            (FunctionCode::WriteMultipleCoils, 0, 3),
            // setpoint + heartbeat in one FC 16; step apart.
            (FunctionCode::WriteMultipleRegisters, 0, 2),
        ]
    );
    let od = plan.on_demand_request(step).expect("step on demand");
    assert_eq!(
        (od.function, od.address, od.quantity),
        (FunctionCode::WriteMultipleRegisters, 2, 1)
    );
}

#[test]
fn default_map_without_on_demand_writes_all_holding_registers_at_once() {
    let map = load();
    let plan = Plan::new(&map, &[]).expect("plan");
    let w: Vec<(u16, u16)> = plan
        .writes()
        .iter()
        .filter(|r| r.table == Table::HoldingRegister)
        .map(|r| (r.address, r.quantity))
        .collect();
    assert_eq!(w, vec![(0, 3)]);
}

#[test]
fn default_map_satisfies_a_typical_requirement_list() {
    let req = [
        Required::bit_in("buffer_2_full"),
        Required::bit_in("mini_hopper_1_overflow"),
        Required::number_in("mini_hopper_1_level"),
        Required::bit_out("vacuum_pump_1_on"),
        Required::number_out("belt_conveyor_speed_setpoint"),
        Required::number_out("heartbeat"),
    ];
    if let Err(e) = IoMap::load(default_map_path(), &req) {
        panic!("{e}");
    }
}

#[test]
fn default_maps_plant_is_the_lab_plant() {
    // The shipped `[plant]` writes out every default: the figures stay bit-identical.
    assert_eq!(*load().plant(), runtime::io_map::PlantConstants::default());
}
