"""FMUComponent on the engine FMUs (FMI 3 arrays, FMI 2 scalar; ME and CS) and on a CS-only
Van der Pol FMU: values against the numpy oracle, derivatives, partials, bad input."""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from scipy.integrate import solve_ivp

from disciplines.propulsion import AB_BASELINE, AB_FMU_PARAMETERS, AirbreathingEngine
from engine_oracle import AirbreathingEngine as NumpyEngine
from engine_oracle import engine
from helpers import run_component
from mdo import fmu_build
from mdo.errors import FMUError, InputError
from mdo.fmu import FMUComponent, FMUOutputError

VDP_SRC = Path(__file__).resolve().parent / "fmus" / "vanderpol"
SCALAR3_SRC = Path(__file__).resolve().parent / "fmus" / "scalar3"
RENAME = {"altitude": "h", "fuel_flow": "mdot"}
OUTS = ("thrust", "mdot", "isp")
INS = ("h", "mach", "throttle")


@pytest.fixture(scope="module")
def vdp_fmu(tmp_path_factory):
    return fmu_build.build_dir(VDP_SRC, tmp_path_factory.mktemp("vdp"))[0]


@pytest.fixture(scope="module")
def scalar3_fmu(tmp_path_factory):
    return fmu_build.build_dir(SCALAR3_SRC, tmp_path_factory.mktemp("scalar3"))[0]


def grid():
    """A grid over the valid ranges of the air-breathing phase and beyond (all atmosphere regions)."""
    h = np.array([-8e3, -1e3, 0.0, 4e3, 11e3, 15e3, 20.063e3, 26e3, 30e3, 47.35e3, 60e3, 85e3, 90e3, 110e3, 124e3, 140e3])
    mach = np.array([0.2, 1.0, 2.5, 4.0, 5.5, 8.0])
    tau = np.array([0.0, 0.4, 0.8, 1.0])
    H, M, T = np.meshgrid(h, mach, tau, indexing="ij")
    return H.ravel(), M.ravel(), T.ravel()


def run(comp, values):
    return run_component(comp, values, name="c")


def partials_rel_error(data) -> float:
    """Largest ||J_analytic - J_check|| / ||J_check|| over all declared pairs."""
    worst = 0.0
    for comp in data.values():
        for pair in comp.values():
            if pair.get("J_fwd") is None or pair.get("J_fd") is None:
                continue
            ref = np.linalg.norm(pair["J_fd"])
            err = np.linalg.norm(pair["J_fwd"] - pair["J_fd"])
            worst = max(worst, err / ref if ref > 0 else err)
    return worst


# ---------------------------------------------------------------------------------------------
# values


@pytest.mark.parametrize("version,interface", [("3.0", "ME"), ("3.0", "CS"), ("2.0", "ME"), ("2.0", "CS")])
def test_outputs_equal_numpy_oracle(version, interface, fmu3, fmu2):
    h, m, t = grid()
    comp = FMUComponent(fmu=str(fmu3 if version == "3.0" else fmu2), num_nodes=h.size, interface=interface,
                        variables=RENAME)
    prob = run(comp, dict(h=h, mach=m, throttle=t))
    assert comp.instance.kind == interface and comp.instance.array_mode == (version == "3.0")
    ref, _ = engine(h, m, t)
    for name, r in zip(OUTS, ref):
        np.testing.assert_allclose(prob.get_val(name), r, rtol=1e-12, atol=1e-300, err_msg=name)
    assert np.count_nonzero(ref[0]) > 0.7 * h.size  # the comparison is not on zeros


def test_fmi2_and_fmi3_agree(fmu3, fmu2):
    rng = np.random.default_rng(11)
    nn = 300
    vals = dict(h=rng.uniform(0, 40e3, nn), mach=rng.uniform(0.3, 7, nn), throttle=rng.uniform(0.8, 1, nn))
    p3 = run(FMUComponent(fmu=str(fmu3), num_nodes=nn, variables=RENAME), vals)
    p2 = run(FMUComponent(fmu=str(fmu2), num_nodes=nn, variables=RENAME), vals)
    for name in OUTS:
        np.testing.assert_allclose(p3.get_val(name), p2.get_val(name), rtol=1e-15, atol=0)


