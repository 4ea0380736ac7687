"""The results directory: every file written atomically (a temporary file in the same folder, then a rename),
so a run interrupted at any moment leaves every finished result readable.

    study.yaml, study.json   the study as given and its digest (what --resume checks)
    runs/<run>.json          one finished run: its seed, strategy figures and every solution it converged
    solutions/<run>_<k>.json the first guess and the converged solution (guess dicts)
    histories/<run>_<k>_{guess,nlp,refined}.csv  time histories: first guess flown, NLP path points, refined
    recorders/<run>_<k>_round<r>.sql             OpenMDAO SqliteRecorder database of each NLP solve
    summary.json, runs.csv, table.md             made from runs/ (mdo report remakes them)
    n2.html, figures/                            the coupled model's N2 and the figures (mdo plot)
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile

import numpy as np

from mdo.errors import InputError


def atomic_write(path: str, data: str | bytes) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.splitext(path)[1])
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def jsonable(obj):
    """numpy arrays and scalars as lists and floats; non-finite floats as None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: str, obj) -> None:
    atomic_write(path, json.dumps(jsonable(obj), indent=1, sort_keys=False) + "\n")


def read_json(path: str):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def guess_from_json(d: dict) -> dict:
    """The guess dict back from its JSON form (lists -> arrays)."""
    return {"initial": {k: float(v) for k, v in d.get("initial", {}).items()},
            "parameters": {k: np.asarray(v, dtype=float) for k, v in d.get("parameters", {}).items()},
            "phases": {pn: {part: ({k: np.asarray(v, dtype=float) for k, v in val.items()}
                                   if isinstance(val, dict) else np.asarray(val, dtype=float))
                            for part, val in ph.items()}
                       for pn, ph in d["phases"].items()},
            # a co-design solution's design variables and vehicle outputs (mdo.study.codesign)
            **{k: {n: np.asarray(v, dtype=float) for n, v in d[k].items()} for k in ("design", "vehicle") if k in d}}


def write_table_csv(path: str, table: dict) -> None:
    keys = list(table)
    n = len(table[keys[0]]) if keys else 0
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(keys)
    for i in range(n):
        w.writerow([table[k][i] for k in keys])
    atomic_write(path, buf.getvalue())


def read_table_csv(path: str) -> dict:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    keys, body = rows[0], rows[1:]
    out = {}
    for j, k in enumerate(keys):
        col = [r[j] for r in body]
        try:
            out[k] = np.array([float(v) for v in col])
        except ValueError:
            out[k] = np.array(col, dtype=object)
    return out


# --- the results directory --------------------------------------------------------------------------
class ResultsDir:
    def __init__(self, path: str):
        self.path = path

    def sub(self, *parts) -> str:
        return os.path.join(self.path, *parts)

    def prepare(self, study, resume: bool) -> None:
        """Create the folder (or check, with resume, that it holds this study's results)."""
        marker = self.sub("study.json")
        if os.path.exists(marker):
            old = read_json(marker)
            if old.get("digest") != study.digest:
                if resume:
                    raise InputError(f"{self.path} holds the results of another study ({old.get('file')}, "
                                     f"sha256 {str(old.get('digest'))[:12]}); --resume needs the same study file",
                                     file=study.file, key="--resume")
                raise InputError(f"{self.path} holds the results of another study ({old.get('file')}); "
                                 "choose another --out or delete it", file=study.file, key="--out")
        try:
            for d in ("runs", "solutions", "histories", "recorders", "figures"):
                os.makedirs(self.sub(d), exist_ok=True)
            probe = self.sub(".write-test")
            with open(probe, "w") as fh:
                fh.write("")
            os.unlink(probe)
        except OSError as err:
            raise InputError(f"the output directory {self.path} is not writable: {err.strerror}",
                             file=study.file, key="outputs.dir") from None
        if not resume:
            for f in os.listdir(self.sub("runs")):
                os.unlink(self.sub("runs", f))
        import yaml

        # the study as resolved (a study that extends another is written whole), so that `mdo report` and
        # `mdo plot` can read it from here alone
        atomic_write(self.sub("study.yaml"), f"# {study.name}, from {study.file}\n"
                     + yaml.safe_dump(study.raw, sort_keys=False))
        write_json(marker, {"file": study.file, "name": study.name, "digest": study.digest})

    def finished_runs(self) -> dict[str, dict]:
        out = {}
        d = self.sub("runs")
        if not os.path.isdir(d):
            return out
        for f in sorted(os.listdir(d)):
            if f.endswith(".json") and not f.startswith("."):
                try:
                    out[f[:-5]] = read_json(os.path.join(d, f))
                except (OSError, ValueError):
                    continue  # not finished (cannot happen with atomic writes, but never trust a file)
        return out
