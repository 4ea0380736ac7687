"""The batched structured-table interpolation of the fast ODE evaluator (mdo.propagation.table_kernels)
against OpenMDAO's own MetaModelStructuredComp / InterpND ('cubic'): values and partials, inside the grid
and extrapolated, 1 to 3 dimensions; the FastODE and its exact Jacobian of a group holding such a table
against the same group run by OpenMDAO (run_model, compute_totals); the out-of-grid error of a table that
does not extrapolate."""
import numpy as np
import openmdao.api as om
import pytest
from openmdao.components.interp_util.interp import InterpND

from mdo.propagation.fast_ode import FastODE
from mdo.propagation.ode_jacobian import ODEJacobian
from mdo.propagation.table_kernels import CubicTable, fast_methods


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.mark.parametrize("dims", [(6,), (10, 7), (5, 6, 4)])
def test_cubic_table_matches_openmdao_inside_and_extrapolated(dims):
    rng = np.random.default_rng(len(dims))
    grid = [np.sort(rng.uniform(0.0, 10.0, n)) for n in dims]
    values = rng.normal(size=dims) * 100.0
    ref = InterpND(method="cubic", points=grid, values=values, extrapolate=True)
    # points inside and up to 20 % of the span beyond either end in every dimension
    X = np.column_stack([rng.uniform(g[0] - 0.2 * (g[-1] - g[0]), g[-1] + 0.2 * (g[-1] - g[0]), 60)
                         for g in grid])
    want = ref._interpolate(X)
    dwant = ref._d_dx
    got, dgot = CubicTable(grid, values).evaluate(X)
    assert got.shape == (60,) and dgot.shape == (60, len(dims))
    assert _rel(got, want) < 1e-13
    for j in range(len(dims)):
        assert _rel(dgot[:, j], dwant[:, j]) < 1e-12


def test_cubic_table_is_not_linear_interpolation():
    # the weights are the natural spline's, not the hat functions': off the knots a cubic's data differ
    g = np.linspace(0.0, 4.0, 5)
    v = g ** 3
    got, _ = CubicTable([g], v).evaluate(np.array([[1.5]]))
    lin = 0.5 * (1.0 + 8.0)
    assert abs(got[0] - lin) > 0.5
    assert abs(got[0] - InterpND(method="cubic", points=[g], values=v)._interpolate(np.array([[1.5]]))[0]) < 1e-12


def _table_comp(nn, extrapolate=True):
    mach = np.linspace(0.0, 1.8, 10)
    h = np.linspace(0.0, 7.0e4, 8)
    M, H = np.meshgrid(mach, h, indexing="ij")
    thrust = 3.0e4 * (1.0 + 0.3 * np.sin(2.0 * M)) * np.exp(-H / 4.0e4) + 50.0 * M * H / 1.0e4
    c = om.MetaModelStructuredComp(vec_size=nn, extrapolate=extrapolate, method="cubic")
    c.add_input("mach", val=np.ones(nn), training_data=mach)
    c.add_input("h", val=np.ones(nn), training_data=h, units="ft")
    c.add_output("thrust", val=np.ones(nn), training_data=thrust, units="lbf")
    return c


