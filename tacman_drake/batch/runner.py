"""The one resumable runner: independent jobs whose records go to one JSONL store.

Used by ``tacman-drake eval`` (:mod:`.suite`), ``tacman-drake sweep`` (:mod:`.sweep`) and the
experiment scripts (:mod:`.experiments`): the store (:mod:`.store`: the file locked, its partial
last line repaired, one fsynced line per finished job), the progress bar on stderr, and the three
ways of running the jobs — in-process, a ``spawn`` process pool, or Ray remote tasks. Only the
parent process writes the file.

A job is a ``spec`` dict; ``runner(payload(spec)) -> record`` runs it (a picklable top-level
function); ``finish(spec, record)`` is called in the parent for every job that ended, in
completion order; a job that raised becomes ``on_error(spec, exception)``; a job whose worker
died (not the job's own doing) is reported on the stream and left unsaved, so a rerun retries it.

Standard library only at import time (Ray is imported for the ray backend alone).
"""

import dataclasses
import sys
import time
from pathlib import Path
from typing import Callable, Optional

from tacman_drake.batch.store import JobError, append_line, format_error, lock, read_jsonl

RAY_HINT = "pip install tacman-drake[ray]"


# ---------------------------------------------------------------------------------------------
# Progress


class Progress:
    """``LABEL [#####.....] 3/8  elapsed 0:42  ETA 1:10`` on stderr; one line per job above it.

    On a terminal the bar is redrawn in place; otherwise every finished job prints one line with
    the bar appended (a log file stays readable).
    """

    def __init__(self, total: int, done: int, stream=None, enabled: bool = True, label: str = "run"):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.label = label
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()

    @staticmethod
    def _clock(seconds: float) -> str:
        seconds = round(seconds)
        h, rem = divmod(seconds, 3600)
        m, s = divmod(rem, 60)
        return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"

    def bar(self) -> str:
        elapsed = time.monotonic() - self.t0
        ran = self.done - self.start_done
        left = self.total - self.done
        eta = self._clock(elapsed / ran * left) if ran else "?"
        n = int(30 * self.done / self.total) if self.total else 30
        return (f"{self.label} [{'#' * n}{'.' * (30 - n)}] {self.done}/{self.total}  "
                f"elapsed {self._clock(elapsed)}  ETA {eta}")

    def draw(self) -> None:
        if self.tty:
            self.stream.write("\r\x1b[K" + self.bar())
            self.stream.flush()

    def cell(self, text: str) -> None:
        """One job finished: print its line (``text``) and the bar."""
        if not self.enabled:
            return
        self.done += 1
        if self.tty:
            self.stream.write("\r\x1b[K" + text + "\n" + self.bar())
        else:
            self.stream.write(text + "  | " + self.bar() + "\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """A message that is not a finished job (e.g. a backend starting)."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\x1b[K" + text + "\n" + self.bar())
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------------------------------------
# Backends


def worker_init():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool


def run_serial(todo, runner, finish, *, payload, on_error) -> None:
    """Runs every job in this process, in order."""
    for spec in todo:
        try:
            record = runner(payload(spec))
        except Exception as e:  # the job's outcome; retried on the next run
            record = on_error(spec, e)
        finish(spec, record)


