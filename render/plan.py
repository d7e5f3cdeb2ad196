"""The effect plan (docs/design.md §6): which passes a render needs, why, and which it skips, and why."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class PlannedPass:
    name: str
    count: int
    reason: str


@dataclass(frozen=True)
class SkippedPass:
    name: str
    count: int
    reason: str


@dataclass
class EffectPlan:
    """Passes to run and passes skipped, with reasons, plus the accuracy figures of the mode."""

    passes: list[PlannedPass] = field(default_factory=list)
    skipped: list[SkippedPass] = field(default_factory=list)
    mode_summary: str = ""
    error_bound_lux: float = 0.0
    warning: str = ""               # the mode's arithmetic loses much here (SlicePlan.warning)
    kept: set = field(default_factory=set)  # components whose last sum is reused or scaled, not formed again
    memory: str = ""                # the predicted peak memory and the budget (render.gpu.memory)
    memory_notes: list = field(default_factory=list)  # what was made cheaper to fit the budget
    predicted_peak_bytes: int = 0
    method: str = ""                # probes and grids: which method computes them, and why (docs/design.md §9)
    bound_note: str = ""            # what error_bound_lux covers, where it is not the accumulation's rounding

    def run(self, name: str, count: int, reason: str) -> None:
        self.passes.append(PlannedPass(name, int(count), reason))

    def skip(self, name: str, count: int, reason: str) -> None:
        self.skipped.append(SkippedPass(name, int(count), reason))

    def keep(self, name: str, reason: str) -> None:
        """The component ``name`` needs no pass: its last sum is reused (or scaled) as ``reason`` says."""
        self.skip(name, 1, reason)
        self.kept.add(name)

    def includes(self, name: str) -> bool:
        """The component ``name`` is in the result: its passes run, or its last sum is kept."""
        return self.count(name) > 0 or name in self.kept

    def count(self, name: str) -> int:
        """Passes of ``name`` that will run (0 when none)."""
        return sum(p.count for p in self.passes if p.name == name)

    def skipped_count(self, name: str) -> int:
        return sum(p.count for p in self.skipped if p.name == name)

    def to_dict(self) -> dict:
        return {
            "passes": [p.__dict__ for p in self.passes],
            "skipped": [p.__dict__ for p in self.skipped],
            "mode": self.mode_summary,
            "error_bound_lux": self.error_bound_lux,
            "predicted_peak_bytes": self.predicted_peak_bytes,
            "memory_notes": list(self.memory_notes),
            "method": self.method,
        }

    def format(self) -> str:
        lines = ["Effect plan"] + ([f"  method: {self.method}"] if self.method else []) + ["  runs:"]
        lines += [f"    {p.count:>7}  {p.name}: {p.reason}" for p in self.passes]
        lines.append("  skips:")
        lines += [f"    {p.count:>7}  {p.name}: {p.reason}" for p in self.skipped] or ["    (nothing)"]
        if self.mode_summary:
            lines.append(f"  accumulation: {self.mode_summary}")
        if self.memory:
            lines.append(f"  memory: {self.memory}")
        lines += [f"  memory note: {note}" for note in self.memory_notes]
        return "\n".join(lines)