@pytest.mark.parametrize("version", ["3.0", "2.0"])
def test_airbreathing_engine_is_the_fmu_and_matches_oracle(version):
    h, m, t = grid()
    nn = h.size
    prob = run(AirbreathingEngine(nn, fmi_version=version, preset="baseline", k_tau=0.3), dict(h=h, mach=m, throttle=t))
    ref = run(NumpyEngine(nn, preset="baseline", k_tau=0.3), dict(h=h, mach=m, throttle=t))
    comp = prob.model.c
    assert isinstance(comp, FMUComponent) and comp.instance.version == int(version[0])
    for name in OUTS:
        np.testing.assert_allclose(prob.get_val(name), ref.get_val(name), rtol=1e-12, atol=1e-300)
    # the engine scale reaches the FMU as a parameter
    assert prob.get_val("mdot")[-1] == pytest.approx(AB_BASELINE["mdot_max"])


def test_compute_on_plain_dicts_at_several_sizes(fmu3, fmu2):
    """The fast ODE evaluator calls compute(dict, dict); one instance per batch size."""
    rng = np.random.default_rng(3)
    for path in (fmu3, fmu2):
        for nn in (1, 7, 64):
            comp = FMUComponent(fmu=str(path), num_nodes=nn, variables=RENAME)
            prob = om.Problem(reports=False)
            prob.model.add_subsystem("c", comp)
            prob.setup()
            prob.final_setup()
            ins = dict(h=rng.uniform(0, 30e3, nn), mach=rng.uniform(0.5, 6, nn), throttle=rng.uniform(0.8, 1, nn))
            outs = {}
            comp.compute(ins, outs)
            ref, _ = engine(ins["h"], ins["mach"], ins["throttle"])
            for name, r in zip(OUTS, ref):
                np.testing.assert_allclose(outs[name], r, rtol=1e-12)
            first = outs["thrust"]
            comp.compute({k: v[::-1].copy() for k, v in ins.items()}, outs)
            assert first is not outs["thrust"]  # results never alias the component's buffers
            np.testing.assert_allclose(outs["thrust"], ref[0][::-1], rtol=1e-12)
            prob.cleanup()


def test_units_map_converts(fmu3):
    nn = 4
    h = np.array([5.0, 10.0, 20.0, 25.0])
    comp = FMUComponent(fmu=str(fmu3), num_nodes=nn,
                        variables={"altitude": {"name": "alt", "units": "km"}, "thrust": {"units": "kN"}})
    prob = run(comp, dict(alt=h, mach=np.full(nn, 2.0), throttle=np.ones(nn)))
    ref, jac = engine(h * 1e3, 2.0, 1.0)
    np.testing.assert_allclose(prob.get_val("thrust"), ref[0] / 1e3, rtol=1e-12)
    totals = prob.compute_totals(of=["thrust"], wrt=["alt"])
    np.testing.assert_allclose(np.diag(totals["thrust", "alt"]), jac[0][0], rtol=1e-10)  # kN/km = N/m


# ---------------------------------------------------------------------------------------------
# derivatives


def _low_level(path, version, nn, h, m, t):
    d = tempfile.mkdtemp(prefix="mdo-test-")
    md = read_model_description(str(path))
    extract(str(path), d)
    ident = md.modelExchange.modelIdentifier
    return md, d, (FMU3Model if version == 3 else FMU2Model)(guid=md.guid, unzipDirectory=d, modelIdentifier=ident)


