"""Where a run's time and memory go: a table of named stages (``--verbose``).

A stage is timed where the work is (``with stage("read mesh"): ...``); the times are kept only
while a :class:`StageLog` records them (``with recording() as log:``, in the command that
prints the table), so library callers pay nothing. The log is a context variable: a GUI worker
thread records into its own log, or none.
"""
from __future__ import annotations

import contextvars
import resource
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

_CURRENT: contextvars.ContextVar["StageLog | None"] = contextvars.ContextVar("skylight_stage_log", default=None)


def peak_rss_bytes() -> int:
    """The process's peak resident memory so far [bytes]: ``VmHWM`` of ``/proc/self/status`` where
    there is one (``getrusage``'s maximum survives ``exec``, so a command started from a large
    process would report its parent's peak), else ``getrusage`` (kB on Linux, bytes on macOS)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak) if sys.platform == "darwin" else int(peak) * 1024


def current_rss_bytes() -> int:
    """The process's resident memory now [bytes] (``/proc/self/statm``; the peak where it is absent)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            pages = int(statm.read().split()[1])
        return pages * resource.getpagesize()
    except (OSError, ValueError, IndexError):
        return peak_rss_bytes()


@dataclass
class StageRow:
    name: str
    seconds: float
    calls: int
    peak_bytes: int     # the process's peak resident memory when the stage last ended


@dataclass
class StageLog:
    """Stage times of one run, in the order the stages first ended; repeated stages add up."""

    rows: dict[str, StageRow] = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)
    nested: list[float] = field(default_factory=list)   # time of the inner stages of each open stage

    def add(self, name: str, seconds: float) -> None:
        row = self.rows.get(name)
        if row is None:
            self.rows[name] = StageRow(name, seconds, 1, peak_rss_bytes())
        else:
            row.seconds += seconds
            row.calls += 1
            row.peak_bytes = peak_rss_bytes()

    def format(self) -> str:
        """The table: stage, calls, time [s] (its own: the time of stages inside it is theirs), share
        of the run, the process's peak memory when it ended [MB]; the rest of the run is "other"."""
        total = max(time.perf_counter() - self.started, 1e-9)
        width = max([len("other (imports, set-up)")] + [len(r.name) for r in self.rows.values()])
        lines = [f"{'stage':<{width}}  calls  time [s]  share  peak memory [MB]"]
        for row in self.rows.values():
            lines.append(f"{row.name:<{width}}  {row.calls:>5}  {row.seconds:>8.2f}  {100 * row.seconds / total:>4.0f} %"
                         f"  {row.peak_bytes / 1e6:>16.0f}")
        other = total - sum(r.seconds for r in self.rows.values())
        lines.append(f"{'other (imports, set-up)':<{width}}  {'':>5}  {other:>8.2f}  {100 * other / total:>4.0f} %")
        lines.append(f"{'whole run':<{width}}  {'':>5}  {total:>8.2f}  {'':>6}  {peak_rss_bytes() / 1e6:>16.0f}")
        return "\n".join(lines)


@contextmanager
def recording():
    """Record the stages timed inside the block into a new :class:`StageLog` (yielded)."""
    log = StageLog()
    token = _CURRENT.set(log)
    try:
        yield log
    finally:
        _CURRENT.reset(token)


@contextmanager
def stage(name: str, finish=None):
    """Time the block as the stage ``name`` when a log is recording (nested stages count in both).

    ``finish``: called at the end of the block while recording, e.g. ``ctx.finish`` so that GL
    work queued in the block is counted in it rather than in the next stage that waits for it.
    """
    log = _CURRENT.get()
    if log is None:
        yield
        return
    start = time.perf_counter()
    log.nested.append(0.0)
    try:
        yield
        if finish is not None:
            finish()
    finally:
        seconds = time.perf_counter() - start
        inner = log.nested.pop()
        if log.nested:
            log.nested[-1] += seconds
        log.add(name, seconds - inner)
