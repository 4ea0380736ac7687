"""Build FMUs from C sources: the logic behind `mdo fmu build`.

A source folder holds a `build.json` that lists the FMUs made from it (name,
FMI version, model identifier, modelDescription file, C sources, headers).
Each FMU is compiled with gcc in strict C99 against the FMI headers that ship
inside fmpy and zipped with its sources, so `fmpy compile` can rebuild it.

The build is idempotent: the sha256 of everything that goes into an FMU
(description, sources, headers, FMI headers, compiler command) is stored as
the zip comment, and an FMU whose stored hash matches is left alone. That
check reads a few small files, so `make` can run it every time.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
import logging
import os
import platform as _platform
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from mdo.errors import FMUError, InputError

log = logging.getLogger(__name__)

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC", "-shared", "-fvisibility=hidden")
LIBS = ("-lm",)
_HASH_PREFIX = b"mdo-fmu-build sha256="
BUILD_FILE = "build.json"


@dataclass(frozen=True)
class FMUSpec:
    """One FMU of a source folder's build.json."""

    source_dir: Path
    name: str
    fmi_version: str
    model_identifier: str
    model_description: Path
    sources: tuple[Path, ...]
    headers: tuple[Path, ...]
    build_description: Path | None = None
    token_header: Path | None = None
    token_macro: str | None = None


def repository_fmus_dir() -> Path:
    """The `fmus/` folder of the source tree this package is installed from (editable install)."""
    here = Path(__file__).resolve().parents[2] / "fmus"
    if not here.is_dir():
        raise InputError(f"no fmus/ source folder next to the installed package (looked in {here}); "
                         "`mdo fmu build` needs an editable install of the repository", file=str(here))
    return here


def fmi_header_dir() -> Path:
    """The FMI 2/3 headers shipped inside fmpy (`<fmpy>/c-code`), found without importing fmpy."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise FMUError("fmpy is not installed: its bundled FMI headers are needed to build FMUs")
    c_code = Path(list(spec.submodule_search_locations)[0]) / "c-code"
    if not (c_code / "fmi2Functions.h").is_file() or not (c_code / "fmi3Functions.h").is_file():
        raise FMUError(f"fmpy's FMI headers not found in {c_code}", file=str(c_code))
    return c_code


def platform_folder(fmi_version: str) -> str:
    """The binaries/ sub-folder for this machine: FMI 2 and FMI 3 spell platforms differently."""
    machine = _platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    system = {"linux": "linux", "darwin": "darwin"}.get(sys.platform.rstrip("0123456789"))
    if system is None:
        raise FMUError(f"building FMUs is only supported on Linux and macOS, not {sys.platform}")
    if fmi_version.startswith("2"):
        if arch not in ("x86_64", "i686", "i386"):
            raise FMUError(f"FMI 2.0 has no standard binaries folder for {arch}-{system}")
        return system + ("64" if arch == "x86_64" else "32")
    return f"{arch}-{system}"


def load_specs(source_dir: Path) -> list[FMUSpec]:
    """Read a source folder's build.json."""
    path = source_dir / BUILD_FILE
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"no {BUILD_FILE} in the FMU source folder", file=str(path)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc}", file=str(path)) from None
    specs = []
    for i, entry in enumerate(data.get("fmus", [])):
        key = f"fmus[{i}]"
        try:
            spec = FMUSpec(
                source_dir=source_dir,
                name=entry["name"],
                fmi_version=str(entry["fmi_version"]),
                model_identifier=entry["model_identifier"],
                model_description=source_dir / entry["model_description"],
                sources=tuple(source_dir / s for s in entry["sources"]),
                headers=tuple(source_dir / h for h in entry.get("headers", [])),
                build_description=(source_dir / entry["build_description"]) if entry.get("build_description") else None,
                token_header=(source_dir / entry["token_header"]) if entry.get("token_header") else None,
                token_macro=entry.get("token_macro"),
            )
        except KeyError as exc:
            raise InputError(f"missing field {exc.args[0]!r}", file=str(path), key=key) from None
        if spec.fmi_version not in ("2.0", "3.0"):
            raise InputError(f"fmi_version must be '2.0' or '3.0', found {spec.fmi_version!r}", file=str(path), key=key)
        for f in (spec.model_description, *spec.sources, *spec.headers,
                  *(p for p in (spec.build_description, spec.token_header) if p)):
            if not f.is_file():
                raise InputError(f"listed file {f.name} does not exist", file=str(path), key=key)
        specs.append(spec)
    if not specs:
        raise InputError("lists no FMUs (expected a non-empty 'fmus' array)", file=str(path))
    return specs


