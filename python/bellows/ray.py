"""The campaign on a Ray cluster: ``bellows.campaign(paths, out, engine="ray")``.

The same three steps as the local engine, with the middle one spread out:

1. the driver locks ``out`` and finds the recordings (``_native.CampaignPlan``);
2. one Ray task per recording hashes it, takes the result an earlier run kept for
   its content, or analyses it and keeps the result (``out/.campaign/recordings/``)
   and its signals (``out/signals/``): exactly the work a local job thread does;
3. the driver gathers the outcomes into the metrics table, the campaign-level fits
   and tables and the summary page.

Every worker needs the ``bellows`` package (``pip install ./python`` on the image, or a
``runtime_env``) and must see the recordings and ``out`` at the same paths as the
driver: a shared file system (NFS, a cluster volume), as Ray's own file-based tools
assume. docs/SCALING.md says how to run it on a real cluster.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from typing import Any, Optional

from . import _native
from .errors import UsageError


def _run_task(task: str, threads: int) -> str:
    """One recording, on a Ray worker (imports the package there)."""
    from bellows import _native as native

    return native.run_task(task, threads)


def campaign(
    inputs: Sequence[str],
    out: str,
    *,
    address: Optional[str] = None,
    signals: bool = True,
    progress: Optional[Callable[[dict[str, Any]], None]] = None,
    cpus_per_task: int = 1,
) -> dict[str, Any]:
    """Run the campaign with one Ray task per recording, on the cluster at
    ``address`` (``"auto"`` for the one this machine belongs to), or in a Ray that is
    already initialised, or else on a local Ray started here and stopped after. Each
    task reserves ``cpus_per_task`` CPUs and reads with as many threads. Returns what
    ``bellows campaign --json`` prints."""
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise UsageError("engine='ray' needs Ray: pip install 'ray>=2.40' (or bellows[ray])") from e
    started = False
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False, configure_logging=False)
        started = True
    try:
        plan = _native.CampaignPlan(list(inputs), os.fspath(out), signals)
        tasks = plan.tasks()
        if progress is not None:
            progress({"event": "planned", "recordings": len(tasks)})
        remote = ray.remote(num_cpus=cpus_per_task, max_retries=2)(_run_task)
        pending = {remote.remote(t, cpus_per_task): json.loads(t)["path"] for t in tasks}
        outcomes: list[tuple[str, str]] = []
        waiting = list(pending)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            for ref in done:
                outcome = ray.get(ref)
                path = pending[ref]
                plan.note(path, outcome)
                outcomes.append((path, outcome))
                if progress is not None:
                    o = json.loads(outcome)
                    kind = next(iter(o)) if isinstance(o, dict) else o
                    skipped = _skipped(o)
                    progress({"event": "analysed", "path": path, "skipped": skipped, "reused": kind != "Analysed"})
        return json.loads(plan.finish(outcomes))
    finally:
        if started:
            ray.shutdown()


def _skipped(outcome: Any) -> Optional[str]:
    """Why an outcome's recording was skipped (the serialized ``Outcome``)."""
    if not isinstance(outcome, dict):
        return None
    kind, value = next(iter(outcome.items()))
    if kind == "Unreadable":
        return str(value)
    if kind in ("Analysed", "Reused"):
        return value[1].get("skipped")
    return None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m bellows.ray RECORDINGS... --out DIR [--address ADDR] [--no-signals]``:
    what ``bellows campaign --engine ray`` runs. Prints the campaign's result as JSON on
    standard output and one line per recording on standard error; errors are the CLI's
    messages, with exit code 1."""
    import argparse
    import sys

    from .errors import BellowsError

    p = argparse.ArgumentParser(prog="python -m bellows.ray", description=main.__doc__)
    p.add_argument("recordings", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local one)")
    p.add_argument("--no-signals", action="store_true", help="do not write the signals dataset")
    a = p.parse_args(argv)
    done = [0]

    def tell(e: dict[str, Any]) -> None:
        if e["event"] == "planned":
            done.append(e["recordings"])
        elif e["event"] == "analysed":
            done[0] += 1
            why = f" (skipped: {e['skipped']})" if e["skipped"] else ""
            print(f"[{done[0]}/{done[-1]}] {e['path']}{why}", file=sys.stderr)

    try:
        r = campaign(a.recordings, a.out, address=a.address, signals=not a.no_signals, progress=tell)
    except BellowsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    json.dump(r, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
