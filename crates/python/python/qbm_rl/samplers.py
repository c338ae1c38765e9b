"""The workspace's annealer as dimod samplers.

Both samplers anneal through the same Rust engine (`sqa::Annealer`): `SqaSampler` runs
simulated quantum annealing (path-integral Monte Carlo, a transverse field driven down at a
fixed inverse temperature), `SaSampler` classical simulated annealing (one replica, an inverse
temperature driven up). `StructuredSqaSampler` and `StructuredSaSampler` add D-Wave's hardware
graphs (Chimera, Pegasus, Zephyr, D-Wave's numbering) so that `dwave.system`'s composites run on
them.

Any binary quadratic model is accepted (SPIN or BINARY, any hashable labels, an offset); the
samples come back in the model's vartype with their energies. A seed gives the same samples on
every call and every thread count; without one, a seed is drawn and reported in
``sampleset.info["seed"]``, so that every sample set can be reproduced.
"""

from __future__ import annotations

import json
import math
import secrets

import dimod
import numpy as np

from . import _native

__all__ = ["SqaSampler", "SaSampler", "StructuredSqaSampler", "StructuredSaSampler"]

_SWEEPS = ("sequential", "random-site", "colour-classes")
_SHAPES = ("linear", "geometric", "logarithmic", "sqrt")


class _Problem:
    """A BQM as the annealer's Ising problem over spins 0..n-1 (the BQM's variable order)."""

    def __init__(self, bqm: dimod.BinaryQuadraticModel):
        if not isinstance(bqm, dimod.BinaryQuadraticModel):
            raise TypeError(f"bqm: expected a dimod.BinaryQuadraticModel, got {type(bqm).__name__}")
        self.labels = list(bqm.variables)
        self.vartype = bqm.vartype
        spin = bqm.spin
        linear, (row, col, quadratic), offset = spin.to_numpy_vectors(variable_order=self.labels)
        linear, quadratic = linear.astype(np.float64), quadratic.astype(np.float64)
        _check_finite(self.labels, linear, row, col, quadratic, offset)
        # Little-endian bytes for the native call: no Python object per number.
        self.h = linear.astype("<f8").tobytes()
        self.couplings = (row.astype("<i8").tobytes(), col.astype("<i8").tobytes(), quadratic.astype("<f8").tobytes())
        self.offset = float(offset)
        self._arrays = (linear, row, col, quadratic)
        self._scales = None

    def scales(self) -> tuple[float, float]:
        """Energy scales for the default schedules (computed only when one is needed): each
        spin's largest possible field, and the smallest non-zero bias."""
        if self._scales is None:
            linear, row, col, quadratic = self._arrays
            field = np.abs(linear)
            np.add.at(field, row, np.abs(quadratic))
            np.add.at(field, col, np.abs(quadratic))
            max_field = float(field.max()) if len(field) else 0.0
            magnitudes = np.concatenate([np.abs(linear), np.abs(quadratic)])
            nonzero = magnitudes[magnitudes > 0]
            self._scales = (max_field, float(nonzero.min()) if len(nonzero) else 0.0)
        return self._scales

    @property
    def max_field(self) -> float:
        return self.scales()[0]

    @property
    def min_bias(self) -> float:
        return self.scales()[1]

    def default_betas(self) -> tuple[float, float]:
        """Hot and cold inverse temperatures: at the hot end a flip of the largest possible
        energy change (twice the largest field) is accepted with probability 1/2, at the cold
        end one of the smallest (twice the smallest bias) with probability 1/100."""
        if self.max_field == 0.0:
            return (0.1, 1.0)
        hot = math.log(2.0) / (2.0 * self.max_field)
        cold = math.log(100.0) / (2.0 * self.min_bias)
        return (hot, max(cold, hot))


def _check_finite(labels, linear, row, col, quadratic, offset):
    if np.isfinite(linear).all() and np.isfinite(quadratic).all() and math.isfinite(offset):
        return
    bad = np.flatnonzero(~np.isfinite(linear))
    if len(bad):
        v = labels[bad[0]]
        raise ValueError(f"bqm: the linear bias of variable {v!r} is {linear[bad[0]]}; biases must be finite")
    bad = np.flatnonzero(~np.isfinite(quadratic))
    if len(bad):
        k = bad[0]
        u, v = labels[row[k]], labels[col[k]]
        raise ValueError(
            f"bqm: the quadratic bias of ({u!r}, {v!r}) is {quadratic[k]}; biases must be finite"
        )
    if not math.isfinite(offset):
        raise ValueError(f"bqm: the offset is {offset}; it must be finite")


