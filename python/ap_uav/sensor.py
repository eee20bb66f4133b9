"""The paper's grid sensor, as the Rust UAV reads it.

A reading is a pure function of the likelihood row P(. | s) for the robot's
true cell s and the uniform draw the orchestrator sends with each request:
the first reading, in increasing order and skipping zero probabilities,
whose cumulative probability exceeds the draw. The sums run left to right in
double precision, as in `shared::rng::inverse_cdf_by`, so this sensor gives
exactly the Rust UAV's readings for a seed (docs/abi.md).

Replace it with any function of an `Observation` that returns a cell
(see examples/custom_sensor.py).
"""

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, List, Sequence, Tuple


@dataclass(frozen=True)
class Observation:
    """What a UAV knows when it is asked for a reading."""

    episode: int
    step: int
    #: The UAV's own cell at this step (its patrol's position).
    position: int
    #: The robot's true cell after its move.
    true_cell: int
    #: The reading's uniform draw in [0, 1).
    draw: float
    #: The map, cells numbered row-major (`y * width + x`).
    width: int
    height: int


#: A sensor model: an observation in, a reported cell out.
SensorModel = Callable[[Observation], int]


def view(width: int, height: int, center: int, fov: int) -> List[int]:
    """The cells a `fov` x `fov` field of view at `center` covers, shifted
    inside the map at its edges (`shared::grid::uav_view_on`)."""
    half = fov // 2
    x, y = center % width, center // width

    def corner(v: int, side: int) -> int:
        return min(max(v - half, 0), max(side - fov, 0))

    col0, row0 = corner(x, width), corner(y, height)
    cols = range(col0, min(col0 + fov, width))
    return [row * width + col for row in range(row0, min(row0 + fov, height)) for col in cols]


def inverse_cdf(row: Sequence[float], draw: float) -> int:
    """The first index whose cumulative probability exceeds `draw`, zeros
    skipped; the last positive one if rounding leaves the draw above the sum
    (`shared::rng::inverse_cdf_by`)."""
    acc = 0.0
    last = 0
    for i, p in enumerate(row):
        if p > 0.0:
            acc += p
            last = i
            if draw < acc:
                return i
    return last


class GridSensor:
    """The paper's UAV sensor (`shared::grid::uav_source_on`): with the robot
    in view V, `hit` on its true cell, `in_view_other / (|V| - 1)` on each
    other cell in view, `(1 - hit - in_view_other) / (n - |V|)` on each cell
    out of view; with the robot out of view, `1 / n` on every cell."""

    def __init__(self, fov: int = 3, hit: float = 0.75, in_view_other: float = 0.2):
        self.fov = fov
        self.hit = hit
        self.in_view_other = in_view_other
        self._views = {}
        # A pure function of its arguments: the rows a patrol reads again.
        self._rows = lru_cache(maxsize=4096)(self._row)

    def likelihood(self, width: int, height: int, position: int, true_cell: int) -> Tuple[float, ...]:
        """P(reading | true_cell) for every reading (a cell) of a UAV at
        `position`."""
        return self._rows(width, height, position, true_cell)

    def _row(self, width: int, height: int, position: int, true_cell: int) -> Tuple[float, ...]:
        n = width * height
        in_view = self._in_view(width, height, position)
        if not in_view[true_cell]:
            return (1.0 / n,) * n
        k = sum(in_view)
        rest = max(1.0 - self.hit - self.in_view_other, 0.0)
        hit = self.hit
        if k > 1:
            per_other = self.in_view_other / (k - 1)
        else:
            hit += self.in_view_other
            per_other = 0.0
        if n > k:
            per_outside = rest / (n - k)
        else:
            hit += rest
            per_outside = 0.0
        return tuple(
            hit if o == true_cell else per_other if in_view[o] else per_outside
            for o in range(n)
        )

    def __call__(self, obs: Observation) -> int:
        row = self.likelihood(obs.width, obs.height, obs.position, obs.true_cell)
        return inverse_cdf(row, obs.draw)

    def _in_view(self, width: int, height: int, position: int) -> List[bool]:
        key = (width, height, position)
        if key not in self._views:
            flags = [False] * (width * height)
            for cell in view(width, height, position, self.fov):
                flags[cell] = True
            self._views[key] = flags
        return self._views[key]
