//! The training cycle over both paths: the learner (seed 3) on the in-process device and on
//! `ecoscan sim --clock lockstep` as a real child process over Modbus TCP on loopback, at the
//! training scan cycle (100 ms scans, 100 ms device steps). The episode records must be
//! identical — energy per actuator, volumes, reward — so what `ecoscan train` measures in
//! process is what the scan loop does over the wire.

mod common;

use common::{SimProcess, relaxed_map_path};
use ecoscan::train::sim::{Truth, run_episodes, run_on};
use ecoscan::train::{TrainConfig, load_map, scan_config};
use plant_sim::scenario::Scenario;
use runtime::control::learned::{Learned, LearnedConfig};
use runtime::transport::{ModbusTcp, TcpConfig};

const EPISODES: u32 = 3;
const SEED: u64 = 3;

#[test]
fn in_process_and_tcp_lockstep_give_identical_episodes() {
    let config = TrainConfig::default();
    let map_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    let cfg = scan_config(&config, &load_map(&map_path).expect("map"));

    let mut scenario = Scenario::nominal();
    scenario.params.step_s = config.scan.device_step_s;
    let learner = Learned::new(LearnedConfig::default(), SEED).expect("valid");
    let local = run_episodes(
        &load_map(&map_path).expect("map"),
        &scenario,
        learner,
        &cfg,
        EPISODES,
        |_, _| true,
    )
    .expect("in process");

    let dir = std::env::temp_dir().join(format!("ecoscan-tcp-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let scenario_file = dir.join("step.toml");
    std::fs::write(
        &scenario_file,
        format!("[params]\nstep_s = {}\n", config.scan.device_step_s),
    )
    .expect("write scenario");
    let sim = SimProcess::lockstep(&["--scenario", scenario_file.to_str().expect("utf-8 path")]);
    // The relaxed map over the wire: a timeout on a busy machine would be a comm loss that
    // makes the two paths differ for reasons that are not the scan's.
    let mut map = load_map(&relaxed_map_path()).expect("map");
    map.set_device_addr(sim.addr);
    let mut transport = ModbusTcp::new(TcpConfig::from_device(map.device())).expect("client");
    let learner = Learned::new(LearnedConfig::default(), SEED).expect("valid");
    let remote = run_on(
        &map,
        &mut transport,
        None::<Truth<ModbusTcp>>,
        learner,
        &cfg,
        EPISODES,
        |_, _| true,
    )
    .expect("over TCP");
    drop(sim);
    let _ = std::fs::remove_dir_all(&dir);

    assert_eq!(local.episodes.len(), EPISODES as usize);
    assert_eq!(remote.episodes.len(), EPISODES as usize);
    for (l, r) in local.episodes.iter().zip(&remote.episodes) {
        assert!(l.record.good && r.record.good);
        assert!(l.record.volume_l > 1.0, "{:?}", l.record);
        assert_eq!(l.record, r.record);
    }
    assert_eq!(local.interlock_trips, remote.interlock_trips);
}
