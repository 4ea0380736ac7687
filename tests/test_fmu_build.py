"""`mdo fmu build` / `mdo fmu info`: strict C99 build, idempotence, conformance of the FMUs."""
from __future__ import annotations

import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from mdo.fmu import build as fmu_build
from mdo.errors import FMUError, InputError
from mdo.fmu import describe_fmu

REPO = Path(__file__).resolve().parent.parent
ENGINE_SRC = REPO / "fmus" / "engine_surrogate"
VDP_SRC = Path(__file__).resolve().parent / "fmus" / "vanderpol"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    paths = fmu_build.build_dir(ENGINE_SRC, out)
    return {p.stem: p for p in paths}


def test_builds_both_fmus_with_the_right_layout(built):
    assert set(built) == {"engine_surrogate", "engine_surrogate_fmi2"}
    with zipfile.ZipFile(built["engine_surrogate"]) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "binaries/x86_64-linux/engine_surrogate.so",
            "sources/buildDescription.xml", "sources/fmi3_engine.c"} <= names
    with zipfile.ZipFile(built["engine_surrogate_fmi2"]) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "binaries/linux64/engine_surrogate_fmi2.so", "sources/fmi2_engine.c"} <= names


@pytest.mark.parametrize("name", ["engine_surrogate", "engine_surrogate_fmi2"])
def test_fmpy_validate_finds_no_problem(built, name):
    assert validate_fmu(str(built[name])) == []


@pytest.mark.parametrize("name", ["engine_surrogate", "engine_surrogate_fmi2"])
def test_binary_links_libm_and_exports_only_fmi(built, name, tmp_path):
    with zipfile.ZipFile(built[name]) as zf:
        so = next(n for n in zf.namelist() if n.endswith(".so"))
        zf.extract(so, tmp_path)
    lib = tmp_path / so
    if shutil.which("readelf"):
        dyn = subprocess.run(["readelf", "-d", str(lib)], capture_output=True, text=True).stdout
        assert "libm.so" in dyn
    if shutil.which("nm"):
        syms = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True).stdout
        exported = [line.split()[-1] for line in syms.splitlines() if " T " in line]
        prefix = "fmi3" if name == "engine_surrogate" else "fmi2"
        assert exported and all(s.startswith(prefix) for s in exported), exported
        # fmpy binds every function of the API: 75 for FMI 3, 44 for FMI 2 (ME + CS)
        assert len(exported) == (75 if prefix == "fmi3" else 44)


def test_second_build_is_a_no_op(built):
    before = {n: p.stat().st_mtime_ns for n, p in built.items()}
    t0 = time.perf_counter()
    again = fmu_build.build_dir(ENGINE_SRC, built["engine_surrogate"].parent)
    elapsed = time.perf_counter() - t0
    assert {p.stem: p.stat().st_mtime_ns for p in again} == before
    assert elapsed < 0.5


def test_source_change_triggers_rebuild(tmp_path):
    src = tmp_path / "engine_surrogate"
    shutil.copytree(ENGINE_SRC, src)
    out = tmp_path / "out"
    first = fmu_build.build_dir(src, out)
    hashes = [fmu_build.stored_hash(p) for p in first]
    c = src / "src" / "engine_model.c"
    c.write_text(c.read_text() + "\n/* changed */\n")
    second = fmu_build.build_dir(src, out)
    assert all(a != fmu_build.stored_hash(p) for a, p in zip(hashes, second))


def test_missing_gcc_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(fmu_build.shutil, "which", lambda name: None)
    with pytest.raises(FMUError, match="gcc not found"):
        fmu_build.build_dir(VDP_SRC, tmp_path, force=True)


def test_compile_error_shows_gcc_output(tmp_path):
    src = tmp_path / "vdp"
    shutil.copytree(VDP_SRC, src)
    c = src / "vanderpol.c"
    # an unused variable is an error under -Werror
    c.write_text(c.read_text().replace("void fmi2FreeInstance(fmi2Component c) { free(c); }",
                                       "void fmi2FreeInstance(fmi2Component c) { int unused; free(c); }"))
    with pytest.raises(FMUError, match="unused"):
        fmu_build.build_dir(src, tmp_path / "out")


def test_token_mismatch_is_caught(tmp_path):
    src = tmp_path / "engine_surrogate"
    shutil.copytree(ENGINE_SRC, src)
    md = src / "fmi2" / "modelDescription.xml"
    md.write_text(md.read_text().replace("b201}", "b299}"))
    with pytest.raises(InputError, match="ENGINE_FMI2_GUID"):
        fmu_build.build_dir(src, tmp_path / "out")


def test_bad_build_description(tmp_path):
    (tmp_path / "build.json").write_text('{"fmus": [{"name": "x"}]}')
    with pytest.raises(InputError, match="fmi_version"):
        fmu_build.build_dir(tmp_path)


def test_cli_build_and_info():
    mdo = Path(sys.executable).with_name("mdo")
    run = subprocess.run([str(mdo), "fmu", "build"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (REPO / "fmus" / "engine_surrogate.fmu").is_file()
    info = subprocess.run([str(mdo), "fmu", "info", str(REPO / "fmus" / "engine_surrogate.fmu")],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    for word in ("FMI 3.0", "x86_64-linux", "providesDirectionalDerivatives=true", "thrust", "kg/s", "N"):
        assert word in info.stdout
    bad = subprocess.run([str(mdo), "fmu", "info", "no_such.fmu"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no_such.fmu" in bad.stderr and "Traceback" not in bad.stderr


def test_describe_lists_variables_units_and_platforms(built):
    text = describe_fmu(built["engine_surrogate_fmi2"])
    assert "FMI 2.0" in text and "linux64" in text and "ModelExchange" in text and "CoSimulation" in text
    for var, unit in (("altitude", "m"), ("thrust", "N"), ("fuel_flow", "kg/s"), ("rhov_ref", "kg/(m2.s)")):
        line = next(ln for ln in text.splitlines() if ln.split()[:1] == [var])
        assert unit in line.split()


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake")
@pytest.mark.parametrize("name", ["engine_surrogate", "engine_surrogate_fmi2"])
def test_shipped_sources_rebuild_with_fmpy_compile(built, name, tmp_path):
    """The sources inside the FMU are complete: fmpy's own CMake build makes a working binary."""
    import numpy as np
    import openmdao.api as om
    from mdo.fmu import FMUComponent

    src_only = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(built[name]) as zin, zipfile.ZipFile(src_only, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    run = subprocess.run([str(Path(sys.executable).with_name("fmpy")), "compile", str(src_only)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    values = []
    for path in (built[name], src_only):
        prob = om.Problem(reports=False)
        prob.model.add_subsystem("c", FMUComponent(fmu=str(path), num_nodes=3), promotes=["*"])
        prob.setup()
        prob.set_val("altitude", [5e3, 15e3, 25e3])
        prob.set_val("mach", [1.2, 3.0, 5.4])
        prob.run_model()
        values.append(prob.get_val("thrust").copy())
        prob.cleanup()
    np.testing.assert_allclose(values[1], values[0], rtol=1e-13)
