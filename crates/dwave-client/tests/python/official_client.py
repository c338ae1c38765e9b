"""The official D-Wave client (dwave-cloud-client) against the local SAPI server.

Run by .ci/run (with numpy, which the client needs for estimate_qpu_access_time):
`python official_client.py ENDPOINT TOKEN`. Lists the solvers, samples an
Ising problem in raw and histogram mode and checks the answers against brute force, sends a
batch of five, checks the answers' timing against the client's estimate_qpu_access_time, drives
the client through four faults armed at run time (/control/faults), sends twenty full
Pegasus-16 problems in one POST of about 10 MB, checks the Zephyr solver's graph against
dwave-networkx's zephyr_graph and samples on it, and expects the official exceptions for an unknown solver and a wrong token.
Exits non-zero on any failure.
"""

import itertools
import json
import random
import sys
import time
import urllib.request

import dwave_networkx as dnx
from dwave.cloud import Client
from dwave.cloud.api import Problems, models
from dwave.cloud.coders import encode_problem_as_qp
from dwave.cloud.exceptions import SolverAuthenticationError, SolverNotFoundError

endpoint, token = sys.argv[1], sys.argv[2]

# A frustrated problem on the first Chimera cell: fields and mixed couplers, ground state by
# brute force over its 8 spins.
h = {q: (0.1 * q - 0.35) for q in range(8)}
J = {(a, b): (0.8 if (a + b) % 3 == 0 else -0.6) for a in range(4) for b in range(4, 8)}


def energy(sample):
    return sum(h[q] * sample[q] for q in h) + sum(v * sample[a] * sample[b] for (a, b), v in J.items())


ground = min(energy(dict(zip(range(8), s))) for s in itertools.product((-1, 1), repeat=8))

