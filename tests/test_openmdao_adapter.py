"""The OpenMDAO internals that the fast ODE evaluation reads (mdo/propagation/openmdao_adapter.py).

The first test is the upgrade guard: on the installed OpenMDAO, every accessor gives the answers
known by construction of a small problem. An OpenMDAO release that renames or reshapes one of the
attributes fails it with a message naming the attribute and the version.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import openmdao
import openmdao.api as om
import pytest

from mdo.propagation import openmdao_adapter as omi
from mdo.propagation.fast_ode import FastODE

PROPAGATION = Path(omi.__file__).parent


def test_the_installed_openmdao_has_the_internals_the_fast_ode_reads():
    omi.check_internals()


def test_a_missing_internal_names_the_attribute_and_the_openmdao_version():
    with pytest.raises(omi.OpenMDAOInternalsError) as err:
        omi.connections(object())
    msg = str(err.value)
    assert "object._conn_global_abs_in2out does not exist" in msg
    assert f"OpenMDAO {openmdao.__version__}" in msg and "openmdao_adapter.py" in msg


def test_an_internal_of_another_form_is_named(monkeypatch):
    """As if a release kept the attribute but gave the connection map another form."""
    monkeypatch.setattr(omi, "connections", lambda model: {})
    with pytest.raises(omi.OpenMDAOInternalsError, match=r"OpenMDAO .*: Group\._conn_global_abs_in2out does "
                                                       r"not map b\.y -> a\.y"):
        omi.check_internals()


def test_the_propagation_modules_read_openmdao_internals_only_through_the_adapter():
    """No other module of mdo/propagation touches a private attribute of an OpenMDAO object: the
    names the adapter documents, on anything but `self`."""
    private = ("_var_allprocs_abs2meta", "_var_abs2meta", "_resolver", "_conn_global_abs_in2out",
               "_var_rel_names", "_inputs", "_outputs", "_subjacs_info", "_approx_schemes")
    pattern = re.compile(r"(\w+)\.(" + "|".join(private) + r")\b")
    found = []
    for path in PROPAGATION.glob("*.py"):
        if path.name == "openmdao_adapter.py":
            continue
        for no, line in enumerate(path.read_text().splitlines(), 1):
            found += [f"{path.name}:{no}: {m.group(0)}" for m in pattern.finditer(line) if m.group(1) != "self"]
    assert not found, found


class _Two(om.ExplicitComponent):
    def setup(self):
        self.add_input("x", val=np.zeros(2), units="km")
        self.add_output("y", val=np.zeros(2), units="m")

    def compute(self, inputs, outputs):
        outputs["y"] = 1000.0 * inputs["x"]


def test_fast_ode_through_the_adapter_gives_run_model_s_answer():
    """The evaluator built from the adapter's answers: a unit conversion and src_indices between
    components, an ExecComp driven through its vectors; values equal to run_model's."""
    class ODE(om.Group):
        def initialize(self):
            self.options.declare("num_nodes", types=int)

        def setup(self):
            self.add_subsystem("a", _Two(), promotes_inputs=["x"])
            self.add_subsystem("b", om.ExecComp("z = 3.0 * y + 1.0", y={"shape": 2, "units": "ft"},
                                                z={"shape": 2}), promotes_outputs=["z"])
            self.connect("a.y", "b.y", src_indices=[1, 0])

    fast = FastODE(ODE, {}, 2)
    x = np.array([0.25, -1.5])
    fast.set_input("x", x)
    fast.evaluate()
    prob = om.Problem(ODE(num_nodes=2), reports=False)
    prob.setup()
    prob.set_val("x", x, units="km")
    prob.run_model()
    assert np.allclose(fast.output("z"), prob.get_val("z"), rtol=1e-14)
    # by hand: y in ft of the swapped nodes
    assert np.allclose(fast.output("z"), 3.0 * 1000.0 * x[::-1] / 0.3048 + 1.0, rtol=1e-14)
