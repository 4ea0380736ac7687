"""What the discipline components share: the `num_nodes` base class, the one-node float path
helpers, the soft floor of the models' domains, and presets of model parameters. No physics lives here."""
from __future__ import annotations

import numpy as np
import openmdao.api as om


def const(x):
    """A constant as a 0-d array: as a ufunc operand it skips the Python-scalar conversion
    (about 0.15 us a call), which matters on the few-node hot path."""
    return np.array(x, dtype=float)


_F64 = np.dtype(np.float64)


def one_real_node(*arrays):
    """The values as Python floats if every array holds exactly one real float64 value, else None.

    One node (the adaptive propagator's batch) is where numpy's fixed cost per call, ~0.3 us,
    is everything: the components then run the same formulas in float arithmetic (math
    functions, ~30 ns an operation). Complex inputs (complex step) keep the array path.
    """
    for a in arrays:
        if a.dtype is not _F64 or a.size != 1:
            return None
    return [a.item() for a in arrays]


#: What float arithmetic raises where numpy returns inf or NaN (math.sin(inf), x/0.0, math.exp
#: overflow): the one-node paths then hand the node to the array path, which gives numpy's answer.
FLOAT_ERRORS = (ArithmeticError, ValueError)


def node_arrays(*values):
    """Shape-(1,) float64 arrays of the given floats (one allocation, then views)."""
    block = np.array(values, dtype=float)
    return [block[i:i + 1] for i in range(len(values))]


def real_part(x):
    """x's real part if it is complex (a complex step), else x itself."""
    return x.real if np.iscomplexobj(x) else x


def soft_floor(x, x0, width):
    """Identity above x0; below it x0 - width*tanh((x0 - x)/width), bounded by x0 - width.

    C2 at x0 (tanh'' = 0 there) and analytic, so it can carry a complex step: the models map inputs far
    outside their domain (an altitude far below ground, a radius near zero) through it so that they stay
    finite. Returns the mapped value and its derivative.
    """
    below = real_part(x) < x0
    if not np.any(below):
        return x, np.ones_like(x)
    u = (x0 - x) / width
    u = np.where(real_part(u) > 40.0, 40.0, u)        # tanh is 1 to double precision beyond 40
    th = np.tanh(u)
    y = np.where(below, x0 - width * th, x)
    dy = np.where(below, 1.0 - th * th, 1.0)
    return y, dy


def declare_preset_options(options, presets: dict, default: str, what: str) -> None:
    """Option `preset` (a key of presets) and one option per parameter of the presets (None: the
    preset's value), for the disciplines whose model comes in named parameter sets."""
    options.declare("preset", default=default, values=tuple(presets), desc="parameter set")
    for key in presets[default]:
        options.declare(key, default=None, types=(int, float), allow_none=True,
                        desc=f"{what} {key} (None: the preset's value)")


def preset_parameters(options, presets: dict) -> dict:
    """The chosen preset's parameters with the per-parameter options that are set."""
    params = dict(presets[options["preset"]])
    for key in params:
        if options[key] is not None:
            params[key] = float(options[key])
    return params


class NodeComponent(om.ExplicitComponent):
    """Base of the per-node discipline components: option ``num_nodes``, which may also be given
    positionally as in the agreed interface (``Rocket(num_nodes)``)."""

    def __init__(self, num_nodes=1, **kwargs):
        super().__init__(num_nodes=num_nodes, **kwargs)

    def initialize(self):
        self.options.declare("num_nodes", types=int, default=1, lower=1,
                             desc="number of nodes (leading dimension of every variable)")

    def _diag(self):
        return np.arange(self.options["num_nodes"])
