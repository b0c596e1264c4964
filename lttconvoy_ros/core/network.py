"""What each robot of a simulated fleet hears of the others over a lossy network.

Without a network model the offline simulator gives every controller every
robot's true position at once. With one (a scenario's ``network``), each
robot sends its state (its controlled point and velocity; alive while its
controller runs) on two channels: at ``fast_rate_hz`` to the robots within
``range_m`` + ``send_margin_m`` of it, and at ``summary_rate_hz`` to the
whole fleet. Every
message is lost with probability ``loss`` and arrives ``delay_s`` late. A
robot's view of another is the last state it received; the controller
then takes it as the node does (:mod:`.fleet_view`): a robot not heard for
HEARTBEAT_PERIODS of the channel it should be heard on (the fast one
within ``range_m``; 0.25 s at least) counts
as not cooperating (standing, left out of the centroid), the fleet's
centroid is that of the cooperating robots as seen, and a neighbour's
pose counts from where it may be by now (its age's travel added to its
body offset).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np

from .errors import ScenarioError
from .fleet_view import HEARTBEAT_PERIODS

KEYS = {'range_m', 'send_margin_m', 'fast_rate_hz', 'summary_rate_hz', 'loss', 'delay_s', 'seed'}
NEIGHBOUR_TIMEOUT_S = 1.0  # the node's default: a pose's age counts up to this long


@dataclass(frozen=True)
class NetworkModel:
    range_m: float
    """A robot expects the fast rate from the robots within this distance of it, m."""
    send_margin_m: float = 1.0
    """... and sends it this much farther: a robot near the range's edge is
    heard at the rate expected of it (else it would flip between cooperating
    and silent as it crosses the edge)."""
    fast_rate_hz: float = 10.0
    summary_rate_hz: float = 1.0
    loss: float = 0.0
    """Probability that one message to one robot is lost."""
    delay_s: float = 0.0
    seed: int = 0
    """Of the losses (a run's draws depend on it alone)."""

    def __post_init__(self) -> None:
        problems = [f'{name} must be > 0' for name in ('range_m', 'fast_rate_hz', 'summary_rate_hz')
                    if not getattr(self, name) > 0]
        if not self.send_margin_m >= 0:
            problems.append('send_margin_m must be >= 0')
        if not 0.0 <= self.loss < 1.0:
            problems.append('loss must be in [0, 1)')
        if not 0.0 <= self.delay_s < 10.0:
            problems.append('delay_s must be in [0, 10) s')
        if problems:
            raise ScenarioError('network: ' + '; '.join(problems))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def same_channel(self, other: 'NetworkModel | None') -> bool:
        """The same network but for the seed (runs that may be simulated side by side)."""
        return other is not None and {**self.to_dict(), 'seed': 0} == {**other.to_dict(), 'seed': 0}


def network_from_dict(data: Any) -> NetworkModel | None:
    if data is None:
        return None
    if not isinstance(data, Mapping) or set(data) - KEYS or 'range_m' not in data:
        raise ScenarioError(f'network must be a mapping with range_m and optionally {sorted(KEYS - {"range_m"})}, '
                            f'got {data!r}')
    try:
        values: dict[str, Any] = {key: (int(value) if key == 'seed' else float(value)) for key, value in data.items()}
    except (TypeError, ValueError):
        raise ScenarioError(f'network: numbers expected, got {dict(data)}') from None
    return NetworkModel(**values)


class FleetViews:
    """Every robot's view of its run's robots (robot g = run * count + i)."""

    def __init__(self, networks: list[NetworkModel], count: int, period_s: float, points: np.ndarray) -> None:
        """``points`` (runs * count, n): where everyone starts, as everyone has heard it."""
        self.model = networks[0]
        self.count, self.period_s = count, period_s
        self.runs = len(networks)
        self.fast_steps = max(1, round(1.0 / (self.model.fast_rate_hz * period_s)))
        self.summary_steps = max(1, round(1.0 / (self.model.summary_rate_hz * period_s)))
        self.delay_steps = round(self.model.delay_s / period_s)
        self.rngs = [np.random.default_rng(network.seed) for network in networks]
        by_run = points.reshape(self.runs, 1, count, -1)
        self.points = np.repeat(by_run, count, axis=1).reshape(self.runs * count, count, -1)
        self.velocities = np.zeros_like(self.points)  # as sent: u*, what the fleet state carries
        self.heard_step = np.zeros((self.runs * count, count), dtype=int)
        # (step, points, velocities, alive) awaiting delivery
        self.sent: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []

    def update(self, k: int, points: np.ndarray, velocities: np.ndarray, alive: np.ndarray) -> None:
        """Step ``k``: robots ``alive`` (runs * count,) send their ``points``
        and ``velocities`` (runs * count, n) if it is time; what was sent
        delay_s ago arrives."""
        if k % self.fast_steps == 0 or k % self.summary_steps == 0:
            self.sent.append((k, points.copy(), velocities.copy(), alive.copy()))
        while self.sent and self.sent[0][0] + self.delay_steps <= k:
            self._deliver(*self.sent.pop(0))

    def _deliver(self, step: int, points: np.ndarray, velocities: np.ndarray, alive: np.ndarray) -> None:
        count, n = self.count, points.shape[-1]
        by_run = points.reshape(self.runs, count, n)
        gaps = np.linalg.norm(by_run[:, :, None, :] - by_run[:, None, :, :], axis=-1)  # (runs, receiver, sender)
        to = np.zeros_like(gaps, dtype=bool)
        if step % self.fast_steps == 0:
            to |= gaps <= self.model.range_m + self.model.send_margin_m
        if step % self.summary_steps == 0:
            to[:] = True
        to &= alive.reshape(self.runs, 1, count)
        if self.model.loss:
            kept = np.stack([rng.random((count, count)) >= self.model.loss for rng in self.rngs])
            to &= kept
        receiver, sender = np.nonzero(to.reshape(self.runs * count, count))
        run = receiver // count
        self.points[receiver, sender] = by_run[run, sender]
        self.velocities[receiver, sender] = velocities.reshape(self.runs, count, n)[run, sender]
        self.heard_step[receiver, sender] = step

    def observed(self, k: int, working: np.ndarray, points: np.ndarray,
                 top_speed: float, measured_speed: np.ndarray) -> tuple[np.ndarray, ...]:
        """For the ``working`` robots at step ``k``: (their views (B, count, n),
        own point true; silent (B, count): not heard within the heartbeat of
        the channel it is heard on; extra body offset (B, count), m: the
        distance each robot seen may have gone since its pose was sent, at
        ``top_speed`` if cooperating, else at its ``measured_speed`` (runs *
        count,)), for an age of at most the neighbour timeout; the views
        carried on by the velocities they were sent with, for the centroid
        (the barrier keeps the pose as sent and its margin)."""
        member = working % self.count
        views = self.points[working].copy()
        views[np.arange(len(working)), member] = points[working]
        age_s = (k - self.heard_step[working]) * self.period_s
        in_range = np.linalg.norm(views - points[working][:, None, :], axis=-1) <= self.model.range_m
        window_s = np.where(in_range, self.fast_steps, self.summary_steps) * self.period_s * HEARTBEAT_PERIODS
        silent = age_s > np.maximum(window_s, 0.25)
        silent[np.arange(len(working)), member] = False
        age_s[np.arange(len(working)), member] = 0.0
        run_base = (working // self.count) * self.count
        speed = np.where(silent, measured_speed[run_base[:, None] + np.arange(self.count)], top_speed)
        age_s = np.minimum(age_s, NEIGHBOUR_TIMEOUT_S)
        carried = views + self.velocities[working] * age_s[..., None]
        return views, silent, speed * age_s, carried
