"""Campaigns over recordings and folders that are not local paths: pyarrow filesystem
URIs (``s3://bucket/rides/``, ``gs://...``, ``hdfs://...``).

The Rust campaign reads and writes local files. For a URI, this module stands between:

- **Inputs.** The driver lists the objects a URI names (one object, every ``*.mcap``
  under a prefix, or a glob pattern) and names each recording by its URI without the
  query string. A task compares the object's size and modification time with the last
  run's hash: when they are the same and the result is kept, nothing is fetched;
  otherwise the task fetches the object to a temporary file with the object's
  modification time, analyses the copy (``Task.local``) and removes it.
- **Output.** The campaign's folder is worked on in a local *staging* folder (the hash
  cache, the tables, the summary; one per output URI, under the system's temporary
  directory unless given). It starts from the output's hash cache, so another machine
  takes up where this one stopped. A task writes its kept result and its signals'
  partitions to a temporary folder and puts them to the output once the analysis is
  done; the driver then removes the partitions of recordings no longer in the
  campaign and puts every file it wrote. Each file is put whole (an object store's PUT
  is atomic), so no reader sees half a table.

The joint air-spring fit reads the rig tests again, so the driver fetches the
quasi-static rig tests (small files) into the staging folder before it.

The output's lock is the staging folder's: two drivers on the same output URI from two
machines are not kept apart.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Optional
from urllib.parse import urlsplit

from . import _native
from .errors import FileError, UsageError

_GLOB = "*?["
# Copies go in reads of 16 MiB: an object store answers each with one ranged GET.
_CHUNK = 16 << 20


def is_uri(s: str) -> bool:
    """Whether ``s`` is a filesystem URI (``scheme://...``) rather than a local path."""
    return "://" in s and not os.path.exists(s)


@dataclass(frozen=True)
class Place:
    """A file or folder on a pyarrow filesystem, with the name the campaign gives it
    (its URI without the query string)."""

    fs: Any
    path: str
    name: str


def resolve(uri: str) -> Place:
    """The filesystem and path of ``uri``; options such as an S3 endpoint go in its
    query string (``s3://bucket/x?endpoint_override=host:9000&scheme=http``), credentials
    in the environment as pyarrow reads them."""
    import pyarrow.fs as pafs

    try:
        fs, path = pafs.FileSystem.from_uri(uri)
    except (ValueError, OSError) as e:
        raise UsageError(
            f"{uri}: not a URI pyarrow can open ({e}); give a local path or a URI such as s3://bucket/prefix/"
        ) from e
    path = path.rstrip("/")
    return Place(fs, path, f"{urlsplit(uri).scheme}://{path}")


def _local(p: Place) -> Optional[str]:
    """The local path of a ``file://`` place, else None."""
    return p.path if p.fs.type_name == "local" else None


def find(uri: str) -> list[Place]:
    """The recordings ``uri`` names: the object itself, every ``*.mcap`` under a prefix,
    or the objects that match a glob pattern (``fnmatch``: ``*`` also matches ``/``)."""
    import pyarrow.fs as pafs

    base = resolve(uri)
    scheme = urlsplit(uri).scheme

    def place(path: str) -> Place:
        return Place(base.fs, path, f"{scheme}://{path}")

    try:
        if any(c in base.path for c in _GLOB):
            root = base.path[: min(base.path.index(c) for c in _GLOB if c in base.path)].rsplit("/", 1)[0]
            sel = pafs.FileSelector(root, recursive=True, allow_not_found=True)
            found = [i.path for i in base.fs.get_file_info(sel) if i.is_file and fnmatch.fnmatchcase(i.path, base.path)]
            if not found:
                raise UsageError(f"`{uri}` matches no object")
            return [place(p) for p in sorted(found)]
        info = base.fs.get_file_info(base.path)
        if info.type == pafs.FileType.File:
            return [place(base.path)]
        if info.type == pafs.FileType.Directory:
            sel = pafs.FileSelector(base.path, recursive=True)
            found = [i.path for i in base.fs.get_file_info(sel) if i.is_file and i.path.lower().endswith(".mcap")]
            return [place(p) for p in sorted(found)]
    except OSError as e:
        raise FileError(f"{uri}: cannot list: {e}") from e
    raise UsageError(f"{uri}: no such object or prefix")


def _get(fs: Any, path: str, to: Path) -> None:
    """Copy ``path`` on ``fs`` to the local file ``to`` (through a temporary name)."""
    to.parent.mkdir(parents=True, exist_ok=True)
    tmp = to.with_name(f"{to.name}.part-{os.getpid()}")
    try:
        with fs.open_input_stream(path) as src, open(tmp, "wb") as dst:
            shutil.copyfileobj(src, dst, _CHUNK)
        os.replace(tmp, to)
    finally:
        tmp.unlink(missing_ok=True)


def _put(local: Path, fs: Any, path: str, name: str) -> None:
    """Copy the local file ``local`` to ``path`` on ``fs`` (``name`` for errors)."""
    try:
        if fs.type_name not in ("s3", "gcs"):  # object stores have no folders to make
            fs.create_dir(str(PurePosixPath(path).parent), recursive=True)
        with open(local, "rb") as src, fs.open_output_stream(path) as dst:
            shutil.copyfileobj(src, dst, _CHUNK)
    except OSError as e:
        raise FileError(f"{name}: cannot write: {e}") from e


def _put_tree(root: Path, out: Place, skip: Callable[[str], bool]) -> None:
    """Put every file under ``root`` to the same place under ``out``, except those
    whose relative path ``skip`` refuses. The campaign's state (``.campaign/``) goes
    last, so a kept result or hash is never there before what it stands for."""
    rels = [
        Path(d, f).relative_to(root).as_posix() for d, _, files in os.walk(root) for f in files
    ]
    for rel in sorted((r for r in rels if not skip(r)), key=lambda r: (r.startswith(".campaign/"), r)):
        _put(root / rel, out.fs, f"{out.path}/{rel}", f"{out.name}/{rel}")


def _exists(fs: Any, path: str) -> bool:
    import pyarrow.fs as pafs

    return bool(fs.get_file_info(path).type == pafs.FileType.File)


def _unreadable(why: str) -> str:
    return json.dumps({"Unreadable": why})


def run_task(task: str, threads: int, source: Optional[Place], out: Optional[Place]) -> str:
    """One task of a campaign plan, where ``source`` (the recording) or ``out`` (the
    campaign's folder) may be on a remote filesystem: the outcome as JSON, as
    ``_native.run_task`` gives it. Runs on any worker that has the package."""
    if source is None and out is None:
        return _native.run_task(task, threads)
    t = json.loads(task)
    name = t["path"]
    with tempfile.TemporaryDirectory(prefix="bellows-task-") as tmp:
        last = t.get("last")
        if out is not None:
            local_out = Path(tmp, "out")
            kept = local_out / ".campaign" / "recordings"
            kept.mkdir(parents=True)
            t["out"] = str(local_out)
            if last is not None:
                remote = f"{out.path}/.campaign/recordings/{last['sha256']}.json"
                try:
                    if _exists(out.fs, remote):
                        _get(out.fs, remote, kept / f"{last['sha256']}.json")
                except OSError as e:
                    raise FileError(f"{out.name}: cannot read the kept result of {name}: {e}") from e
        if source is not None:
            import pyarrow.fs as pafs

            try:
                info = source.fs.get_file_info(source.path)
                if info.type != pafs.FileType.File:
                    return _unreadable(f"{name}: no such object")
                if last is not None and last["bytes"] == info.size and last["modified_ns"] == info.mtime_ns:
                    reused = _native.reuse(json.dumps(t))
                    if reused is not None:
                        return reused
                local = Path(tmp, "in", PurePosixPath(source.path).name)
                _get(source.fs, source.path, local)
            except OSError as e:
                return _unreadable(f"{name}: cannot fetch: {e}")
            if info.mtime_ns is not None:
                os.utime(local, ns=(info.mtime_ns, info.mtime_ns))
            t["local"] = str(local)
        outcome = _native.run_task(json.dumps(t), threads)
        if out is not None and next(iter(json.loads(outcome))) == "Analysed":
            _put_tree(local_out, out, skip=lambda rel: rel == ".campaign/lock")
        return outcome


def _result(outcome: str) -> Optional[dict[str, Any]]:
    """The recording's result in an outcome's JSON, when it has one."""
    o = json.loads(outcome)
    if isinstance(o, dict):
        kind, value = next(iter(o.items()))
        if kind in ("Analysed", "Reused"):
            return dict(value[1])
    return None


def event(path: str, outcome: str) -> dict[str, Any]:
    """The progress event of one outcome."""
    o = json.loads(outcome)
    kind, value = next(iter(o.items()))
    skipped: Optional[str] = None
    if kind == "Unreadable":
        skipped = str(value)
    elif kind in ("Analysed", "Reused"):
        skipped = value[1].get("skipped")
    return {"event": "analysed", "path": path, "skipped": skipped, "reused": kind != "Analysed"}


def _renamed(x: Any, pairs: Sequence[tuple[str, str]]) -> Any:
    """``x`` (JSON data) with every local path of ``pairs`` replaced by its name."""
    if isinstance(x, str):
        for local, name in pairs:
            x = x.replace(local, name)
        return x
    if isinstance(x, list):
        return [_renamed(v, pairs) for v in x]
    if isinstance(x, dict):
        return {k: _renamed(v, pairs) for k, v in x.items()}
    return x


class Staged:
    """A campaign plan whose recordings or folder may be URIs: the driver's side."""

    def __init__(self, inputs: Sequence[str], out: str, signals: bool, staging: Optional[str] = None) -> None:
        self.signals = signals
        self.out: Optional[Place] = None
        self.sources: dict[str, Place] = {}
        local_out = out
        if is_uri(out):
            place = resolve(out)
            if _local(place) is not None:
                local_out = place.path
            else:
                self.out = place
                digest = hashlib.sha256(place.name.encode()).hexdigest()[:16]
                local_out = staging or os.path.join(tempfile.gettempdir(), "bellows-campaigns", digest)
        elif staging is not None:
            raise UsageError("staging is for an output URI (s3://...)")
        self.local_out = Path(local_out)
        names: list[str] = []
        local_inputs: list[str] = []
        for i in inputs:
            if not is_uri(i):
                local_inputs.append(i)
                continue
            for p in find(i):
                if _local(p) is not None:
                    local_inputs.append(p.path)
                elif self.out is None or not p.name.startswith(self.out.name + "/"):
                    self.sources[p.name] = p
                    names.append(p.name)
        if self.out is not None:
            self._pull_hashes()
        if not self.sources and self.out is None:
            self.plan = _native.CampaignPlan(local_inputs, str(self.local_out), signals)
            return
        if local_inputs:
            self.local_out.mkdir(parents=True, exist_ok=True)
            names += _native.find_recordings(local_inputs, str(self.local_out))
        self.plan = _native.CampaignPlan([], str(self.local_out), signals, names)

    def _pull_hashes(self) -> None:
        """Start from the output's hash cache (the truth; the staging folder may be
        another machine's, or stale)."""
        assert self.out is not None
        local = self.local_out / ".campaign" / "hashes.json"
        remote = f"{self.out.path}/.campaign/hashes.json"
        try:
            if _exists(self.out.fs, remote):
                _get(self.out.fs, remote, local)
            else:
                local.unlink(missing_ok=True)
        except OSError as e:
            raise FileError(f"{self.out.name}: cannot read the campaign's hash cache: {e}") from e

    def tasks(self) -> list[tuple[str, str, Optional[Place], Optional[Place]]]:
        """``(name, task, source, out)`` for :func:`run_task`, one per recording."""
        jobs = []
        for t in self.plan.tasks():
            name = json.loads(t)["path"]
            jobs.append((name, t, self.sources.get(name), self.out))
        return jobs

    def note(self, name: str, outcome: str) -> None:
        self.plan.note(name, outcome)

    def finish(self, outcomes: list[tuple[str, str]]) -> dict[str, Any]:
        """The campaign-level results from the outcomes; for an output URI, the
        partitions of recordings no longer in the campaign are removed and every file
        the driver wrote is put there. Returns what ``bellows campaign --json``
        prints, with names (URIs) for paths."""
        copies: dict[str, str] = {}
        for name, o in outcomes:
            src, r = self.sources.get(name), _result(o)
            if src is not None and r is not None and r["kind"] == "rig_quasi_static":
                copy = self.local_out / ".inputs" / r["sha256"] / PurePosixPath(src.path).name
                if not copy.exists():
                    try:
                        _get(src.fs, src.path, copy)
                    except OSError as e:
                        raise FileError(f"{name}: cannot fetch for the joint air-spring fit: {e}") from e
                copies[name] = str(copy)
        # Copies of rig tests that left the campaign (or changed) are not kept.
        inputs = self.local_out / ".inputs"
        if inputs.is_dir():
            keep = {Path(c).parent for c in copies.values()}
            for d in inputs.iterdir():
                if d not in keep:
                    shutil.rmtree(d, ignore_errors=True)
        report = json.loads(self.plan.finish(outcomes, copies))
        if self.out is None:
            return dict(report)
        pairs = [(c, n) for n, c in copies.items()] + [(str(self.local_out), self.out.name)]
        report = _renamed(report, pairs)
        for f in ("campaign.json", "airspring.json"):
            p = self.local_out / f
            if p.exists():
                p.write_text(json.dumps(_renamed(json.loads(p.read_text()), pairs), indent=2))
        if self.signals:
            self._prune({r["key"] for r in report["results"]})

        def skip(rel: str) -> bool:
            top = rel.split("/", 1)[0]
            return top in (".inputs", "signals") or rel == ".campaign/lock" or rel.startswith(".campaign/recordings/")

        _put_tree(self.local_out, self.out, skip)
        return dict(report)

    def _prune(self, keys: set[str]) -> None:
        """Remove the output dataset's partitions whose ``recording=`` is not in
        ``keys`` (recordings removed, or changed: a new content has a new key)."""
        import pyarrow.fs as pafs

        assert self.out is not None
        fs = self.out.fs

        def dirs(path: str) -> list[str]:
            sel = pafs.FileSelector(path, allow_not_found=True)
            return [i.path for i in fs.get_file_info(sel) if i.type == pafs.FileType.Directory]

        try:
            for bus in dirs(f"{self.out.path}/signals"):
                for message in dirs(bus):
                    for rec in dirs(message):
                        key = PurePosixPath(rec).name.removeprefix("recording=")
                        if key not in keys:
                            fs.delete_dir(rec)
        except OSError as e:
            raise FileError(f"{self.out.name}/signals: cannot prune old partitions: {e}") from e


def campaign_local(
    inputs: Sequence[str],
    out: str,
    jobs: Optional[int],
    signals: bool,
    progress: Optional[Callable[[dict[str, Any]], None]],
    staging: Optional[str] = None,
) -> dict[str, Any]:
    """The local engine for a campaign with URIs: ``jobs`` threads (default: one per
    core), each running :func:`run_task`."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    staged = Staged(inputs, out, signals, staging)
    tasks = staged.tasks()
    if progress is not None:
        progress({"event": "planned", "recordings": len(tasks)})
    cores = os.cpu_count() or 1
    n = jobs or cores
    outcomes: list[tuple[str, str]] = []
    pool = ThreadPoolExecutor(max_workers=n)
    try:
        pending = {pool.submit(run_task, t, max(1, cores // n), src, o): name for name, t, src, o in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                name = pending.pop(f)
                outcome = f.result()
                staged.note(name, outcome)
                outcomes.append((name, outcome))
                if progress is not None:
                    progress(event(name, outcome))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return staged.finish(outcomes)
