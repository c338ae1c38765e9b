"""The samplers against dimod's own test helpers and its exact solver."""

import threading
import time
import unittest

import dimod
import dimod.testing
import numpy as np
import pytest

import qbm_rl

# Small anneals keep the suite fast; dimod's helpers use the samplers' defaults.
FAST = {"num_reads": 8, "num_sweeps": 200}


def random_ising(n, seed, density=0.5):
    """Integer biases in -3..3: energies are exact in binary floating point, and ties between
    distinct ground states are common enough that the test compares energies, not states."""
    rng = np.random.default_rng(seed)
    h = {i: float(rng.integers(-3, 4)) for i in range(n)}
    J = {
        (i, j): float(rng.integers(-3, 4))
        for i in range(n)
        for j in range(i + 1, n)
        if rng.random() < density
    }
    return dimod.BinaryQuadraticModel.from_ising(h, J, offset=float(rng.integers(-5, 6)))


@dimod.testing.load_sampler_bqm_tests(qbm_rl.SqaSampler)
@dimod.testing.load_sampler_bqm_tests(qbm_rl.SaSampler)
class TestDimodHelpers(unittest.TestCase):
    """dimod's generated checks: every BQM class, SPIN and BINARY, offsets, the empty model;
    variables, vartype and every sample's energy."""


@pytest.mark.parametrize("sampler", [qbm_rl.SqaSampler(), qbm_rl.SaSampler()], ids=["sqa", "sa"])
def test_the_sampler_api(sampler):
    dimod.testing.assert_sampler_api(sampler)
    assert "seed" in sampler.parameters and "num_reads" in sampler.parameters


@pytest.mark.parametrize("make", [qbm_rl.SqaSampler, qbm_rl.SaSampler], ids=["sqa", "sa"])
@pytest.mark.parametrize("seed", range(6))
def test_ground_states_are_the_exact_solvers(make, seed):
    # 10 spins, 8 reads of 200 sweeps ending cold: on problems this small each read reaches a
    # ground state with probability well above 1/2 (checked over many seeds while writing
    # this), so all 8 missing it is below 1 in 256; the seeds are fixed, so the outcome is too.
    bqm = random_ising(10, seed)
    exact = dimod.ExactSolver().sample(bqm).first.energy
    sampleset = make().sample(bqm, seed=seed, **FAST)
    dimod.testing.assert_sampleset_energies(sampleset, bqm)
    assert sampleset.first.energy == pytest.approx(exact, abs=1e-9)


def test_binary_models_keep_their_labels_vartype_and_offset():
    Q = {("x", "x"): -1.0, ("y", "y"): -1.0, ("x", "y"): 2.0, (("t", 1), ("t", 1)): 0.5}
    bqm = dimod.BinaryQuadraticModel.from_qubo(Q, offset=3.0)
    sampleset = qbm_rl.SaSampler().sample(bqm, seed=1, **FAST)
    assert sampleset.vartype is dimod.BINARY
    assert set(sampleset.variables) == {"x", "y", ("t", 1)}
    assert set(np.unique(sampleset.record.sample)) <= {0, 1}
    dimod.testing.assert_sampleset_energies(sampleset, bqm)
    assert sampleset.first.energy == pytest.approx(2.0)


@pytest.mark.parametrize("make", [qbm_rl.SqaSampler, qbm_rl.SaSampler], ids=["sqa", "sa"])
def test_a_seed_gives_the_same_samples_on_every_call_and_thread_count(make):
    bqm = random_ising(12, 99)
    one = make().sample(bqm, seed=5, num_threads=1, **FAST)
    again = make().sample(bqm, seed=5, num_threads=2, **FAST)
    assert np.array_equal(one.record.sample, again.record.sample)
    assert np.array_equal(one.record.energy, again.record.energy)
    unseeded = make().sample(bqm, **FAST)
    replay = make().sample(bqm, seed=unseeded.info["seed"], **FAST)
    assert np.array_equal(unseeded.record.sample, replay.record.sample)


def test_the_info_reports_seed_schedule_and_final_point():
    bqm = random_ising(6, 3)
    info = qbm_rl.SqaSampler().sample(bqm, seed=11, beta=2.0, gamma_range=(3.0, 0.1), **FAST).info
    assert info["seed"] == 11
    assert info["schedule"] == {
        "type": "transverse-field",
        "beta": 2.0,
        "gamma": {"shape": "linear", "start": 3.0, "end": 0.1},
    }
    assert info["final_point"]["beta"] == 2.0
    assert info["final_point"]["gamma"] == pytest.approx(0.1)
    assert info["num_replicas"] == 8


def test_every_slice_as_a_sample():
    bqm = random_ising(6, 4)
    sampleset = qbm_rl.SqaSampler().sample(bqm, seed=2, num_replicas=5, return_slices=True, **FAST)
    assert len(sampleset) == 8 * 5
    dimod.testing.assert_sampleset_energies(sampleset, bqm)
    best = qbm_rl.SqaSampler().sample(bqm, seed=2, num_replicas=5, **FAST)
    # Each read's returned sample is its lowest slice.
    slices = sampleset.record.energy.reshape(8, 5)
    assert np.array_equal(np.sort(best.record.energy), np.sort(slices.min(axis=1)))


def test_explicit_schedules():
    bqm = random_ising(6, 5)
    schedule = np.geomspace(0.1, 5.0, 50)
    sampleset = qbm_rl.SaSampler().sample(bqm, seed=3, num_reads=4, num_sweeps=50, beta_schedule=schedule)
    assert sampleset.info["schedule"]["beta"]["values"] == pytest.approx(list(schedule))
    with pytest.raises(ValueError, match="beta_schedule: 50 values for 100 annealing steps"):
        qbm_rl.SaSampler().sample(bqm, num_sweeps=100, beta_schedule=schedule)