def test_fmi3_directional_and_adjoint_derivatives_match_central_differences(fmu3):
    rng = np.random.default_rng(5)
    nn = 6
    h, m, t = rng.uniform(1e3, 35e3, nn), rng.uniform(0.5, 7, nn), rng.uniform(0.5, 1, nn)
    md, d, f = _low_level(fmu3, 3, nn, h, m, t)
    try:
        f.instantiate(logMessage=lambda *a: None)
        f.enterConfigurationMode()
        f.setUInt64([1], [nn])
        f.exitConfigurationMode()
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.updateDiscreteStates()
        f.enterContinuousTimeMode()
        x0 = np.concatenate([h, m, t])

        def outputs(x):
            f.setFloat64([2, 3, 4], list(x))
            return np.array(f.getFloat64([5, 6, 7], 3 * nn))

        J = np.zeros((3 * nn, 3 * nn))
        for c in range(3 * nn):
            step = 1e-6 * max(1.0, abs(x0[c]))
            xp, xm = x0.copy(), x0.copy()
            xp[c] += step
            xm[c] -= step
            J[:, c] = (outputs(xp) - outputs(xm)) / (2 * step)
        outputs(x0)
        seed = rng.normal(size=3 * nn)
        dd = np.array(f.getDirectionalDerivative([5, 6, 7], [2, 3, 4], list(seed), 3 * nn))
        np.testing.assert_allclose(dd, J @ seed, rtol=1e-6, atol=1e-6 * np.abs(J @ seed).max())
        wbar = rng.normal(size=3 * nn)
        adj = np.array(f.getAdjointDerivative([5, 6, 7], [2, 3, 4], list(wbar), 3 * nn))
        np.testing.assert_allclose(adj, J.T @ wbar, rtol=1e-6, atol=1e-6 * np.abs(J.T @ wbar).max())
        # adjoint is the exact transpose of the directional derivative
        assert wbar @ dd == pytest.approx(adj @ seed, rel=1e-13)
        f.terminate()
    finally:
        f.freeInstance()
        shutil.rmtree(d)


