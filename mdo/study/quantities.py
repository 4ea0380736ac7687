"""Quantities with units as a study writes them: `5 km`, `6 deg`, `2.47e5 kg`, `R_e + 30 km`, `2 * v_f`.

A quantity is a number with an optional unit, a named constant of the study, or a sum, difference, product
or quotient of those (with parentheses). Units are OpenMDAO's own unit strings (`m**2`, `kg/s`, `deg`) and
every conversion goes through OpenMDAO's unit library, so the YAML accepts exactly the units an OpenMDAO
variable accepts. A quantity evaluates to (value in SI-consistent base form, unit string) and is then
converted to the units of the variable it sets.
"""
from __future__ import annotations

import os
import re
from configparser import ConfigParser
from dataclasses import dataclass

import openmdao.utils.units as om_units
from openmdao.utils.units import _find_unit, convert_units, is_compatible, valid_units

from mdo.study.hints import did_you_mean


def _library() -> tuple[set, set]:
    """(prefixes, unit names) of OpenMDAO's unit library file."""
    cp = ConfigParser()
    cp.optionxform = str  # unit names are case-sensitive
    cp.read(os.path.join(os.path.dirname(om_units.__file__), "unit_library.ini"))
    base = {name.strip() for _, name in cp.items("base_units")}  # 'length: m'
    return set(cp.options("prefixes")), base | set(cp.options("units"))


_PREFIXES, _NAMES = _library()


def known_units(unit: str) -> bool:
    """valid_units, but independent of what was parsed before.

    OpenMDAO adds every prefixed unit it parses to its table, and then accepts that name with a second
    prefix: 'kms' is unknown until 'ms' has been read anywhere in the process, then it is 1 s. So each
    name must be a unit of the library itself, or one prefix and such a unit."""
    for name in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", unit):
        if not (name in _NAMES or any(name.startswith(p) and name[len(p):] in _NAMES for p in _PREFIXES)):
            return False
    return valid_units(unit)


class QuantityError(ValueError):
    """A quantity that cannot be read or converted; the schema adds file, line and key."""


@dataclass(frozen=True)
class Quantity:
    value: float
    units: str | None  # None: a plain number

    def to(self, units: str | None) -> float:
        """The value in `units`. A plain number is taken as already in those units; dimensionless
        target units accept only a plain number or a dimensionless quantity."""
        if self.units is None or units is None:
            if self.units is not None and units is None and not _find_unit(self.units).is_dimensionless():
                raise QuantityError(f"a plain number expected, found a quantity in {self.units!r}")
            return float(self.value)
        if not is_compatible(self.units, units):
            raise QuantityError(f"units {self.units!r} cannot be converted to {units!r}")
        return float(convert_units(self.value, self.units, units))


_TOKEN = re.compile(r"\s*(?:(?P<num>[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)|(?P<name>[A-Za-z_][A-Za-z_0-9]*)"
                    r"|(?P<op>\*\*|[-+*/()]))")
_UNIT = re.compile(r"\s*(?P<unit>[A-Za-z_][A-Za-z_0-9]*(?:\s*(?:\*\*\s*-?[0-9]+|[*/]\s*[A-Za-z_][A-Za-z_0-9]*"
                   r"(?:\*\*-?[0-9]+)?))*|%)")


class _Parser:
    def __init__(self, text: str, constants: dict[str, Quantity]):
        self.text = text
        self.pos = 0
        self.constants = constants

    def error(self, what: str) -> QuantityError:
        return QuantityError(f"{what} in quantity {self.text!r} (at character {self.pos + 1})")

    def peek(self):
        m = _TOKEN.match(self.text, self.pos)
        if not m or m.end() == self.pos:
            return None
        return m

    def parse(self) -> Quantity:
        q = self.expr()
        if self.text[self.pos:].strip():
            raise self.error(f"unexpected {self.text[self.pos:].strip()!r}")
        return q

    def expr(self) -> Quantity:
        q = self.term()
        while (m := self.peek()) and m.group("op") in ("+", "-"):
            self.pos = m.end()
            r = self.term()
            q = _add(q, r, -1.0 if m.group("op") == "-" else 1.0, self)
        return q

    def term(self) -> Quantity:
        q = self.factor()
        while (m := self.peek()) and m.group("op") in ("*", "/"):
            self.pos = m.end()
            r = self.factor()
            q = _mul(q, r, m.group("op"), self)
        return q

    def factor(self) -> Quantity:
        m = self.peek()
        if m is None:
            raise self.error("a number, a unit or a constant expected")
        self.pos = m.end()
        if m.group("op") == "-":
            q = self.factor()
            return Quantity(-q.value, q.units)
        if m.group("op") == "(":
            q = self.expr()
            m2 = self.peek()
            if not m2 or m2.group("op") != ")":
                raise self.error("')' expected")
            self.pos = m2.end()
            return q
        if m.group("num") is not None:
            value = float(m.group("num"))
            u = _UNIT.match(self.text, self.pos)
            if u and u.group("unit"):
                unit = re.sub(r"\s+", "", u.group("unit"))
                if unit not in self.constants:
                    if unit != "%" and not known_units(unit):
                        raise QuantityError(f"unknown unit {unit!r} in quantity {self.text!r}")
                    self.pos = u.end()
                    return Quantity(value, unit)
            return Quantity(value, None)
        if m.group("name") is not None:
            name = m.group("name")
            if name in self.constants:
                return self.constants[name]
            hint = did_you_mean(name, sorted(self.constants))
            raise QuantityError(f"unknown constant {name!r} in quantity {self.text!r}{hint} (constants: "
                                f"{', '.join(sorted(self.constants)) or 'none defined'})")
        raise self.error(f"unexpected {m.group(0).strip()!r}")


def _add(a: Quantity, b: Quantity, sign: float, p: _Parser) -> Quantity:
    if a.units is None and b.units is None:
        return Quantity(a.value + sign * b.value, None)
    if a.units is None or b.units is None:
        raise p.error("a plain number added to a quantity with units")
    if not is_compatible(a.units, b.units):
        raise p.error(f"units {a.units!r} and {b.units!r} added")
    return Quantity(a.value + sign * convert_units(b.value, b.units, a.units), a.units)


def _mul(a: Quantity, b: Quantity, op: str, p: _Parser) -> Quantity:
    if op == "/" and b.value == 0:
        raise p.error("division by zero")
    if b.units is None:
        return Quantity(a.value * b.value if op == "*" else a.value / b.value, a.units)
    if a.units is None and op == "*":
        return Quantity(a.value * b.value, b.units)
    units = f"({a.units or '1'}){op}({b.units})"
    if not known_units(units):
        raise p.error(f"units {units!r} cannot be formed")
    return Quantity(a.value * b.value if op == "*" else a.value / b.value, units)


def parse_quantity(raw, constants: dict[str, Quantity] | None = None) -> Quantity:
    """A YAML scalar (number or string) as a Quantity; raises QuantityError."""
    if isinstance(raw, bool):
        raise QuantityError(f"a number or a quantity with units expected, found {raw!r}")
    if isinstance(raw, (int, float)):
        return Quantity(float(raw), None)
    if not isinstance(raw, str):
        raise QuantityError(f"a number or a quantity with units expected, found {type(raw).__name__} {raw!r}")
    q = _Parser(raw.strip(), constants or {}).parse()
    if q.units == "%":
        return Quantity(q.value / 100.0, None)
    return q
