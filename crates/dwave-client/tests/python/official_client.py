"""The official D-Wave client (dwave-cloud-client) against the local SAPI server.

Run by .ci/run (with numpy, which the client needs for estimate_qpu_access_time):
`python official_client.py ENDPOINT TOKEN`. Lists the solvers, samples an
Ising problem in raw and histogram mode and checks the answers against brute force, sends a
batch of five, checks the answers' timing against the client's estimate_qpu_access_time, and
expects the official exceptions for an unknown solver and a wrong token.
Exits non-zero on any failure.
"""

import itertools
import sys

from dwave.cloud import Client
from dwave.cloud.exceptions import SolverAuthenticationError, SolverNotFoundError

endpoint, token = sys.argv[1], sys.argv[2]

# A frustrated problem on the first Chimera cell: fields and mixed couplers, ground state by
# brute force over its 8 spins.
h = {q: (0.1 * q - 0.35) for q in range(8)}
J = {(a, b): (0.8 if (a + b) % 3 == 0 else -0.6) for a in range(4) for b in range(4, 8)}


def energy(sample):
    return sum(h[q] * sample[q] for q in h) + sum(v * sample[a] * sample[b] for (a, b), v in J.items())


ground = min(energy(dict(zip(range(8), s))) for s in itertools.product((-1, 1), repeat=8))

with Client(endpoint=endpoint, token=token, cache_enabled=False) as client:
    names = sorted(s.name for s in client.get_solvers())
    print("solvers:", names)
    assert "sim_chimera_4" in names and "sim_pegasus_4" in names, names
    solver = client.get_solver(name="sim_chimera_4")
    print("solver:", solver.name, "qubits:", len(solver.nodes), "couplers:", len(solver.edges) // 2)
    # `edges` lists each coupler in both orientations.
    assert len(solver.nodes) == 128 and len(solver.edges) == 2 * 352

    for mode in ("raw", "histogram"):
        future = solver.sample_ising(h, J, num_reads=40, answer_mode=mode, label=f"ci-{mode}")
        samples, energies, counts = future.samples, future.energies, future.num_occurrences
        variables = list(future.variables)
        assert sorted(variables) == list(range(8)), variables
        assert sum(counts) == 40, counts
        if mode == "raw":
            assert len(samples) == 40 and all(c == 1 for c in counts)
        else:
            assert list(energies) == sorted(energies), energies
            assert len(set(map(tuple, ([s[q] for q in variables] for s in samples)))) == len(samples)
        for sample, e in zip(samples, energies):
            spins = {q: sample[q] for q in variables}
            assert abs(energy(spins) - e) < 1e-9, (energy(spins), e)
        assert abs(min(energies) - ground) < 1e-9, (min(energies), ground)
        print(f"{mode}: {len(samples)} rows, lowest energy {min(energies):.4f} (exact ground {ground:.4f})")

    # The published timing model: the client's own estimate is what the answer reports.
    future = solver.sample_ising(h, J, num_reads=25, annealing_time=40, answer_mode="raw")
    reported = future.timing["qpu_access_time"]
    estimated = solver.estimate_qpu_access_time(
        num_qubits=len(future.variables), num_reads=25, annealing_time=40)
    assert abs(reported - estimated) <= 1e-9 * estimated, (reported, estimated)
    print(f"timing: qpu_access_time {reported:.1f} us, as estimate_qpu_access_time says")

    # Five concurrent problems go out as one batch and all come back.
    futures = [solver.sample_ising(h, J, num_reads=5, answer_mode="raw") for _ in range(5)]
    assert all(len(f.samples) == 5 for f in futures)
    print("batch of 5: ok")

    try:
        client.get_solver(name="no_such_solver")
        raise AssertionError("an unknown solver was found")
    except SolverNotFoundError:
        print("unknown solver: SolverNotFoundError")

try:
    with Client(endpoint=endpoint, token="not-the-token", cache_enabled=False) as stranger:
        stranger.get_solvers()
    raise AssertionError("a wrong token was accepted")
except SolverAuthenticationError:
    print("wrong token: SolverAuthenticationError")

print("official client check: ok")
