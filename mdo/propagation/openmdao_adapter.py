"""Everything the fast ODE evaluation reads from OpenMDAO's private internals, in one place.

`FastODE` (mdo.propagation.fast_ode) and `ODEJacobian` (mdo.propagation.ode_jacobian) evaluate an
ODE group's components without `run_model`; for that they need what a set-up Problem knows about
its variables and connections, which OpenMDAO keeps in private attributes. They read it only
through the functions below, so an OpenMDAO release that renames or reshapes one of them breaks
this module alone, and loudly: every access of a private attribute goes through `_private`, which
raises `OpenMDAOInternalsError` naming the attribute and the installed OpenMDAO version, and
`check_internals()` (run by tests/test_openmdao_adapter.py) exercises every function on a small
problem against answers worked out by hand. Written against OpenMDAO 3.45.

What is read (attribute: what for):

- ``System._var_allprocs_abs2meta[io]``: absolute name -> metadata (``units``, ``shape``, ``tags``)
- ``System._var_abs2meta[io]``: the local metadata: an input's ``val`` (and ``src_indices`` before 3.45)
- ``Group.get_conn_graph().get_src_index_array(name)``: an input's source indices (3.45)
- ``System._resolver``: ``prom2abs_iter(io)`` and ``abs2prom(name, io)``, promoted <-> absolute names
- ``Group._conn_global_abs_in2out``: absolute input -> absolute source output (``_auto_ivc.*`` if none)
- ``System._var_rel_names[io]``: a component's variable names, in declaration order
- ``Component._inputs`` / ``._outputs``: a component's vectors, for a compute that needs them (ExecComp)
- ``Component._subjacs_info``: (of, wrt) absolute names -> declared partial (``shape``, ``rows``,
  ``cols``, ``val``, ``diagonal``)
- ``Component._approx_schemes``: non-empty if OpenMDAO approximates some partials (fd/cs)
"""
from __future__ import annotations

from typing import Iterator

import numpy as np
import openmdao
import openmdao.api as om

#: the OpenMDAO release the accessors below were written against
WRITTEN_FOR = "3.45"


class OpenMDAOInternalsError(RuntimeError):
    """An OpenMDAO internal that the fast ODE evaluation reads is missing or has another form."""


def _fail(what: str, detail: str) -> OpenMDAOInternalsError:
    return OpenMDAOInternalsError(
        f"OpenMDAO {openmdao.__version__}: {what} {detail}; the fast ODE evaluation reads it (written for "
        f"OpenMDAO {WRITTEN_FOR}): mdo/propagation/openmdao_adapter.py must be updated for this release")


def _private(obj, name: str):
    try:
        return getattr(obj, name)
    except AttributeError:
        raise _fail(f"{type(obj).__name__}.{name}", "does not exist") from None


def all_meta(system, io: str) -> dict:
    """Absolute name -> metadata (units, shape, tags) of every input or output (io) of the system."""
    return _private(system, "_var_allprocs_abs2meta")[io]


def local_meta(system, io: str) -> dict:
    """Absolute name -> local metadata (val, src_indices) of the system's inputs or outputs."""
    return _private(system, "_var_abs2meta")[io]


def promoted_inputs(model) -> Iterator[tuple[str, list[str]]]:
    """(promoted name, absolute names) of every promoted input of the model."""
    for prom, names in _private(model, "_resolver").prom2abs_iter("input"):
        yield prom, [names] if isinstance(names, str) else list(names)


def promoted_name(model, abs_name: str, io: str) -> str:
    """The promoted name of an absolute variable name in the model."""
    return _private(model, "_resolver").abs2prom(abs_name, io)


def connections(model) -> dict[str, str]:
    """Absolute input -> absolute source output (an ``_auto_ivc.`` output for an unconnected input)."""
    return _private(model, "_conn_global_abs_in2out")


def variable_names(comp, io: str) -> list[str]:
    """A component's input or output names relative to it, in declaration order."""
    return list(_private(comp, "_var_rel_names")[io])


def src_indices(model, abs_in: str) -> np.ndarray | None:
    """The flat source indices of an input's connection, or None if it takes its whole source.

    OpenMDAO 3.45 keeps them in its connection graph (``Group.get_conn_graph()``, whose
    ``get_src_index_array`` composes the src_indices met along the promotion path); older releases in the
    input's metadata, where 3.45 no longer has them (there, reading the metadata found none and the
    evaluator took the whole source)."""
    get_graph = getattr(model, "get_conn_graph", None)
    if get_graph is None:
        si = local_meta(model, "input").get(abs_in, {}).get("src_indices")
        return None if si is None else np.asarray(si.shaped_array(flat=True), dtype=int)
    graph = get_graph()
    try:
        arr = graph.get_src_index_array(abs_in)
    except AttributeError:
        raise _fail(f"{type(graph).__name__}.get_src_index_array", "does not exist") from None
    return None if arr is None else np.asarray(arr, dtype=int).ravel()


def vectors(comp):
    """(inputs, outputs): the component's own vectors, for a compute that needs them (ExecComp)."""
    return _private(comp, "_inputs"), _private(comp, "_outputs")


def declared_partials(comp) -> Iterator[tuple[str, str, dict]]:
    """(of, wrt, metadata) of every partial the component declared, absolute names; metadata has
    ``shape`` and, where given, ``rows``, ``cols``, ``val``, ``diagonal``."""
    for (of, wrt), meta in _private(comp, "_subjacs_info").items():
        yield of, wrt, meta


def approximated(comp) -> bool:
    """Whether OpenMDAO approximates some of the component's partials (declare_partials method fd/cs)."""
    return bool(_private(comp, "_approx_schemes"))


