"""Cross-checks of a modelDescription's XML, made before fmpy reads it.

fmpy trusts the references inside a description: an unknown value reference ends in a bare
KeyError (`cannot read modelDescription.xml: 3`), duplicate names are accepted (one name then
reads another variable's values), and an output that the model structure does not list, or a
dependency on an output, passes unnoticed (a variable switched from input to output stays at its
start value). Each check here raises an FMUError that names the file and the variable.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from mdo.errors import FMUError

_FMI3_STRUCTURE = ("Output", "ContinuousStateDerivative", "ClockedState", "InitialUnknown", "EventIndicator")


def _vr_of(el: ET.Element, path: Path) -> int:
    name = el.get("name")
    raw = el.get("valueReference")
    if raw is None:
        raise FMUError(f"variable {name!r} has no valueReference", file=str(path))
    try:
        vr = int(raw)
    except ValueError:
        raise FMUError(f"variable {name!r}: valueReference {raw!r} is not an integer", file=str(path)) from None
    if vr < 0:
        raise FMUError(f"variable {name!r}: valueReference {vr} is negative", file=str(path))
    return vr


def _ints(text: str | None, what: str, path: Path) -> list[int]:
    try:
        return [int(t) for t in (text or "").split()]
    except ValueError:
        raise FMUError(f"{what}: {text!r} is not a list of integers", file=str(path)) from None


def check_description(root: ET.Element, path: Path) -> None:
    """Names and value references unique; every reference of the model structure and of array
    dimensions resolves; outputs and the model structure's Output list agree; outputs depend on
    inputs, states, parameters or time only (never on another output)."""
    fmi2 = (root.get("fmiVersion") or "").startswith("2")
    elements = [el for el in root.iterfind("ModelVariables/*")
                if not fmi2 or el.tag == "ScalarVariable"]
    by_name: dict[str, int] = {}
    by_vr: dict[int, ET.Element] = {}
    for el in elements:
        name = el.get("name")
        if not name:
            raise FMUError(f"a {el.tag} in ModelVariables has no name", file=str(path))
        vr = _vr_of(el, path)
        if name in by_name:
            raise FMUError(f"variable name {name!r} is declared twice (value references {by_name[name]} "
                           f"and {vr})", file=str(path))
        by_name[name] = vr
        other = by_vr.get(vr)
        if other is not None:
            # FMI 2 aliases share a value reference and a type; FMI 3 has no aliases of that kind.
            same_type = fmi2 and len(other) and len(el) and other[0].tag == el[0].tag
            if not same_type:
                raise FMUError(f"variables {other.get('name')!r} and {name!r} share value reference {vr}",
                               file=str(path))
        else:
            by_vr[vr] = el
    if fmi2:
        _check_fmi2_structure(root, elements, path)
    else:
        _check_fmi3_structure(root, by_vr, path)


def _causality(el: ET.Element) -> str:
    return el.get("causality") or "local"


def _check_outputs(listed: list[ET.Element], elements, states: set[int], deps, path: Path) -> None:
    """listed: the Output entries' variables; deps: per entry, the variables they depend on."""
    names = {el.get("name") for el in listed}
    for el in listed:
        if _causality(el) != "output":
            raise FMUError(f"ModelStructure lists {el.get('name')!r} as an output, but its causality is "
                           f"{_causality(el)!r}", file=str(path))
    for el in elements:
        if _causality(el) == "output" and el.get("name") not in names:
            raise FMUError(f"variable {el.get('name')!r} has causality 'output' but is not in the model "
                           "structure's outputs", file=str(path))
    for el, on in zip(listed, deps):
        for d, key in on:
            if _causality(d) == "output" and key not in states:
                raise FMUError(f"output {el.get('name')!r} depends on {d.get('name')!r}, whose causality is "
                               "'output'; outputs can depend on inputs, states, parameters and time only",
                               file=str(path))


def _check_fmi3_structure(root: ET.Element, by_vr: dict[int, ET.Element], path: Path) -> None:
    for el in by_vr.values():
        for dim in el.iterfind("Dimension"):
            ref = dim.get("valueReference")
            if ref is not None:
                r = _ints(ref, f"variable {el.get('name')!r}: Dimension valueReference", path)
                if len(r) != 1 or r[0] not in by_vr:
                    raise FMUError(f"variable {el.get('name')!r}: Dimension valueReference {ref} matches no "
                                   "variable", file=str(path))
    states = set()
    for el in by_vr.values():
        if el.get("derivative") is not None:
            states.update(_ints(el.get("derivative"), f"variable {el.get('name')!r}: derivative", path))
    outputs, deps = [], []
    for tag in _FMI3_STRUCTURE:
        for entry in root.iterfind(f"ModelStructure/{tag}"):
            ref = entry.get("valueReference")
            vr = _ints(ref, f"ModelStructure {tag} valueReference", path)
            if len(vr) != 1 or vr[0] not in by_vr:
                raise FMUError(f"ModelStructure {tag} valueReference {ref} matches no variable", file=str(path))
            var = by_vr[vr[0]]
            on = []
            for d in _ints(entry.get("dependencies"), f"dependencies of {var.get('name')!r}", path):
                if d not in by_vr:
                    raise FMUError(f"the dependencies of {tag} {var.get('name')!r} name value reference {d}, "
                                   "which matches no variable", file=str(path))
                on.append((by_vr[d], d))
            if tag == "Output":
                outputs.append(var)
                deps.append(on)
    _check_outputs(outputs, by_vr.values(), states, deps, path)


def _check_fmi2_structure(root: ET.Element, elements: list[ET.Element], path: Path) -> None:
    n = len(elements)

    def variable(index: int, what: str) -> ET.Element:
        if not 1 <= index <= n:
            raise FMUError(f"{what} refers to variable index {index}, but ModelVariables has {n} variables "
                           "(indices start at 1)", file=str(path))
        return elements[index - 1]

    states = set()
    for el in elements:
        typed = el[0] if len(el) else None
        if typed is not None and typed.get("derivative") is not None:
            for i in _ints(typed.get("derivative"), f"variable {el.get('name')!r}: derivative", path):
                variable(i, f"the derivative attribute of {el.get('name')!r}")
                states.add(i)
    outputs, deps = [], []
    for group in ("Outputs", "Derivatives", "InitialUnknowns"):
        for entry in root.iterfind(f"ModelStructure/{group}/Unknown"):
            idx = _ints(entry.get("index"), f"ModelStructure {group} index", path)
            if len(idx) != 1:
                raise FMUError(f"ModelStructure {group}: an Unknown has index {entry.get('index')!r}", file=str(path))
            var = variable(idx[0], f"ModelStructure {group}")
            on = [(variable(d, f"the dependencies of {var.get('name')!r} in {group}"), d)
                  for d in _ints(entry.get("dependencies"), f"dependencies of {var.get('name')!r}", path)]
            if group == "Outputs":
                outputs.append(var)
                deps.append(on)
    _check_outputs(outputs, elements, states, deps, path)
