"""The FMU file and its modelDescription: archive checks, the variables, units, capabilities.

Everything here reads the file; nothing loads the binary. fmpy parses the description; before it
does, `checked_description` cross-checks the XML itself (names, value references, the model
structure's references and causalities), so a malformed description is an FMUError that names
the variable instead of fmpy's bare KeyError.
"""
from __future__ import annotations

import difflib
import os
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from mdo.errors import FMUError
from mdo.fmu.checks import check_description

SUPPORTED_VERSIONS = ("2.0", "3.0")
REAL = ("Real", "Float64")
INTEGER_TYPES = ("UInt64", "Int64", "UInt32", "Int32", "UInt16", "Int16", "UInt8", "Int8")


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str
    causality: str
    variability: str
    units: str | None  # OpenMDAO spelling, or None for dimensionless / no unit
    fmu_unit: str | None
    start: str | None
    size_vr: int | None  # FMI 3: value reference of the structural parameter sizing a 1-D array
    fixed_shape: tuple[int, ...]  # FMI 3: dimensions given by a start value
    description: str
    min: str | None = None
    max: str | None = None


def _fmpy():
    import fmpy

    return fmpy


# Reading a damaged archive fails in any of these (bad CRC and bad headers are BadZipFile, a bad
# deflate stream zlib.error, a cut-off member EOFError, a bad offset OSError or ValueError).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError)


def zip_members(path: Path) -> list[str]:
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.namelist()
    except ZIP_ERRORS as exc:
        raise FMUError(f"damaged FMU archive: {exc}", file=str(path)) from None


def read_member(path: Path, member: str) -> bytes:
    """One member's bytes; a damaged archive (CRC, truncation, bad compression) is an FMUError
    naming the file and the member."""
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.read(member)
    except KeyError:
        raise FMUError(f"the archive has no {member}", file=str(path)) from None
    except ZIP_ERRORS as exc:
        raise FMUError(f"damaged FMU archive, cannot read {member}: {exc}", file=str(path)) from None


def extract(path: Path, dest: Path) -> None:
    """Unzip the FMU into dest, every member checked (CRC) and kept inside dest."""
    root = Path(dest).resolve()
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            for info in infos:
                target = (root / info.filename).resolve()
                if info.filename.startswith("/") or "\\" in info.filename or \
                        (target != root and root not in target.parents):
                    break
            else:
                for info in infos:
                    zf.extract(info, root)
                return
    except ZIP_ERRORS as exc:
        raise FMUError(f"damaged FMU archive, cannot extract it: {exc}", file=str(path)) from None
    raise FMUError(f"archive member {info.filename!r} would be written outside the unzip folder",
                   file=str(path))


def binary_platforms(members: list[str]) -> list[str]:
    return sorted({m.split("/")[1] for m in members if m.startswith("binaries/") and m.count("/") >= 2
                   and not m.endswith("/")})


def check_fmu_file(path: str | os.PathLike) -> Path:
    """Missing file, not a zip, no modelDescription.xml: each gets an FMUError naming the file."""
    p = Path(path)
    if not p.is_file():
        raise FMUError("FMU file not found" + (" (it is a folder)" if p.is_dir() else ""), file=str(p))
    if not zipfile.is_zipfile(p):
        raise FMUError("not an FMU: the file is not a zip archive", file=str(p))
    if "modelDescription.xml" not in zip_members(p):
        raise FMUError("not an FMU: the archive has no modelDescription.xml at its root", file=str(p))
    return p