def run_pool(todo, runner, workers, finish, bar, stream, *, payload, on_error, describe) -> None:
    """Runs the jobs in a ``spawn`` process pool of ``workers``; ``finish`` as each one ends.

    On any exception in the parent (Ctrl-C included) our own workers are terminated and the
    exception re-raised; jobs already finished have been through ``finish``.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=worker_init)
    try:
        futures = {executor.submit(runner, payload(spec)): spec for spec in todo}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for future in done:
                spec = futures[future]
                try:
                    record = future.result()
                except BrokenProcessPool as e:  # a worker died (not the job's doing): not saved
                    print(f"\n{bar.label}: worker process died ({e}); {describe(spec)} not saved — "
                          "rerun to resume", file=stream)
                    continue
                except Exception as e:
                    record = on_error(spec, e)
                finish(spec, record)
            bar.draw()
    except BaseException:
        for process in list(getattr(executor, "_processes", {}).values()):  # our own workers only
            process.terminate()
        executor.shutdown(wait=True, cancel_futures=True)
        raise
    executor.shutdown(wait=True)


def import_ray():
    """The ``ray`` module, or JobError telling how to install it."""
    try:
        import ray
    except ImportError as e:
        raise JobError(f"--backend ray needs Ray, which is not installed ({e}); {RAY_HINT}") from None
    return ray


def run_ray(todo, runner, workers, finish, bar, stream, *, payload, on_error, describe,
            init_kwargs: Optional[dict] = None) -> dict:
    """Runs the jobs as Ray remote tasks (one CPU each) on a local Ray instance of ``workers`` CPUs.

    Starts Ray (``ray.init(num_cpus=workers, _node_ip_address="127.0.0.1")``: a local instance
    on the loopback, no dashboard, workers' output not forwarded; with ``init_kwargs["address"]``
    it connects to that cluster instead) unless it is already initialized, and shuts down what it
    started. A
    task that raised becomes ``on_error(spec, cause)`` with the original exception, as in the
    process pool; a task lost to Ray itself (worker crash, out of memory) is reported and left
    unsaved. On Ctrl-C the pending tasks are cancelled.

    Returns ``{"ray_init_s": seconds ray.init took (None if Ray was already running)}``.
    """
    ray = import_ray()
    started = not ray.is_initialized()
    info = {"ray_init_s": None}
    if started:
        t0 = time.perf_counter()
        import logging

        if (init_kwargs or {}).get("address"):  # the user's cluster: connect, as given
            kwargs = dict(log_to_driver=False, logging_level=logging.WARNING)
        else:  # a local instance bound to the loopback (these machines allow 127.0.0.1 only)
            kwargs = dict(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                          logging_level=logging.WARNING, _node_ip_address="127.0.0.1")
        kwargs.update(init_kwargs or {})
        ray.init(**kwargs)
        info["ray_init_s"] = round(time.perf_counter() - t0, 2)
        bar.note(f"ray: local instance with {workers} CPUs started in {info['ray_init_s']:.1f} s")
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(runner)
        refs = {remote.remote(payload(spec)): spec for spec in todo}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1, timeout=1.0)
                for ref in done:
                    spec = refs[ref]
                    try:
                        record = ray.get(ref)
                    except ray.exceptions.RayTaskError as e:  # the task raised: the job's outcome
                        cause = getattr(e, "cause", None)
                        record = on_error(spec, cause if isinstance(cause, BaseException) else e)
                    except ray.exceptions.RayError as e:  # lost to Ray, not the job's doing
                        print(f"\n{bar.label}: ray task lost ({type(e).__name__}: {e}); {describe(spec)} "
                              "not saved — rerun to resume", file=stream)
                        continue
                    finish(spec, record)
                bar.draw()
        except BaseException:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # already finished or gone
                    pass
            raise
    finally:
        if started:
            ray.shutdown()
    return info


# ---------------------------------------------------------------------------------------------
# One resumable batch


def without_key(spec: dict) -> dict:
    """The payload a runner gets: the spec without its ``key`` (the key is the parent's)."""
    return {k: v for k, v in spec.items() if k != "key"}


def error_record(spec: dict, exc: BaseException) -> dict:
    """The record of an episode that raised (``termination: error``; retried on the next run)."""
    return {"scenario": spec["scenario"], "method": spec["method"], "seed": spec["seed"],
            "success": False, "termination": "error", "error": format_error(exc)}


def result_line(head: str, record: dict) -> str:
    """``HEAD: success sr_w=1.0 success at 13.25 s (20.1 s wall)`` or ``HEAD: ERROR …``."""
    if "error" in record:
        return f"{head}: ERROR {record['error']}"
    tts = record.get("time_to_success_s")
    return (f"{head}: {'success' if record.get('success') else 'failure'} sr_w={record.get('sr_w')} "
            f"{record.get('termination')}" + (f" at {tts} s" if tts is not None else "")
            + f" ({record.get('wall_time_s')} s wall)")


BACKENDS = ("process", "ray")


@dataclasses.dataclass
class Batch:
    """What :func:`run_batch` leaves: the latest record per key and how the run went."""

    specs: list
    latest: dict  # key -> the latest record in the file (this run's included)
    skipped: int  # specs already in the file before this run
    info: dict  # backend facts (``ray_init_s``)

    @property
    def rows(self) -> list:
        """The latest record of every spec, in spec order (None where missing)."""
        return [self.latest.get(s["key"]) for s in self.specs]

    def tally(self) -> dict:
        rows = self.rows
        got = [r for r in rows if r is not None]
        missing = len(rows) - len(got)
        return {"errors": sum(1 for r in got if "error" in r), "missing": missing,
                "successes": sum(1 for r in got if r.get("success")),
                "ran": len(rows) - self.skipped - missing}

    def summary(self, head: str, noun: str, out, table) -> str:
        """``HEAD: 12 NOUN (4 run now, 8 from OUT); 10/12 success, …; table TABLE``."""
        t = self.tally()
        return (f"{head}: {len(self.specs)} {noun} ({t['ran']} run now, {self.skipped} from {out}); "
                f"{t['successes']}/{len(self.specs)} success"
                + (f", {t['errors']} errors (retried on rerun)" if t["errors"] else "")
                + (f", {t['missing']} missing" if t["missing"] else "") + f"; table {table}")


@dataclasses.dataclass
class BatchResult:
    """What ``tacman-drake eval`` / ``sweep`` return: the files and how the batch went."""

    out: Path
    table: Optional[Path]
    total: int  # specs asked for
    skipped: int  # already in the file
    ran: int  # finished in this run (including errors)
    errors: int  # specs whose latest record is an error
    missing: int  # specs with no record (interrupted, or a lost worker)
    successes: int
    records: list  # the latest record of every spec, in spec order (None where missing)
    summary: str

    @property
    def complete(self) -> bool:
        return self.errors == 0 and self.missing == 0


def run_batch(specs, runner, out, *, label: str, noun: str, workers: int, backend: str = "process",
              decorate: Callable[[dict, dict], dict], head: Callable[[dict], str],
              describe: Callable[[dict], str], error: type = JobError, progress: bool = True,
              stream=None, ray_init: Optional[dict] = None) -> Batch:
    """Runs every spec of ``specs`` whose ``key`` is not yet in ``out`` (or whose latest record
    there is an error), appending each finished record to ``out``.

    The file is locked for the run (``error`` if another run holds it) and its partial last line
    repaired; ``decorate(spec, record)`` adds the spec's fields to a record before it is written;
    ``head(spec)`` starts its progress line and ``describe(spec)`` names it in messages.
    ``backend``: ``"process"`` (``workers`` > 1 a spawn pool, else in-process) or ``"ray"``.
    Ctrl-C prints how many new ``noun`` were saved and re-raises KeyboardInterrupt.
    """
    stream = stream or sys.stderr
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    info: dict = {}
    with open(out, "ab") as fh:
        try:
            lock(fh, out, f"tacman-drake {label}")
        except JobError as e:
            raise error(str(e)) from None
        latest = {}
        for record in read_jsonl(out, repair=True, who=f"tacman-drake {label}",
                                 warn=lambda m: print(f"tacman-drake {label}: warning: {m}", file=stream)):
            latest[record["key"]] = record
        todo = [s for s in specs if s["key"] not in latest or "error" in latest[s["key"]]]
        skipped = len(specs) - len(todo)
        if skipped:
            print(f"{label}: {skipped} of {len(specs)} {noun} already in {out}, skipped", file=stream)
        bar = Progress(len(specs), skipped, stream=stream, enabled=progress, label=label)
        bar.draw()

        def finish(spec, record):
            record = {**decorate(spec, record), "key": spec["key"]}
            append_line(fh, record)
            latest[spec["key"]] = record
            bar.cell(result_line(f"[{bar.done + 1}/{len(specs)}] {head(spec)}", record))

        common = dict(payload=without_key, on_error=error_record)
        try:
            if todo and backend == "ray":
                info = run_ray(todo, runner, workers, finish, bar, stream, describe=describe,
                               init_kwargs=ray_init, **common)
            elif todo and min(workers, len(todo)) == 1:
                run_serial(todo, runner, finish, **common)
            elif todo:
                run_pool(todo, runner, min(workers, len(todo)), finish, bar, stream, describe=describe,
                         **common)
        except KeyboardInterrupt:
            bar.close()
            done_now = sum(1 for s in specs if s["key"] in latest) - skipped
            print(f"{label}: interrupted; {done_now} new {noun} saved in {out} — rerun the same "
                  "command to resume", file=stream)
            raise
        bar.close()
    return Batch(specs=specs, latest=latest, skipped=skipped, info=info)
