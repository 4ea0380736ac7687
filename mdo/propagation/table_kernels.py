"""Batched evaluation of OpenMDAO's structured-table interpolation, for the fast ODE evaluator.

`om.MetaModelStructuredComp` with ``method='cubic'`` (OpenMDAO's natural cubic spline, the thrust table of
dymos's min-time-to-climb) is not vectorised in OpenMDAO: its ``compute`` loops over the nodes in Python,
and at every node it recomputes the spline coefficients of every dimension but the last (a tridiagonal
sweep over the grid, twice: for the values and for their derivatives). At 8 nodes a call it costs about
1.3 ms, which a Runge-Kutta propagation pays at every stage.

`fast_methods(comp)` gives a (compute, compute_partials) pair that evaluates all nodes at once with a few
array operations: the same spline (OpenMDAO's own ``compute_coeffs`` gives its coefficient matrices, once
per table), in weight form (`CubicTable`), so the values and the partials are the component's own to
round-off (tests/test_table_kernels.py: 1e-13 relative). At 8 nodes a call costs some 40 us instead of
1.3 ms. At a point exactly on a knot OpenMDAO's bracketing search may pick either neighbouring interval
depending on its previous call; here the interval is always the one the knot ends (the spline and its
first derivative are continuous there).

Nothing else is taken over: a subclass that overrides ``compute`` or ``compute_partials`` keeps its own
methods, a table with ``extrapolate=False`` goes back to the component's own compute
when any point is outside the grid or NaN (which raises its AnalysisError), and a component with
``training_data_gradients`` or another method is left to its own methods (None is returned).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om
from openmdao.components.interp_util.interp_cubic import InterpCubic

_coeffs = InterpCubic.compute_coeffs  # uses none of its instance's state: (self, grid, values, x)
_FACT = 1.0 / 6.0


class CubicTable:
    """OpenMDAO's ``cubic`` InterpND over a regular grid, evaluated for many points at once.

    OpenMDAO interpolates dimension by dimension, from the last: a natural cubic spline through the
    values interpolated in the later dimensions (and one through their derivatives). A natural spline's
    second derivatives are linear in its data (s = v @ S, S from the grid alone: OpenMDAO's own
    ``compute_coeffs`` applied to the identity), so the value at a point is a weight vector w(x) times
    the data in each dimension: the tensor product of one weight row per dimension and node, and each
    derivative the same with that dimension's weights replaced by their x-derivatives.

    evaluate(xi) with xi (nn, ndim) -> (values (nn,), d values / d xi (nn, ndim)).
    """

    def __init__(self, grid, values):
        self.grid = tuple(np.asarray(g, dtype=float) for g in grid)
        self.values = np.asarray(values, dtype=float)
        if self.values.ndim != len(self.grid) or any(len(g) < 4 for g in self.grid):
            raise ValueError("table values must have one dimension per grid, of 4 points at least")
        self._poly = tuple(self._interval_polynomials(g) for g in self.grid)

    @staticmethod
    def _interval_polynomials(grid):
        """C (n - 1, 4, n): on interval i the weights are sum_k C[i, k] b**k, b = (x - grid[i]) / h_i.

        OpenMDAO's value on interval i is a v_i + b v_{i+1} + h_i**2 / 6 ((a**3 - a) s_i + (b**3 - b) s_{i+1})
        with a = 1 - b and s = v @ S; a**3 - a = -2 b + 3 b**2 - b**3."""
        n = len(grid)
        S = _coeffs(None, grid, np.eye(n), grid)   # S[j, :]: second derivatives for the unit data e_j
        h = np.diff(grid)
        C = np.zeros((n - 1, 4, n))
        eye = np.eye(n)
        for i in range(n - 1):
            q = h[i] * h[i] * _FACT
            si, sj = S[:, i], S[:, i + 1]
            C[i, 0] = eye[i]
            C[i, 1] = eye[i + 1] - eye[i] + q * (-2.0 * si - sj)
            C[i, 2] = q * 3.0 * si
            C[i, 3] = q * (sj - si)
        return C

    @staticmethod
    def _interval(grid, x):
        """The grid interval of each x: grid[i] < x <= grid[i + 1], the end intervals beyond the grid
        (OpenMDAO's extrapolation uses the end intervals' polynomials)."""
        return np.searchsorted(grid[1:-1], x.real, side="left")  # x.real of a real array is a view: no copy

    def _weights(self, d, x):
        """(nn, 2, n_d): the weights of dimension d's data at the points x, and their x-derivatives."""
        grid = self.grid[d]
        idx = self._interval(grid, x)
        g0 = grid[idx]
        r = 1.0 / (grid[idx + 1] - g0)
        b = (x - g0) * r
        P = np.zeros((len(x), 2, 4), dtype=b.dtype)
        P[:, 0, 0] = 1.0
        P[:, 0, 1] = b
        P[:, 0, 2] = b2 = b * b
        P[:, 0, 3] = b2 * b
        P[:, 1, 1] = r
        P[:, 1, 2] = (2.0 * r) * b
        P[:, 1, 3] = (3.0 * r) * b2
        return P @ self._poly[d][idx]

    @staticmethod
    def _contract(t, w):
        """sum_j t[n, ..., j] w[n, j] for every node n."""
        nn = w.shape[0]
        return (t.reshape(nn, -1, t.shape[-1]) @ w[:, :, None]).reshape(t.shape[:-1])

    def evaluate(self, xi):
        xi = np.asarray(xi)
        nd = len(self.grid)
        if xi.ndim != 2 or xi.shape[1] != nd:
            raise ValueError(f"points must be (n, {nd}), got {xi.shape}")
        nn = len(xi)
        if nd == 2:  # [w0; dw0] V [w1, dw1]: value and both derivatives in two batched products
            W0, W1 = self._weights(0, xi[:, 0]), self._weights(1, xi[:, 1])
            R = (W0 @ self.values) @ np.swapaxes(W1, 1, 2)                     # (nn, 2, 2)
            return R[:, 0, 0], np.stack([R[:, 1, 0], R[:, 0, 1]], axis=1)
        # contract the data's dimensions from the last: val (nn, n_0..n_k), ders[j] its d/dx_j (j > k)
        Wd = self._weights(nd - 1, xi[:, nd - 1])                     # (nn, 2, n)
        both = np.moveaxis(self.values @ Wd.reshape(-1, Wd.shape[-1]).T, -1, 0)   # (2 nn, n_0..)
        val, ders = both[0::2], {nd - 1: both[1::2]}
        for k in range(nd - 2, -1, -1):
            Wd = self._weights(k, xi[:, k])
            W = Wd[:, 0]
            ders = {j: self._contract(t, W) for j, t in ders.items()}
            ders[k] = self._contract(val, Wd[:, 1])
            val = self._contract(val, W)
        return val.reshape(nn), np.stack([ders[j].reshape(nn) for j in range(nd)], axis=1)

    def inside(self, xi) -> bool:
        """Whether every point lies within the grid (OpenMDAO's tolerance, 1e-14 of the last knot)
        and none is NaN."""
        for i, g in enumerate(self.grid):
            p = xi[:, i]
            eps = 1e-14 * g[-1]
            if np.isnan(p).any() or np.any(p < g[0] - eps) or np.any(p > g[-1] + eps):
                return False
        return True


