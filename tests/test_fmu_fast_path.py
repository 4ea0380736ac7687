"""The generated fast compute of FMUComponent (FMI 3 arrays): the same bits as the general path
and as fmpy's own wrappers, outputs that later calls never overwrite, reuse of its output memory,
FMI status and NaN checks, and the partials after it."""
from __future__ import annotations

import gc
import pickle
import shutil
import tempfile

import numpy as np
import openmdao.api as om
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model

from engine_oracle import engine
from mdo.fmu import fast as fmu_mod
from mdo.errors import FMUError
from mdo.fmu import FMUComponent, FMUOutputError

RENAME = {"altitude": "h", "fuel_flow": "mdot"}
OUTS = ("thrust", "mdot", "isp")
INS = ("h", "mach", "throttle")


def _component(path, nn, **kw):
    comp = FMUComponent(fmu=str(path), num_nodes=nn, variables=RENAME, **kw)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", comp)
    prob.setup()
    prob.final_setup()
    return prob, comp


def _inputs(rng, nn):
    return {"h": rng.uniform(-2e3, 40e3, nn), "mach": rng.uniform(0.2, 8.0, nn),
            "throttle": rng.uniform(0.0, 1.0, nn)}


def _general(comp, inputs):
    """The same component's general compute path."""
    out = {}
    comp.compute_general(inputs, out)
    return out


def _fmpy_reference(path, inputs, nn):
    """The FMU evaluated through fmpy's own Python wrappers: a second, independent caller."""
    d = tempfile.mkdtemp(prefix="mdo-test-")
    md = read_model_description(str(path))
    extract(str(path), d)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU3Model(guid=md.guid, unzipDirectory=d, modelIdentifier=md.modelExchange.modelIdentifier)
    try:
        f.instantiate(logMessage=lambda *a: None)
        f.enterConfigurationMode()
        f.setUInt64([vr["N"]], [nn])
        f.exitConfigurationMode()
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.updateDiscreteStates()
        f.enterContinuousTimeMode()
        f.setFloat64([vr["altitude"], vr["mach"], vr["throttle"]],
                     list(np.concatenate([inputs["h"], inputs["mach"], inputs["throttle"]])))
        got = np.array(f.getFloat64([vr["thrust"], vr["fuel_flow"], vr["isp"]], 3 * nn)).reshape(3, nn)
        f.terminate()
    finally:
        f.freeInstance()
        shutil.rmtree(d)
    return dict(zip(OUTS, got))


@pytest.mark.parametrize("interface", ["ME", "CS"])
def test_fast_path_equals_general_path_and_fmpy_bit_for_bit(fmu3, interface):
    rng = np.random.default_rng(7)
    for nn in (1, 20, 100):
        prob, comp = _component(fmu3, nn, interface=interface)
        assert comp.fast_compute is not None and comp.instance.kind == interface
        for _ in range(3):
            ins = _inputs(rng, nn)
            fast = {}
            comp.compute(ins, fast)
            slow = _general(comp, ins)
            ref = _fmpy_reference(fmu3, ins, nn)
            for name in OUTS:
                assert fast[name].shape == (nn,) and fast[name].dtype == np.float64
                assert np.array_equal(fast[name], slow[name]), (nn, name)
                assert np.array_equal(fast[name], ref[name]), (nn, name)
            # and the physics: the numpy oracle (independent formula)
            for name, r in zip(OUTS, engine(ins["h"], ins["mach"], ins["throttle"])[0]):
                np.testing.assert_allclose(fast[name], r, rtol=1e-12, atol=1e-300)
        prob.cleanup()


