# Times openjij's SQASampler (sparse model) and dwave-samplers' SimulatedAnnealingSampler on the
# problems written by `cargo xtask bench-peers`; prints one JSON object per timing.
# Arguments: problems.json cases.json. Single-threaded: the caller sets OMP_NUM_THREADS=1.
import json, sys, time

problems = json.load(open(sys.argv[1]))
cases = json.load(open(sys.argv[2]))

import openjij as oj
from dwave.samplers import SimulatedAnnealingSampler


def best_of(repeats, call):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


for case in cases:
    p = problems[case["problem"]]
    h = {i: v for i, v in enumerate(p["h"])}
    J = {(a, b): v for a, b, v in p["couplings"]}
    reads, sweeps = case["reads"], case["sweeps"]
    if case["sampler"] == "openjij-sqa":
        # openjij takes its graph type from the model: build it sparse (CSR), its fast path.
        bqm = oj.BinaryQuadraticModel(h, J, "SPIN", sparse=True)
        sampler = oj.SQASampler()
        call = lambda: sampler.sample(bqm, beta=2.0, gamma=3.0, num_sweeps=sweeps,
                                      trotter=case["replicas"], num_reads=reads, seed=1)
    else:
        # All reads in one native call.
        sampler = SimulatedAnnealingSampler()
        call = lambda: sampler.sample_ising(h, J, num_reads=reads, num_sweeps=sweeps,
                                            beta_range=[0.1, 10.0],
                                            beta_schedule_type="geometric", seed=1)
    seconds = best_of(case["repeats"], call)
    print(json.dumps(dict(case, seconds=seconds)), flush=True)