def _schedule(name: str, shape: str, ends, values, steps: int) -> dict:
    """A `sqa::Schedule` (as JSON) from a shape and its ends, or from explicit values."""
    if values is not None:
        values = [float(v) for v in np.asarray(values, dtype=np.float64).ravel()]
        if len(values) != steps:
            raise ValueError(f"{name}_schedule: {len(values)} values for {steps} annealing steps")
        return {"shape": "values", "values": values}
    if shape not in _SHAPES:
        raise ValueError(f"{name}_schedule_type: {shape!r} is not one of {', '.join(_SHAPES)}")
    try:
        start, end = (float(x) for x in ends)
    except (TypeError, ValueError):
        raise TypeError(f"{name}_range: expected two numbers (start, end), got {ends!r}") from None
    return {"shape": shape, "start": start, "end": end}


def _seed(seed) -> int:
    if seed is None:
        return secrets.randbits(63)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed: expected an int, got {type(seed).__name__}")
    if not 0 <= int(seed) < 2**64:
        raise ValueError(f"seed: {seed} is outside 0..2**64")
    return int(seed)


def _count(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name}: {value} is below {minimum}")
    return int(value)


def _steps(values: dict, per_name: str) -> tuple[int, int]:
    """Sweeps per annealing step and the annealing steps, from ``num_sweeps`` and `per_name`."""
    per = _count(per_name, values[per_name])
    sweeps = _count("num_sweeps", values["num_sweeps"])
    if sweeps % per:
        raise ValueError(f"num_sweeps: {sweeps} is not a multiple of {per_name} ({per})")
    return per, sweeps // per


class _Annealer(dimod.Sampler):
    """What both samplers share: parameters checked, the call, the sample set."""

    _defaults: dict = {}

    def __init__(self, **defaults):
        unknown = set(defaults) - set(self._defaults)
        if unknown:
            raise TypeError(
                f"{type(self).__name__}: unknown parameter(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(self._defaults)}"
            )
        self._own_defaults = {**self._defaults, **defaults}
        self._properties = {"best_kernel": _native.BEST_KERNEL}

    @property
    def parameters(self) -> dict:
        return {name: [] for name in self._defaults}

    @property
    def properties(self) -> dict:
        return self._properties

    def sample(self, bqm: dimod.BinaryQuadraticModel, **parameters) -> dimod.SampleSet:
        """Anneals `bqm`; every parameter not given takes the sampler's default (see the
        class). Unknown parameters raise `TypeError`, bad values `ValueError`."""
        unknown = set(parameters) - set(self._defaults)
        if unknown:
            raise TypeError(
                f"{type(self).__name__}.sample: unknown parameter(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(self._defaults)}"
            )
        values = {**self._own_defaults, **parameters}
        problem = _Problem(bqm)
        seed = _seed(values["seed"])
        num_reads = _count("num_reads", values["num_reads"])
        if not problem.labels:
            # dimod's convention for an empty model: an empty sample set.
            return dimod.SampleSet.from_samples(
                [], bqm.vartype, energy=[], info={"seed": seed}
            )
        config, keep_slices = self._config(problem, values)
        result = _native.anneal(problem.h, *problem.couplings, problem.offset, json.dumps(config), seed)
        return self._sampleset(problem, result, config, seed, keep_slices)

    def _sampleset(self, problem, result, config, seed, keep_slices) -> dimod.SampleSet:
        n, replicas = result["num_spins"], result["num_replicas"]
        spins = np.frombuffer(result["spins"], dtype=np.int8).reshape(-1, replicas, n)
        energies = np.frombuffer(result["energies"], dtype="<f8").reshape(-1, replicas)
        if keep_slices:
            spins = spins.reshape(-1, n)
            energies = energies.ravel()
        else:
            # Each read's lowest-energy slice (the first where several tie).
            best = np.argmin(energies, axis=1)
            rows = np.arange(len(best))
            spins, energies = spins[rows, best], energies[rows, best]
        if problem.vartype is dimod.BINARY:
            spins = (spins + 1) // 2
        beta, gamma = result["final_point"]
        info = {
            "seed": seed,
            "parameters": config,
            "schedule": config["annealing"],
            "num_replicas": replicas,
            "kernel": result["kernel"],
            "final_point": {"beta": beta, "gamma": gamma},
            "timing": {"anneal_us": result["anneal_us"]},
        }
        # The record built directly (dimod's own layout: sample, energy, num_occurrences):
        # `SampleSet.from_samples` would check and copy what is known to be right here.
        record = np.empty(len(energies), dtype=[("sample", np.int8, (n,)), ("energy", np.float64), ("num_occurrences", np.intc)])
        record["sample"] = spins
        record["energy"] = energies
        record["num_occurrences"] = 1
        return dimod.SampleSet(record.view(np.recarray), problem.labels, info, problem.vartype)

    @staticmethod
    def _common(values, steps: int, replicas: int) -> dict:
        sweep = values["sweep"]
        if sweep not in _SWEEPS:
            raise ValueError(f"sweep: {sweep!r} is not one of {', '.join(_SWEEPS)}")
        precision = values["precision"]
        if precision not in ("f64", "f32"):
            raise ValueError(f"precision: {precision!r} is not 'f64' or 'f32'")
        return {
            "num_reads": _count("num_reads", values["num_reads"]),
            "replicas": replicas,
            "steps": steps,
            "sweep": sweep,
            "threads": _count("num_threads", values["num_threads"], minimum=0),
            "precision": precision,
        }


