"""Resumable data writers: a journal of finished jobs, so a killed `datagen` / `onpolicy` run can be finished.

Both writers split their work into jobs (one trajectory task, or one rollout, of one scene) that are
deterministic for their key. While a run is in progress, ``OUT/.progress/`` holds ``options.json`` (the run's
options) and one ``<key>.json`` per finished job with the sidecar rows it produced, written by the worker that
ran it after its trajectory folders are complete (write to a temporary name, then rename). With ``resume``
(``--resume``) a later run with the same options skips the finished jobs, deletes the trajectory folders of the
unfinished ones (a kill may have left them half written) and runs the rest; the result is the dataset an
uninterrupted run writes. When ``dataset.json`` is written, ``.progress/`` is removed.
A journal entry that is not whole, or that names a trajectory folder that is missing or holds an empty file (what
a crash of the machine can leave), is dropped on resume and its job run again.

The saved options include the writer's name and version (``generator``), so a folder another writer, or another
version of this one, started is refused rather than finished with mixed data. While a run holds a folder it keeps
an exclusive lock on ``.progress/lock`` (released when its process ends), so a second run on the same folder is
refused instead of deleting the first run's half-written trajectories.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
from pathlib import Path

PROGRESS = ".progress"
_MISSING = "<not set>"
_locks: dict[str, int] = {}  # output folder -> the descriptor of its held lock, in this process


class ResumeError(ValueError):
    """The output folder cannot be written or resumed as asked (the caller re-raises it as its own error)."""


def normalise(options: dict) -> dict:
    """``options`` as JSON would give them back (tuples become lists), so saved and given options compare."""
    return json.loads(json.dumps(options, sort_keys=True))


def start(out: str | os.PathLike, options: dict, *, resume: bool, generator: str,
          flag: str = "--resume") -> dict[str, list[dict]] | None:
    """Prepare ``out`` for a run with ``options`` by writer ``generator``; returns the finished jobs' rows by key.

    Returns None when ``resume`` is set and ``out`` already holds a finished dataset written by ``generator`` with
    the same options (nothing to do). Raises :class:`ResumeError` if ``out`` is not empty and ``resume`` is not set,
    if it holds something ``generator`` did not write, if its saved options differ from ``options``, or if another
    run is writing it now.
    """
    out = Path(out)
    options = normalise({**options, "generator": generator})
    if out.exists() and not out.is_dir():
        raise ResumeError(f"output folder {out} is a file; choose a new --out")
    busy = out.exists() and any(out.iterdir())
    prog = out / PROGRESS
    if busy and not resume:
        hint = f", or {flag} to finish an interrupted run into it" if prog.is_dir() else ""
        raise ResumeError(f"output folder {out} exists and is not empty; choose a new --out{hint}")
    if prog.is_dir():
        _lock(out)
    if busy:
        sidecar = out / "dataset.json"
        saved = _read_sidecar(sidecar, generator, unfinished=(prog / "options.json").exists()) \
            if sidecar.exists() else None
        if saved is not None:
            if prog.is_dir():  # killed between writing dataset.json and removing the journal
                finish(out)
            common = [k for k in options if k in saved]  # the sidecar has more fields, and older ones fewer
            _check_same(out, {k: options[k] for k in common}, {k: saved[k] for k in common}, flag)
            return None
        if not (prog / "options.json").exists():
            raise ResumeError(f"{out} holds no interrupted run to resume (no {PROGRESS}/options.json: it was not "
                              f"written by this tool, or by a version without {flag}); choose a new --out")
        saved = json.loads((prog / "options.json").read_text())
        saved.setdefault("generator", generator)  # journals of the first version, before the field was saved
        _check_same(out, options, saved, flag)
    if not (prog / "options.json").exists():
        shutil.rmtree(prog, ignore_errors=True)  # a kill before options.json was in place left nothing to keep
        tmp = out / (PROGRESS + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        _write_atomic(tmp / "options.json", options)
        os.replace(tmp, prog)  # the journal appears with its options, or not at all
        _lock(out)
    done = {}
    for p in sorted(prog.glob("*.json")):
        if p.name != "options.json":
            rows = _read_entry(p, out)
            if rows is None:  # the job is run again; clean_unfinished deletes what it left
                p.unlink()
            else:
                done[p.stem] = rows
    return done


def _read_entry(path: Path, out: Path) -> list[dict] | None:
    """The rows of journal entry ``path``, or None if the job must run again: the entry is not whole JSON, or a
    trajectory folder it names is missing, empty or holds an empty file (what a crash of the machine, not just of
    the process, can leave of files the system had not yet written to disk)."""
    try:
        rows = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and isinstance(r.get("name"), str) for r in rows):
        return None
    for r in rows:
        folder = out / r["name"]
        files = list(folder.iterdir()) if folder.is_dir() else []
        if not files or any(f.is_file() and f.stat().st_size == 0 for f in files):
            return None
    return rows


def _read_sidecar(path: Path, generator: str, *, unfinished: bool) -> dict | None:
    """``path`` (a ``dataset.json``) as one dict of its fields and options; None if it is a half-written one that
    the journal beside it will replace (``unfinished``). Refuses one ``generator`` did not write."""
    try:
        saved = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        saved = None
    if saved is None and unfinished:  # a kill while it was being written (before it was written atomically)
        path.unlink()
        return None
    if not isinstance(saved, dict) or not isinstance(saved.get("options", {}), dict):
        raise ResumeError(f"{path} is not a dataset.json this tool wrote (not a JSON object); choose a new --out")
    if saved.get("generator") != generator:
        raise ResumeError(f"{path.parent} was written by {saved.get('generator', 'another tool')!s}, not "
                          f"{generator}; choose a new --out")
    return {**{k: v for k, v in saved.items() if k != "options"}, **saved.get("options", {})}


def _lock(out: Path) -> None:
    """Hold ``out/.progress/lock`` for the rest of this process (a new lock replaces this process's older one on
    ``out``, as after an interrupted call); refuses while another process holds it."""
    key = str(out.resolve())
    if key in _locks:
        os.close(_locks.pop(key))
    fd = os.open(out / PROGRESS / "lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ResumeError(f"another run is writing {out} now (it holds {out / PROGRESS / 'lock'}); wait for it to "
                          "finish or stop it, then run again") from None
    _locks[key] = fd


def _check_same(out: Path, given: dict, saved: dict, flag: str) -> None:
    diff = sorted(k for k in set(given) | set(saved) if given.get(k, _MISSING) != saved.get(k, _MISSING))
    if diff:
        def show(d, k):
            return repr(d[k]) if k in d else _MISSING
        shown = "; ".join(f"{k}: {show(saved, k)} there, {show(given, k)} now" for k in diff[:5])
        more = f"; and {len(diff) - 5} more" if len(diff) > 5 else ""
        why = (" (the model's weights changed since the interrupted run)" if "weights_sha256" in diff
               else " (another version of the writer)" if "generator" in diff else "")
        raise ResumeError(f"{out} was written with other options{why} ({shown}{more}); {flag} needs the same "
                          "options as the interrupted run (or choose a new --out)")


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
    """Remove the journal (after ``dataset.json`` is written) and release its lock."""
    shutil.rmtree(Path(out) / PROGRESS, ignore_errors=True)
    fd = _locks.pop(str(Path(out).resolve()), None)
    if fd is not None:
        os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary name, so a kill leaves the old file or the new, never half."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())  # on disk before the rename can be, so a crash of the machine leaves no empty file
    os.replace(tmp, path)


def _write_atomic(path: Path, obj) -> None:
    write_text_atomic(path, json.dumps(obj, sort_keys=True))
