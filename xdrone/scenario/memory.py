"""Resident memory of a mission's processes over time (VmRSS from /proc), for soak runs."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable


def rss_kb(pid: int) -> int | None:
    """The resident set size of `pid` in KiB (/proc/PID/status VmRSS); None when it is gone or unknown."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


@dataclass
class MemorySample:
    """One look at every process: wall-clock seconds since the start, the vehicle's simulated time, KiB each."""

    wall_s: float
    sim_s: float | None
    rss_kb: dict[str, int]


class MemorySampler(threading.Thread):
    """Samples each named process's VmRSS every `period_s` wall-clock seconds until closed."""

    def __init__(self, pids: Callable[[], dict[str, int]], sim_time: Callable[[], float | None],
                 period_s: float = 2.0) -> None:
        super().__init__(name="scenario-memory", daemon=True)
        self.pids, self.sim_time, self.period_s = pids, sim_time, period_s
        self.samples: list[MemorySample] = []
        self._t0 = time.monotonic()
        self._halt = threading.Event()
        self.start()

    def sample(self) -> None:
        """Take one sample now (processes that are gone are left out)."""
        found = {name: kb for name, pid in self.pids().items() if (kb := rss_kb(pid)) is not None}
        if found:
            self.samples.append(MemorySample(round(time.monotonic() - self._t0, 3), self.sim_time(), found))

    def run(self) -> None:
        while not self._halt.wait(self.period_s):
            self.sample()

    def close(self) -> list[MemorySample]:
        """Stop sampling; the samples."""
        self._halt.set()
        self.join(timeout=2.0)
        return self.samples


def memory_growth(samples: list[MemorySample], names: tuple[str, ...], from_sim_s: float) -> dict[str, dict]:
    """Per process: RSS at the first sample at or after simulated time `from_sim_s`, the largest after it,
    the last, and the growth (largest - first) / first; None values when no sample is that late."""
    out = {}
    for name in names:
        after = [s.rss_kb[name] for s in samples if s.sim_s is not None and s.sim_s >= from_sim_s and name in s.rss_kb]
        if not after:
            out[name] = {"base_kb": None, "max_kb": None, "last_kb": None, "growth": None}
            continue
        out[name] = {"base_kb": after[0], "max_kb": max(after), "last_kb": after[-1],
                     "growth": (max(after) - after[0]) / after[0]}
    return out
