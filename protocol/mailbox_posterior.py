"""Where the range readings put the mailbox: the one posterior, and its description in words.

The rollout estimate weighs every cell centre by how well it explains the (north, east, range)
readings since the start or the last find: Gaussian range errors of `range_sigma` metres, uniform
prior, and no mailbox on a cell the drone stood on (it would have been found). The station says the
same posterior in words ("within 3 m of N31 E27, 80 %", "anywhere on a ring 12 m away") and marks it
on the console map. It lives here, below the learner and the station, so that both use this one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

RANGE_SIGMA_M = 0.3
"""The range reading's standard error the flight assumes where it has not learnt one (noise and position error)."""
MASS = 0.8
"""The share of the posterior a description covers."""
SPOT_RADIUS_M = 6.0
"""A region this tight is "within R m of" a point; wider ones are a ring or a spread."""
RING_WIDTH_M = 3.0
"""Candidates whose distances from the drone spread less than this lie "on a ring"."""
ARC_CONCENTRATION = 0.7
"""A ring whose candidates' mean direction vector is longer than this is an arc to one side (about 90 degrees)."""
MAX_REGION = 400
"""Region cells kept for the map (a 40 m square has 1600)."""
COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


def compass(north: float, east: float) -> str:
    """The eight-point compass name of a direction given as (north, east)."""
    return COMPASS[int(round(math.degrees(math.atan2(east, north)) / 45.0)) % 8]


class ReadingRun:
    """The (north, east, range) readings since the start of the episode or the last find, decision by decision."""

    def __init__(self) -> None:
        self._key: tuple[int, int] | None = None
        self.readings: list[tuple[float, float, float]] = []
        self._sums: ResidualSums | None = None

    def sums(self, centres: np.ndarray, found_radius: float) -> ResidualSums:
        """The run's residual sums on these centres, kept from decision to decision (`ResidualSums`)."""
        if self._sums is None or self._sums.centres is not centres or self._sums.found_radius != found_radius:
            self._sums = ResidualSums(centres, found_radius)
        return self._sums

    def add(self, decision) -> list[tuple[float, float, float]]:
        """Add a decision's reading (a new episode or a find starts a new run); the run, this reading last."""
        key = (decision.episode, decision.found)
        if key != self._key or decision.step == 0:
            self.readings = []  # earlier ranges were to another mailbox
            self._key = key
        self.readings.append((decision.north, decision.east, decision.range_m))
        return self.readings


@lru_cache(maxsize=8)
def cell_centres(size: float, cell: float) -> np.ndarray:
    """Every cell centre of the square as (north, east) rows, north-major (one read-only array per geometry:
    every decision's posterior and rollout estimate asks for it)."""
    c = (np.arange(int(round(size / cell))) + 0.5) * cell
    n, e = np.meshgrid(c, c, indexing="ij")
    out = np.stack([n.ravel(), e.ravel()], axis=1)
    out.flags.writeable = False
    return out


def posterior(history: np.ndarray, centres: np.ndarray, found_radius: float, range_sigma: float) -> np.ndarray:
    """P(mailbox at each centre | the (north, east, range) readings since the last find), uniform prior."""
    return ResidualSums(centres, found_radius).update(history).posterior(range_sigma)


class ResidualSums:
    """Per centre, the sum of the readings' squared range residuals and how many readings stood on it, kept from
    call to call: a caller whose readings grow by one a decision (a flight) pays one pass over the centres for it
    instead of one per reading. `update` checks what it is given against what it holds, so a stale cache gives the
    same answer as a fresh one (readings that are not the held ones plus some are summed afresh)."""

    REBUILD_AFTER = 64
    """Readings taken off the front (a capped window sliding on) before the sums are summed afresh: subtracting
    leaves rounding in a float's last digits, and this keeps it from piling up."""

    def __init__(self, centres: np.ndarray, found_radius: float) -> None:
        self.centres = centres
        self.found_radius = found_radius
        self.readings = np.zeros((0, 3))
        self.squares = np.zeros(len(centres))
        """Per centre: the sum over the readings of (predicted range - range)^2."""
        self.stood = np.zeros(len(centres), dtype=np.int64)
        """Per centre: the readings taken within the found radius of it (`stood_on`)."""
        self._dropped = 0

    def update(self, history: np.ndarray) -> ResidualSums:
        """Hold the sums of `history` ((north, east, range) rows): the held readings plus new ones at the end, or one
        fewer at the front, cost only the rows that changed."""
        h = np.asarray(history, dtype=float).reshape(-1, 3)
        held = self.readings
        for shift in (0, 1):  # the same readings and more; or the oldest dropped from a capped window as well
            keep = len(held) - shift
            if 0 < keep <= len(h) and (shift == 0 or self._dropped < self.REBUILD_AFTER) \
                    and np.array_equal(h[:keep], held[shift:]):
                if shift:
                    self._add(held[:shift], -1)
                    self._dropped += shift
                self._add(h[keep:], 1)
                self.readings = h.copy()
                return self
        self.squares[:] = 0.0
        self.stood[:] = 0
        self._dropped = 0
        self._add(h, 1)
        self.readings = h.copy()
        return self

    def _add(self, rows: np.ndarray, sign: int) -> None:
        if len(rows):
            pred = predicted_ranges(rows, self.centres)
            self.squares += sign * np.square(pred - rows[None, :, 2]).sum(axis=1)
            self.stood += sign * stood_on(pred, self.found_radius)

    def posterior(self, range_sigma: float) -> np.ndarray:
        """P(mailbox at each centre | the readings held), uniform prior (`posterior`)."""
        s = max(range_sigma, 1e-3)  # a floor keeps exact grid readings from dividing by zero
        loglik = -0.5 * self.squares / (s * s)
        visited = self.stood > 0
        loglik[visited] = -np.inf
        if not np.isfinite(loglik).any():
            loglik = np.zeros(len(self.centres))
            loglik[visited] = -np.inf
        w = np.exp(loglik - loglik.max())
        return w / w.sum()