def test_fmi2_directional_derivative_matches_central_differences(fmu2):
    md, d, f = _low_level(fmu2, 2, 1, None, None, None)
    try:
        f.instantiate()
        f.setupExperiment()
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.newDiscreteStates()
        f.enterContinuousTimeMode()
        for x0 in ([8e3, 1.7, 0.9], [22e3, 4.6, 1.0], [65e3, 7.0, 0.3]):
            x0 = np.array(x0)

            def outputs(x):
                f.setReal([0, 1, 2], list(x))
                return np.array(f.getReal([3, 4, 5]))

            for c in range(3):
                step = 1e-6 * max(1.0, abs(x0[c]))
                xp, xm = x0.copy(), x0.copy()
                xp[c] += step
                xm[c] -= step
                fd = (outputs(xp) - outputs(xm)) / (2 * step)
                outputs(x0)
                dd = np.array(f.getDirectionalDerivative([3, 4, 5], [c], [1.0]))
                np.testing.assert_allclose(dd, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
        f.terminate()
    finally:
        f.freeInstance()
        shutil.rmtree(d)


@pytest.mark.parametrize("version,interface", [("3.0", "ME"), ("3.0", "CS"), ("2.0", "ME"), ("2.0", "CS")])
def test_check_partials(version, interface, fmu3, fmu2):
    rng = np.random.default_rng(21)
    # away from the US76 layer breaks, where the exact model's slope jumps
    h = np.array([2e3, 6e3, 9e3, 14e3, 17e3, 24e3, 28e3, 40e3, 60e3, 100e3])
    nn = h.size
    comp = FMUComponent(fmu=str(fmu3 if version == "3.0" else fmu2), num_nodes=nn, interface=interface,
                        variables=RENAME)
    prob = run(comp, dict(h=h, mach=rng.uniform(0.5, 8, nn), throttle=rng.uniform(0.5, 1, nn)))
    data = prob.check_partials(method="fd", form="central", step=1e-6, step_calc="rel_element", out_stream=None)
    assert partials_rel_error(data) < 1e-6
    # and the declared sparsity is the true one: fuel flow depends on the throttle only
    assert set(data["c"]) >= {("mdot", "throttle"), ("thrust", "h"), ("isp", "mach")}
    assert ("mdot", "h") not in comp._declared_partials_patterns


def test_partials_equal_oracle_jacobian(fmu3):
    h, m, t = grid()
    nn = h.size
    prob = run(FMUComponent(fmu=str(fmu3), num_nodes=nn, variables=RENAME), dict(h=h, mach=m, throttle=t))
    _, jac = engine(h, m, t)
    J = prob.compute_totals(of=list(OUTS), wrt=list(INS))
    for r, of in enumerate(OUTS):
        for c, wrt in enumerate(INS):
            np.testing.assert_allclose(np.diag(J[of, wrt]), jac[r][c], rtol=1e-10,
                                       atol=1e-12 * (np.abs(jac[r][c]).max() + 1e-300), err_msg=f"{of}/{wrt}")


def test_complex_step_through_the_fmu(fmu3, fmu2):
    """Complex step on a model containing the FMU gives the analytic partials (via the FMU derivatives)."""
    rng = np.random.default_rng(4)
    nn = 5
    for path in (fmu3, fmu2):
        prob = run(FMUComponent(fmu=str(path), num_nodes=nn, variables=RENAME),
                   dict(h=rng.uniform(3e3, 30e3, nn), mach=rng.uniform(1, 6, nn), throttle=rng.uniform(0.8, 1, nn)))
        data = prob.check_partials(method="cs", out_stream=None)
        assert partials_rel_error(data) < 1e-12


def test_parameter_as_design_input(fmu3):
    """mdot_max (the engine scale) as an OpenMDAO input: thrust is linear in it."""
    nn = 4
    comp = FMUComponent(fmu=str(fmu3), num_nodes=nn, variables=RENAME, parameter_inputs=["mdot_max"],
                        parameters={"mdot_max": 40.0})
    vals = dict(h=np.array([5e3, 10e3, 15e3, 20e3]), mach=np.array([1.2, 2.0, 3.0, 4.1]), throttle=np.ones(nn))
    prob = run(comp, vals)
    ref, _ = engine(vals["h"], vals["mach"], 1.0, {"mdot_max": 40.0})
    np.testing.assert_allclose(prob.get_val("thrust"), ref[0], rtol=1e-12)
    prob.set_val("mdot_max", 55.0)
    prob.run_model()
    ref55, _ = engine(vals["h"], vals["mach"], 1.0, {"mdot_max": 55.0})
    np.testing.assert_allclose(prob.get_val("thrust"), ref55[0], rtol=1e-12)
    J = prob.compute_totals(of=["thrust", "mdot"], wrt=["mdot_max"])
    np.testing.assert_allclose(J["thrust", "mdot_max"].ravel(), ref55[0] / 55.0, rtol=1e-7)
    np.testing.assert_allclose(J["mdot", "mdot_max"].ravel(), 1.0, rtol=1e-7)
    # complex step w.r.t. the parameter input works too (central difference inside)
    data = prob.check_partials(method="cs", out_stream=None)
    assert partials_rel_error(data) < 1e-6


@pytest.mark.parametrize("version", ["3.0", "2.0"])
def test_finite_difference_fallback_matches_derivatives(version, fmu3, fmu2):
    rng = np.random.default_rng(9)
    nn = 8
    path = str(fmu3 if version == "3.0" else fmu2)
    vals = dict(h=rng.uniform(3e3, 30e3, nn), mach=rng.uniform(1, 6, nn), throttle=rng.uniform(0.8, 1, nn))
    exact = run(FMUComponent(fmu=path, num_nodes=nn, variables=RENAME), vals)
    approx = run(FMUComponent(fmu=path, num_nodes=nn, variables=RENAME, use_directional_derivatives=False), vals)
    assert not approx.model.c.instance.provides_dd
    Je = exact.compute_totals(of=list(OUTS), wrt=list(INS))
    Ja = approx.compute_totals(of=list(OUTS), wrt=list(INS))
    for key in Je:
        scale = np.abs(Je[key]).max() + 1e-300
        assert np.abs(Ja[key] - Je[key]).max() / scale < 1e-6, key
    # colored: once the sparsity is known, a Jacobian costs a few evaluations, not 2 per column
    comp = approx.model.c
    calls = []
    original = comp.instance.evaluate
    comp.instance.evaluate = lambda: (calls.append(1), original())[1]
    approx.set_val("mach", vals["mach"] * 1.01)
    approx.run_model()
    calls.clear()
    approx.compute_totals(of=list(OUTS), wrt=list(INS))
    assert len(calls) <= 2 * 3 + 1 < 2 * 3 * nn


def test_ode_group_with_the_fmu_passes_check_partials_and_totals():
    from disciplines.ode import SpaceplaneODE

    rng = np.random.default_rng(17)
    nn = 4
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=nn, mode="airbreathing"), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    engine_comp = next(s for s in prob.model.system_iter(recurse=True, typ=FMUComponent))
    assert engine_comp.instance.array_mode
    r_e = 6378137.0
    prob.set_val("r", r_e + rng.uniform(6e3, 25e3, nn))
    prob.set_val("v", rng.uniform(400, 1000, nn))
    prob.set_val("gamma", rng.uniform(0.0, 0.2, nn))
    prob.set_val("m", rng.uniform(2.0e5, 2.4e5, nn))
    prob.set_val("alpha", rng.uniform(0.02, 0.1, nn))
    prob.set_val("throttle", rng.uniform(0.8, 1.0, nn))
    prob.run_model()
    assert np.all(prob.get_val("thrust") > 1e5)
    data = prob.check_partials(method="cs", out_stream=None)
    assert partials_rel_error(data) < 1e-6
    # totals through the FMU against finite differences of the whole group (independent of the FMU derivatives)
    of = ["r_dot", "v_dot", "gamma_dot", "m_dot"]
    wrt = ["r", "v", "alpha", "throttle"]
    tot = prob.check_totals(of=of, wrt=wrt, method="fd", form="central", step=1e-6, step_calc="rel_element",
                            out_stream=None)
    worst = 0.0
    for key, d in tot.items():
        ref = np.linalg.norm(d["J_fd"])
        if ref > 0:
            worst = max(worst, np.linalg.norm(d["J_fwd"] - d["J_fd"]) / ref)
    assert worst < 1e-6


