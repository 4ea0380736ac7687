"""The AIDEA driver's design space: the flat design vector (driver-scaled) and its bounds, model units <->
driver units, the responses and their eq. 5 penalty layout, the initial points."""
from __future__ import annotations

import logging

import numpy as np

from mdo.errors import InputError
from mdo.optimize.penalty import PenaltyLayout, continuity_rule, scale as _scale, scaled_bounds

# one logger for the whole driver, as before it was split into modules
log = logging.getLogger("mdo.optimize.driver")


def _unscale(v, meta):
    if meta.get("total_scaler") is not None:
        v = v / meta["total_scaler"]
    if meta.get("total_adder") is not None:
        v = v - meta["total_adder"]
    return v


class _DesignSpace:
    """The design-space part of `mdo.optimize.driver.AIDEADriver` (a mixin of the driver's own state)."""

    def _bounds(self):
        lower, upper, self._layout = [], [], []
        i = 0
        for name, meta in self._designvars.items():
            size = meta["size"]
            lo, hi, _ = scaled_bounds(meta, size)
            # OpenMDAO marks a missing bound with inf or with its 1e30 sentinel
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
                raise InputError(f"finite lower and upper bounds expected for AIDEA, found lower={meta['lower']},"
                                 f" upper={meta['upper']}", key=f"design variable {name}")
            lower.append(lo)
            upper.append(hi)
            self._layout.append((name, slice(i, i + size)))
            i += size
        return np.concatenate(lower), np.concatenate(upper)

    def _prepare_responses(self):
        if len(self._objs) != 1:
            raise InputError(f"AIDEA needs exactly one objective, found {list(self._objs)}", key="objective")
        self._obj_name = next(iter(self._objs))
        if self._objs[self._obj_name]["size"] != 1:
            raise InputError(f"a scalar objective expected, found size {self._objs[self._obj_name]['size']}",
                             key=f"objective {self._obj_name}")
        w_beta = float(self.options["penalty_weight"])
        w_alpha = self.options["continuity_weight"]
        self.penalty = PenaltyLayout.from_meta(self._cons, w_beta if w_alpha is None else float(w_alpha), w_beta,
                                               continuity_rule(self._problem().model))

    def _current_point(self) -> np.ndarray:
        vals = self.get_design_var_values(driver_scaling=True)
        return np.concatenate([np.ravel(vals[name]) for name, _ in self._layout]).astype(float)

    def _set_x(self, x: np.ndarray) -> None:
        # _set_design_var takes model units (OpenMDAO >= 3.45 unscales in the design-var vector)
        for name, value in self._model_values(x).items():
            self._set_design_var(name, value)

    def _model_values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        return {name: _unscale(x[s], self._designvars[name]) for name, s in self._layout}

    def _initial_points(self, lower, upper) -> np.ndarray | None:
        """initial_population and include_model_point as driver-scaled rows, or None."""
        rows = []
        if self.options["include_model_point"]:
            x = self._current_point()
            clipped = np.clip(x, lower, upper)
            if not np.array_equal(x, clipped):
                log.info("AIDEA driver: the model's design point is outside the bounds; clipped")
            rows.append(clipped)
        given = self.options["initial_population"]
        if given is not None:
            total = int(lower.size)
            if isinstance(given, np.ndarray) or (isinstance(given, (list, tuple)) and given
                                                 and not isinstance(given[0], dict)):
                arr = np.atleast_2d(np.asarray(given, dtype=float))
                if arr.shape[1] != total:
                    raise InputError(f"initial_population rows of {total} values (the flat design vector) "
                                     f"expected, found shape {arr.shape}", key="initial_population")
                points = [{name: arr[k, s] for name, s in self._layout} for k in range(arr.shape[0])]
            else:
                points = list(given)
            for k, point in enumerate(points):
                if not isinstance(point, dict):
                    raise InputError(f"a dict of design-variable values expected, found {type(point).__name__}",
                                     key=f"initial_population[{k}]")
                unknown = sorted(set(point) - set(self._designvars))
                if unknown:
                    raise InputError(f"design variables among {sorted(self._designvars)} expected, found "
                                     f"{unknown}", key=f"initial_population[{k}]")
                x = self._current_point()
                for name, s in self._layout:
                    if name in point:
                        v = np.broadcast_to(np.asarray(point[name], dtype=float).ravel(), (s.stop - s.start,))
                        x[s] = _scale(v, self._designvars[name])
                rows.append(x)
        return np.vstack(rows) if rows else None