def source_hash(spec: FMUSpec, header_dir: Path) -> str:
    """sha256 of every input of the build, including the compiler command."""
    h = hashlib.sha256()
    h.update(repr((spec.name, spec.fmi_version, spec.model_identifier, CFLAGS, LIBS)).encode())
    fmi_headers = sorted(header_dir.glob(f"fmi{spec.fmi_version[0]}*.h"))
    for f in (spec.model_description, *spec.sources, *spec.headers,
              *(p for p in (spec.build_description,) if p), *fmi_headers):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def stored_hash(fmu_path: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu_path) as zf:
            comment = zf.comment
    except (OSError, zipfile.BadZipFile):
        return None
    if comment.startswith(_HASH_PREFIX):
        return comment[len(_HASH_PREFIX):].decode(errors="replace")
    return None


def _check_token(spec: FMUSpec) -> None:
    """The C code and the modelDescription must carry the same GUID / instantiation token."""
    if not (spec.token_header and spec.token_macro):
        return
    text = spec.model_description.read_text()
    attr = "guid" if spec.fmi_version == "2.0" else "instantiationToken"
    m = re.search(rf'\b{attr}="([^"]+)"', text)
    found = m.group(1) if m else None
    c = re.search(rf'#define\s+{re.escape(spec.token_macro)}\s+"([^"]+)"', spec.token_header.read_text())
    in_c = c.group(1) if c else None
    if found is None or found != in_c:
        raise InputError(f"{attr} {found!r} does not match {spec.token_macro} = {in_c!r} in {spec.token_header.name}",
                         file=str(spec.model_description))


def _compiler() -> str:
    cc = shutil.which("gcc")
    if cc is None:
        raise FMUError("gcc not found on PATH: building the FMUs needs a C compiler "
                       "(on Debian/Ubuntu: apt-get install gcc)")
    return cc


def build_fmu(spec: FMUSpec, out_dir: Path, force: bool = False) -> Path:
    """Build one FMU into out_dir/<name>.fmu unless an up-to-date one is there."""
    header_dir = fmi_header_dir()
    digest = source_hash(spec, header_dir)
    target = out_dir / f"{spec.name}.fmu"
    if not force and target.is_file() and stored_hash(target) == digest:
        log.debug("%s is up to date", target)
        return target
    _check_token(spec)
    cc = _compiler()
    plat = platform_folder(spec.fmi_version)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="mdo-fmu-build-") as tmp:
        stage = Path(tmp)
        bin_dir = stage / "binaries" / plat
        bin_dir.mkdir(parents=True)
        ext = ".dylib" if sys.platform == "darwin" else ".so"
        lib = bin_dir / f"{spec.model_identifier}{ext}"
        include_dirs = sorted({str(p.parent) for p in (*spec.sources, *spec.headers)})
        cmd = [cc, *CFLAGS, *(f"-I{d}" for d in include_dirs), f"-I{header_dir}",
               *(str(s) for s in spec.sources), "-o", str(lib), *LIBS]
        log.info("building %s (FMI %s)", target.name, spec.fmi_version)
        log.debug("%s", " ".join(cmd))
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FMUError(f"gcc failed (exit {proc.returncode}) building {spec.name}:\n{proc.stderr.strip()}",
                           file=str(spec.source_dir))
        tmp_fmu = out_dir / f".{spec.name}.fmu.tmp{os.getpid()}"
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(spec.model_description, "modelDescription.xml")
            zf.write(lib, f"binaries/{plat}/{lib.name}")
            for f in (*spec.sources, *spec.headers):
                zf.write(f, f"sources/{f.name}")
            if spec.build_description is not None:
                zf.write(spec.build_description, "sources/buildDescription.xml")
            zf.comment = _HASH_PREFIX + digest.encode()
        os.replace(tmp_fmu, target)  # atomic: a reader never sees half an FMU
    return target


def build_dir(source_dir: Path, out_dir: Path | None = None, force: bool = False) -> list[Path]:
    """Build every FMU that source_dir/build.json lists (default output: the parent folder)."""
    source_dir = Path(source_dir)
    out = Path(out_dir) if out_dir is not None else source_dir.parent
    return [build_fmu(spec, out, force=force) for spec in load_specs(source_dir)]


def build_all(force: bool = False, fmus_dir: Path | None = None) -> list[Path]:
    """Build the FMU source folders under the repository's fmus/ (each with a build.json)."""
    root = Path(fmus_dir) if fmus_dir is not None else repository_fmus_dir()
    built = []
    for sub in sorted(p for p in root.iterdir() if (p / BUILD_FILE).is_file()):
        built.extend(build_dir(sub, root, force=force))
    if not built:
        log.warning("no FMU source folders (with %s) under %s", BUILD_FILE, root)
    for p in built:
        log.info("FMU ready: %s", p)
    return built


def engine_fmu_path(fmi_version: str = "3.0", build: bool = True) -> Path:
    """Path of the engine-surrogate FMU, building it first if it is missing or stale."""
    name = "engine_surrogate" if str(fmi_version).startswith("3") else "engine_surrogate_fmi2"
    root = repository_fmus_dir()
    if build:
        build_dir(root / "engine_surrogate", root)
    path = root / f"{name}.fmu"
    if not path.is_file():
        raise FMUError(f"{path.name} has not been built: run `mdo fmu build`", file=str(path))
    return path
