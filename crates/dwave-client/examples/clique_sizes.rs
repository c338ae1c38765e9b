//! Clique embeddings of K_n in the Advantage, 2000Q and Advantage2 graphs: chain lengths and
//! time (`cargo run --release -p dwave-client --example clique_sizes`).

use dwave_client::embedding::CliqueEmbedder;
use ising_model::topology::{Chimera, Pegasus, Zephyr};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for graph in [
        Pegasus::new(16)?.graph(),
        Chimera::new(16, 16, 4)?.graph(),
        Zephyr::new(12, 4)?.graph(),
    ] {
        let started = std::time::Instant::now();
        let cliques = CliqueEmbedder::new(&graph)?;
        println!(
            "{}: lines built in {:?}",
            graph.topology(),
            started.elapsed()
        );
        for n in [8, 12, 16, 24, 32, 40, 48, 64, 72, 100, 120, 150, 177, 180] {
            let started = std::time::Instant::now();
            match cliques.chains(n) {
                Ok(chains) => {
                    let longest = chains.iter().map(Vec::len).max().unwrap_or(0);
                    let qubits: usize = chains.iter().map(Vec::len).sum();
                    println!(
                        "  K{n}: max chain {longest}, mean {:.2}, {:?}",
                        qubits as f64 / n as f64,
                        started.elapsed()
                    );
                }
                Err(e) => println!("  K{n}: {e} ({:?})", started.elapsed()),
            }
        }
    }
    Ok(())
}
