"""The world the drone flies in, learned from the flight: range noise, move failures, seconds per move.

The rollout estimate (`learner.estimates.rollout_estimate`) simulates the agent in a grid world
with three parameters: the share of moves that fail (`sigma`), the noise of the range the agent
reads (`range_noise`), and the error of a reading that the mailbox posterior allows
(`range_sigma`). Constants for them are right only where the world matches; here each comes from
what the pilot saw, with its uncertainty:

- Range noise from the readings' own consistency. Readings taken from several places can only
  all be explained by one mailbox cell if they are consistent with each other; how far they
  disagree is the noise. The posterior over a grid of sigmas marginalises the unknown mailbox
  over the cell centres (uniform prior over the cells not stood on, as `mailbox_posterior`);
  after a find the mailbox is known and the residuals against the true distance count directly.
  Segments (the readings between finds) share one sigma and each has its own mailbox.
- Move failures: a Beta posterior of the failure probability from moves flown and failed
  (Jeffreys prior; the value used is the observed share, which is what the pilot flew with).
- Seconds per move: a running mean with its standard error.

Each gives a `Learned` value with an 80 % interval; `world_arguments` turns them into the
estimate's (sigma, range_noise, range_sigma) and `parameter_spread` into how far the success
estimate moves across those intervals, to add to the estimate's own spread.
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np

from flightsim.world import WorldConfig
from learner.estimates.rollout_estimate import RolloutSettings, estimate
from learner.estimates.rollouts import Drones, cell_centres, mailbox_posterior
from learner.estimates.quantiles import beta_cdf, beta_quantile, chi2_quantile
from protocol.mailbox_posterior import RANGE_SIGMA_M, ResidualSums

INTERVAL = 0.8
"""The probability every interval here holds (10th to 90th percentile)."""
Z_INTERVAL = 1.2815515655446004
"""The standard normal's 90th percentile: an 80 % interval is the mean +- this many standard errors."""
SIGMA_GRID = np.geomspace(0.01, 5.0, 320)
"""Range-noise values the posterior is computed on (metres): 2 % apart (finer than the interval of a few hundred
readings), from an exact sensor to a useless one."""
PRIOR_SIGMA_M = RANGE_SIGMA_M
"""The prior's centre: the noise the pilot assumes without learning (the station's default too)."""
PRIOR_LOG_SD = 1.0
"""The prior's width in log-metres: a factor of e either way is one standard deviation, so 30 readings outweigh it."""
EXACT_BELOW_M = 0.02
"""Learned noise below this is simulated as none: far under the agent's 0.1 m range-change resolution."""


@dataclass(frozen=True)
class Learned:
    """A learned parameter: the value to use, its 80 % interval, the evidence behind it, its standard error."""

    value: float
    low: float
    high: float
    count: int
    """Readings, moves or timed moves it was learned from."""
    stderr: float = math.nan


@dataclass(frozen=True)
class NoisePosterior:
    """The posterior over `sigmas` of the range noise, its summary, and the mailbox cell the readings favour."""

    sigmas: np.ndarray
    weights: np.ndarray
    estimate: Learned
    """Posterior mean, 10th and 90th percentiles, readings, posterior standard deviation."""
    ml: float
    """The joint maximum-likelihood sigma (mailbox cell and sigma fitted together; biased low, for reference)."""
    unknown: np.ndarray | None = field(default=None, repr=False, compare=False)
    """The readings of the last segment with an unknown mailbox (None: every mailbox found)."""
    config: WorldConfig | None = field(default=None, repr=False, compare=False)

    @property
    def mailbox(self) -> tuple[float, float] | None:
        """The most likely mailbox of the last segment with an unknown one (cell centre), at the posterior-mean sigma
        (computed when asked: a posterior over every cell, which the pilot's decisions do not need)."""
        if self.unknown is None or self.config is None:
            return None
        post = mailbox_posterior(self.unknown, self.config, self.estimate.value)
        return tuple(map(float, cell_centres(self.config)[int(np.argmax(post))]))


def _grid_quantiles(values: np.ndarray, weights: np.ndarray, qs: Sequence[float]) -> list[float]:
    c = np.cumsum(weights)
    c /= c[-1]
    return [float(values[min(int(np.searchsorted(c, q - 1e-12)), len(values) - 1)]) for q in qs]


