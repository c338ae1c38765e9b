"""A QBM agent annealing through D-Wave's own Python stack (dwave-system's DWaveSampler and
EmbeddingComposite, dwave-cloud-client underneath) against the workspace's local SAPI server:
the path a user takes to a QPU, offline. Needs the server binary (`QBM_RL_XTASK`, set by the Rust
test runner where the build has one) and dwave-system; skipped, saying so, otherwise."""

import os
import pathlib
import subprocess
import time

import pytest

import qbm_rl

XTASK = os.environ.get("QBM_RL_XTASK")
pytestmark = pytest.mark.skipif(not XTASK, reason="QBM_RL_XTASK (the xtask binary with sapi-serve) is not set")
system = pytest.importorskip("dwave.system", reason="dwave-system is not installed")

TOKEN = "PYTEST-TOKEN"


@pytest.fixture
def endpoint(tmp_path: pathlib.Path):
    endpoint_file = tmp_path / "endpoint"
    server = subprocess.Popen(
        [XTASK, "sapi-serve", "--chimera", "4", "--token", TOKEN, "--endpoint-file", str(endpoint_file)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        for _ in range(300):
            if endpoint_file.exists() and endpoint_file.read_text().strip():
                break
            if server.poll() is not None:
                pytest.fail(f"sapi-serve exited: {server.stderr.read().decode()}")
            time.sleep(0.1)
        else:
            pytest.fail("sapi-serve wrote no endpoint in 30 s")
        yield endpoint_file.read_text().strip()
    finally:
        server.kill()
        server.wait()


def test_ferl_trains_through_dwave_system_on_the_local_server(endpoint):
    qpu = system.DWaveSampler(endpoint=endpoint, token=TOKEN, solver="sim_chimera_4")
    assert qpu.properties["topology"]["type"] == "chimera"
    sampler = system.EmbeddingComposite(qpu)
    # A QPU reports no temperature: the free energy's point is the config's (the paper's
    # beta for FERL's SA), as for the studies' "dwave" sampler.
    agent = qbm_rl.FerlAgent(
        qbm_rl.Tt24Env(),
        seed=1,
        sampler=sampler,
        sample_kwargs={"num_reads": 16},
        free_energy_point="override",
        free_energy_beta=0.746,
        free_energy_gamma=0.0,
    ).learn(5)
    assert agent.num_timesteps == 5
    assert agent.predict([0.5])[0] in (0, 1)
