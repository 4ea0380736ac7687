"""What a transcription is: the hooks through which a Phase, its propagation component, the
Trajectory, the batch evaluator and the guess helpers ask for everything that differs between
multiple and single shooting. Each transcription is one class (multiple_shooting.py,
single_shooting.py); nothing outside those two classes asks which one it has.
"""
from __future__ import annotations

import warnings

from mdo.errors import InputError

#: the grid options a transcription may carry for its phase (Phase keywords of the same names)
GRID_OPTIONS = ("num_segments", "num_control_nodes", "steps_per_segment", "method", "num_path_points")


class Transcription:
    """A transcription, optionally with its phase's grid (as dymos's `Radau(num_segments=...)`).

    Given to `Phase(..., transcription=...)` it holds for that phase; given to
    `Trajectory(transcription=...)` it holds for every phase without its own (there it carries
    no grid: grids belong to phases).
    """

    #: the name of the transcription ("multiple" or "single"), as the older string option
    name: str = ""
    #: whether Trajectory(bounds_as_constraints=True) turns this transcription's bounds into linear
    #: constraints
    bounds_as_constraints: bool = False
    #: whether a study solves this transcription with its gradient driver (build_problem(driver=True))
    gradient_nlp: bool = False

    def __init__(self, **grid):
        for k in grid:
            if k not in GRID_OPTIONS:
                raise InputError(f"{type(self).__name__}: unknown option {k!r}; its options are "
                                 f"{', '.join(GRID_OPTIONS)}", key=f"transcription.{k}")
        self.grid = {k: v for k, v in grid.items() if v is not None}

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.grid.items())})"

    def __eq__(self, other):
        if isinstance(other, str):
            warnings.warn(f"comparing a transcription with {other!r} is deprecated: "
                          f"Trajectory.transcription is a {type(self).__name__} object; compare its "
                          f".name, or better, call its hooks", DeprecationWarning, stacklevel=2)
            return self.name == other
        return type(self) is type(other) and self.grid == other.grid

    def __hash__(self):
        return hash((self.name, tuple(sorted(self.grid.items()))))

    # ------------------------------------------------------------------ lanes (numerics level)
    def lane_layout(self, N):
        """The LaneLayout of a phase's propagation lanes (numerics N)."""
        raise NotImplementedError

    def layout(self, N):
        return N.layout(self)

    def scale(self, N):
        """The scale of each entry of a lane's input vector z (the variables' refs)."""
        return N.layout(self).z_scale(N.spec)

    def evaluate(self, N, Z, pvals, starts=None, raw=False):
        """Lane inputs Z (lanes, nz) -> lane outputs Y (lanes, ny); starts: each segment's start time
        since the phase's start (a time-dependent ODE)."""
        raise NotImplementedError

    def jacobian(self, N, z, pvals, param_derivs=(), starts=None, exact=False, where=""):
        """(y (lanes, ny), J (lanes, ny, nz), {parameter: (lanes, ny, size)}) at z (lanes, nz)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the propagation component
    def add_state_variables(self, comp, spec, nseg):
        """The propagation component's state inputs and the outputs only this transcription has."""
        raise NotImplementedError

    def check_derivatives(self, N, derivatives, param_derivs) -> bool:
        """Whether the component's partials are exact sensitivities (derivatives='exact' asked)."""
        return False

    def declare_block(self, comp, of, wrt, no, nw, shared_cols=False):
        """Declare the partials of `of` (indices yo in a lane's outputs) w.r.t. `wrt` (nw per lane, or nw
        in all with shared_cols)."""
        raise NotImplementedError

    def timed_chain(self, N) -> bool:
        """Whether a lane's outputs depend on earlier segments' durations through its start time."""
        return False

    # ------------------------------------------------------------------ the Phase
    def add_state_design(self, phase, ivc):
        """The phase's design outputs for its states (multiple shooting's segment initial states)."""

    def propagation_promotes(self, spec) -> list:
        """Inputs of the propagation the phase promotes (beyond its parameters)."""
        return []

    def connect_states(self, phase):
        """Connections and defaults of the states between design, propagation and continuity."""

    def continuity_options(self) -> dict:
        return {"state_defects": False}

    def add_state_terms(self, phase):
        """Design variables and constraints of the states, before the controls'."""

    def add_control_design_var(self, phase, c):
        phase._dv(f"design.controls:{c.name}", c.lower, c.upper, c.ref, None, f"controls:{c.name}")

    def add_domain_terms(self, phase):
        """Constraints that grade a trajectory stopped at the edge of the model's domain."""

    def bound_states(self, traj, pn, first, starts_only=()) -> list:
        """Constraints that hold phase pn's state bounds where its design variables do not (single
        shooting); returns their aliases."""
        return []

    # ------------------------------------------------------------------ the Trajectory
    def check_link(self, traj, a, b, only):
        """A link from phase a into this transcription's phase b, before anything is built."""

    def link_state_by_connection(self, traj, a, b, var) -> bool:
        """Link state var from phase a into this transcription's phase b by a connection (True), or
        leave it to a linkage constraint (False)."""
        return False

    def add_trajectory_terms(self, traj, name, phase):
        """Terms of the first phase that live on the Trajectory."""

    def initial_state_variable(self, phase_name, state):
        """(path relative to the trajectory, index) of the phase's first initial-state value."""
        raise NotImplementedError

    def set_initial_values(self, prob, pre, phase_name, values: dict, units=None):
        """Set the first phase's initial states {state: value} in prob."""
        for s, v in values.items():
            path, idx = self.initial_state_variable(phase_name, s)
            if idx is None:
                prob.set_val(pre + path, v, units=units)
            else:
                val = prob.get_val(pre + path, units=units).copy()
                val[idx] = v
                prob.set_val(pre + path, val, units=units)

    # A phase's initial state fed from another variable of the problem (a co-design's free initial
    # mass): prepare before the phases are built, feed after; the batch path does the same.
    def prepare_fed_initial_state(self, st):
        raise NotImplementedError

    def feed_initial_state(self, traj, tie, phase_name, st, source):
        """Feed state st of phase `phase_name` from output `source` (relative to traj); tie: the name of a
        subsystem the transcription may add for it."""
        raise NotImplementedError

    def batch_feed_initial_state(self, inputs, phase_name, state, value):
        """The batch evaluation's inputs with the fed value (n, 1)."""

    def batch_initial_state_tie(self, out, tie, phase_name, state, value):
        """The batch evaluation's outputs of feed_initial_state's subsystem."""

    # ------------------------------------------------------------------ batch evaluation
    def batch_state_inputs(self, traj, pn, ph) -> list:
        """The trajectory inputs of phase pn's states a batch evaluation starts from."""
        raise NotImplementedError

    def batch_propagate(self, N, inp, pn, lanes, pvals, U, DT, prev_final, fed):
        """The phase's propagation for the candidates `lanes`: X0, XF (nseg, nx, m), XP (nseg, nx, P, m),
        UP (nseg, nu, P, m), PK (nseg, npeak, P - 1, m), FR (nseg, m)."""
        raise NotImplementedError

    def batch_state_outputs(self, out, pn, spec, X0, XF):
        """The outputs of the states only this transcription has (segment initial states, defects)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ guesses
    def guess_state_source(self, pn, state) -> str:
        """The output (relative to the trajectory) holding the segments' initial values of a state."""
        raise NotImplementedError

    def set_guess_states(self, prob, pre, pn, ph, d, guess, first):
        """Set a guess's states of phase pn (d: its part of the guess; first: the trajectory's first phase)."""
        raise NotImplementedError

    def set_line_states(self, prob, pre, pn, ph, name, a, b, f_seg, units):
        """set_linear_guess's states: a + (b - a) * f_seg at each segment start."""
        raise NotImplementedError

    def complete_guess(self, traj, guess):
        """The guess with everything this transcription's variables need (single -> multiple states)."""
        return guess