def _segment_squares(readings: np.ndarray, config: WorldConfig, mailbox: tuple[float, float] | None,
                     sums: ResidualSums | None = None) -> np.ndarray:
    """A segment's sums of squared range residuals: per cell the mailbox may be in (`sums`, if given, kept between
    calls), or at the known mailbox."""
    h = np.asarray(readings, dtype=float).reshape(-1, 3)
    if mailbox is not None:
        d = np.hypot(h[:, 0] - mailbox[0], h[:, 1] - mailbox[1])
        return np.array([np.sum((d - h[:, 2]) ** 2)])
    # The cells the mailbox posterior allows at all: not stood on since (its own rule), or every cell if the drone
    # stood on them all.
    sums = (sums or ResidualSums(cell_centres(config), config.found_radius)).update(h)
    allowed = sums.stood == 0
    return sums.squares[allowed] if allowed.any() else sums.squares.copy()


CELL_NATS = 40.0
"""A cell whose log-likelihood at a sigma lies more than this below the best cell's adds under e^-40 (4e-18) of the
best's weight to the evidence, 1600 such cells under 7e-15 of it (a float's last digits): the sum over cells stops
there."""


def _log_evidence(ss: np.ndarray, k: int, sigmas: np.ndarray) -> np.ndarray:
    """Log evidence per sigma (up to a constant) of k readings whose cells' sums of squares are `ss`."""
    # Gaussian readings: log L(cell, s) = -ss / (2 s^2) - k log s (+ const); the cells are summed out (log-sum-exp)
    # over those within CELL_NATS of the best cell at each sigma (in order of their sums: a prefix per sigma).
    sigmas = np.asarray(sigmas, dtype=float)
    ordered = np.sort(np.asarray(ss, dtype=float))
    lo = ordered[0]
    scale = -0.5 / (sigmas * sigmas)
    ends = np.searchsorted(ordered, lo + CELL_NATS / -scale, side="right") if np.isfinite(lo) else np.ones(len(scale))
    ends = np.maximum(np.asarray(ends, dtype=np.int64), 1)
    total = np.empty(len(scale))
    for b in range(0, len(scale), EVIDENCE_BLOCK):  # a block of sigmas at once, each row cut at its own prefix
        e, c = ends[b:b + EVIDENCE_BLOCK], scale[b:b + EVIDENCE_BLOCK]
        terms = np.exp(np.multiply.outer(c, ordered[:e.max()] - lo))
        terms[np.arange(e.max())[None, :] >= e[:, None]] = 0.0
        total[b:b + EVIDENCE_BLOCK] = terms.sum(axis=1)
    return lo * scale + np.log(total) - k * np.log(sigmas)


EVIDENCE_BLOCK = 16
"""Sigmas whose sums over cells `_log_evidence` takes in one array: the prefixes of neighbouring sigmas differ
little, so a block wastes few exponentials on cells past a row's own prefix, and costs one numpy call, not 16."""


COARSE_EVERY = 8
"""The posterior is first computed on every 8th sigma of the grid (16 % apart) to find where its weight lies."""
REGION_NATS = 40.0
"""Sigmas whose coarse log posterior lies more than this below the best (and beyond the next coarse point) carry
less than e^-40 of the weight each, the whole grid's under 2e-15: they are left at zero instead of computed (cells x
sigmas exponentials is most of the cost of learning the noise)."""


