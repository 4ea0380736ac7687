"""AIDEADriver: AIDEA over any OpenMDAO problem.

Design variables and their bounds come from the problem (driver-scaled, so
ref/scaler apply); AIDEA itself works in the unit cube by default, so the
scaling does not change its search. The fitness of a candidate is eq. 5 of the
paper, in driver-scaled units (`mdo.optimize.penalty`):

    phi = J + w_alpha * sum|control-continuity residuals| + w_beta * sum(other violations)

where a violation is max(0, lower - g) or max(0, g - upper) per element (both for
a two-sided constraint) and |h - equals| for an equality. `penalty_weight` is
w_beta (default 1000), `continuity_weight` w_alpha (default: the same). The
control-continuity residuals are the control jumps between segments and the
control linkages of any Trajectory in the model. Once the weights exceed the
largest Lagrange multiplier (in driver-scaled units) the L1 penalty's minimum is
the constrained optimum. A candidate whose evaluation raises (AnalysisError or any
other exception) or gives NaN gets +inf: infeasible, counted, and the run goes on.

The local search after each contraction works on the problem itself: SLSQP on
the objective with the constraint vector, gradients from batched finite
differences, the result judged by the penalty (`aidea_options` key
`local_search`: True == "slsqp", "nelder-mead" on the penalty, or False).

Batch evaluation: if `problem.model`, or a subsystem of it whose responses cover
the driver's objective and constraints (a Trajectory inside a larger model), has
`evaluate_design_batch` (see `SupportsDesignBatch`), a whole generation (or a whole
finite-difference stencil of the local search) is one call; otherwise the model
runs point by point.

MPI: the points of a generation are spread over groups of `procs_per_model`
ranks, each holding a copy of the model, and the values all-gathered so every
rank runs the same AIDEA. Two ways in: (a) as OpenMDAO's population drivers, a
problem on the world communicator, which the driver splits (OpenMDAO then needs
PETSc for a problem with comm.size > 1); (b) without PETSc:
`pop, model = mdo.parallel.split_for_population(procs_per_model)`,
`om.Problem(comm=model)` and `AIDEADriver(population_comm=pop)`. Under (b) every
group's problem is its own, so give each rank its own recorder file.

Recording: point by point, each evaluation is one driver case (RecordingDebugging).
With a batch evaluator the model never holds a single candidate, so each DE
generation is recorded instead: the model is run once at the best point so far
(only when a recorder is attached; that run is not counted in the budget). The
final case is the best point, which is left set in the model.

Initial points: `initial_population` (a list of {design var: value} dicts or an
array (k, n_x) of the flat design vector, model units) and `include_model_point`
(the design point in the model when the run starts) replace the first members of
the first population.

After `run_driver()`: `driver.aidea_result` (the full `AIDEAResult`),
`driver.clusters` (ranked; each a dict with rank, fun, size and design_vars in
model units), `driver.set_cluster(rank)`, which puts a cluster's best point in
the model so that a gradient driver can start from it, and
`driver.cluster_guesses(traj, n)`, the first n clusters as
(cluster dict, first-guess dict of `mdo.transcription.guess`) pairs.

The design space (bounds, units, initial points) is in `mdo.optimize.aidea_driver_design`, the
evaluation of candidates in `mdo.optimize.aidea_driver_evaluation`.
"""
from __future__ import annotations

import logging
import sys
import warnings
from typing import Protocol, runtime_checkable

import numpy as np
from openmdao.core.driver import Driver
from openmdao.core.driver import RecordingDebugging
from openmdao.utils.mpi import MPI

from mdo.errors import InputError
from mdo.optimize.aidea import AIDEAResult, aidea
from mdo.optimize.aidea_driver_design import _DesignSpace
from mdo.optimize.aidea_driver_evaluation import _Evaluation
from mdo.optimize.options import PRESETS, AIDEAOptions
from mdo.parallel import MPIExecutor, SerialExecutor

log = logging.getLogger(__name__)


@runtime_checkable
class SupportsDesignBatch(Protocol):
    """What a model offers to have whole generations evaluated in one call (the Trajectory does, through
    its `mdo.transcription.batch.BatchEvaluator`).

    `dv` maps each design-variable name as the driver knows it (the keys of
    `driver._designvars`, usually promoted names) to an array of shape (n, size),
    size being the design variable's size after its indices, in model units: the units given to add_design_var (the source's if
    none), without ref/ref0/scaler/adder. The return value maps the objective and
    every constraint name (the keys of `driver._objs` and `driver._cons`) to
    arrays of shape (n, size) in the same kind of model units, `size` being the
    response's size after its indices. NaN or inf marks a failed candidate.
    """

    def evaluate_design_batch(self, dv: dict[str, np.ndarray]) -> dict[str, np.ndarray]: ...


