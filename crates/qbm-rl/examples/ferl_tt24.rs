//! Trains one FERL agent on TT24-T4 with the paper code's simulated annealer and prints its
//! optimality: `cargo run --release -p qbm-rl --example ferl_tt24 -- STEPS [replay]`.
//! The environment variables `LR` (initial learning rate), `SCALE` (initial weight scale) and
//! `ONLINE` (read action choices and current Q from the online QBM) vary the settings.

use beamline_envs::Tt24;
use qbm_rl::{FerlAgent, FerlConfig, Trainer, agent_rng};
use sqa::{AnnealParameters, Annealer};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: usize = args.first().map_or(Ok(100), |s| s.parse())?;
    let replay = args.get(1).is_none_or(|s| s == "replay");
    let sampler = Annealer::new(AnnealParameters::paper_ferl_simulated_annealing())?;
    let lr: f64 = std::env::var("LR")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(FerlConfig::default().lr_start);
    let scale: f64 = std::env::var("SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(FerlConfig::default().weight_scale);
    let q_from_target = std::env::var("ONLINE").is_err();
    let config = FerlConfig {
        replay,
        lr_start: lr,
        weight_scale: scale,
        q_from_target,
        ..FerlConfig::default()
    }
    .with_paper_beta();
    let start = std::time::Instant::now();
    for run in 0..3 {
        let mut rng = agent_rng(2022, run);
        let mut env = Tt24::paper()?;
        let mut agent = FerlAgent::new(config.clone(), 1, 2, &mut rng)?;
        let mut trainer = Trainer::new(&mut env, steps).with_sampler(&sampler);
        let log = trainer.train(&mut agent, &mut rng, &mut ())?;
        let mut policy = trainer.policy(&mut agent, &mut rng);
        let optimality = Tt24::paper()?.optimality(200, |s| policy.discrete(s).unwrap_or(0));
        println!(
            "run {run}: {} steps, {} episodes, {} anneals, optimality {:.3}",
            log.steps, log.episodes, log.anneals, optimality
        );
    }
    println!("{:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
