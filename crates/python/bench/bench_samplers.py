"""The samplers from Python against the samplers people use there, through dimod, one thread.

Every sampler gets the same dimod BQM and is timed over its whole `sample` call (model
conversion, anneal, sample set), best of `--repeats` runs, the samplers interleaved run by run so
that a slow minute of a shared machine slows them all. Peers: openjij's `SQASampler` for
simulated quantum annealing and dwave-samplers' `SimulatedAnnealingSampler` for simulated
annealing, with the same reads, sweeps and temperatures. Prints a Markdown table.

Run by `cargo xtask-release bench-python` (which makes the environment); by hand:
``python bench_samplers.py [--repeats N] [--quick]``.
"""

import argparse
import os
import platform
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import dimod  # noqa: E402
import numpy as np  # noqa: E402

import qbm_rl  # noqa: E402


def chimera_bqm(m, seed):
    """Random +-1 couplings and fields in [-1, 1] on a Chimera C_m (D-Wave's numbering)."""
    graph = qbm_rl.StructuredSaSampler("chimera", m)
    rng = np.random.default_rng(seed)
    h = {v: float(rng.uniform(-1, 1)) for v in graph.nodelist}
    J = {e: float(rng.choice([-1.0, 1.0])) for e in graph.edgelist}
    return dimod.BinaryQuadraticModel.from_ising(h, J)


def cell_bqm(rows, cols, seed):
    """A clamped-QBM-sized problem: the hidden units of rows x cols Chimera cells, as the
    critics' Ising problems are (random fields from the clamped inputs, random couplings)."""
    graph = qbm_rl.StructuredSaSampler("chimera", max(rows, cols))
    keep = {v for v in graph.nodelist if (v // 8) // max(rows, cols) < rows and (v // 8) % max(rows, cols) < cols}
    rng = np.random.default_rng(seed)
    h = {v: float(rng.normal(0, 0.5)) for v in sorted(keep)}
    J = {(a, b): float(rng.normal(0, 0.5)) for a, b in graph.edgelist if a in keep and b in keep}
    return dimod.BinaryQuadraticModel.from_ising(h, J)


def peers():
    out = {}
    try:
        import openjij

        out["openjij-sqa"] = openjij.SQASampler()
    except ImportError as e:
        print(f"openjij missing ({e}); its rows are left out", file=sys.stderr)
    try:
        from dwave.samplers import SimulatedAnnealingSampler

        out["dwave-sa"] = SimulatedAnnealingSampler()
    except ImportError as e:
        print(f"dwave-samplers missing ({e}); its rows are left out", file=sys.stderr)
    return out


def cases(quick):
    critic = cell_bqm(4, 4, 1)  # 128 spins: the paper's critic (16 cells)
    ferl = cell_bqm(1, 2, 2)  # 16 spins: the paper's FERL QBM
    large = chimera_bqm(4 if quick else 16, 3)
    sqa = qbm_rl.SqaSampler(num_threads=1)
    sa = qbm_rl.SaSampler(num_threads=1)
    beta_range = (0.1, 10.0)

    def sa_case(name, bqm, reads, sweeps):
        ours = dict(num_reads=reads, num_sweeps=sweeps, beta_range=beta_range, beta_schedule_type="geometric", seed=1)
        return name, bqm, [
            ("qbm_rl SaSampler", lambda: sa.sample(bqm, **ours)),
            ("dwave-sa", lambda p: p.sample(bqm, num_reads=reads, num_sweeps=sweeps, beta_range=list(beta_range), beta_schedule_type="geometric", seed=1)),
        ]

    def sqa_case(name, bqm, reads, sweeps, replicas, sweep):
        ours = dict(num_reads=reads, num_sweeps=sweeps, num_replicas=replicas, beta=2.0, gamma_range=(3.0, 0.01), sweep=sweep, seed=1)
        return name, bqm, [
            (f"qbm_rl SqaSampler ({sweep})", lambda: sqa.sample(bqm, **ours)),
            ("openjij-sqa", lambda p: p.sample(bqm, beta=2.0, gamma=3.0, trotter=replicas, num_reads=reads, num_sweeps=sweeps, seed=1)),
        ]

    n_large = len(large.variables)
    return [
        sa_case("FERL anneal: SA, 16 spins, 16 reads x 180 sweeps", ferl, 16, 180),
        sqa_case("critic: SQA, 128 spins x 5 slices, 1 read x 100 sweeps", critic, 1, 100, 5, "colour-classes"),
        sqa_case("critic: SQA, 128 spins x 5 slices, 1 read x 100 sweeps", critic, 1, 100, 5, "sequential"),
        sqa_case("critic, QPU-like: SQA, 128 spins x 5 slices, 10 reads x 100 sweeps", critic, 10, 100, 5, "sequential"),
        sa_case(f"Chimera: SA, {n_large} spins, 100 reads x 100 sweeps", large, 100, 100),
        sqa_case(f"Chimera: SQA, {n_large} spins x 4 slices, 10 reads x 100 sweeps", large, 10, 100, 4, "sequential"),
    ]


def best_of(repeats, calls):
    """Each call's best time, and the sample set of our sampler's best run (its time in the
    annealer tells the Python layer's share)."""
    best = [float("inf")] * len(calls)
    ours = None
    for _ in range(repeats):
        for i, call in enumerate(calls):
            start = time.perf_counter()
            result = call()
            seconds = time.perf_counter() - start
            if seconds < best[i]:
                best[i] = seconds
                if i == 0:
                    ours = result
    return best, ours


def show(seconds):
    return f"{seconds * 1e3:.2f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.0f} us"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="a small Chimera and 3 repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else args.repeats
    available = peers()
    print(f"# bench-python: {platform.processor() or platform.machine()}, qbm_rl kernel {qbm_rl.samplers._native.BEST_KERNEL}, best of {repeats}, one thread\n")
    print("| workload | ours | time | in the annealer | peer | peer time | speed-up (peer / ours) |")
    print("|---|---|---:|---:|---|---:|---:|")
    for name, _bqm, ((ours_name, ours), (peer_name, peer)) in cases(args.quick):
        sampler = available.get(peer_name)
        calls = [ours] + ([lambda: peer(sampler)] if sampler else [])
        times, sampleset = best_of(repeats, calls)
        inside = show(sampleset.info["timing"]["anneal_us"] * 1e-6)
        if sampler:
            print(f"| {name} | {ours_name} | {show(times[0])} | {inside} | {peer_name} | {show(times[1])} | {times[1] / times[0]:.1f}x |", flush=True)
        else:
            print(f"| {name} | {ours_name} | {show(times[0])} | {inside} | - | - | - |", flush=True)


if __name__ == "__main__":
    main()