# ---------------------------------------------------------------------------------------- self-check

class _Probe(om.ExplicitComponent):
    def setup(self):
        self.add_input("x", val=np.ones(3), units="km", tags=["probe_tag"])
        self.add_input("k", val=2.0)
        self.add_output("y", val=np.zeros(3), units="m")
        self.declare_partials("y", "x", rows=np.arange(3), cols=np.arange(3), val=1000.0)
        self.declare_partials("y", "k")

    def compute(self, inputs, outputs):
        outputs["y"] = 1000.0 * inputs["x"] * inputs["k"]


class _ProbeFD(om.ExplicitComponent):
    def setup(self):
        self.add_input("y", val=np.zeros(2), units="ft")
        self.add_output("z", val=np.zeros(2))
        self.declare_partials("z", "y", method="fd")

    def compute(self, inputs, outputs):
        outputs["z"] = inputs["y"]


def _expect(ok: bool, what: str, detail: str) -> None:
    if not ok:
        raise _fail(what, detail)


def check_internals() -> None:
    """Every accessor above on a small set-up problem, against answers known by construction: raises
    `OpenMDAOInternalsError` naming what changed. A probe component with a promoted input in km, a
    sparse and a dense partial; a second one reading two of its outputs through src_indices in other
    units, with fd partials; an ExecComp."""
    model = om.Group()
    model.add_subsystem("a", _Probe(), promotes_inputs=["x"])
    model.add_subsystem("b", _ProbeFD())
    model.add_subsystem("c", om.ExecComp("w = 2.0 * v"))
    model.connect("a.y", "b.y", src_indices=[2, 0])
    prob = om.Problem(model=model, reports=False)
    prob.setup(check=False)
    prob.final_setup()

    meta = all_meta(model, "input")
    _expect(isinstance(meta, dict) and "a.x" in meta, "System._var_allprocs_abs2meta['input']",
            f"has no entry 'a.x' (found {sorted(meta)[:5]})")
    for key, want in (("units", "km"), ("shape", (3,))):
        _expect(key in meta["a.x"] and tuple(np.atleast_1d(meta["a.x"][key])) == tuple(np.atleast_1d(want)),
                f"System._var_allprocs_abs2meta['input']['a.x'][{key!r}]", f"is not {want!r}")
    _expect("probe_tag" in set(meta["a.x"].get("tags", ())), "System._var_allprocs_abs2meta tags",
            "do not hold a variable's tags")
    _expect(all_meta(model, "output").get("a.y", {}).get("units") == "m",
            "System._var_allprocs_abs2meta['output']", "does not give output 'a.y' in m")
    val = local_meta(model, "input").get("a.k", {}).get("val")
    _expect(val is not None and np.asarray(val).ravel().tolist() == [2.0], "System._var_abs2meta['input']['a.k']['val']",
            "is not the declared default 2.0")

    proms = dict(promoted_inputs(model))
    _expect(proms.get("x") == ["a.x"] and proms.get("a.k") == ["a.k"], "System._resolver.prom2abs_iter('input')",
            f"does not map promoted x -> [a.x], a.k -> [a.k] (found {proms})")
    _expect(promoted_name(model, "a.x", "input") == "x" and promoted_name(model, "b.z", "output") == "b.z",
            "System._resolver.abs2prom", "does not give the promoted names")

    conns = connections(model)
    _expect(conns.get("b.y") == "a.y", "Group._conn_global_abs_in2out", f"does not map b.y -> a.y ({conns})")
    _expect(str(conns.get("a.x", "")).startswith("_auto_ivc."), "Group._conn_global_abs_in2out",
            "does not map an unconnected input to an _auto_ivc output")

    comp_a, comp_b, comp_c = model.a, model.b, model.c
    _expect(variable_names(comp_a, "input") == ["x", "k"] and variable_names(comp_a, "output") == ["y"],
            "System._var_rel_names", "does not list a component's variables in declaration order")

    idx = src_indices(model, "b.y")
    _expect(idx is not None and idx.tolist() == [2, 0], "the connection graph's get_src_index_array",
            "does not give the connection's flat source indices [2, 0]")
    _expect(src_indices(model, "a.x") is None, "the connection graph's get_src_index_array",
            "is not None for an input without src_indices")

    ins, outs = vectors(comp_c)
    ins["v"] = 3.0
    comp_c.compute(ins, outs)
    _expect(float(np.asarray(outs["w"]).ravel()[0]) == 6.0, "Component._inputs/_outputs",
            "do not serve as an ExecComp's compute arguments")

    parts = {(of, wrt): m for of, wrt, m in declared_partials(comp_a)}
    sparse, dense = parts.get(("a.y", "a.x")), parts.get(("a.y", "a.k"))
    _expect(sparse is not None and dense is not None, "Component._subjacs_info",
            f"does not hold the declared partials by absolute (of, wrt) names (found {sorted(parts)})")
    _expect(tuple(sparse["shape"]) == (3, 3) and np.array_equal(sparse.get("rows"), np.arange(3))
            and np.array_equal(sparse.get("cols"), np.arange(3))
            and np.allclose(np.asarray(sparse.get("val"), dtype=float), 1000.0),
            "Component._subjacs_info[...]", "does not give a sparse partial's shape, rows, cols and val")
    _expect(tuple(dense["shape"]) == (3, 1) and dense.get("rows") is None, "Component._subjacs_info[...]",
            "does not give a dense partial's shape (3, 1) without rows")
    _expect(not approximated(comp_a) and approximated(comp_b), "Component._approx_schemes",
            "does not tell a component with fd partials from one without")
