"""The campaign on a Ray cluster: ``bellows.campaign(paths, out, engine="ray")``.

The same three steps as the local engine, with the middle one spread out:

1. the driver locks ``out`` and finds the recordings (``_native.CampaignPlan``);
2. one Ray task per recording hashes it, takes the result an earlier run kept for
   its content, or analyses it and keeps the result (``out/.campaign/recordings/``)
   and its signals (``out/signals/``): exactly the work a local job thread does;
3. the driver gathers the outcomes into the metrics table, the campaign-level fits
   and tables and the summary page.

Every worker needs the ``bellows`` package (``pip install ./python`` on the image, or a
``runtime_env``). Local paths must be the same on every worker (a shared file system:
NFS, a cluster volume); pyarrow filesystem URIs (``s3://bucket/rides/``) are fetched and
written by each task, with the credentials the worker's environment gives pyarrow
(:mod:`bellows._staged`). docs/SCALING.md says how to run it on a real cluster.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from typing import Any, Optional

from . import _staged
from .errors import UsageError


def campaign(
    inputs: Sequence[str],
    out: str,
    *,
    address: Optional[str] = None,
    signals: bool = True,
    progress: Optional[Callable[[dict[str, Any]], None]] = None,
    cpus_per_task: int = 1,
    staging: Optional[str] = None,
) -> dict[str, Any]:
    """Run the campaign with one Ray task per recording, on the cluster at
    ``address`` (``"auto"`` for the one this machine belongs to), or in a Ray that is
    already initialised, or else on a local Ray started here and stopped after. Each
    task reserves ``cpus_per_task`` CPUs and reads with as many threads. ``inputs``
    and ``out`` may be pyarrow filesystem URIs (``s3://...``): then the tasks fetch
    the recordings and put their results there (:mod:`bellows._staged`). Returns what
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
        staged = _staged.Staged(list(inputs), os.fspath(out), signals, staging)
        tasks = staged.tasks()
        if progress is not None:
            progress({"event": "planned", "recordings": len(tasks)})
        remote = ray.remote(num_cpus=cpus_per_task, max_retries=2)(_staged.run_task)
        pending = {remote.remote(t, cpus_per_task, src, o): name for name, t, src, o in tasks}
        outcomes: list[tuple[str, str]] = []
        waiting = list(pending)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            for ref in done:
                outcome = ray.get(ref)
                name = pending[ref]
                staged.note(name, outcome)
                outcomes.append((name, outcome))
                if progress is not None:
                    progress(_staged.event(name, outcome))
        return staged.finish(outcomes)
    finally:
        if started:
            ray.shutdown()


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
    p.add_argument("--staging", default=None, help="local working folder of an --out URI (default: under the temporary directory)")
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
        r = campaign(
            a.recordings, a.out, address=a.address, signals=not a.no_signals, progress=tell, staging=a.staging
        )
    except BellowsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    json.dump(r, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
