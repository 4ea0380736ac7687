"""Reading a study's YAML with the line of every key, and the checked access the schema is written in.

Every error about the study is a `StudyError`: one message naming the file, the line and the YAML path of
the key (`phases.rocket.states.r.lower`), what was expected and what was found.
"""
from __future__ import annotations

import os
from typing import Any, Callable

import yaml

from mdo.errors import InputError
from mdo.study.hints import did_you_mean
from mdo.study.quantities import QuantityError, parse_quantity

REQUIRED = object()


class StudyError(InputError):
    """A study file that cannot be used (syntax, keys, values, units, references)."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 key: str | None = None):
        where = ", ".join(p for p in (file and f"file {file}", line and f"line {line}",
                                      key and f"key {key}") if p)
        ValueError.__init__(self, f"{where}: {message}" if where else message)
        self.file, self.line, self.key = file, line, key


def load_study_yaml(path: str, _seen: tuple = ()) -> tuple[Any, dict[tuple, tuple[str, int]]]:
    """load_yaml, with `extends: other.yaml` (relative to this file) merged under this file's keys: mappings
    merge key by key, anything else replaces, and a key set to null removes the base's key."""
    data, lines = load_yaml(path)
    lines = {k: (path, v) for k, v in lines.items()}
    if not isinstance(data, dict) or "extends" not in data:
        return data, lines
    base_rel = data.pop("extends")
    if not isinstance(base_rel, str):
        raise StudyError(f"a study file name expected, found {base_rel!r}", file=path, line=lines[("extends",)][1],
                         key="extends")
    base_path = os.path.normpath(os.path.join(os.path.dirname(path), base_rel))
    if base_path in _seen or base_path == os.path.normpath(path):
        chain = " -> ".join(_seen + (os.path.normpath(path), base_path))
        raise StudyError(f"a cycle of extends: {chain}", file=path, line=lines[("extends",)][1], key="extends")
    if not os.path.isfile(base_path):
        raise StudyError(f"the study it extends, {base_path}, does not exist", file=path,
                         line=lines[("extends",)][1], key="extends")
    base, base_lines = load_study_yaml(base_path, _seen + (os.path.normpath(path),))
    return _merge(base, data, (), base_lines, lines), base_lines


def _merge(base, over, path, lines, over_lines):
    if not (isinstance(base, dict) and isinstance(over, dict)):
        for k in [k for k in lines if k[:len(path)] == path]:
            del lines[k]
        lines.update({k: v for k, v in over_lines.items() if k[:len(path)] == path})
        return over
    out = dict(base)
    for k, v in over.items():
        if v is None:
            out.pop(k, None)
            # a message about the removed key (now missing) points at the null that removed it
            for p in [p for p in lines if p[:len(path) + 1] == path + (k,)]:
                del lines[p]
            lines[path + (k,)] = over_lines[path + (k,)]
        else:
            out[k] = _merge(base.get(k), v, path + (k,), lines, over_lines) if k in base else v
            lines[path + (k,)] = over_lines[path + (k,)]
            if k not in base:
                lines.update({p: l for p, l in over_lines.items() if p[:len(path) + 1] == path + (k,)})
    return out