def __getattr__(name):
    if name == "BatchEvaluator":  # the protocol's name until it was told apart from the Trajectory's class
        warnings.warn("mdo.optimize.driver.BatchEvaluator is now SupportsDesignBatch", DeprecationWarning,
                      stacklevel=2)
        return SupportsDesignBatch
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class AIDEADriver(_DesignSpace, _Evaluation, Driver):
    """Adaptive inflationary differential evolution as an OpenMDAO driver (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.supports["optimization"] = True
        self.supports["inequality_constraints"] = True
        self.supports["equality_constraints"] = True
        self.supports["two_sided_constraints"] = True
        self.supports["linear_constraints"] = True
        self.supports["multiple_objectives"] = False
        self.supports["integer_design_vars"] = False
        self.supports["gradients"] = False
        self.supports["distributed_design_vars"] = False
        self.supports._read_only = True
        self.aidea_result: AIDEAResult | None = None
        self.clusters: list[dict] = []
        self._layout: list[tuple[str, slice]] = []
        self._executor = None
        self._problem_comm = None
        self._use_batch = False
        self._bar = None
        self._last_nfev = 0

    def _declare_options(self):
        self.options.declare("preset", default="maddock2018", values=sorted(PRESETS),
                             desc="AIDEA preset: the paper's settings or the reference code's")
        self.options.declare("aidea_options", default={}, types=dict,
                             desc="AIDEA options overriding the preset (keys of mdo.optimize.AIDEAOptions)")
        self.options.declare("max_evals", default=None, allow_none=True, types=int,
                             desc="evaluation budget; None keeps the preset's (or aidea_options')")
        self.options.declare("seed", default=None, allow_none=True, types=int,
                             desc="seed of the run's numpy Generator; the same seed gives the same run")
        self.options.declare("penalty_weight", default=1000.0, lower=0.0,
                             desc="w_beta of eq. 5: weight of the summed constraint violations other than "
                                  "control continuity (driver units)")
        self.options.declare("continuity_weight", default=None, allow_none=True, lower=0.0,
                             desc="w_alpha of eq. 5: weight of the summed control-continuity residuals "
                                  "(control jumps, control linkages); None: penalty_weight")
        self.options.declare("initial_population", default=None, allow_none=True,
                             desc="initial points: a list of {design var: value} dicts or an array (k, n_x) "
                                  "of flat design vectors, model units")
        self.options.declare("include_model_point", default=False, types=bool,
                             desc="start with the model's current design point (clipped to the bounds) as "
                                  "a member of the first population")
        self.options.declare("batch", default="auto", values=("auto", True, False),
                             desc="use the model's evaluate_design_batch: 'auto' when it has one")
        self.options.declare("procs_per_model", default=1, lower=1,
                             desc="MPI processes per model evaluation")
        self.options.declare("population_comm", default=None, allow_none=True,
                             desc="MPI communicator over which generations are spread, for a problem "
                                  "built on a model communicator (see mdo.parallel.split_for_population); "
                                  "None: the problem's own communicator")
        self.options.declare("record", default="auto", values=("auto", "evaluation", "generation", "none"),
                             desc="what a recorder case is: each evaluation (point by point) or each "
                                  "generation; 'auto' picks evaluation without a batch evaluator")
        self.options.declare("progress", default=True, types=bool,
                             desc="progress bar on a terminal (generation, evaluations, best value)")

    def _get_name(self):
        return "AIDEA"

    # --- MPI ------------------------------------------------------------------------------------
    def _population_comm(self):
        pc = self.options["population_comm"]
        return self._problem_comm if pc is None else pc

    def _setup_comm(self, comm):
        self._problem_comm = comm
        ppm = self.options["procs_per_model"]
        if self.options["population_comm"] is not None:
            return comm  # the caller built the problem on its model communicator already
        if not MPI or comm.size == 1:
            if ppm != 1 and not MPI:
                raise InputError(f"procs_per_model = {ppm} needs MPI, which is not in use",
                                 key="procs_per_model")
            return comm
        if comm.size % ppm:
            raise InputError(f"{comm.size} MPI processes cannot be split into groups of {ppm}",
                             key="procs_per_model")
        n_groups = comm.size // ppm
        return comm.Split(comm.rank % n_groups)

    def _setup_recording(self):
        pc = self._population_comm()
        if MPI and pc is not None and pc.size > 1:
            n_groups = pc.size // self.options["procs_per_model"]
            for recorder in self._rec_mgr:
                recorder.record_on_process = pc.rank < n_groups
        super()._setup_recording()

    # --- progress and generation records --------------------------------------------------------------
    def _on_generation(self, info: dict) -> None:
        if self._bar is not None:
            self._bar.update(info["nfev"] - self._last_nfev)
            self._bar.set_postfix(gen=info["generation"], best=f"{info['best_ever']:.6g}")
        elif info["generation"] % 50 == 0:
            log.info("AIDEA generation %d: %d evaluations, best %.6g", info["generation"], info["nfev"],
                     info["best_ever"])
        self._last_nfev = info["nfev"]
        if self._record_mode == "generation" and self._rec_mgr._recorders and info["best_x"] is not None:
            self._run_at(info["best_x"], record=True)

    def _run_at(self, x: np.ndarray, record: bool = True) -> None:
        self._set_x(x)
        with RecordingDebugging(self._get_name(), self.iter_count, self) as rec:
            try:
                self._run_solve_nonlinear()
            except Exception as err:
                log.warning("model run at the recorded point failed: %s", err)
            rec.abs = rec.rel = 0.0
        self.iter_count += 1

    def _make_bar(self, total: int):
        pc = self._population_comm()
        rank0 = pc is None or not MPI or pc.rank == 0
        if not (self.options["progress"] and rank0 and sys.stderr.isatty()):
            return None
        from tqdm import tqdm

        return tqdm(total=total, unit="eval", desc="AIDEA", leave=False)

    # --- run --------------------------------------------------------------------------------------
    def run(self):
        self.result.reset()
        self._check_for_missing_objective()
        lower, upper = self._bounds()
        self._prepare_responses()
        self._batch_system = None
        if self.options["batch"] in ("auto", True):
            self._batch_system = self._find_batch_evaluator()
        if self.options["batch"] is True and self._batch_system is None:
            raise InputError("batch=True but neither the model nor a subsystem covering the driver's responses "
                             "has an evaluate_design_batch method", key="batch")
        self._use_batch = self._batch_system is not None
        mode = self.options["record"]
        self._record_mode = ("generation" if self._use_batch else "evaluation") if mode == "auto" else mode
        if self._record_mode == "evaluation" and self._use_batch:
            log.warning("record='evaluation' is not possible with a batch evaluator; recording generations")
            self._record_mode = "generation"
        comm = self._population_comm()
        if MPI and comm is not None and comm.size > 1:
            self._executor = MPIExecutor(comm, self.options["procs_per_model"])
        else:
            self._executor = SerialExecutor()
        opts = dict(self.options["aidea_options"])
        if self.options["max_evals"] is not None:
            opts["max_evals"] = self.options["max_evals"]
        total = AIDEAOptions.from_any(opts, self.options["preset"]).max_evals
        x0 = self._initial_points(lower, upper)
        self._bar = self._make_bar(total)
        self._last_nfev = 0
        res = None
        try:
            res = aidea(self._fitness, lower, upper, options=opts, preset=self.options["preset"],
                        seed=self.options["seed"], batch=True, callback=self._on_generation,
                        constraints=self.penalty, x0=x0)
        finally:
            if self._bar is not None:
                if res is not None:  # the evaluations of the last local search
                    self._bar.update(res.nfev - self._last_nfev)
                    self._bar.set_postfix(gen=len(res.history), best=f"{res.fun:.6g}")
                self._bar.close()
                self._bar = None
        self.aidea_result = res
        self.clusters = [dict(rank=c.rank, fun=c.fun, size=c.size, x=c.x,
                              design_vars=self._model_values(c.x)) for c in res.clusters]
        self._run_at(res.x)  # leaves the best point in the model, recorded as the final case
        self.result.success = bool(np.isfinite(res.fun))
        log.info("AIDEA driver: best penalised objective %.6g after %d evaluations (%d clusters)",
                 res.fun, res.nfev, len(res.clusters))
        return not np.isfinite(res.fun)

    def set_cluster(self, rank: int = 1) -> dict[str, np.ndarray]:
        """Put the best point of cluster `rank` (1 = best) in the model and run it; returns its design vars."""
        matches = [c for c in self.clusters if c["rank"] == rank]
        if not matches:
            raise InputError(f"a cluster rank in 1..{len(self.clusters)} expected, found {rank}", key="rank")
        self._run_at(matches[0]["x"])
        return matches[0]["design_vars"]

    def cluster_guesses(self, traj=None, n: int | None = None) -> list[tuple[dict, dict]]:
        """The best points of the first n clusters (all if None) as first guesses for the study pipeline.

        Returns [(cluster dict, guess dict)], the guess as `mdo.transcription.guess.get_guess` builds it
        (controls, durations, segment states of the propagation, parameters) after `set_cluster(rank)`.
        traj: the Trajectory the guesses are of; None finds the one in the model (the batch evaluator's,
        else the only Trajectory). The model is left at the last cluster's point.
        """
        from mdo.transcription.guess import get_guess

        if traj is None:
            traj = self._trajectory()
        if n is not None and (not isinstance(n, (int, np.integer)) or n < 0):
            raise InputError(f"a number of clusters >= 0 expected, found {n!r}", key="n")
        out = []
        for c in self.clusters[: len(self.clusters) if n is None else int(n)]:
            self.set_cluster(c["rank"])
            out.append((c, get_guess(self._problem(), traj)))
        return out

    def _trajectory(self):
        sys_ = getattr(self, "_batch_system", None)
        if sys_ is not None and hasattr(sys_, "phases"):
            return sys_
        model = self._problem().model
        found = [s for s in model.system_iter(include_self=True, recurse=True)
                 if hasattr(s, "phases") and hasattr(s, "transcription")]
        if len(found) != 1:
            raise InputError(f"one Trajectory in the model expected, found {len(found)}: pass traj", key="traj")
        return found[0]