def range_noise(segments: Sequence[np.ndarray], config: WorldConfig,
                mailboxes: Sequence[tuple[float, float] | None] | None = None, prior_sigma: float = PRIOR_SIGMA_M,
                prior_log_sd: float | None = PRIOR_LOG_SD, sigmas: np.ndarray = SIGMA_GRID,
                closed: dict[int, tuple[np.ndarray, float]] | None = None,
                open_sums: ResidualSums | None = None) -> NoisePosterior | None:
    """The range noise's posterior from (north, east, range) readings per segment; None without any reading.

    `mailboxes[j]` is segment j's mailbox (north, east) once it was found, None while unknown.
    `prior_log_sd=None` gives the scale-invariant prior (flat in log sigma), under which a known
    mailbox's interval is the chi-square interval of the residuals. `closed` keeps, between calls, the evidence of
    the segments before the last, for a caller that never changes those (a flight's `WorldLearner`; same grid);
    `open_sums` the last segment's residual sums (`ResidualSums`, which checks them against the readings).
    """
    segs = [np.asarray(s, dtype=float).reshape(-1, 3) for s in segments]
    boxes = list(mailboxes) if mailboxes is not None else [None] * len(segs)
    if len(boxes) != len(segs):
        raise ValueError(f"{len(segs)} segments but {len(boxes)} mailboxes")
    # A reading with a non-finite number (a lost range message) says nothing; the segment's others still count.
    segs = [s[np.all(np.isfinite(s), axis=1)] for s in segs]
    used = [(j, s, b) for j, (s, b) in enumerate(zip(segs, boxes)) if len(s)]
    if not used:
        return None
    sigmas = np.asarray(sigmas, dtype=float)
    log_post = np.zeros(len(sigmas))
    if prior_log_sd is not None:
        log_post -= 0.5 * ((np.log(sigmas) - math.log(prior_sigma)) / prior_log_sd) ** 2
    # The grid is geometric, so equal weights per point are a prior flat in log sigma: no Jacobian to add.
    # The segments before the last are closed (a find or a new episode ended them): their evidence over the whole grid
    # is kept by the caller that asks for it. The last one grows by a reading a decision.
    *before, (_, last, last_box) = used
    ss = _segment_squares(last, config, last_box, open_sums)
    ss_min = float(ss.min())
    for j, s, b in before:  # each ended before the last one began
        evidence = None if closed is None else closed.get(j)
        if evidence is None:
            whole = _segment_squares(s, config, b)
            evidence = (_log_evidence(whole, len(s), sigmas), float(whole.min()))
            if closed is not None:
                closed[j] = evidence
        log_post, ss_min = log_post + evidence[0], ss_min + evidence[1]
    count = sum(len(s) for _, s, _ in used)
    coarse = np.unique(np.r_[np.arange(0, len(sigmas), COARSE_EVERY), len(sigmas) - 1])
    rough = log_post[coarse] + _log_evidence(ss, len(last), sigmas[coarse])
    near = np.flatnonzero(rough >= rough.max() - REGION_NATS)
    fine = np.arange(coarse[max(near[0] - 1, 0)], coarse[min(near[-1] + 1, len(coarse) - 1)] + 1)
    region = np.full(len(sigmas), -np.inf)
    region[fine] = log_post[fine] + _log_evidence(ss, len(last), sigmas[fine])
    log_post = region
    w = np.exp(log_post - log_post.max())
    w /= w.sum()
    mean = float(np.sum(w * sigmas))
    sd = float(np.sqrt(max(np.sum(w * sigmas ** 2) - mean ** 2, 0.0)))
    low, high = _grid_quantiles(sigmas, w, ((1 - INTERVAL) / 2, (1 + INTERVAL) / 2))
    unknown = [s for _, s, b in used if b is None]
    ml = math.sqrt(ss_min / count)
    return NoisePosterior(sigmas, w, Learned(mean, low, high, count, sd), ml, unknown[-1] if unknown else None, config)


def known_mailbox_noise(readings: np.ndarray, mailbox: tuple[float, float]) -> Learned | None:
    """Range noise from readings of a known mailbox: RMS residual and its 80 % chi-square interval; None without any."""
    h = np.asarray(readings, dtype=float).reshape(-1, 3)
    k = len(h)
    if k == 0:
        return None
    e = h[:, 2] - np.hypot(h[:, 0] - mailbox[0], h[:, 1] - mailbox[1])
    ss = float(np.sum(e ** 2))
    rms = math.sqrt(ss / k)
    lo_q, hi_q = (chi2_quantile(q, k) for q in ((1 - INTERVAL) / 2, (1 + INTERVAL) / 2))
    return Learned(rms, math.sqrt(ss / hi_q), math.sqrt(ss / lo_q), k, rms / math.sqrt(2 * k))


@dataclass(frozen=True)
class FailurePosterior:
    """Beta(alpha, beta) over the probability that a move fails, and its summary."""

    alpha: float
    beta: float
    estimate: Learned
    """Observed share (0 before the first move), the 80 % equal-tailed interval, moves, posterior sd."""

    @property
    def mean(self) -> float:
        """The posterior mean."""
        return self.alpha / (self.alpha + self.beta)