def test_bad_input_is_a_python_exception_naming_it():
    sampler = qbm_rl.SqaSampler()
    nan = dimod.BinaryQuadraticModel({"a": float("nan"), "b": 1.0}, {("a", "b"): 1.0}, 0.0, "SPIN")
    with pytest.raises(ValueError, match="linear bias of variable 'a' is nan"):
        sampler.sample(nan)
    inf = dimod.BinaryQuadraticModel({"a": 0.0, "b": 1.0}, {("a", "b"): float("inf")}, 0.0, "SPIN")
    with pytest.raises(ValueError, match=r"quadratic bias of \('[ab]', '[ab]'\) is inf"):
        sampler.sample(inf)
    bqm = random_ising(4, 0)
    with pytest.raises(TypeError, match="unknown parameter.*num_sweps"):
        sampler.sample(bqm, num_sweps=10)
    with pytest.raises(TypeError, match="unknown parameter"):
        qbm_rl.SaSampler(temperature=3)
    with pytest.raises(ValueError, match="num_reads: 0 is below 1"):
        sampler.sample(bqm, num_reads=0)
    with pytest.raises(ValueError, match="sweep: 'spiral'"):
        sampler.sample(bqm, sweep="spiral")
    with pytest.raises(TypeError, match="seed: expected an int"):
        sampler.sample(bqm, seed="seven")
    with pytest.raises(ValueError, match="beta"):
        sampler.sample(bqm, beta=-1.0)
    with pytest.raises(ValueError, match="num_sweeps: 10 is not a multiple"):
        sampler.sample(bqm, num_sweeps=10, num_sweeps_per_gamma=3)
    with pytest.raises(TypeError, match="bqm: expected a dimod.BinaryQuadraticModel"):
        sampler.sample({"a": 1.0})


def test_the_interpreter_is_released_during_an_anneal():
    bqm = random_ising(64, 8, density=0.2)
    # Long enough to tell a stall from the switch interval on any machine: doubled until it
    # takes 0.3 s alone.
    params = dict(seed=1, num_reads=4, num_sweeps=1000, num_threads=1)
    for _ in range(8):
        start = time.perf_counter()
        qbm_rl.SqaSampler().sample(bqm, **params)
        alone = time.perf_counter() - start
        if alone > 0.3:
            break
        params["num_sweeps"] *= 2
    worker = threading.Thread(target=qbm_rl.SqaSampler().sample, args=(bqm,), kwargs=params)
    worker.start()
    gaps, last = [], time.perf_counter()
    while worker.is_alive():
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    worker.join()
    # Held, the interpreter would stall this loop for the whole anneal; released, the loop
    # only waits for the switch interval (5 ms) or the scheduler.
    assert max(gaps) < alone / 2, f"longest stall {max(gaps):.3f} s of a {alone:.3f} s anneal"


class TestStructured:
    def test_the_structured_api_on_each_topology(self):
        for topology, size, qubits in [("pegasus", 4, 264), ("chimera", 2, 32), ("zephyr", 2, 160)]:
            sampler = qbm_rl.StructuredSqaSampler(topology, size)
            dimod.testing.assert_structured_api(sampler)
            assert len(sampler.nodelist) == qubits
            assert sampler.properties["topology"]["type"] == topology

    def test_without_arguments_it_is_advantages_pegasus_16(self):
        sampler = qbm_rl.StructuredSqaSampler()
        assert sampler.properties["topology"] == {"type": "pegasus", "shape": [16]}
        assert len(sampler.nodelist) == 5640 and len(sampler.edgelist) == 40484

    def test_a_model_off_the_graph_is_refused(self):
        sampler = qbm_rl.StructuredSaSampler("chimera", 1)
        # 0 and 1 are on the same shore of a Chimera cell: no coupler.
        bqm = dimod.BinaryQuadraticModel({0: 1.0, 1: 1.0}, {(0, 1): 1.0}, 0.0, "SPIN")
        with pytest.raises(dimod.exceptions.BinaryQuadraticModelStructureError, match=r"\((0, 1|1, 0)\)"):
            sampler.sample(bqm)
        ok = dimod.BinaryQuadraticModel({0: 1.0, 4: 1.0}, {(0, 4): 1.0}, 0.0, "SPIN")
        assert sampler.sample(ok, seed=1, **FAST).first.energy == -1.0

    def test_embedding_composites_solve_a_small_problem(self):
        from dwave.system import EmbeddingComposite, FixedEmbeddingComposite

        # A frustrated triangle with a field: not embeddable on Chimera or Pegasus directly
        # (no triangles in Chimera), so EmbeddingComposite must chain.
        bqm = random_ising(6, 12, density=1.0)
        exact = dimod.ExactSolver().sample(bqm).first.energy
        child = qbm_rl.StructuredSqaSampler("chimera", 4)
        composite = EmbeddingComposite(child)
        dimod.testing.assert_composite_api(composite)
        sampleset = composite.sample(bqm, seed=3, num_reads=16, num_sweeps=500, chain_strength=8.0)
        assert sampleset.first.energy == pytest.approx(exact)
        embedding = composite.sample(bqm, seed=3, num_reads=4, return_embedding=True).info[
            "embedding_context"
        ]["embedding"]
        fixed = FixedEmbeddingComposite(child, embedding)
        assert fixed.sample(bqm, seed=3, num_reads=16, num_sweeps=500).first.energy == pytest.approx(exact)