# ---------------------------------------------------------------------------------------------
# a CS-only FMU that nobody wrote for the engine: forced Van der Pol, stepped with doStep


@pytest.mark.parametrize("mu,u", [(1.0, 0.0), (2.5, 0.4)])
def test_vanderpol_cs_only_against_solve_ivp(vdp_fmu, mu, u):
    dt, steps = 0.05, 200
    comp = FMUComponent(fmu=str(vdp_fmu), num_nodes=1, step_size=dt, parameters={"mu": mu})
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("vdp", comp, promotes=["*"])
    prob.setup()
    assert comp.instance.kind == "CS" and not comp.instance.provides_dd
    prob.set_val("u", u)
    xs = []
    for _ in range(steps):
        prob.run_model()
        xs.append([prob.get_val("x0")[0], prob.get_val("x1")[0]])
    xs = np.array(xs)

    def rhs(t, x):
        return [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0] + u]

    t_eval = dt * np.arange(1, steps + 1)
    sol = solve_ivp(rhs, (0, t_eval[-1]), [2.0, 0.0], t_eval=t_eval, rtol=1e-11, atol=1e-12, method="DOP853")
    np.testing.assert_allclose(xs, sol.y.T, atol=1e-7)
    assert comp.instance.time == pytest.approx(t_eval[-1])
    prob.cleanup()


def test_stateful_cs_fmu_refuses_node_loop(vdp_fmu, private_tmp):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("vdp", FMUComponent(fmu=str(vdp_fmu), num_nodes=3))
    with pytest.raises(FMUError, match="num_nodes=1"):
        prob.setup()
    assert list(private_tmp.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# bad input: a clear error naming the file and the problem; nothing left in temp folders


def _setup(path, **opts):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", FMUComponent(fmu=str(path), **opts), promotes=["*"])
    prob.setup()
    return prob


def test_missing_file(private_tmp):
    with pytest.raises(FMUError, match=r"no_such\.fmu.*not found"):
        _setup("no_such.fmu")
    assert list(private_tmp.iterdir()) == []


def test_not_a_zip(tmp_path, private_tmp):
    bad = tmp_path / "fake.fmu"
    bad.write_text("not a zip")
    with pytest.raises(FMUError, match=r"fake\.fmu.*not a zip"):
        _setup(bad)
    assert list(private_tmp.iterdir()) == []


def _rezip(src, dst, drop=(), edit_md=None):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(p) for p in drop):
                continue
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and edit_md:
                data = edit_md(data.decode()).encode()
            zout.writestr(item, data)
    return dst