@lru_cache(maxsize=256)
def move_failures(moves: int, failed: int, prior: tuple[float, float] = (0.5, 0.5)) -> FailurePosterior:
    """The failure probability's Beta posterior from moves flown and failed (Jeffreys prior by default; cached: the
    pilot asks at every decision, and the interval's quantiles cost about 4 ms)."""
    if not 0 <= failed <= moves:
        raise ValueError(f"failed moves must lie in 0..moves, got {failed} of {moves}")
    a, b = prior[0] + failed, prior[1] + moves - failed
    lo_q, hi_q = (1 - INTERVAL) / 2, (1 + INTERVAL) / 2
    # The Jeffreys interval's usual ends: none failed, the low end is 0; all failed, the high end is 1.
    low = 0.0 if failed == 0 and moves else beta_quantile(lo_q, a, b)
    high = 1.0 if failed == moves and moves else beta_quantile(hi_q, a, b)
    sd = math.sqrt(a * b / ((a + b) ** 2 * (a + b + 1)))
    return FailurePosterior(a, b, Learned(failed / moves if moves else 0.0, low, high, moves, sd))


@dataclass
class RunningMean:
    """Mean and standard error of a stream of values (Welford's update: one pass, no list kept)."""

    count: int = 0
    mean: float = 0.0
    m2: float = 0.0
    """Sum of squared deviations from the running mean."""

    def add(self, value: float) -> None:
        """Count one value (non-finite ones are skipped: a move the clock did not time)."""
        if not math.isfinite(value):
            return
        self.count += 1
        delta = value - self.mean
        self.mean += delta / self.count
        self.m2 += delta * (value - self.mean)

    @property
    def stderr(self) -> float:
        """Standard error of the mean (NaN below two values)."""
        return math.sqrt(self.m2 / (self.count - 1) / self.count) if self.count > 1 else math.nan

    def learned(self) -> Learned | None:
        """The mean with its 80 % normal interval; None before the first value."""
        if not self.count:
            return None
        se = self.stderr
        half = Z_INTERVAL * se if math.isfinite(se) else math.inf
        return Learned(self.mean, self.mean - half, self.mean + half, self.count, se)


class WorldArguments(NamedTuple):
    """The world arguments of `rollout_estimate.estimate`, in its order."""

    sigma: float
    range_noise: float
    range_sigma: float


def world_arguments(noise: Learned | None, failures: Learned | None,
                    default_range_sigma: float = PRIOR_SIGMA_M) -> WorldArguments:
    """The estimate's (sigma, range_noise, range_sigma) from what was learned; the defaults where nothing was."""
    sigma = failures.value if failures is not None else 0.0
    if noise is None:
        return WorldArguments(sigma, 0.0, default_range_sigma)
    r_noise = noise.value if noise.value >= EXACT_BELOW_M else 0.0
    # The posterior weighs the readings with the learnt value, as the agent's belief does. Its interval's top
    # spread the candidates wider than the flights turned out: re-scoring the flown decisions of seeds 1-3, the
    # steps' 80 % interval held 88 % (0.5 m) and 78 % (1 m) with the top, 84 % and 76 % with the value.
    return WorldArguments(sigma, r_noise, noise.value)


def interval_ends(noise: Learned | None, failures: Learned | None,
                  default_range_sigma: float = PRIOR_SIGMA_M) -> tuple[WorldArguments, WorldArguments]:
    """The kind and the harsh world within the intervals: both parameters at their low ends, then at their high ends."""
    lo = [Learned(v.low, v.low, v.low, v.count) if v is not None else None for v in (noise, failures)]
    hi = [Learned(v.high, v.high, v.high, v.count) if v is not None else None for v in (noise, failures)]
    kind = world_arguments(lo[0], lo[1], default_range_sigma)
    harsh = world_arguments(hi[0], hi[1], default_range_sigma)
    # Both ends keep the value's readings error: the posterior's width is the estimate's, not the world's.
    keep = world_arguments(noise, failures, default_range_sigma).range_sigma
    return kind._replace(range_sigma=keep), harsh._replace(range_sigma=keep)