def load_yaml(path: str) -> tuple[Any, dict[tuple, int]]:
    """(data, {key path tuple: line}) of a YAML file; StudyError on unreadable or malformed files."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as err:
        raise StudyError(f"cannot read the study: {err.strerror}", file=path) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        col = f", column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err)
        # where the parser stopped is often past the mistake (an unclosed bracket or quote): say where the
        # construct it was reading began
        cmark, context = getattr(err, "context_mark", None), getattr(err, "context", None)
        if cmark is not None and context and (cmark.line, cmark.column) != (mark and (mark.line, mark.column)):
            problem += f" ({context} that begins at line {cmark.line + 1}, column {cmark.column + 1})"
        raise StudyError(f"YAML syntax error{col}: {problem}", file=path, line=line) from None
    if node is None:
        raise StudyError("the study is empty", file=path, line=1)
    lines: dict[tuple, int] = {}
    loader = yaml.SafeLoader("")
    return _value(node, (), lines, loader, path), lines


def _value(node, path, lines, loader, file):
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out = {}
        for knode, vnode in node.value:
            key = loader.construct_object(knode, deep=True)
            if not isinstance(key, str):
                raise StudyError(f"keys are names, found {key!r}", file=file, line=knode.start_mark.line + 1,
                                 key=".".join(map(str, path)) or None)
            if key in out:
                raise StudyError(f"key {key!r} given twice", file=file, line=knode.start_mark.line + 1,
                                 key=".".join(map(str, path + (key,))))
            out[key] = _value(vnode, path + (key,), lines, loader, file)
            # the line of the key itself: a block mapping's value node starts on the line of its first key,
            # which is not where a message about the mapping (a key missing from it) should point
            lines[path + (key,)] = knode.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_value(v, path + (i,), lines, loader, file) for i, v in enumerate(node.value)]
    return loader.construct_object(node, deep=True)


class Context:
    """The file, where each key was written (file, line) and the study's named constants, shared by every
    Section."""

    def __init__(self, file: str, lines: dict[tuple, tuple[str, int]]):
        self.file = file
        self.lines = lines
        self.constants: dict = {}

    def error(self, path: tuple, message: str) -> StudyError:
        file, line = self.file, None
        for k in range(len(path), -1, -1):  # the nearest key that has a line
            where = self.lines.get(tuple(path[:k]))
            if where is not None:
                file, line = where
                break
        return StudyError(message, file=file, line=line, key=".".join(map(str, path)) or None)


class Section:
    """A mapping of the study at `path`: take() each known key, then done() rejects the rest."""

    def __init__(self, ctx: Context, data: Any, path: tuple, what: str = "a mapping"):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ctx.error(path, f"{what} expected, found {_kind(data)} {data!r}")
        self.ctx, self.data, self.path = ctx, data, path
        self.used: set[str] = set()

    def has(self, key: str) -> bool:
        return key in self.data

    def take(self, key: str, conv: Callable | None = None, default: Any = REQUIRED) -> Any:
        self.used.add(key)
        if key not in self.data or self.data[key] is None and default is not REQUIRED:
            if default is REQUIRED:
                self._misspelled()
                raise self.ctx.error(self.path + (key,), f"missing key {key!r}"
                                     + (f" in {'.'.join(map(str, self.path))}" if self.path else ""))
            return default
        value = self.data[key]
        return value if conv is None else conv(self, key, value)

    def sub(self, key: str, what: str = "a mapping", required: bool = False) -> "Section":
        if required and key not in self.data:
            self.take(key)
        self.used.add(key)
        return Section(self.ctx, self.data.get(key), self.path + (key,), what)

    def items(self, key: str):
        """(name, Section) for a mapping of named mappings (states, controls, phases)."""
        sec = self.sub(key)
        sec.used = set(sec.data)
        return [(name, Section(self.ctx, v, self.path + (key, name))) for name, v in sec.data.items()]

    def error(self, key: str | None, message: str) -> StudyError:
        return self.ctx.error(self.path + ((key,) if key is not None else ()), message)

    def _misspelled(self) -> None:
        """A required key is missing: if a key not read yet is a near miss of one read so far (the missing
        one included), the misspelling is the error to report, not its consequence."""
        for k in self.data:
            if k not in self.used:
                hint = did_you_mean(k, sorted(self.used), cutoff=0.8)
                if hint:
                    raise self.error(k, f"unknown key {k!r}{hint}")

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            k = unknown[0]
            hint = did_you_mean(k, sorted(self.used)) or f"; known keys: {', '.join(sorted(self.used))}"
            raise self.error(k, f"unknown key {k!r}{hint}")


def _kind(v) -> str:
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", type(None): "nothing"}.get(
        type(v), type(v).__name__)


# --- converters: conv(section, key, raw) -> value ----------------------------------------------------
def integer(minimum: int | None = None):
    def conv(sec, key, raw):
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise sec.error(key, f"an integer expected, found {_kind(raw)} {raw!r}")
        if minimum is not None and raw < minimum:
            raise sec.error(key, f"an integer >= {minimum} expected, found {raw}")
        return raw
    return conv


def number(lower: float | None = None, upper: float | None = None, strict_lower: bool = False):
    def conv(sec, key, raw):
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            try:
                q = parse_quantity(raw, sec.ctx.constants)
                value = q.to(None)
            except QuantityError as err:
                raise sec.error(key, f"a number expected: {err}") from None
        else:
            value = float(raw)
        _range(sec, key, value, lower, upper, strict_lower, "")
        return value
    return conv


def quantity(units: str | None, lower: float | None = None, upper: float | None = None,
             strict_lower: bool = False):
    """A quantity converted to `units` (a plain number is taken in those units)."""
    def conv(sec, key, raw):
        try:
            value = parse_quantity(raw, sec.ctx.constants).to(units)
        except QuantityError as err:
            raise sec.error(key, f"a quantity in units compatible with {units!r} expected: {err}" if units
                            else str(err)) from None
        _range(sec, key, value, lower, upper, strict_lower, f" {units}" if units else "")
        return value
    return conv


def _range(sec, key, value, lower, upper, strict_lower, unit):
    if lower is not None and (value < lower or (strict_lower and value == lower)):
        raise sec.error(key, f"a value {'>' if strict_lower else '>='} {lower:g}{unit} expected, "
                             f"found {value:g}{unit}")
    if upper is not None and value > upper:
        raise sec.error(key, f"a value <= {upper:g}{unit} expected, found {value:g}{unit}")


def boolean(sec, key, raw):
    if not isinstance(raw, bool):
        raise sec.error(key, f"true or false expected, found {_kind(raw)} {raw!r}")
    return raw


def text(choices: tuple | None = None):
    def conv(sec, key, raw):
        if not isinstance(raw, str):
            raise sec.error(key, f"a string expected, found {_kind(raw)} {raw!r}")
        if choices is not None and raw not in choices:
            raise sec.error(key, f"one of {', '.join(map(str, choices))} expected, found {raw!r}"
                                 f"{did_you_mean(raw, choices)}")
        return raw
    return conv
