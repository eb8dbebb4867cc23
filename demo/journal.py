"""Resumable data writers: a journal of finished jobs, so a killed `datagen` / `onpolicy` run can be finished.

Both writers split their work into jobs (one trajectory task, or one rollout, of one scene) that are
deterministic for their key. While a run is in progress, ``OUT/.progress/`` holds ``options.json`` (the run's
options) and one ``<key>.json`` per finished job with the sidecar rows it produced, written by the worker that
ran it after its trajectory folders are complete (write to a temporary name, then rename). With ``resume``
(``--resume``) a later run with the same options skips the finished jobs, deletes the trajectory folders of the
unfinished ones (a kill may have left them half written) and runs the rest; the result is the dataset an
uninterrupted run writes. When ``dataset.json`` is written, ``.progress/`` is removed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

PROGRESS = ".progress"


class ResumeError(ValueError):
    """The output folder cannot be written or resumed as asked (the caller re-raises it as its own error)."""


def normalise(options: dict) -> dict:
    """``options`` as JSON would give them back (tuples become lists), so saved and given options compare."""
    return json.loads(json.dumps(options, sort_keys=True))


def start(out: str | os.PathLike, options: dict, *, resume: bool,
          flag: str = "--resume") -> dict[str, list[dict]] | None:
    """Prepare ``out`` for a run with ``options``; returns the finished jobs' rows by key.

    Returns None when ``resume`` is set and ``out`` already holds a finished dataset written with the same
    options (nothing to do). Raises :class:`ResumeError` if ``out`` is not empty and ``resume`` is not set, if it
    holds something this module did not write, or if its saved options differ from ``options``.
    """
    out = Path(out)
    options = normalise(options)
    if out.exists() and not out.is_dir():
        raise ResumeError(f"output folder {out} is a file; choose a new --out")
    busy = out.exists() and any(out.iterdir())
    if busy and not resume:
        hint = f", or {flag} to finish an interrupted run into it" if (out / PROGRESS).is_dir() else ""
        raise ResumeError(f"output folder {out} exists and is not empty; choose a new --out{hint}")
    prog = out / PROGRESS
    if busy:
        sidecar = out / "dataset.json"
        if sidecar.exists():
            saved = json.loads(sidecar.read_text())
            saved = {**{k: v for k, v in saved.items() if k != "options"}, **saved.get("options", {})}
            if prog.is_dir():  # killed between writing dataset.json and removing the journal
                shutil.rmtree(prog)
            common = [k for k in options if k in saved]  # the sidecar has more fields, and older ones fewer
            _check_same(out, {k: options[k] for k in common}, {k: saved[k] for k in common}, flag)
            return None
        if not (prog / "options.json").exists():
            raise ResumeError(f"{out} holds no interrupted run to resume (no {PROGRESS}/options.json: it was not "
                              f"written by this tool, or by a version without {flag}); choose a new --out")
        _check_same(out, options, json.loads((prog / "options.json").read_text()), flag)
    prog.mkdir(parents=True, exist_ok=True)
    if not (prog / "options.json").exists():
        _write_atomic(prog / "options.json", options)
    done = {}
    for p in sorted(prog.glob("*.json")):
        if p.name != "options.json":
            done[p.stem] = json.loads(p.read_text())
    return done


def _check_same(out: Path, given: dict, saved: dict, flag: str) -> None:
    diff = sorted(k for k in set(given) | set(saved) if given.get(k) != saved.get(k))
    if diff:
        shown = "; ".join(f"{k}: {saved.get(k)!r} there, {given.get(k)!r} now" for k in diff[:5])
        raise ResumeError(f"{out} was written with other options ({shown}); {flag} needs the same options as the "
                          "interrupted run (or choose a new --out)")


def clean_unfinished(out: str | os.PathLike, done: dict[str, list[dict]], pattern: str) -> int:
    """Delete the folders in ``out`` whose names match ``pattern`` (the writer's trajectory names) and that no
    finished job wrote; returns how many."""
    keep = {r["name"] for rows in done.values() for r in rows}
    n = 0
    for d in Path(out).iterdir():
        if d.is_dir() and d.name not in keep and re.fullmatch(pattern, d.name):
            shutil.rmtree(d)
            n += 1
    return n


def record(out: str | os.PathLike, key: str, rows: list[dict]) -> None:
    """Mark job ``key`` finished with its sidecar ``rows`` (call after its trajectory folders are written)."""
    prog = Path(out) / PROGRESS
    prog.mkdir(parents=True, exist_ok=True)
    _write_atomic(prog / f"{key}.json", rows)


def finish(out: str | os.PathLike) -> None:
    """Remove the journal (after ``dataset.json`` is written)."""
    shutil.rmtree(Path(out) / PROGRESS, ignore_errors=True)


def _write_atomic(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, sort_keys=True))
    os.replace(tmp, path)