def test_no_binary_for_this_platform(fmu3, tmp_path, private_tmp):
    src_only = _rezip(fmu3, tmp_path / "sources_only.fmu", drop=("binaries/",))
    with pytest.raises(FMUError, match=r"sources_only\.fmu.*no binary for this platform.*no binaries at all.*sources"):
        _setup(src_only)
    # binaries for another platform only: the message lists them
    other = tmp_path / "windows_only.fmu"
    with zipfile.ZipFile(fmu3) as zin, zipfile.ZipFile(other, "w") as zout:
        for item in zin.infolist():
            name = item.filename.replace("x86_64-linux/engine_surrogate.so", "x86_64-windows/engine_surrogate.dll")
            zout.writestr(name, zin.read(item.filename))
    with pytest.raises(FMUError, match=r"binaries for: x86_64-windows"):
        _setup(other)
    assert list(private_tmp.iterdir()) == []


def test_unsupported_fmi_version(fmu2, tmp_path, private_tmp):
    old = _rezip(fmu2, tmp_path / "fmi1.fmu", edit_md=lambda s: s.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    with pytest.raises(FMUError, match=r"fmi1\.fmu.*unsupported FMI version '1\.0'"):
        _setup(old)
    assert list(private_tmp.iterdir()) == []


def test_unknown_variable_lists_close_names(fmu3, private_tmp):
    with pytest.raises(FMUError, match=r"engine_surrogate\.fmu.*'thrst'.*close names: thrust"):
        _setup(fmu3, variables={"thrst": "T"})
    with pytest.raises(FMUError, match=r"'mdotmax'.*mdot_max"):
        _setup(fmu3, parameters={"mdotmax": 3.0})
    with pytest.raises(FMUError, match=r"'isp'.*only tunable parameters"):
        _setup(fmu3, parameter_inputs=["isp"])
    assert list(private_tmp.iterdir()) == []


@pytest.mark.parametrize("version", ["3.0", "2.0"])
def test_error_status_carries_the_fmu_log(fmu3, fmu2, version, private_tmp):
    path = fmu3 if version == "3.0" else fmu2
    with pytest.raises(FMUError, match=r"setting start values of mach_width.*FMU log: \[Error\].*mach_width must be"):
        _setup(path, parameters={"mach_width": -1.0})
    assert list(private_tmp.iterdir()) == []


def test_error_status_on_the_hot_path(fmu3, private_tmp):
    prob = _setup(fmu3, num_nodes=2, parameter_inputs=["rhov_ref"])
    prob.set_val("rhov_ref", -5.0)
    with pytest.raises(FMUError, match=r"engine_surrogate\.fmu.*setting parameters rhov_ref.*rhov_ref must be"):
        prob.run_model()
    prob.cleanup()
    assert list(private_tmp.iterdir()) == []


def test_nan_outputs_from_finite_inputs_raise(scalar3_fmu, private_tmp):
    prob = _setup(scalar3_fmu, num_nodes=3)
    prob.set_val("x", [1.0, 2.0, 3.0])
    prob.set_val("y", [1.0, -4.0, 2.0])  # w = sqrt(y): NaN at node 1
    with pytest.raises(FMUOutputError, match=r"scalar3\.fmu.*NaN outputs \{'w': \[1\]\}.*node 1: x=2, y=-4") as info:
        prob.run_model()
    # an AnalysisError, so drivers can back off, and an InputError like every bad-input error here
    assert isinstance(info.value, om.AnalysisError) and isinstance(info.value, InputError)
    prob.cleanup()
    assert list(private_tmp.iterdir()) == []


def test_nan_inputs_propagate(fmu3, fmu2):
    """Garbage in, garbage out, as numpy would: a NaN input gives NaN at its node only."""
    for path in (fmu3, fmu2):
        prob = _setup(path, num_nodes=3)
        prob.set_val("altitude", [1e3, np.nan, 2e3])
        prob.run_model()
        thrust = prob.get_val("thrust")
        assert np.isnan(thrust[1]) and np.all(np.isfinite(thrust[[0, 2]]))
        prob.cleanup()


def test_airbreathing_engine_bad_parameter_names_the_key():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ab", AirbreathingEngine(2, w_mach=0.0))
    with pytest.raises(InputError, match="w_mach"):
        prob.setup()
    assert set(AB_FMU_PARAMETERS) == set(AB_BASELINE)


def test_fmu_inside_the_fast_ode_evaluator():
    """The platform's fast evaluator calls compute() on plain dicts, one ODE instance per batch size."""
    from disciplines.ode import SpaceplaneODE
    from mdo.propagation.fast_ode import FastODE

    rng = np.random.default_rng(23)
    for nn in (1, 6):
        fast = FastODE(SpaceplaneODE, {"mode": "airbreathing"}, nn)
        prob = om.Problem(reports=False)
        prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=nn, mode="airbreathing"), promotes=["*"])
        prob.setup()
        values = {"r": 6378137.0 + rng.uniform(6e3, 25e3, nn), "v": rng.uniform(400, 1000, nn),
                  "gamma": rng.uniform(0.0, 0.2, nn), "m": rng.uniform(2.0e5, 2.4e5, nn),
                  "alpha": rng.uniform(0.02, 0.1, nn), "throttle": rng.uniform(0.8, 1.0, nn)}
        for k, v in values.items():
            fast.set_input(k, v)
            prob.set_val(k, v)
        fast.evaluate()
        prob.run_model()
        for name in ("thrust", "v_dot", "m_dot"):
            np.testing.assert_allclose(fast.output(name), prob.get_val(name), rtol=1e-13, err_msg=name)
        prob.cleanup()


