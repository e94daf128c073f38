"""The pymunk side of the batched arenas: the cars of ``n`` arenas in one ``Space``.

The arenas lie side by side on a grid, far enough apart that no car of one can touch a car
of another (and each car's shape filter touches only the other side), in a spatial hash
whose cells each hold one arena. The cars' velocities go in through ``pymunk.batch`` (one
numpy buffer, ``records``, no copy) and the contacts come out through
``pymunk.batch.get_space_arbiters`` (collision persistence 1: the cached arbiters are
exactly the pairs touching after this step): no Python callback per contact.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pymunk
import pymunk.batch as pb

from twocars.arena import EVADER, PURSUER, _sensor
from twocars.config import GameConfig

_VEL = pb.BodyFields.VELOCITY  # record: vx, vy
_VEL_SPIN = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY  # record: vx, vy, w
_PAIRS = pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID
_BYTES_PER_CAR = 6000  # measured: 3.6-4.6 KB per car (pymunk's body and shape, the arrays)


def _memory_limit() -> float:
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: 8 GiB
        return 8.0 * 2**30


MEMORY_LIMIT = _memory_limit()
"""Most memory batched arenas may ask for: half the machine's."""


def bytes_needed(config: GameConfig, n: int) -> float:
    """A generous estimate of the memory of ``n`` arenas (the pairing arrays grow as P x E)."""
    cars = config.n_pursuers + config.n_evaders
    return n * (cars * _BYTES_PER_CAR + 64.0 * config.n_pursuers * config.n_evaders)


class CarSpace:
    """The kinematic bodies of ``n`` arenas' cars, in insertion order (arena-major, cars in
    ``config.agents`` order). ``offset[a]`` takes arena ``a``'s frame to the space's;
    ``records`` (n, cars, 2 or 3) are the velocities (and, with ``angles``, the turn rates)
    that ``step`` gives pymunk."""

    def __init__(
        self,
        config: GameConfig,
        n: int,
        angles: bool,
        hash_count: float,
        place: tuple[int, int] | None = None,
    ) -> None:
        """``place`` = (first, total): these ``n`` arenas are arenas first .. first + n - 1
        of a grid of ``total``, at their places in it (a shard of ``twocars.workers``: the
        same offsets, so the same floating-point numbers, as in the whole grid)."""
        self.n, self.n_cars = n, config.n_pursuers + config.n_evaders
        c, n_p = self.n_cars, config.n_pursuers
        x0, y0, x1, y1 = config.arena
        gap = 6 * max(config.capture_radius, config.target_radius)
        spacing = max(x1 - x0, y1 - y0) + 2 * gap
        first, total = (0, n) if place is None else place
        cols = math.ceil(math.sqrt(total))
        k = np.arange(first, first + n)
        # each arena in the middle of one hash cell
        origin = np.stack([(k % cols) * spacing, (k // cols) * spacing], axis=1)
        self.offset = origin + np.array([gap - x0, gap - y0])  # arena -> space frame, (n, 2)
        self.start = (x0 + 1.0, y0 + 1.0)  # the bodies' place in their arena until a reset
        space = pymunk.Space()
        space.use_spatial_hash(spacing, max(1000, int(hash_count * n)))
        space.collision_persistence = 1  # the cached arbiters are this step's contacts
        self.bodies: list[pymunk.Body] = []
        for a in range(n):
            ox, oy = self.offset[a]
            for i in range(c):
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
                body.position = (ox + self.start[0], oy + self.start[1])
                shape = pymunk.Circle(body, config.car_radius)
                space.add(body, _sensor(shape, PURSUER if i < n_p else EVADER))
                self.bodies.append(body)
        self.space = space
        buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()  # also the static body's
        where = {int(body_id): k for k, body_id in enumerate(ids)}
        slots = np.array([where[b.id] for b in self.bodies])
        if not np.array_equal(slots, np.arange(n * c)):
            raise RuntimeError("pymunk lists bodies out of insertion order: unsupported")
        # cars' records first, in insertion order; the static body's record is zero
        self.angles = angles
        self._fields, width = (_VEL_SPIN, 3) if angles else (_VEL, 2)
        self._records = np.zeros((len(ids), width))
        self.records = self._records[: n * c].reshape(n, c, width)
        self._set = pb.Buffer()
        self._set.set_float_buf(self._records)
        order = np.argsort(ids)  # body id -> flat car index (-1: the static body)
        self._ids, self._car_of = ids[order], np.where(order < n * c, order, -1)
        self._arbiters = pb.Buffer()

    def step(self, dt: float) -> None:
        """The records written into pymunk and one ``space.step`` for every arena."""
        pb.set_space_bodies(self.space, self._fields, self._set)
        self.space.step(dt)

    def contacts(self) -> np.ndarray:
        """This step's car contacts from pymunk's arbiters, (evader, pursuer) pairs of flat car
        indices (arena * cars + car)."""
        buf = self._arbiters
        buf.clear()
        pb.get_space_arbiters(self.space, _PAIRS, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        cars = self._car_of[np.searchsorted(self._ids, ids)].reshape(-1, 2)
        return np.sort(cars, axis=1)[:, ::-1]  # the larger index first: the evader

    def read(self, fields: pb.BodyFields, width: int) -> np.ndarray:
        """The cars' values of one body field, (n, cars, width): one field at a time, as
        pymunk 7.3 and 7.4 pack position and angle in other orders."""
        buf = pb.Buffer()
        pb.get_space_bodies(self.space, fields, buf)
        data = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, width)
        return data[: self.n * self.n_cars].reshape(self.n, self.n_cars, width)
