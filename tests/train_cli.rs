//! `ecoscan train` as a process: same seeds ⇒ identical summary.json and episodes.csv; the
//! summary carries every field README's Results report; the pictures are real PNG and SVG
//! files.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ecoscan-train-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn train(out: &Path, extra: &[&str]) {
    assert!(common::train(out, extra).success());
}

#[test]
fn same_seeds_give_identical_summary_and_csv() {
    let (a, b) = (temp_dir("det-a"), temp_dir("det-b"));
    train(&a, &["--no-plots"]);
    train(&b, &["--no-plots", "--threads", "1"]);
    for f in ["summary.json", "episodes.csv"] {
        let x = std::fs::read(a.join(f)).expect("written");
        let y = std::fs::read(b.join(f)).expect("written");
        assert_eq!(x, y, "{f} differs");
    }
    let csv = std::fs::read_to_string(a.join("episodes.csv")).expect("csv");
    // Header + 3 controllers × 2 seeds × 20 episodes.
    assert_eq!(csv.lines().count(), 1 + 3 * 2 * 20);
    assert!(
        csv.lines().next().is_some_and(|h| h.ends_with(
            "vacuum_pump_2_mean_on_s,energy_belt_conveyor_kj,energy_vibration_conveyor_kj,energy_vacuum_pump_1_kj,energy_vacuum_pump_2_kj,energy_rotary_feeder_kj,volumes_from,measured_volume_l,measured_spill_l,measured_shortfall_l,overflow_events"
        )),
        "header"
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn summary_has_every_reported_field_and_pictures_are_written() {
    let out = temp_dir("fields");
    train(&out, &["--scenario", "drift", "--drift-episodes", "10"]);
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    for key in [
        "episodes",
        "seeds",
        "energy_limit_kj_per_episode",
        "energy_reduction_vs_paper_baseline_pct",
        "energy_reduction_vs_rule_pct",
        "volume_ratio_vs_paper_baseline",
        "settled_episode",
        "energy_vs_limit",
        "possible_reduction_vs_paper_baseline_pct",
        "drift",
    ] {
        assert!(v.get(key).is_some(), "summary.json lacks {key}");
    }
    for c in ["paper_baseline", "rule", "learned"] {
        for f in [
            "energy_kj_per_episode",
            "volume_l_per_episode",
            "spill_l",
            "shortfall_l",
        ] {
            for s in ["mean", "sd"] {
                assert!(v[c][f][s].is_number(), "{c}.{f}.{s}");
                assert!(v["drift"][c][f][s].is_number(), "drift.{c}.{f}.{s}");
            }
        }
    }
    assert_eq!(v["episodes"], 20);
    assert_eq!(v["drift"]["episodes"], 30);
    assert_eq!(v["drift"]["change_episode"], 20);
    for prefix in ["", "drift_"] {
        for fig in ["fig4_energy", "fig5_volume", "fig6_reward"] {
            let png = std::fs::read(out.join(format!("{prefix}{fig}.png"))).expect("png");
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{prefix}{fig}.png");
            let svg = std::fs::read_to_string(out.join(format!("{prefix}{fig}.svg"))).expect("svg");
            assert!(
                svg.contains("<svg") && svg.contains("learner"),
                "{prefix}{fig}.svg"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_bad_config_is_refused_naming_the_file_and_key() {
    let out = temp_dir("badcfg");
    let cfg = out.join("train.toml");
    std::fs::write(&cfg, "[learner]\nreward_scale = \"lots\"\n").expect("write");
    let o = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "train",
            "--episodes",
            "1",
            "--seeds",
            "1",
            "--quiet",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("train.toml") && err.contains("reward_scale"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_family_run_writes_a_row_per_plant_and_each_plant_reruns_alone() {
    let out = temp_dir("family");
    train(&out, &["--no-plots", "--family", "2"]);
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let plants = v["plants"].as_array().expect("a table of plants");
    assert_eq!(plants.len(), 2);
    assert_eq!(v["mean"]["plants"], 2);
    for (id, row) in plants.iter().enumerate() {
        assert_eq!(row["plant"], id);
        for c in ["learner", "rule", "paper_baseline"] {
            let x = row[c]["vs_limit"]["mean"].as_f64().expect("a figure");
            // Nothing measures below its plant's limit (tests/limit_fixed_programs.rs).
            assert!(x >= 1.0 - 1e-4, "plant {id} {c}: {x}");
        }
        assert!(row["learner_vs_better_fixed"].is_number());
        assert!(row["keys"]["pump_model"].is_string());
    }
    // Plant 1 alone, from its printed scenario file: the same figures.
    let file = out.join(plants[1]["scenario_file"].as_str().expect("file"));
    let alone = temp_dir("family-alone");
    train(
        &alone,
        &["--no-plots", "--scenario", file.to_str().expect("utf-8")],
    );
    let a: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(alone.join("summary.json")).expect("summary"),
    )
    .expect("valid JSON");
    for (c, key) in [
        ("learner", "learned"),
        ("rule", "rule"),
        ("paper_baseline", "paper_baseline"),
    ] {
        assert_eq!(
            plants[1][c]["vs_limit"], a[key]["energy_vs_limit"],
            "{c}: the family's row and the plant alone"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&alone);
}