# ---------------------------------------------------------------------------------------------
# a scalar FMI 3 FMU: the node-by-node path of FMI 3, ME and CS


@pytest.mark.parametrize("interface", ["ME", "CS"])
def test_scalar_fmi3_fmu_node_by_node(scalar3_fmu, interface):
    nn = 7
    comp = FMUComponent(fmu=str(scalar3_fmu), num_nodes=nn, interface=interface, parameter_inputs=["k"],
                        variables={"x": {"name": "x_km", "units": "km"}})
    x_km = np.linspace(-1e-3, 2e-3, nn)
    y = np.linspace(0.5, 3.0, nn)
    prob = run(comp, dict(x_km=x_km, y=y, k=0.7))
    assert comp.instance.version == 3 and not comp.instance.array_mode and comp.instance.kind == interface
    x = x_km * 1e3  # the FMU works in metres
    np.testing.assert_allclose(prob.get_val("z"), x * x * y + 0.7 * np.sin(x), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(prob.get_val("w"), np.sqrt(y), rtol=1e-15)
    J = prob.compute_totals(of=["z", "w"], wrt=["x_km", "y", "k"])
    np.testing.assert_allclose(np.diag(J["z", "x_km"]), 1e3 * (2 * x * y + 0.7 * np.cos(x)), rtol=1e-12)
    np.testing.assert_allclose(np.diag(J["z", "y"]), x * x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.diag(J["w", "y"]), 0.5 / np.sqrt(y), rtol=1e-12)
    np.testing.assert_allclose(J["z", "k"].ravel(), np.sin(x), rtol=1e-7, atol=1e-12)
    assert not J["w", "x_km"].any()
    data = prob.check_partials(method="fd", form="central", step=1e-6, step_calc="rel_element", out_stream=None)
    assert partials_rel_error(data) < 1e-6
