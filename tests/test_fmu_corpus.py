"""A corpus of broken FMUs, each made here from the good engine surrogates: every one must give an
FMUError that names the file and the problem, and none may kill the process.

Damaged archives (cut off, bad CRC, members missing or escaping the unzip folder), damaged
binaries (cut off, emptied, headers pointing past the end, another class, machine or type), and
modelDescriptions that lie (duplicate names and value references, references to nothing,
causalities that disagree with the model structure, a structural parameter too small for the
nodes asked for, a wrong token). All loads run in one child process, so a signal (SIGBUS from a
cut-off library, SIGSEGV) shows as that child's death on the case it was loading.
"""
from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

NUM_NODES = 4


# ---------------------------------------------------------------------------------- making the corpus

def _members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write(dst: Path, members: dict[str, bytes], stored=()) -> Path:
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data, compress_type=zipfile.ZIP_STORED if name in stored else zipfile.ZIP_DEFLATED)
    return dst


def _library(members) -> str:
    return next(n for n in members if n.startswith("binaries/") and n.endswith(".so"))


def _edit_xml(old: str, new: str, count: int = 1):
    def edit(m):
        text = m["modelDescription.xml"].decode()
        assert old in text, old
        m["modelDescription.xml"] = text.replace(old, new, count).encode()
    return edit


def _edit_library(fn):
    def edit(m):
        lib = _library(m)
        m[lib] = fn(bytearray(m[lib]))
    return edit


def _put(offset: int, fmt: str, value):
    def fn(b):
        struct.pack_into(fmt, b, offset, value)
        return bytes(b)
    return fn