def control(method, path, body=None):
    """The local server's control endpoint (faults, request log), with the token."""
    base = endpoint.split("/sapi/v2/")[0]
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(base + path, data=data, method=method,
                                     headers={"X-Auth-Token": token, "Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=10) as answer:
        return json.loads(answer.read())


def faults_checked(client, solver):
    """The official client through faults armed at run time."""
    start = len(control("GET", "/control/requests"))
    # 1. Two 503s with Retry-After on the solver list: urllib3 waits and retries; the third works.
    control("POST", "/control/faults", {"route": "solvers", "count": 2,
                                        "fault": {"kind": "server-error", "status": 503, "retry_after_s": 1}})
    assert client.get_solvers(refresh=True), "no solvers after the retries"
    statuses = [r["status"] for r in control("GET", "/control/requests")[start:]
                if r["path"].startswith("/sapi/v2/solvers/remote/")]
    assert statuses[:3] == [503, 503, 200], statuses
    print("fault 1, 503 + Retry-After twice on solvers: retried, then answered")
    # 2. A problem that fails on the QPU: the official client raises its failure.
    control("POST", "/control/faults", {"route": "submit", "count": 1,
                                        "fault": {"kind": "fail-problem", "message": "injected QPU failure"}})
    try:
        solver.sample_ising(h, J, num_reads=5).result()
        raise AssertionError("a failed problem gave a result")
    except AssertionError:
        raise
    except Exception as e:
        assert "injected QPU failure" in str(e), repr(e)
        print(f"fault 2, a failing problem: {type(e).__name__}")
    # 3. A 429 with Retry-After on a status poll: retried.
    control("POST", "/control/faults", {"route": "poll", "count": 1,
                                        "fault": {"kind": "rate-limited", "retry_after_s": 1}})
    assert len(solver.sample_ising(h, J, num_reads=5, answer_mode="raw").samples) == 5
    print("fault 3, 429 + Retry-After on a poll: retried, then answered")
    # 4. A problem that never completes, cancelled by the client: CANCELLED on the server.
    control("POST", "/control/faults", {"route": "submit", "count": 1, "fault": {"kind": "never-complete"}})
    future = solver.sample_ising(h, J, num_reads=5, label="ci-stuck")
    for _ in range(100):
        if future.id is not None:
            break
        time.sleep(0.05)
    future.cancel()
    status = None
    for _ in range(100):
        status = control("GET", f"/sapi/v2/problems/?id={future.id}")[0]["status"]
        if status == "CANCELLED":
            break
        time.sleep(0.05)
    assert status == "CANCELLED", status
    print("fault 4, a problem that never completes: cancelled")
    assert control("GET", "/control/faults") == [], "faults left armed"


def large_batch_checked(client):
    """Twenty full random Pegasus-16 problems in one POST, through the official client's own
    multi-problem submit (dwave.cloud.api.Problems.submit_problems, the request its submission
    thread sends when problems pile up): about 10 MB, beyond the 2 MiB a default web server
    takes; all accepted and answered."""
    big = client.get_solver(name="sim_pegasus_16")
    rng = random.Random(7)
    identity = models.SolverIdentity.model_validate(big.data["identity"])
    jobs = []
    for _ in range(20):
        h_big = {q: rng.uniform(-1, 1) for q in big.nodes}
        J_big = {(a, b): rng.uniform(-1, 1) for a, b in big.edges if a < b}
        data = models.ProblemData.model_validate(encode_problem_as_qp(big, h_big, J_big))
        jobs.append(models.ProblemJob(data=data, params={"num_reads": 1}, solver=identity,
                                      type="ising", label="ci-large-batch"))
    start = len(control("GET", "/control/requests"))
    statuses = Problems.from_config(endpoint=endpoint, token=token).submit_problems(jobs)
    ids = [s.id for s in statuses]
    assert len(ids) == 20 and all(ids), statuses
    posts = [r for r in control("GET", "/control/requests")[start:] if r["method"] == "POST"]
    assert len(posts) == 1 and posts[0]["status"] == 200, posts
    size = posts[0]["bytes"] or 0
    assert size > 2 << 20, f"the batch was {size} bytes: {posts}"
    for problem_id in ids:
        for _ in range(600):
            status = control("GET", f"/sapi/v2/problems/?id={problem_id}")[0]["status"]
            if status == "COMPLETED":
                break
            time.sleep(0.05)
        assert status == "COMPLETED", (problem_id, status)
    print(f"20 full Pegasus-16 problems ({len(big.nodes)} qubits) in one POST of "
          f"{size / 2**20:.1f} MiB: accepted and answered")


def zephyr_checked(client):
    """The served Zephyr solver is dwave-networkx's zephyr_graph(4), qubit for qubit and
    coupler for coupler, and answers a frustrated problem on one of its tiles exactly."""
    solver = client.get_solver(name="sim_zephyr_4")
    assert solver.properties["topology"] == {"type": "zephyr", "shape": [4, 4]}, \
        solver.properties["topology"]
    reference = dnx.zephyr_graph(4, 4)
    assert set(solver.nodes) == set(reference.nodes), "zephyr qubits differ"
    served = {tuple(sorted(e)) for e in solver.edges}
    theirs = {tuple(sorted(e)) for e in reference.edges}
    assert served == theirs, (len(served - theirs), len(theirs - served))
    # Qubits 0..3 (vertical, w = 0) and the horizontal qubits they cross: a K(4, 4) of couplers.
    rows = [0, 1, 2, 3]
    coords = dnx.zephyr_coordinates(4, 4)
    cols = sorted({b for a in rows for b in reference.neighbors(a)
                   if coords.linear_to_zephyr(b)[0] == 1})[:4]
    zh = {q: 0.1 * (i - 3) for i, q in enumerate(rows + cols)}
    zJ = {(a, b): (0.7 if (a + b) % 3 else -0.9) for a in rows for b in cols if reference.has_edge(a, b)}
    assert len(zJ) >= 4, zJ
    qubits = rows + cols
    def zenergy(s):
        return sum(zh[q] * s[q] for q in qubits) + sum(v * s[a] * s[b] for (a, b), v in zJ.items())
    zground = min(zenergy(dict(zip(qubits, spins)))
                  for spins in itertools.product((-1, 1), repeat=len(qubits)))
    future = solver.sample_ising(zh, zJ, num_reads=40, answer_mode="raw")
    assert abs(min(future.energies) - zground) < 1e-9, (min(future.energies), zground)
    print(f"zephyr(4, 4): {len(served)} couplers as dwave-networkx's; ground {zground:.4f} found")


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

    faults_checked(client, solver)
    large_batch_checked(client)
    zephyr_checked(client)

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