def parameter_spread(layers: list, mode: str, config: WorldConfig, drones: Drones, histories: list[np.ndarray],
                     steps_left: np.ndarray, noise: Learned | None, failures: Learned | None, seed: int = 0,
                     settings: RolloutSettings = RolloutSettings(),
                     sums: Sequence[ResidualSums] | None = None) -> np.ndarray:
    """Per state and action, the standard deviation the parameters' uncertainty adds to the success estimate.

    The estimate at the kind and at the harsh end of the intervals, with the same random numbers (its own
    generator from `seed`, so the caller's stream is untouched); their difference is an 80 % range,
    i.e. 2 * Z_INTERVAL standard deviations of a normal.
    """
    kind, harsh = interval_ends(noise, failures)
    if kind == harsh:
        return np.zeros((len(drones.cell), 4))
    ends = [estimate(layers, mode, config, drones, histories, steps_left, np.random.default_rng([seed, 0x3E7]), *w,
                     settings=settings, sums=sums).success for w in (kind, harsh)]
    return np.abs(ends[0] - ends[1]) / (2 * Z_INTERVAL)


def combined_spread(spread: np.ndarray, contribution: np.ndarray) -> np.ndarray:
    """The estimate's own standard error and the parameters' contribution together (independent: variances add)."""
    return np.sqrt(np.square(spread) + np.square(contribution))


@dataclass
class WorldLearner:
    """What a flight keeps to learn its world: readings per segment (closed by a find), moves, seconds per move."""

    config: WorldConfig
    prior_sigma: float = PRIOR_SIGMA_M
    segments: list[list[tuple[float, float, float]]] = field(default_factory=lambda: [[]])
    mailboxes: list[tuple[float, float] | None] = field(default_factory=lambda: [None])
    moves: int = 0
    failed: int = 0
    seconds: RunningMean = field(default_factory=RunningMean)
    closed_evidence: dict[int, tuple[np.ndarray, float]] = field(default_factory=dict, repr=False)
    """The noise evidence of each segment a find or a new episode ended (`range_noise`'s `closed`)."""
    open_sums: ResidualSums | None = field(default=None, repr=False)
    """The last segment's residual sums per cell, grown a reading a decision (`range_noise`'s `open_sums`)."""

    def reading(self, north: float, east: float, range_m: float) -> None:
        """One range reading, taken at (north, east)."""
        self.segments[-1].append((float(north), float(east), float(range_m)))

    def found(self, north: float, east: float) -> None:
        """A find at (north, east): the segment's mailbox is the cell centre there, and a new segment starts."""
        c = self.config.cell
        box = tuple(float((math.floor(v / c) + 0.5) * c) for v in (north, east))
        self.mailboxes[-1] = box  # type: ignore[assignment]
        self.segments.append([])
        self.mailboxes.append(None)

    def move(self, failed: bool, seconds: float = math.nan) -> None:
        """One flown move that counts for failures (see the pilot's MoveStats), with its duration."""
        self.moves += 1
        self.failed += int(failed)
        self.seconds.add(seconds)

    def noise(self) -> NoisePosterior | None:
        """The range noise's posterior over all segments so far (None before the first reading)."""
        if self.open_sums is None:
            self.open_sums = ResidualSums(cell_centres(self.config), self.config.found_radius)
        return range_noise([np.array(s) for s in self.segments], self.config, self.mailboxes, self.prior_sigma,
                           closed=self.closed_evidence, open_sums=self.open_sums)

    def failures(self) -> FailurePosterior:
        """The move failures' Beta posterior."""
        return move_failures(self.moves, self.failed)

    def arguments(self) -> WorldArguments:
        """The estimate's world arguments from everything learned so far."""
        noise = self.noise()
        return world_arguments(noise.estimate if noise else None, self.failures().estimate, self.prior_sigma)


__all__ = ["EXACT_BELOW_M", "FailurePosterior", "INTERVAL", "Learned", "NoisePosterior", "PRIOR_LOG_SD", "PRIOR_SIGMA_M",
           "RunningMean", "SIGMA_GRID", "WorldArguments", "WorldLearner", "Z_INTERVAL", "beta_cdf", "beta_quantile",
           "chi2_quantile", "combined_spread", "interval_ends", "known_mailbox_noise", "move_failures",
           "parameter_spread", "range_noise", "world_arguments"]
