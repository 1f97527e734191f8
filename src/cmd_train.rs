//! `ecoscan train`: learn on the co-simulated plant and compare with the baselines.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use ecoscan::train::{
    ENERGY_BASIS, Summary, TrainConfig, TrainOptions, TrainScenario, load_map, train_scenario,
};

use crate::cli_support::write_json;

/// Arguments of `ecoscan train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Episodes per seed (15 s of plant time each).
    #[arg(long, default_value_t = 450)]
    episodes: u32,
    /// Seeds 0..N (the learner's and the plant's noise seed).
    #[arg(long, default_value_t = 10)]
    seeds: u32,
    /// Output directory (created): episodes.csv, summary.json, fig4–6 PNG and SVG.
    #[arg(long, default_value = "train-out")]
    out: PathBuf,
    /// Train config (TOML: [scan] cycle_s, device_step_s, decision_period_s, episode_s;
    /// [learner] state, reward, reward_scale, hyper, ranges).
    #[arg(long)]
    config: Option<PathBuf>,
    /// `nominal`, `drift` (also runs nominal; the drift part goes under "drift") or a
    /// scenario file (TOML).
    #[arg(long, default_value = "nominal")]
    scenario: String,
    /// Train on plants 0..N of the family of random plants instead (`--scenario` is then
    /// not used): a table per plant in summary.json, each plant's scenario file in OUT/family/.
    #[arg(long, conflicts_with_all = ["scenario", "resume"])]
    family: Option<u32>,
    /// Drift scenario: episodes after the change (the change comes after --episodes).
    #[arg(long, default_value_t = 150)]
    drift_episodes: u32,
    /// The I/O map.
    #[arg(long, default_value = "io_map.toml")]
    map: PathBuf,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Save each learner's weights every N episodes (and at the end) into OUT/retain/.
    #[arg(long, default_value_t = 50)]
    retain_every: u32,
    /// Resume each seed's learner from OUT/retain/ when its file is there.
    #[arg(long)]
    resume: bool,
    /// Skip the pictures.
    #[arg(long)]
    no_plots: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Run `ecoscan train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let config = match &args.config {
        Some(p) => TrainConfig::load(p)?,
        None => TrainConfig::default(),
    };
    let map = load_map(&args.map)?;
    crate::cli_support::single_device(&map, "train")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let retain_dir = args.out.join("retain");
    std::fs::create_dir_all(&retain_dir)
        .with_context(|| format!("cannot create {}", retain_dir.display()))?;
    let base = TrainOptions {
        episodes: args.episodes,
        seeds: args.seeds,
        config,
        scenario: TrainScenario::nominal(),
        threads: args.threads,
        retain_dir: Some(retain_dir.clone()),
        retain_every: args.retain_every,
        resume: args.resume,
        progress: !args.quiet,
        kill_after: None,
    };
    if let Some(plants) = args.family {
        let summary = ecoscan::train::family::run_family(&map, &base, plants, &args.out)?;
        write_json(&args.out.join("summary.json"), &summary)?;
        print_family(&summary);
        eprintln!();
        eprintln!(
            "ecoscan train --family {plants}: {} episodes x {} seeds x 3 controllers per plant in {:.2} s wall; results in {}",
            args.episodes,
            args.seeds,
            started.elapsed().as_secs_f64(),
            args.out.display()
        );
        return Ok(());
    }
    let (main_opts, drift_opts) = match args.scenario.as_str() {
        "nominal" => (base, None),
        "drift" => {
            let drift = TrainOptions {
                episodes: args.episodes + args.drift_episodes,
                scenario: TrainScenario::drift(args.episodes, config.scan.episode_s),
                retain_dir: Some(args.out.join("retain-drift")),
                ..base.clone()
            };
            if let Some(d) = &drift.retain_dir {
                std::fs::create_dir_all(d)
                    .with_context(|| format!("cannot create {}", d.display()))?;
            }
            (base, Some(drift))
        }
        file => (
            TrainOptions {
                scenario: TrainScenario::file(std::path::Path::new(file))?,
                ..base
            },
            None,
        ),
    };
    let main = train_scenario(&map, &main_opts, &args.out, "", !args.no_plots)?;
    let drift = match &drift_opts {
        Some(o) => Some(train_scenario(
            &map,
            o,
            &args.out,
            "drift_",
            !args.no_plots,
        )?),
        None => None,
    };
    let summary = Summary {
        episodes: args.episodes,
        seeds: args.seeds,
        cycle_s: config.scan.cycle_s,
        device_step_s: config.scan.device_step_s,
        decision_period_s: config.scan.decision_period_s,
        episode_s: config.scan.episode_s,
        energy_basis: ENERGY_BASIS,
        main,
        drift,
    };
    write_json(&args.out.join("summary.json"), &summary)?;
    print_summary(&summary);
    eprintln!();
    eprintln!(
        "ecoscan train: {} episodes x {} seeds x 3 controllers{} in {:.2} s wall; results in {}",
        args.episodes,
        args.seeds,
        if summary.drift.is_some() {
            " (+ drift)"
        } else {
            ""
        },
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

fn print_family(s: &ecoscan::train::family::FamilySummary) {
    println!(
        "plant  pumps      air   demand L/s          limit J/L   learner  rule     paper-baseline  learner/better  learner spill/short L"
    );
    for r in &s.plants {
        let demand: Vec<String> = r
            .keys
            .demand_l_per_s
            .iter()
            .map(|q| format!("{q:.3}"))
            .collect();
        println!(
            "{:>5}  {:<9}  {:<5} {:<19} {:>9.1}   {:.4}   {:.4}   {:.4}          {:.4}          {:.3}/{:.3}",
            r.plant,
            r.keys.pump_model,
            r.keys.count_air,
            demand.join(">"),
            r.energy_limit_j_per_l,
            r.learner.vs_limit.mean,
            r.rule.vs_limit.mean,
            r.paper_baseline.vs_limit.mean,
            r.learner_vs_better_fixed,
            r.learner.spill_l,
            r.learner.shortfall_l
        );
    }
    let m = &s.mean;
    println!(
        "mean over {} plants: learner {:.4}, rule {:.4}, paper-baseline {:.4} x limit; learner / better fixed {:.4}; worst plant {} (x limit), {} (vs better fixed); {} of {} plants meet <= 1.03 x limit and <= 1.01 x the better fixed program",
        m.plants,
        m.learner_vs_limit,
        m.rule_vs_limit,
        m.paper_baseline_vs_limit,
        m.learner_vs_better_fixed,
        m.worst_plant_vs_limit,
        m.worst_plant_vs_better_fixed,
        m.plants_meeting_targets,
        m.plants
    );
}

fn print_summary(s: &Summary) {
    let one = |label: &str, m: &ecoscan::train::ScenarioSummary, drifted: bool| {
        println!(
            "{label}: limit {:.1} J/L (attainable in the priming ranges {:.1}); J/L (x limit): paper-baseline {:.1} ({:.3}), rule {:.1} ({:.3}), learner {:.1} ({:.3}) over episodes {}..{}",
            m.energy_limit_j_per_l,
            m.attainable_limit_j_per_l,
            m.paper_baseline.energy_j_per_l.mean,
            m.paper_baseline_vs_limit,
            m.rule.energy_j_per_l.mean,
            m.rule_vs_limit,
            m.learned.energy_j_per_l.mean,
            m.energy_vs_limit,
            m.window_first_episode,
            m.episodes
        );
        let settled = match m.settled_episode {
            Some(e) => format!("settled at episode {e}"),
            None => "not settled".to_owned(),
        };
        let resettled = match (
            m.resettled_episodes_after_change,
            m.resettled_to_attainable_episodes_after_change,
        ) {
            (Some(n), Some(a)) => {
                format!("; re-settled {n} episodes after the change ({a} to the attainable limit)")
            }
            (Some(n), None) => {
                format!("; re-settled {n} episodes after the change (not to the attainable limit)")
            }
            (None, _) if drifted => "; not re-settled after the change".to_owned(),
            (None, _) => String::new(),
        };
        println!(
            "  saving vs paper-baseline {:.2} % of a possible {:.2} %; vs rule {:.2} %; learner spill {:.3} L, shortfall {:.3} L (mean per seed, as the device reported; measured {:.3} L, {:.3} L, {:.1} overflow events); {settled}{resettled}",
            m.energy_reduction_vs_paper_baseline_pct,
            m.possible_reduction_vs_paper_baseline_pct,
            m.energy_reduction_vs_rule_pct,
            m.learned.spill_l.mean,
            m.learned.shortfall_l.mean,
            m.learned.measured_spill_l.mean,
            m.learned.measured_shortfall_l.mean,
            m.learned.overflow_events.mean,
        );
    };
    one("nominal", &s.main, false);
    if let Some(d) = &s.drift {
        one("drift", d, true);
    }
}