class SqaSampler(_Annealer):
    """Simulated quantum annealing: `num_replicas` Trotter slices at inverse temperature
    `beta`, the transverse field from `gamma_range[0]` to `gamma_range[1]` over `num_sweeps`
    annealing steps (`num_sweeps_per_gamma` Metropolis sweeps each), the path-integral Monte
    Carlo of `sqa::Annealer`.

    Parameters (defaults in brackets; any of them may also be given to the constructor as the
    sampler's own default):

    * ``num_reads`` [10]: independent anneals;
    * ``num_replicas`` [8]: Trotter slices ``N_r``;
    * ``num_sweeps`` [1000], ``num_sweeps_per_gamma`` [1];
    * ``beta`` [the model's cold inverse temperature, see below];
    * ``gamma_range`` [(2 x the largest field, 0.01 x the smallest bias)],
      ``gamma_schedule_type`` ['linear'; or 'geometric', 'logarithmic', 'sqrt'], or
      ``gamma_schedule`` (one value per annealing step);
    * ``sweep`` ['sequential'; 'random-site', 'colour-classes'], ``precision`` ['f64'; 'f32'];
    * ``seed`` [drawn, then reported], ``num_threads`` [0: every core; the samples do not
      depend on it];
    * ``return_slices`` [False]: every Trotter slice of every read as a sample (``num_reads x
      num_replicas`` samples, read by read, as a QPU-style server returns them); by default
      each read's lowest-energy slice.

    The default cold inverse temperature accepts a flip of the smallest possible energy change
    (twice the smallest non-zero bias) with probability 1/100.
    """

    _defaults = {
        "num_reads": 10,
        "num_replicas": 8,
        "num_sweeps": 1000,
        "num_sweeps_per_gamma": 1,
        "beta": None,
        "gamma_range": None,
        "gamma_schedule_type": "linear",
        "gamma_schedule": None,
        "sweep": "sequential",
        "precision": "f64",
        "seed": None,
        "num_threads": 0,
        "return_slices": False,
    }

    def _config(self, problem: _Problem, values: dict):
        per, steps = _steps(values, "num_sweeps_per_gamma")
        beta = values["beta"]
        if beta is None:
            beta = problem.default_betas()[1]
        gamma_range = values["gamma_range"]
        if gamma_range is None:
            scale = problem.max_field or 1.0
            gamma_range = (2.0 * scale, 0.01 * (problem.min_bias or 1.0))
        gamma = _schedule(
            "gamma", values["gamma_schedule_type"], gamma_range, values["gamma_schedule"], steps
        )
        config = self._common(values, steps, _count("num_replicas", values["num_replicas"]))
        config["sweeps_per_step"] = per
        try:
            beta = float(beta)
        except (TypeError, ValueError):
            raise TypeError(f"beta: expected a number, got {beta!r}") from None
        config["annealing"] = {"type": "transverse-field", "beta": beta, "gamma": gamma}
        return config, bool(values["return_slices"])