@pytest.mark.parametrize("interface", ["ME", "CS"])
def test_fmi2_node_loop_equals_fmpy_bit_for_bit(fmu2, interface):
    """The FMI 2 loop's raw set/get calls (one per node) against fmpy's FMU2Model wrappers."""
    from fmpy.fmi2 import FMU2Model

    rng = np.random.default_rng(17)
    nn = 9
    prob, comp = _component(fmu2, nn, interface=interface)
    assert comp.fast_compute is None and not comp.instance.array_mode
    ins = _inputs(rng, nn)
    out = {}
    comp.compute(ins, out)
    d = tempfile.mkdtemp(prefix="mdo-test-")
    md = read_model_description(str(fmu2))
    extract(str(fmu2), d)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Model(guid=md.guid, unzipDirectory=d, modelIdentifier=md.modelExchange.modelIdentifier)
    try:
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.newDiscreteStates()
        f.enterContinuousTimeMode()
        for j in range(nn):
            f.setReal([vr["altitude"], vr["mach"], vr["throttle"]], [ins["h"][j], ins["mach"][j], ins["throttle"][j]])
            got = f.getReal([vr["thrust"], vr["fuel_flow"], vr["isp"]])
            assert [out[name][j] for name in OUTS] == got, j
        f.terminate()
    finally:
        f.freeInstance()
        shutil.rmtree(d)
    prob.cleanup()


def test_fast_path_takes_any_input_the_general_path_takes(fmu3):
    """Other dtypes, byte orders, strides, broadcast shapes and Python floats are converted as
    numpy assignment converts them, to the same bits."""
    nn = 6
    prob, comp = _component(fmu3, nn)
    rng = np.random.default_rng(8)
    base = _inputs(rng, 2 * nn)
    variants = [
        {"h": base["h"][::2], "mach": base["mach"][1::2], "throttle": base["throttle"][:nn]},  # strided
        {"h": np.arange(nn) * 3000, "mach": np.full(nn, 2), "throttle": [1.0] * nn},  # ints, a list
        {"h": base["h"][:nn].astype(">f8"), "mach": base["mach"][:nn].astype(np.float32),
         "throttle": np.array([0.9])},  # big-endian, float32, one value for every node
        {"h": 12e3, "mach": np.float64(3.0), "throttle": np.array(0.85)},  # scalars
    ]
    for ins in variants:
        fast = {}
        comp.compute(ins, fast)
        slow = _general(comp, ins)
        for name in OUTS:
            assert np.array_equal(fast[name], slow[name]), (name, ins)
        h, m, t = (np.broadcast_to(np.asarray(ins[k], dtype=float), (nn,)) for k in INS)
        np.testing.assert_allclose(fast["thrust"], engine(h, m, t)[0][0], rtol=1e-12)
    with pytest.raises(ValueError):
        comp.compute({"h": np.ones(nn + 1), "mach": np.ones(nn), "throttle": np.ones(nn)}, {})
    prob.cleanup()


def test_fast_path_only_where_it_applies(fmu3, fmu2):
    cases = [(fmu3, {}, True), (fmu2, {}, False),
             (fmu3, {"variables": {"altitude": {"name": "h", "units": "km"}}}, False),
             (fmu3, {"parameter_inputs": ["rhov_ref"]}, False), (fmu3, {"fast_path": False}, False)]
    for path, kw, expected in cases:
        comp = FMUComponent(fmu=str(path), num_nodes=4, **({"variables": RENAME} | kw))
        prob = om.Problem(reports=False)
        prob.model.add_subsystem("c", comp)
        prob.setup()
        assert (comp.fast_compute is not None) == expected, kw
        prob.cleanup()
        assert comp.fast_compute is None  # a closed instance is never called again


def test_outputs_kept_by_the_caller_are_never_overwritten(fmu3):
    """Every array handed out keeps its values through later calls: whole outputs, slices of
    them and memoryviews, held across more calls than the component has output blocks."""
    rng = np.random.default_rng(11)
    nn = 20
    prob, comp = _component(fmu3, nn)
    kept, expected = [], []
    for i in range(3 * fmu_mod._RING_MAX):
        out = {}
        comp.compute(_inputs(rng, nn), out)
        if i % 3 == 0:
            kept.append(out["thrust"])
        elif i % 3 == 1:
            kept.append(out["isp"][5:12])  # only a slice survives the call
        else:
            kept.append(memoryview(out["mdot"]))
        expected.append(np.array(kept[-1], copy=True))
        del out
    for got, want in zip(kept, expected):
        assert np.array_equal(np.asarray(got), want)
    # a second pass: the same arrays still hold their values after many more calls
    for _ in range(50):
        comp.compute(_inputs(rng, nn), {})
    for got, want in zip(kept, expected):
        assert np.array_equal(np.asarray(got), want)
    prob.cleanup()


