"""Running many runs: the cache is consulted first, the rest go to a process pool.

Each whole-stack flight starts its own native firmware process, so flights are independent
and a pool of ``jobs`` worker processes (default: every core) runs them side by side. A
worker stores its finished run in the cache itself, so a sweep interrupted at any point
keeps every run that finished; the next start skips them (``resume``). Progress is shown
with a rich progress bar on stderr.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from uavarm.sim.experiments.cache import RunCache
from uavarm.sim.experiments.cache import code_version as current_code_version
from uavarm.sim.experiments.metrics import RunMetrics
from uavarm.sim.experiments.runs import RunOutcome, RunSpec, execute

CODE_CHANGED = (
    "the code (sources or native firmware) changed since the start: run again to redo "
    "this run with the new code"
)


def default_jobs() -> int:
    """Every core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _work(spec: RunSpec, key: str, cache_root: Path, expect_code: str | None) -> RunOutcome:
    """Worker: fly, store a success in the cache, return the outcome without traces.

    With ``expect_code`` the code version is checked before and after the flight: a run
    during which the sources or the firmware changed is reported, never cached under a key
    that names other code.
    """
    if expect_code is not None and current_code_version() != expect_code:
        return RunOutcome(spec, key, None, error=CODE_CHANGED)
    out = execute(spec, key)
    if out.ok and expect_code is not None and current_code_version() != expect_code:
        return replace(out, metrics=None, traces={}, error=CODE_CHANGED)
    if out.ok:
        RunCache(cache_root).save(key, out.summary(), out.traces)
    return replace(out, traces={})


def from_cache(spec: RunSpec, key: str, cache: RunCache) -> RunOutcome | None:
    """Return the stored outcome of a finished run, or None."""
    data = cache.load(key)
    if data is None or not isinstance(data.get("metrics"), dict):
        return None
    if data.get("rejected_moves"):
        return None  # stored before a refused maneuver failed the run: fly it again
    try:
        metrics = RunMetrics.from_dict(data["metrics"])
    except (KeyError, TypeError, ValueError):
        return None  # an older or damaged entry: redo the run
    return RunOutcome(spec, key, metrics, wall_s=float(data.get("wall_s", 0.0)), cached=True)


@dataclass(frozen=True)
class PoolOptions:
    """How to run: worker count, resume from the cache, show progress."""

    jobs: int = 0  # 0: default_jobs()
    resume: bool = True
    progress: bool = True
    title: str = "flights"
    verify_code: bool = True  # check the code version around each run (off in tests)


def run_all(
    specs: Sequence[RunSpec],
    cache: RunCache,
    code_version: str,
    options: PoolOptions | None = None,
    console: Console | None = None,
    on_done: Callable[[RunOutcome], None] | None = None,
) -> list[RunOutcome]:
    """Run every spec (finished ones from the cache when resuming); outcomes in spec order."""
    opts = options or PoolOptions()
    keys = [s.key(code_version) for s in specs]
    results: list[RunOutcome | None] = [None] * len(specs)
    todo: list[int] = []
    for i, (spec, key) in enumerate(zip(specs, keys, strict=True)):
        hit = from_cache(spec, key, cache) if opts.resume else None
        if hit is None:
            todo.append(i)
        else:
            results[i] = hit
    jobs = opts.jobs or default_jobs()
    expect = code_version if opts.verify_code else None
    con = console or Console(stderr=True)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
        console=con,
        disable=not opts.progress,
        transient=False,
    ) as progress:
        cached = len(specs) - len(todo)
        task = progress.add_task(
            opts.title, total=len(specs), completed=cached,
            last=f"{cached} from cache" if cached else "",
        )  # fmt: skip

        def done(i: int, out: RunOutcome) -> None:
            results[i] = out
            s = out.spec
            state = "ok" if out.ok else "[red]failed[/red]"
            progress.update(
                task, advance=1,
                last=f"{s.scenario.name} {s.method.name} seed {s.seed}: {state}",
            )  # fmt: skip
            if on_done is not None:
                on_done(out)

        if jobs <= 1 or len(todo) <= 1:
            for i in todo:
                done(i, _work(specs[i], keys[i], cache.root, expect))
        else:
            ctx = mp.get_context("spawn")  # no fork of a process with rich's refresh thread
            with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
                futures: dict[Future[RunOutcome], int] = {
                    pool.submit(_work, specs[i], keys[i], cache.root, expect): i for i in todo
                }
                try:
                    for fut in as_completed(futures):
                        i = futures[fut]
                        try:
                            out = fut.result()
                        except Exception as exc:  # the worker process itself died
                            out = RunOutcome(specs[i], keys[i], None, error=f"worker: {exc!r}")
                        done(i, out)
                except BaseException:
                    for f in futures:
                        f.cancel()
                    raise
    return [r for r in results if r is not None]
