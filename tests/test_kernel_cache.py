"""The compiled-kernel cache (mdo.jit.compile_source) survives damaged and edited cache files.

Each run is a fresh process (a process keeps its kernels in memory), so what is tested is what a
later run finds on disk: a cut-off or emptied kernel source or numba index/data file, an edited
source, and a cache folder that cannot be written.
"""
from __future__ import annotations

import logging
import os
import subprocess
import sys

import pytest

pytest.importorskip("numba")

SCRIPT = """
import logging, sys
logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
import mdo.jit as J
fn = J.compile_source("def run(x):\\n    return 3.0 * x + 1.0", {}, "run", "test-kernel-cache v1")
print(fn(2.0), sum(fn.stats.cache_hits.values()), sum(fn.stats.cache_misses.values()))
"""


def _run(cache):
    env = dict(os.environ, MDO_CACHE_DIR=str(cache), MDO_JIT="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    value, hits, misses = r.stdout.split()
    return float(value), int(hits), int(misses), r.stderr


def _files(cache, pattern):
    found = sorted(cache.glob(pattern)) + sorted((cache / "__pycache__").glob(pattern))
    assert found, pattern
    return found


def test_a_healthy_cache_is_loaded(tmp_path):
    assert _run(tmp_path)[:3] == (7.0, 0, 1)
    assert _run(tmp_path)[:3] == (7.0, 1, 0)


@pytest.mark.parametrize("damage", ["cut", "empty", "edited"])
def test_a_damaged_or_edited_kernel_source_is_rewritten_and_recompiled(tmp_path, damage):
    _run(tmp_path)
    (src,) = _files(tmp_path, "kernel_*.py")
    text = src.read_text()
    src.write_text({"cut": text[: len(text) // 2], "empty": "", "edited": text.replace("3.0 * x", "4.0 * x")}[damage])
    value, hits, misses, err = _run(tmp_path)
    assert (value, hits, misses) == (7.0, 0, 1)  # the generated source's result, not the file's
    assert "differs from the generated source" in err and str(src) in err
    assert src.read_text() == text
    assert _run(tmp_path)[:3] == (7.0, 1, 0)  # repaired for the next process, without a warning
    assert "differs" not in _run(tmp_path)[3]


@pytest.mark.parametrize("which, damage", [("nbi", "empty"), ("nbi", "cut"), ("nbc", "empty"), ("nbc", "cut")])
def test_damaged_numba_cache_files_are_deleted_and_the_kernel_recompiled(tmp_path, which, damage):
    _run(tmp_path)
    for f in _files(tmp_path, f"kernel_*.{which}"):
        data = f.read_bytes()
        f.write_bytes(b"" if damage == "empty" else data[: len(data) // 2])
    value, hits, misses, err = _run(tmp_path)
    assert (value, hits, misses) == (7.0, 0, 1)
    assert "cannot be read" in err
    assert _run(tmp_path)[:3] == (7.0, 1, 0)


def test_an_unwritable_cache_folder_gives_one_warning_naming_it(tmp_path, monkeypatch, caplog):
    import mdo.jit as J

    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    folder = blocker / "kernels"  # cannot be made, even by root
    monkeypatch.setenv("MDO_CACHE_DIR", str(folder))
    monkeypatch.setattr(J, "_WARNED", set())
    with caplog.at_level(logging.WARNING, logger="mdo.jit"):
        assert J.cache_dir() is None
        assert J.cache_dir() is None
    warned = [r for r in caplog.records if r.name == "mdo.jit"]
    assert len(warned) == 1
    assert str(folder) in warned[0].getMessage() and "MDO_CACHE_DIR" in warned[0].getMessage()