def _first_load_filesz(b):
    phoff, = struct.unpack_from("<Q", b, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", b, 0x36)
    for k in range(phnum):
        if struct.unpack_from("<I", b, phoff + k * phentsize)[0] == 1:
            struct.pack_into("<Q", b, phoff + k * phentsize + 32, len(b) * 4)
            return bytes(b)
    raise AssertionError("no PT_LOAD")


def _bad_crc(member_of):
    """Store the member uncompressed, then flip one byte of its data: the CRC no longer matches."""
    def make(good: Path, dst: Path) -> Path:
        m = _members(good)
        name = member_of(m)
        _write(dst, m, stored={name})
        with zipfile.ZipFile(dst) as zf:
            info = zf.getinfo(name)
        raw = bytearray(dst.read_bytes())
        n_name, n_extra = struct.unpack_from("<HH", raw, info.header_offset + 26)
        at = info.header_offset + 30 + n_name + n_extra + info.file_size // 2
        raw[at] ^= 0xFF
        dst.write_bytes(bytes(raw))
        return dst
    return make


def _edited(*edits):
    def make(good: Path, dst: Path) -> Path:
        m = _members(good)
        for e in edits:
            e(m)
        return _write(dst, m)
    return make


def _raw(fn):
    def make(good: Path, dst: Path) -> Path:
        dst.write_bytes(fn(good.read_bytes()))
        return dst
    return make


def _drop(pred):
    def edit(m):
        for n in [n for n in m if pred(n)]:
            del m[n]
    return edit


def _add(name, data):
    def edit(m):
        m[name] = data
    return edit


A3 = '<Float64 name="altitude" valueReference="2" causality="input"'
T3 = '<Float64 name="thrust" valueReference="5" causality="output"'
A2 = '<ScalarVariable name="altitude" valueReference="0" causality="input"'
T2 = '<ScalarVariable name="thrust" valueReference="3" causality="output"'

# (case, which good FMU, how to break it, what the message must say besides the file)
CASES = [
    ("empty file", 3, _raw(lambda b: b""), r"not a zip archive"),
    ("random bytes", 3, _raw(lambda b: os.urandom(2048)), r"not a zip archive"),
    ("zip cut in half", 3, _raw(lambda b: b[: len(b) // 2]), r"not a zip archive|damaged FMU archive"),
    ("no modelDescription", 3, _edited(_drop(lambda n: n == "modelDescription.xml")), r"no modelDescription\.xml"),
    ("description not XML", 3, _edited(_add("modelDescription.xml", b"\x00\x01 not xml")), r"not valid XML"),
    ("description cut off", 3, _edited(lambda m: m.update({"modelDescription.xml": m["modelDescription.xml"][:2000]})),
     r"not valid XML"),
    ("bad CRC in description", 3, _bad_crc(lambda m: "modelDescription.xml"),
     r"damaged FMU archive, cannot read modelDescription\.xml.*CRC"),
    ("bad CRC in binary", 3, _bad_crc(_library), r"damaged FMU archive.*CRC"),
    ("bad CRC in FMI 2 binary", 2, _bad_crc(_library), r"damaged FMU archive.*CRC"),
    ("member escaping the folder", 3, _edited(_add("../escaped.txt", b"x")), r"'\.\./escaped\.txt' would be written outside"),
    ("FMI 1.0", 3, _edited(_edit_xml('fmiVersion="3.0"', 'fmiVersion="1.0"')), r"unsupported FMI version '1\.0'"),
    ("no binaries", 3, _edited(_drop(lambda n: n.startswith("binaries/"))), r"no binary for this platform.*no binaries at all"),
    ("binary of another platform", 3,
     _edited(lambda m: m.update({"binaries/aarch64-darwin/engine_surrogate.dylib": m.pop(_library(m))})),
     r"no binary for this platform.*binaries for: aarch64-darwin"),
    ("wrong model identifier", 3, _edited(_edit_xml('modelIdentifier="engine_surrogate"', 'modelIdentifier="engine"', 2)),
     r"expected binaries/x86_64-linux/engine\.so"),
    ("no interface", 3, _edited(lambda m: m.update({"modelDescription.xml": re.sub(
        rb"<(ModelExchange|CoSimulation)\b.*?/>", b"", m["modelDescription.xml"], flags=re.S)})),
     r"neither Model Exchange nor Co-Simulation"),
    ("binary cut in half", 3, _edited(_edit_library(lambda b: bytes(b[: len(b) // 2]))), r"is not a loadable library"),
    ("binary one byte short", 3, _edited(_edit_library(lambda b: bytes(b[:-1]))), r"section table.*does not lie within"),
    ("binary emptied", 3, _edited(_edit_library(lambda b: b"")), r"is not a loadable library: no ELF header"),
    ("binary is text", 3, _edited(_edit_library(lambda b: b"#!/bin/sh\necho hello\n" * 40)), r"no ELF header"),
    ("binary header only", 3, _edited(_edit_library(lambda b: bytes(b[:64]))), r"program headers.*do not lie within"),
    ("section table past the end", 3, _edited(_edit_library(_put(0x28, "<Q", 10 ** 9))),
     r"section table \(\d+ entries at offset 1000000000\)"),
    ("segment past the end", 3, _edited(_edit_library(_first_load_filesz)), r"segment \d+ ends at byte \d+, past the end"),
    ("32-bit class", 3, _edited(_edit_library(_put(4, "B", 1))), r"a 32-bit library in a 64-bit process"),
    ("other machine", 3, _edited(_edit_library(_put(0x12, "<H", 183 if os.uname().machine == "x86_64" else 62))),
     r"built for ELF machine"),
    ("not a shared object", 3, _edited(_edit_library(_put(0x10, "<H", 2))), r"ELF type 2, not a shared object"),
    ("FMI 2 binary cut off", 2, _edited(_edit_library(lambda b: bytes(b[: len(b) * 3 // 4]))), r"is not a loadable library"),
    ("duplicate name", 3, _edited(_edit_xml('name="mach" valueReference="3"', 'name="altitude" valueReference="3"')),
     r"variable name 'altitude' is declared twice \(value references 2 and 3\)"),
    ("duplicate value reference", 3, _edited(_edit_xml('name="isp" valueReference="7"', 'name="isp" valueReference="6"')),
     r"variables 'fuel_flow' and 'isp' share value reference 6"),
    ("missing value reference", 3, _edited(_edit_xml('name="mach" valueReference="3"', 'name="mach"')),
     r"variable 'mach' has no valueReference"),
    ("value reference not a number", 3, _edited(_edit_xml('name="mach" valueReference="3"', 'name="mach" valueReference="three"')),
     r"variable 'mach': valueReference 'three' is not an integer"),
    ("output references nothing", 3, _edited(_edit_xml('<Output valueReference="6"', '<Output valueReference="60"')),
     r"ModelStructure Output valueReference 60 matches no variable"),
    ("dependency on nothing", 3, _edited(_edit_xml('<Output valueReference="6" dependencies="4"',
                                                   '<Output valueReference="6" dependencies="40"')),
     r"dependencies of Output 'fuel_flow' name value reference 40, which matches no variable"),
    ("dimension references nothing", 3, _edited(_edit_xml('<Dimension valueReference="1"/>', '<Dimension valueReference="99"/>')),
     r"variable 'altitude': Dimension valueReference 99 matches no variable"),
    ("input made an output", 3, _edited(_edit_xml(A3, A3.replace('"input"', '"output"'))),
     r"variable 'altitude' has causality 'output' but is not in the model structure's outputs"),
    ("output made local", 3, _edited(_edit_xml(T3, T3.replace('"output"', '"local"'))),
     r"ModelStructure lists 'thrust' as an output, but its causality is 'local'"),
    ("input made an output, listed", 3, _edited(
        _edit_xml(A3, A3.replace('"input"', '"output"')),
        _edit_xml("  <ModelStructure>\n", '  <ModelStructure>\n    <Output valueReference="2"/>\n')),
     r"output 'thrust' depends on 'altitude', whose causality is 'output'"),
    ("structural parameter max below num_nodes", 3, _edited(_edit_xml('max="100000000"', 'max="3"')),
     rf"num_nodes = {NUM_NODES} is above the maximum 3 of the structural parameter 'N'"),
    ("size not a structural parameter", 3, _edited(_edit_xml('causality="structuralParameter"', 'causality="parameter"')),
     r"array size 'N' is not an integer structural parameter"),
    ("wrong instantiation token", 3, _edited(_edit_xml('instantiationToken="{6f1c', 'instantiationToken="{0000')),
     r"fmi3Instantiate\w+ failed.*token mismatch"),
    ("unit without OpenMDAO spelling", 3, _edited(_edit_xml('unit="kg/s"', 'unit="furlong/fortnight"')),
     r"unit 'furlong/fortnight' of variable 'fuel_flow' has no OpenMDAO equivalent"),
    ("FMI 2 duplicate name", 2, _edited(_edit_xml('name="mach" valueReference="1"', 'name="throttle" valueReference="1"')),
     r"variable name 'throttle' is declared twice"),
    ("FMI 2 index out of range", 2, _edited(_edit_xml('<Unknown index="5" dependencies="3"', '<Unknown index="50" dependencies="3"')),
     r"ModelStructure Outputs refers to variable index 50, but ModelVariables has \d+ variables"),
    ("FMI 2 input made an output", 2, _edited(_edit_xml(A2, A2.replace('"input"', '"output"'))),
     r"variable 'altitude' has causality 'output' but is not in the model structure's outputs"),
    ("FMI 2 output made a parameter", 2, _edited(_edit_xml(T2, T2.replace('"output"', '"parameter"'))),
     r"ModelStructure lists 'thrust' as an output, but its causality is 'parameter'"),
    ("FMI 2 wrong GUID", 2, _edited(lambda m: m.update({"modelDescription.xml": re.sub(
        rb'guid="\{[0-9a-f]', b'guid="{z', m["modelDescription.xml"])})),
     r"fmi2Instantiate failed|fmi2Instantiate.*(token|GUID|guid)"),
]

LOADER = """
import json, sys
import openmdao.api as om
from mdo.errors import FMUError
from mdo.fmu import FMUComponent
for name, path in json.loads(sys.argv[1]):
    print(json.dumps({"start": name}), flush=True)
    try:
        prob = om.Problem(reports=False)
        prob.model.add_subsystem("c", FMUComponent(fmu=path, num_nodes=%d))
        prob.setup()
        prob.run_model()
        prob.cleanup()
        res = {"case": name, "error": None}
    except FMUError as exc:
        res = {"case": name, "error": "FMUError", "message": str(exc)}
    except BaseException as exc:
        res = {"case": name, "error": type(exc).__name__, "message": str(exc)}
    print(json.dumps(res), flush=True)
""" % NUM_NODES


def test_corpus_has_at_least_thirty_cases():
    assert len(CASES) >= 30
    assert len({c[0] for c in CASES}) == len(CASES)


def test_every_broken_fmu_is_an_fmu_error_naming_the_file_and_the_problem(fmu3, fmu2, tmp_path):
    good = {3: Path(fmu3), 2: Path(fmu2)}
    made = []
    for k, (name, version, make, _) in enumerate(CASES):
        made.append((name, str(make(good[version], tmp_path / f"broken_{k:02d}.fmu"))))
    env = dict(os.environ, TMPDIR=str(tmp_path))
    run = subprocess.run([sys.executable, "-c", LOADER, json.dumps(made)], capture_output=True, text=True,
                         timeout=300, env=env)
    lines = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    results = {r["case"]: r for r in lines if "case" in r}
    started = [r["start"] for r in lines if "start" in r]
    assert run.returncode == 0, (f"the loader died (exit {run.returncode}) on {started[-1] if started else '?'}:"
                                 f"\n{run.stderr[-3000:]}")
    failures = []
    for (name, _, _, said), (_, path) in zip(CASES, made):
        r = results.get(name)
        if r is None or r["error"] != "FMUError" or path not in r["message"] or not re.search(said, r["message"]):
            failures.append(f"{name}: expected FMUError naming {Path(path).name} and /{said}/, got {r}")
    assert not failures, "\n".join(failures)
    # Nothing left behind by the failed loads.
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("mdo-fmu-")]