class SaSampler(_Annealer):
    """Classical simulated annealing (one replica) through the same engine: the inverse
    temperature from ``beta_range[0]`` to ``beta_range[1]`` over ``num_sweeps`` sweeps
    (``num_sweeps_per_beta`` at each value), with dwave-samplers' parameter names.

    Parameters (defaults in brackets): ``num_reads`` [10], ``num_sweeps`` [1000],
    ``num_sweeps_per_beta`` [1], ``beta_range`` [(hot, cold) from the model: a flip of the
    largest possible energy change accepted with probability 1/2 at the hot end, of the
    smallest with probability 1/100 at the cold end], ``beta_schedule_type`` ['geometric';
    'linear', 'logarithmic', 'sqrt'] or ``beta_schedule`` (one value per annealing step),
    ``sweep`` ['sequential'; 'random-site', 'colour-classes'], ``precision`` ['f64'; 'f32'],
    ``seed`` [drawn, then reported], ``num_threads`` [0: every core].
    """

    _defaults = {
        "num_reads": 10,
        "num_sweeps": 1000,
        "num_sweeps_per_beta": 1,
        "beta_range": None,
        "beta_schedule_type": "geometric",
        "beta_schedule": None,
        "sweep": "sequential",
        "precision": "f64",
        "seed": None,
        "num_threads": 0,
    }

    def _config(self, problem: _Problem, values: dict):
        per, steps = _steps(values, "num_sweeps_per_beta")
        beta_range = values["beta_range"]
        if beta_range is None:
            beta_range = problem.default_betas()
        beta = _schedule(
            "beta", values["beta_schedule_type"], beta_range, values["beta_schedule"], steps
        )
        config = self._common(values, steps, 1)
        config["sweeps_per_step"] = per
        config["annealing"] = {"type": "inverse-temperature", "beta": beta}
        return config, True


class _Structured(dimod.Structured):
    """A hardware graph: nodes and edges with D-Wave's numbering, and D-Wave's `topology`
    property, so that `dwave.system.EmbeddingComposite` and `FixedEmbeddingComposite` run on
    the sampler."""

    def _init_graph(self, topology: str, size: int | None, tile: int | None):
        if size is None:
            size = {"pegasus": 16, "chimera": 16, "zephyr": 12}.get(topology, 0)
        nodes, edges = _native.hardware_graph(topology, size, tile)
        self._nodelist = nodes
        self._edgelist = [tuple(e) for e in edges]
        shape = [size] if topology == "pegasus" else ([size, size, tile or 4] if topology == "chimera" else [size, tile or 4])
        self._properties["topology"] = {"type": topology, "shape": shape}
        self._properties["qubits"] = list(nodes)
        self._properties["couplers"] = [list(e) for e in self._edgelist]
        adjacency = {v: set() for v in nodes}
        for u, v in self._edgelist:
            adjacency[u].add(v)
            adjacency[v].add(u)
        self._adjacency = adjacency

    @property
    def adjacency(self):
        return self._adjacency

    @property
    def nodelist(self):
        return self._nodelist

    @property
    def edgelist(self):
        return self._edgelist

    def sample(self, bqm, **parameters):
        _check_structure(self, bqm)
        return super().sample(bqm, **parameters)


def _check_structure(sampler, bqm):
    adjacency = sampler.adjacency
    for v in bqm.variables:
        if v not in adjacency:
            raise dimod.exceptions.BinaryQuadraticModelStructureError(
                f"bqm: variable {v!r} is not a qubit of the {sampler.properties['topology']['type']} graph"
            )
    for u, v in bqm.quadratic:
        if v not in adjacency[u]:
            raise dimod.exceptions.BinaryQuadraticModelStructureError(
                f"bqm: ({u!r}, {v!r}) is not a coupler of the {sampler.properties['topology']['type']} graph"
            )


class StructuredSqaSampler(_Structured, SqaSampler):
    """`SqaSampler` on a hardware graph: ``topology`` 'pegasus' [default; ``size`` 16, Advantage's
    P16], 'chimera' (``size`` m for an m x m grid of K_{t,t} cells, ``tile`` t [4]; default 16)
    or 'zephyr' (``size`` m, ``tile`` t [4]; default 12, Advantage2's Z12). Other keyword
    arguments are the sampler's own defaults."""

    def __init__(self, topology: str = "pegasus", size: int | None = None, tile: int | None = None, **defaults):
        SqaSampler.__init__(self, **defaults)
        self._init_graph(topology, size, tile)


class StructuredSaSampler(_Structured, SaSampler):
    """`SaSampler` on a hardware graph, chosen as for `StructuredSqaSampler`."""

    def __init__(self, topology: str = "pegasus", size: int | None = None, tile: int | None = None, **defaults):
        SaSampler.__init__(self, **defaults)
        self._init_graph(topology, size, tile)