def test_the_previous_output_survives_the_next_call(fmu3):
    """The fast ODE evaluator's pattern: one dict, overwritten each call, read after the next."""
    rng = np.random.default_rng(12)
    nn = 5
    prob, comp = _component(fmu3, nn)
    out = {}
    a, b = _inputs(rng, nn), _inputs(rng, nn)
    comp.compute(a, out)
    first = {k: out[k] for k in OUTS}
    comp.compute(b, out)
    ref_a, ref_b = engine(a["h"], a["mach"], a["throttle"])[0], engine(b["h"], b["mach"], b["throttle"])[0]
    for k, name in enumerate(OUTS):
        assert first[name] is not out[name]
        np.testing.assert_allclose(first[name], ref_a[k], rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(out[name], ref_b[k], rtol=1e-12, atol=1e-300)
    prob.cleanup()


def test_output_memory_is_reused_when_nobody_holds_it(fmu3):
    """A caller that keeps only the latest outputs needs two blocks, whatever the number of calls;
    a caller that keeps everything gets fresh arrays once the ring is full."""
    rng = np.random.default_rng(13)
    nn = 8
    prob, comp = _component(fmu3, nn)
    ring = comp.fast_compute.ring
    out = {}
    for _ in range(200):
        comp.compute(_inputs(rng, nn), out)
    assert len(ring) == 2
    held = []
    for _ in range(3 * fmu_mod._RING_MAX):
        o = {}
        comp.compute(_inputs(rng, nn), o)
        held.append(o["thrust"])
    assert len(ring) == fmu_mod._RING_MAX
    assert len({id(x) for x in held}) == len(held)
    del held, o
    gc.collect()
    prob.cleanup()


def test_without_exact_reference_counts_every_output_is_a_copy(fmu3, monkeypatch):
    """Where sys.getrefcount cannot be trusted (free-threaded builds, other interpreters) the fast
    compute keeps no ring and hands out a fresh copy per call, with the same values."""
    monkeypatch.setattr(fmu_mod, "_REFCOUNTS_EXACT", False)
    rng = np.random.default_rng(14)
    nn = 20
    prob, comp = _component(fmu3, nn)
    assert comp.fast_compute.ring == ()
    kept = []
    for _ in range(4):
        ins, out = _inputs(rng, nn), {}
        comp.compute(ins, out)
        slow = _general(comp, ins)
        for name in OUTS:
            assert np.array_equal(out[name], slow[name])
        kept.append((out, slow))
    for out, slow in kept:
        for name in OUTS:
            assert np.array_equal(out[name], slow[name])
    prob.cleanup()


def test_error_status_on_the_fast_path_names_the_fmu(fmu3):
    prob, comp = _component(fmu3, 4)
    comp.instance.fmu.terminate()  # the FMU now refuses inputs
    with pytest.raises(FMUError, match=r"engine_surrogate\.fmu.*fmi3SetFloat64 returned Error.*FMU log: .*"
                                       r"inputs cannot be set"):
        comp.compute(_inputs(np.random.default_rng(0), 4), {})
    prob.cleanup()


def test_nan_scan_finds_a_nan_anywhere(fmu3):
    """The argmax scan of the outputs: one NaN at any position of any output, next to infinities,
    is found, and from finite inputs it is the FMU's failure."""
    nn = 20
    prob, comp = _component(fmu3, nn)
    f = comp.instance
    f.in_buf[...] = 1.0
    for k in range(f.n_out):
        for j in range(nn):
            f.out_buf[...] = 1.0
            f.out_buf[(k + 1) % f.n_out, (j + 3) % nn] = np.inf
            f.out_buf[k, j] = np.nan
            with pytest.raises(FMUOutputError, match=rf"NaN outputs \{{'{f.out_vars[k].name}': \[{j}\]\}}"):
                f.check_nan()
    f.out_buf[...] = np.inf
    f.out_buf[0, 0] = -np.inf
    f.check_nan()  # infinities are not NaN
    prob.cleanup()


def test_nan_from_finite_inputs_raises_on_the_fast_path_as_on_the_general_path(fmu3):
    """Mach 1e308 overflows the surrogate's capture term (inf * 0): NaN from finite inputs."""
    nn = 4
    prob, comp = _component(fmu3, nn)
    ins = {"h": np.full(nn, 1e4), "mach": np.array([2.0, 1e308, 2.0, 2.0]), "throttle": np.ones(nn)}
    messages = []
    for fast in (True, False):
        with pytest.raises(FMUOutputError, match=r"NaN outputs \{'thrust': \[1\], 'isp': \[1\]\}.*node 1: "
                                                 r"altitude=10000, mach=1e\+308") as info:
            comp.compute(ins, {}) if fast else _general(comp, ins)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    ok = {}
    comp.compute(_inputs(np.random.default_rng(5), nn), ok)  # and the component carries on
    assert np.isfinite(ok["thrust"]).all()
    prob.cleanup()


def test_nan_input_node_gives_nan_output_on_the_fast_path(fmu3):
    nn = 6
    prob, comp = _component(fmu3, nn)
    ins = _inputs(np.random.default_rng(2), nn)
    ins["mach"][3] = np.nan
    out = {}
    comp.compute(ins, out)
    assert np.isnan(out["thrust"][3]) and np.isfinite(np.delete(out["thrust"], 3)).all()
    prob.cleanup()


def test_partials_after_fast_compute_at_another_point(fmu3):
    """compute_partials at x after a compute at y must push x to the FMU: the Jacobian is x's."""
    rng = np.random.default_rng(4)
    nn = 7
    prob, comp = _component(fmu3, nn)
    x, y = _inputs(rng, nn), _inputs(rng, nn)
    _, jac = engine(x["h"], x["mach"], x["throttle"])
    for sequence in ((x,), (y,), (x, y), (y, x, y)):
        for point in sequence:
            comp.compute(point, {})
        partials = {}
        comp.compute_partials(x, partials)
        for i, of in enumerate(OUTS):
            for c, wrt in enumerate(INS):
                ref = np.broadcast_to(jac[i][c], (nn,))
                if (of, wrt) not in partials:  # not declared: the FMU says it does not depend on it
                    assert not ref.any(), (of, wrt)
                    continue
                np.testing.assert_allclose(partials[of, wrt], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max(),
                                           err_msg=f"{of} / {wrt} after {len(sequence)} computes")
    prob.cleanup()


def test_fast_path_survives_pickling(fmu3):
    rng = np.random.default_rng(9)
    nn = 20
    prob, comp = _component(fmu3, nn)
    ins = _inputs(rng, nn)
    before = {}
    comp.compute(ins, before)
    copy = pickle.loads(pickle.dumps(comp))
    assert copy.fast_compute is not None and copy.fast_compute is not comp.fast_compute
    after = {}
    copy.compute(ins, after)
    for name in OUTS:
        assert np.array_equal(before[name], after[name])
    copy.close_instance()
    prob.cleanup()


def test_without_the_fast_module_the_general_path_gives_the_same_bits(fmu3):
    """mdo/fmu/fast.py is removable: with it gone (its import fails), the component takes the
    general compute and its outputs are bit for bit those of the fast one."""
    import subprocess
    import sys

    script = (
        "import sys, numpy as np, openmdao.api as om\n"
        "if sys.argv[2] == 'gone':\n"
        "    sys.modules['mdo.fmu.fast'] = None  # import of the module fails, as if deleted\n"
        "from mdo.fmu import FMUComponent\n"
        "c = FMUComponent(fmu=sys.argv[1], num_nodes=7)\n"
        "p = om.Problem(reports=False); p.model.add_subsystem('c', c); p.setup(); p.final_setup()\n"
        "rng = np.random.default_rng(3)\n"
        "ins = {'altitude': rng.uniform(0, 3e4, 7), 'mach': rng.uniform(0.2, 6, 7), 'throttle': rng.uniform(0, 1, 7)}\n"
        "out = {}\n"
        "c.compute(ins, out)\n"
        "print(c.fast_compute is None, np.concatenate([out[k] for k in sorted(out)]).tobytes().hex())\n")
    runs = {how: subprocess.run([sys.executable, "-c", script, str(fmu3), how], capture_output=True, text=True,
                                timeout=120, check=True).stdout.split() for how in ("gone", "there")}
    assert runs["gone"][0] == "True" and runs["there"][0] == "False"
    assert runs["gone"][1] == runs["there"][1]