def _cubic_structured(comp):
    if comp.options["training_data_gradients"] or comp.options["method"] != "cubic":
        return None
    cls = type(comp)
    if (cls.compute is not om.MetaModelStructuredComp.compute
            or cls.compute_partials is not om.MetaModelStructuredComp.compute_partials):
        return None  # a subclass with its own compute: its methods, not the table's alone
    pnames = list(comp.pnames)
    tables = {}
    for out, interp in comp.interps.items():
        if getattr(interp, "_compute_d_dvalues", False) or interp.x_interp is not None:
            return None
        tables[out] = CubicTable(interp.grid, interp.values)
    extrapolate = bool(comp.options["extrapolate"])
    # the class's own methods (batch_tables may have put others on the instance)
    own_compute = type(comp).compute.__get__(comp)
    own_partials = type(comp).compute_partials.__get__(comp)
    cache = {"pt": None, "d": None}

    def point(inputs):
        return np.array([np.asarray(inputs[p]).ravel() for p in pnames]).T

    def compute(inputs, outputs):
        pt = point(inputs)
        if not extrapolate and not next(iter(tables.values())).inside(pt):
            cache["pt"] = None
            own_compute(inputs, outputs)  # raises the component's own AnalysisError
            return
        d = {}
        for out, table in tables.items():
            val, der = table.evaluate(pt)
            outputs[out] = val
            d[out] = der
        cache["pt"], cache["d"] = pt, d

    def compute_partials(inputs, partials):
        pt = point(inputs)
        if cache["pt"] is None or cache["pt"].shape != pt.shape or not np.array_equal(cache["pt"], pt):
            if not extrapolate and not next(iter(tables.values())).inside(pt):
                own_partials(inputs, partials)
                return
            compute(inputs, {})
        for out, der in cache["d"].items():
            for i, p in enumerate(pnames):
                partials[out, p] = der[:, i]

    return compute, compute_partials


def fast_methods(comp):
    """(compute, compute_partials) evaluating the component's nodes at once with its own results, or
    None when the component is not one this module knows (then its own methods are used)."""
    if isinstance(comp, om.MetaModelStructuredComp):
        return _cubic_structured(comp)
    return None


def batch_tables(group) -> int:
    """Give every table component of a set-up group that `fast_methods` knows the batched compute and
    compute_partials (instance attributes, so OpenMDAO's own run_model and linearisation call them: the
    phase's path ODE, evaluated by OpenMDAO once per iteration at every path point, pays OpenMDAO's loop
    over the nodes otherwise). They are made at the first call, when the component's interpolants exist
    (after OpenMDAO's set-up of its variables), and made again after every set-up (a new configure), so
    new training data are read. Returns the number of components given them."""
    from openmdao.core.component import Component
    n = 0
    for comp in group.system_iter(recurse=True, typ=Component):
        if not isinstance(comp, om.MetaModelStructuredComp):
            continue
        _install_lazy(comp)
        n += 1
    return n


def _install_lazy(comp):
    def ensure():
        fm = fast_methods(comp)
        if fm is None:
            fm = (type(comp).compute.__get__(comp), type(comp).compute_partials.__get__(comp))
        comp.compute, comp.compute_partials = fm
        return fm

    def compute(inputs, outputs):
        ensure()[0](inputs, outputs)

    def compute_partials(inputs, partials):
        ensure()[1](inputs, partials)

    comp.compute, comp.compute_partials = compute, compute_partials