def predicted_ranges(history: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(centres, readings) the range each reading would have read of a mailbox at each centre."""
    h = np.asarray(history, dtype=float).reshape(-1, 3)
    return np.hypot(centres[:, None, 0] - h[None, :, 0], centres[:, None, 1] - h[None, :, 1])


def stood_on(pred: np.ndarray, found_radius: float) -> np.ndarray:
    """Per centre, the readings taken within the found radius of it: where any was, no mailbox can be (the find would
    have ended the search). `pred` is `predicted_ranges`."""
    return (pred < found_radius).sum(axis=1)


@dataclass(frozen=True)
class Belief:
    """A posterior summed up: a spot (centre, radius), a ring (distance from the drone), or a spread."""

    kind: str
    """"spot", "ring", "arc" or "spread"."""
    north: float
    east: float
    """Spot and spread: the centre; ring: the drone; arc: the arc's mean direction from the drone (a unit vector)."""
    radius_m: float
    """Spot: the radius holding `mass`; ring: its distance from the drone; spread: the region's mean distance."""
    mass: float
    cells: int
    """Cells holding `mass` of the posterior."""
    region: tuple[tuple[float, float], ...] = ()
    """Those cells' centres (north, east), most likely first: what the console marks."""

    def words(self) -> str:
        """ "within 3 m of N31 E27 (80 %)", "anywhere on a ring 12 m away", "anywhere in 300 cells"."""
        if self.kind == "spot":
            return (f"within {max(1, round(self.radius_m))} m of N{round(self.north)} E{round(self.east)} "
                    f"({round(self.mass * 100)} %)")
        if self.kind == "ring":
            return f"anywhere on a ring {round(self.radius_m)} m away"
        if self.kind == "arc":
            return f"on an arc {round(self.radius_m)} m away to the {compass(self.north, self.east)}"
        return f"anywhere in {self.cells} cells ({round(self.mass * 100)} %)"

    def as_dict(self) -> dict:
        """The record form."""
        return {"kind": self.kind, "north": round(self.north, 2), "east": round(self.east, 2),
                "radius_m": round(self.radius_m, 2), "mass": round(self.mass, 3), "cells": self.cells,
                "words": self.words()}


def describe(weights: np.ndarray, centres: np.ndarray, drone: tuple[float, float]) -> Belief:
    """The smallest set of cells holding MASS of the posterior, described as a spot, a ring or a spread."""
    order = np.argsort(-weights, kind="stable")
    cum = np.cumsum(weights[order])
    k = int(np.searchsorted(cum, MASS - 1e-12) + 1)
    top, w = centres[order[:k]], weights[order[:k]]
    mass = float(cum[k - 1])
    region = tuple((float(n), float(e)) for n, e in top[:MAX_REGION])
    mean = (w[:, None] * top).sum(axis=0) / w.sum()
    radius = float(np.max(np.hypot(top[:, 0] - mean[0], top[:, 1] - mean[1]))) if k > 1 else 0.5
    if radius <= SPOT_RADIUS_M:
        return Belief("spot", float(mean[0]), float(mean[1]), radius, mass, k, region)
    dist = np.hypot(top[:, 0] - drone[0], top[:, 1] - drone[1])
    if float(dist.max() - dist.min()) <= RING_WIDTH_M:
        ang = np.arctan2(top[:, 1] - drone[1], top[:, 0] - drone[0])
        vec = np.array([np.average(np.cos(ang), weights=w), np.average(np.sin(ang), weights=w)])
        if np.hypot(*vec) > ARC_CONCENTRATION:  # the candidates lie to one side: say which
            unit = vec / np.hypot(*vec)
            return Belief("arc", float(unit[0]), float(unit[1]), float(np.average(dist, weights=w)), mass, k, region)
        return Belief("ring", float(drone[0]), float(drone[1]), float(np.average(dist, weights=w)), mass, k, region)
    return Belief("spread", float(mean[0]), float(mean[1]), float(np.average(dist, weights=w)), mass, k, region)


def belief_of(readings: list[tuple[float, float, float]], size: float = 40.0, cell: float = 1.0,
              found_radius: float = 0.5, range_sigma: float = RANGE_SIGMA_M,
              run: ReadingRun | None = None) -> tuple[Belief, np.ndarray, np.ndarray]:
    """(description, weights, centres) of the readings since the last find; the drone is at the last reading.
    `run`, the `ReadingRun` the readings come from, keeps their residual sums for the next decision."""
    centres = cell_centres(size, cell)
    h = np.asarray(readings, dtype=float)
    w = (posterior(h, centres, found_radius, range_sigma) if run is None
         else run.sums(centres, found_radius).update(h).posterior(range_sigma))
    last = readings[-1]
    return describe(w, centres, (float(last[0]), float(last[1]))), w, centres
