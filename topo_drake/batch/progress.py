"""Progress of a batch over object runs and hypotheses: throughput and time left.

The number of hypotheses of a run is known once its loops are; until then each unprepared run
is counted at the mean of the prepared ones. Throughput is hypotheses finished per minute of
wall time since the first task; the time left is the estimated hypotheses left over it.
Modes: "bar" (a tqdm bar on stderr), "lines" (one line per finished run, for logs), "off".
"""

from __future__ import annotations

import sys
import time


def format_duration(seconds: float) -> str:
    """``1h02m``, ``3m05s`` or ``42s``."""
    s = int(round(max(0.0, seconds)))
    if s >= 3600:
        return f"{s // 3600}h{(s % 3600) // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


class Progress:
    """Counts of a batch and their display (see the module doc)."""

    def __init__(self, mode: str, runs: int, skipped: int = 0, stream=None):
        self.mode, self.runs, self.skipped = mode, runs, skipped
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.prepared = self.planned_hypotheses = self.done = self.runs_done = 0
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(
                total=0,
                unit="hyp",
                file=self.stream,
                dynamic_ncols=True,
                leave=True,
                bar_format="{desc} |{bar}| {n}/{total} hypotheses [{elapsed}, {postfix}]",
            )
            self._refresh()

    # ------------------------------------------------------------------ counts
    def planned(self, hypotheses: int) -> None:
        """A run's targets are known: ``hypotheses`` more to do."""
        self.prepared += 1
        self.planned_hypotheses += hypotheses
        self._refresh()

    def hypothesis_done(self) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(1)
            self._refresh()

    def run_done(self, run: str, status: str, hypotheses: int, error: str = "") -> None:
        self.runs_done += 1
        if self.mode == "lines":
            detail = f"{hypotheses} hypotheses" if status == "ok" else f"{status}: {error}"
            left = self.seconds_left()
            eta = f"about {format_duration(left)} left" if left == left else "time left unknown"
            print(
                f"[{self.runs_done}/{self.runs}] {run}: {detail}; {self.rate():.0f} hypotheses/min, {eta}",
                file=self.stream,
                flush=True,
            )
        self._refresh()

    def tick(self) -> None:
        if self._bar is not None:
            self._refresh()

    # ------------------------------------------------------------------ estimates
    def estimated_total(self) -> float:
        """Hypotheses of the whole batch: planned ones plus the mean for each unprepared run."""
        mean = self.planned_hypotheses / self.prepared if self.prepared else 0.0
        return self.planned_hypotheses + mean * (self.runs - self.prepared)

    def rate(self) -> float:
        """Hypotheses per minute so far."""
        minutes = (time.perf_counter() - self.t0) / 60.0
        return self.done / minutes if minutes > 0 else 0.0

    def seconds_left(self) -> float:
        rate = self.rate()
        return 60.0 * max(0.0, self.estimated_total() - self.done) / rate if rate > 0 else float("nan")

    def _refresh(self) -> None:
        if self._bar is None:
            return
        self._bar.total = max(int(round(self.estimated_total())), self.done)
        self._bar.set_description_str(f"objects {self.runs_done}/{self.runs}", refresh=False)
        left = self.seconds_left()
        eta = format_duration(left) if left == left else "?"
        self._bar.set_postfix_str(f"{self.rate():.0f} hyp/min, {eta} left", refresh=False)
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