class _Accel(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("thrust", np.ones(nn), units="N")
        self.add_input("m", np.ones(nn), units="kg")
        self.add_output("a", np.ones(nn), units="m/s**2")
        ar = np.arange(nn)
        self.declare_partials("a", ["thrust", "m"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["a"] = inputs["thrust"] / inputs["m"]

    def compute_partials(self, inputs, partials):
        partials["a", "thrust"] = 1.0 / inputs["m"]
        partials["a", "m"] = -inputs["thrust"] / inputs["m"] ** 2


class _TableODE(om.Group):
    """A table between two explicit components: h in m -> ft for the table, thrust -> an acceleration."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)
        self.options.declare("extrapolate", default=True)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_subsystem("table", _table_comp(nn, self.options["extrapolate"]), promotes_inputs=["mach", "h"])
        self.add_subsystem("acc", _Accel(num_nodes=nn), promotes_inputs=["m"], promotes_outputs=["a"])
        self.connect("table.thrust", "acc.thrust")
        self.set_input_defaults("h", np.full(nn, 1000.0), units="m")


def test_fast_methods_equal_the_components_own():
    nn = 9
    p = om.Problem(reports=False)
    comp = p.model.add_subsystem("t", _table_comp(nn))
    p.setup()
    p.final_setup()
    fm = fast_methods(comp)
    assert fm is not None
    rng = np.random.default_rng(3)
    for _ in range(3):
        ins = {"mach": rng.uniform(-0.2, 2.0, nn), "h": rng.uniform(-3.0e3, 8.0e4, nn)}
        own, fast = {}, {}
        comp.compute(ins, own)
        fm[0](ins, fast)
        assert _rel(fast["thrust"], own["thrust"]) < 1e-13
        pown, pfast = {}, {}
        comp.compute_partials(ins, pown)
        fm[1](ins, pfast)
        assert set(pfast) == set(pown) == {("thrust", "mach"), ("thrust", "h")}
        for k in pown:
            assert _rel(pfast[k], pown[k]) < 1e-12
    # compute_partials at a point other than the last compute's: the partials of that point
    a = {"mach": np.full(nn, 0.5), "h": np.full(nn, 1.0e4)}
    b = {"mach": np.full(nn, 1.5), "h": np.full(nn, 5.0e4)}
    fm[0](a, {})
    pb, pown = {}, {}
    fm[1](b, pb)
    comp.compute(b, {})
    comp.compute_partials(b, pown)
    assert _rel(pb["thrust", "mach"], pown["thrust", "mach"]) < 1e-12


def test_other_methods_are_left_to_the_component():
    c = om.MetaModelStructuredComp(vec_size=3, method="slinear")
    c.add_input("x", val=np.ones(3), training_data=np.linspace(0.0, 1.0, 5))
    c.add_output("y", val=np.ones(3), training_data=np.linspace(0.0, 1.0, 5) ** 2)
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", c)
    p.setup()
    p.final_setup()
    assert fast_methods(c) is None
    assert fast_methods(om.ExecComp("y = 2 * x")) is None


def test_fast_ode_and_its_jacobian_against_openmdao():
    nn = 7
    rng = np.random.default_rng(5)
    mach, h, m = rng.uniform(0.1, 1.9, nn), rng.uniform(0.0, 2.1e4, nn), rng.uniform(1.0e4, 2.0e4, nn)
    ev = FastODE(_TableODE, {}, nn)
    step = next(st for st in ev.steps if st.comp.pathname.endswith("table"))
    assert step.compute is not step.comp.compute  # the batched path is the one in use
    for name, v in (("mach", mach), ("h", h), ("m", m)):
        ev.set_input(name, v)
    ev.evaluate()
    p = om.Problem(_TableODE(num_nodes=nn), reports=False)
    p.setup(force_alloc_complex=True)
    p.set_val("mach", mach)
    p.set_val("h", h, units="m")
    p.set_val("m", m)
    p.run_model()
    assert _rel(ev.output("a"), p.get_val("a")) < 1e-13
    jac = ODEJacobian(ev, FastODE(_TableODE, {}, nn + 1), ["mach", "h", "m"], ["a"])
    dF = jac.evaluate()                                           # (1, ncol, nn)
    tot = p.compute_totals(of=["a"], wrt=["mach", "h", "m"])
    for name in ("mach", "h", "m"):
        want = np.diag(tot["a", name])
        got = dF[0, jac.columns[name].start]
        assert _rel(got, want) < 1e-10, name


def test_table_without_extrapolation_raises_the_components_error_outside():
    from openmdao.core.analysis_error import AnalysisError
    nn = 4
    ev = FastODE(_TableODE, {"extrapolate": False}, nn)
    ev.set_input("mach", np.array([0.5, 0.9, 1.2, 1.7]))
    ev.set_input("h", np.array([100.0, 2000.0, 8000.0, 15000.0]))
    ev.set_input("m", np.full(nn, 1.0e4))
    ev.evaluate()
    assert np.all(np.isfinite(ev.output("a")))
    ev.set_input("mach", np.array([0.5, 0.9, 1.2, 2.5]))
    with pytest.raises(AnalysisError, match="out of bounds"):
        ev.evaluate()


def test_phase_path_ode_tables_are_batched_and_agree_with_the_class_methods():
    """A Phase's path ODE (run by OpenMDAO) gets the batched methods on its table component; its outputs and
    total derivatives at the path points equal those of the component's class methods."""
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory

    def build():
        traj = Trajectory(transcription="multiple")
        ph = Phase(_TableODE, num_segments=2, num_control_nodes=3, steps_per_segment=2, method="rk4")
        ph.add_state("v", rate_source="a", units="m/s", fix_initial=True, ref=100.0)
        ph.add_control("mach", lower=0.0, upper=2.0, val=0.8)
        ph.add_control("h", lower=0.0, upper=3.0e4, val=5000.0, units="m")
        ph.add_parameter("m", 1.0e4, units="kg")
        ph.set_segment_duration_bounds(1.0, 20.0)
        ph.add_objective("time")
        traj.add_phase("phase0", ph)
        p = om.Problem(model=traj, reports=False)
        p.setup()
        p.set_val("phase0.design.t_duration", [5.0, 7.0])
        p.set_val("phase0.design.controls:mach", np.array([[0.3, 0.9, 1.4], [1.4, 1.9, 2.2]]))
        return p

    p = build()
    p.run_model()
    comp = p.model.phase0.ode.table
    assert "compute" in vars(comp) and vars(comp)["compute"].__name__ == "compute"
    got = p.get_val("phase0.ode.table.thrust").copy()
    J = p.compute_totals(of=["phase0.ode.table.thrust"], wrt=["phase0.design.controls:mach"])
    # the same model with the class's own methods
    q = build()
    own = q.model.phase0.ode.table
    own.compute = type(own).compute.__get__(own)
    own.compute_partials = type(own).compute_partials.__get__(own)
    q.run_model()
    want = q.get_val("phase0.ode.table.thrust")
    Jw = q.compute_totals(of=["phase0.ode.table.thrust"], wrt=["phase0.design.controls:mach"])
    assert _rel(got, want) < 1e-13
    key = ("phase0.ode.table.thrust", "phase0.design.controls:mach")
    assert _rel(J[key], Jw[key]) < 1e-12


def test_cubic_table_takes_complex_steps():
    # complex-step derivatives through the batched table equal its analytic ones (the sensitivities'
    # complex-step checks run through it)
    rng = np.random.default_rng(1)
    grid = [np.sort(rng.uniform(0.0, 10.0, 6)), np.sort(rng.uniform(0.0, 5.0, 7))]
    table = CubicTable(grid, rng.normal(size=(6, 7)))
    X = np.column_stack([rng.uniform(-1.0, 11.0, 5), rng.uniform(-1.0, 6.0, 5)])
    v, d = table.evaluate(X)
    for j in range(2):
        Xc = X.astype(complex)
        Xc[:, j] += 1e-30j
        vc, _ = table.evaluate(Xc)
        assert np.allclose(vc.imag / 1e-30, d[:, j], rtol=1e-12, atol=1e-12 * np.max(np.abs(d)))
        assert np.allclose(vc.real, v, rtol=1e-14, atol=1e-14 * np.max(np.abs(v)))


def test_a_subclass_with_its_own_compute_keeps_it():
    class Scaled(om.MetaModelStructuredComp):
        def compute(self, inputs, outputs):
            super().compute(inputs, outputs)
            outputs["thrust"] = 2.0 * outputs["thrust"]

    nn = 3
    mach = np.linspace(0.0, 1.8, 5)
    c = Scaled(vec_size=nn, extrapolate=True, method="cubic")
    c.add_input("mach", val=np.ones(nn), training_data=mach)
    c.add_output("thrust", val=np.ones(nn), training_data=mach ** 2)
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", c)
    p.setup()
    p.final_setup()
    assert fast_methods(c) is None
