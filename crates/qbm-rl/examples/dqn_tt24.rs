//! Trains DQN agents on TT24-T4 and prints their optimality:
//! `cargo run --release -p qbm-rl --example dqn_tt24 -- STEPS`.

use beamline_envs::{Tt24, Tt24Config, Tt24Optics};
use qbm_rl::{DqnAgent, DqnConfig, Trainer, agent_rng};

fn main() -> anyhow::Result<()> {
    let steps: usize = std::env::args().nth(1).map_or(Ok(400), |s| s.parse())?;
    for run in 0..5 {
        let mut rng = agent_rng(7, run);
        let config = Tt24Config {
            max_steps: 13,
            ..Tt24Config::default()
        };
        let mut env = Tt24::new(Tt24Optics::paper()?, config)?;
        let mut agent = DqnAgent::new(DqnConfig::default(), 1, 2, &mut rng)?;
        Trainer::new(&mut env, steps).train(&mut agent, &mut rng, &mut ())?;
        let optimality = env.optimality(200, |s| agent.greedy_action(s));
        println!(
            "run {run}: optimality {optimality:.3} ({} parameters)",
            agent.num_params()
        );
    }
    Ok(())
}