def read_model_description(path: str | os.PathLike):
    """(fmpy's ModelDescription, the XML root), after the file checks, the FMI version check and
    the cross-checks of `check_description`."""
    p = check_fmu_file(path)
    raw = read_member(p, "modelDescription.xml")
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise FMUError(f"modelDescription.xml is not valid XML: {exc}", file=str(p)) from None
    version = root.get("fmiVersion") or ""
    if version not in SUPPORTED_VERSIONS and not version.startswith("3.0."):
        raise FMUError(f"unsupported FMI version {version!r}: FMUComponent supports FMI "
                       + " and ".join(SUPPORTED_VERSIONS), file=str(p))
    check_description(root, p)
    try:
        md = _fmpy().read_model_description(str(p), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for malformed descriptions
        raise FMUError(f"cannot read modelDescription.xml: {type(exc).__name__}: {exc}", file=str(p)) from exc
    return md, root


def interface_flags(root: ET.Element) -> dict[str, dict[str, str]]:
    """Capability attributes per interface, read from the XML itself: fmpy 0.3.32 misses some
    FMI 3 flags (providesDirectionalDerivatives is reported False, FMPy #878)."""
    return {tag: dict(el.attrib) for tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")
            if (el := root.find(tag)) is not None}


def _om_units(unit: str | None, md, path: Path, var: str) -> str | None:
    if unit is None or unit in ("", "1", "-"):
        return None
    from openmdao.utils.units import valid_units

    if valid_units(unit):
        return unit
    # Not an OpenMDAO spelling: rebuild it from the SI exponents of its UnitDefinition.
    for u in md.unitDefinitions or []:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            if b.factor != 1.0 or b.offset != 0.0:
                break
            parts = [f"{sym}**{e}" if e != 1 else sym
                     for sym, e in (("kg", b.kg), ("m", b.m), ("s", b.s), ("A", b.A), ("K", b.K),
                                    ("mol", b.mol), ("cd", b.cd), ("rad", b.rad)) if e]
            spelled = "*".join(parts) if parts else None
            if spelled is None or valid_units(spelled):
                return spelled
    raise FMUError(f"unit {unit!r} of variable {var!r} has no OpenMDAO equivalent; give the "
                   "variable's units in the `variables` option", file=str(path))


def _bounds(root: ET.Element) -> dict[str, tuple[str | None, str | None]]:
    """name -> (min, max) from the XML: fmpy 0.3.32 leaves them None for FMI 3 integers."""
    out = {}
    for el in root.iterfind("ModelVariables/*"):
        src = el[0] if el.tag == "ScalarVariable" and len(el) else el  # FMI 2: on the type element
        if el.get("name") is not None:
            out[el.get("name")] = (src.get("min"), src.get("max"))
    return out


def variables_of(md, path: Path, root: ET.Element | None = None) -> dict[str, Variable]:
    bounds = _bounds(root) if root is not None else {}
    out = {}
    for v in md.modelVariables:
        size_vr, fixed = None, ()
        dims = getattr(v, "dimensions", None) or []
        if len(dims) == 1 and dims[0].valueReference is not None:
            size_vr = dims[0].valueReference
        elif dims:
            fixed = tuple(int(d.start) if d.start is not None else -1 for d in dims)
        lo, hi = bounds.get(v.name, (None, None))
        out[v.name] = Variable(
            name=v.name, vr=v.valueReference, type=v.type, causality=v.causality or "local",
            variability=v.variability or "continuous",
            units=_om_units(v.unit, md, path, v.name) if v.type in REAL else None,
            fmu_unit=v.unit, start=v.start, size_vr=size_vr, fixed_shape=fixed,
            description=v.description or "", min=lo, max=hi)
    return out


def unknown_name_error(path: Path, key: str, name: str, known) -> FMUError:
    close = difflib.get_close_matches(name, list(known), n=5, cutoff=0.5)
    hint = f"; close names: {', '.join(close)}" if close else "; the FMU has: " + ", ".join(sorted(known)[:20])
    return FMUError(f"no variable {name!r} in the FMU{hint}", file=str(path), key=key)


def describe_fmu(path: str | os.PathLike) -> str:
    """Text listing of an FMU: variables, units, capabilities and binary platforms."""
    p = Path(path)
    md, root = read_model_description(p)
    flags = interface_flags(root)
    lines = [f"{p.name}: {md.modelName} (FMI {md.fmiVersion})"]
    if md.description:
        lines.append(f"  {md.description}")
    lines.append(f"  generated by: {md.generationTool or '?'}")
    members = zip_members(p)
    plats = binary_platforms(members)
    has_sources = any(m.startswith("sources/") for m in members)
    lines.append("  platforms: " + (", ".join(plats) if plats else "none")
                 + (" (+ C sources)" if has_sources else ""))
    lines.append("  interfaces:")
    for tag, attrs in flags.items():
        caps = ", ".join(f"{k}={v}" for k, v in sorted(attrs.items()) if k != "modelIdentifier")
        lines.append(f"    {tag} ({attrs.get('modelIdentifier')}): {caps or 'no optional capabilities'}")
    lines.append("  variables:")
    header = f"    {'name':<24} {'vr':>4} {'type':<8} {'causality':<20} {'variability':<12} {'unit':<12} {'start':<10} shape"
    lines.append(header)
    names = {v.valueReference: v.name for v in md.modelVariables}
    for v in md.modelVariables:
        dims = getattr(v, "dimensions", None) or []
        shape = "x".join(names.get(d.valueReference, "?") if d.valueReference is not None else str(d.start)
                         for d in dims) or "scalar"
        lines.append(f"    {v.name:<24} {v.valueReference:>4} {v.type:<8} {v.causality or '':<20} "
                     f"{v.variability or '':<12} {v.unit or '-':<12} {str(v.start) if v.start is not None else '':<10} {shape}")
    return "\n".join(lines)
