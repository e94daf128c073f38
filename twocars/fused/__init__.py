"""The batched step's arithmetic compiled with numba: one pass over the cars before the
physics and one after it.

``twocars.batch.BatchGame`` computes a step either with numpy (whole-array operations,
``twocars.observation.relative`` with ``xp=ARRAY``: the reference, always available) or
with these kernels, which do the same float operations in the same order, car by car, with
no temporaries and one call where numpy makes dozens (after pymunk's step has filled the
caches with its own data, each numpy call costs 2-3x its cost in a loop of its own,
measured). Before the physics, ``move``: the arcs of Eqs 19-20 into pymunk's velocity
records. After it, ``after_physics``: the mirrored integration, the observation packed
straight into float32, the step rewards and the boundary tests; then ``resolve``: the
rules (``twocars.rules``) on the step's contacts, the ends and time outs. ``restart`` restarts
arenas; ``observe`` observes chosen ones. The kernels hold no GIL (``nogil``).

The two arctangents of an observation (eps, the target's angle) are a polynomial with a bound
on its error, libm's ``atan2`` where the bound does not settle the float32
(``twocars.fused.arctan``): the same float32 as ``math.atan2``'s, 6x faster than numpy's
``arctan2`` without AVX-512. A test plays the same games both ways and finds them equal
bit for bit: observations, rewards, outcomes, poses.

numba is optional (``pip install 'twocars[fast]'``); without it, or with the environment
variable ``TWOCARS_NUMBA=0``, ``BatchGame`` uses numpy. The observation's entries are
written here by name (``twocars.fused.observe``): a new entry of
``twocars.observation.TABLE`` needs its line in ``_observe_arena`` and ``_observe_pair``
too (the test above fails until it has them).
"""

from twocars.fused.numbers import (
    AVAILABLE,
    CONSTANTS,
    ENABLED,
    TERMS,
    coefficients,
    constants,
)
from twocars.fused.observe import bearings, observe
from twocars.fused.rules import resolve
from twocars.fused.starts import draw_starts
from twocars.fused.step import after_physics, move, poses_ok, restart
from twocars.fused.views import joint_steering, learner_infos, learner_outputs

__all__ = [
    "AVAILABLE",
    "CONSTANTS",
    "ENABLED",
    "TERMS",
    "after_physics",
    "bearings",
    "coefficients",
    "constants",
    "draw_starts",
    "joint_steering",
    "learner_infos",
    "learner_outputs",
    "move",
    "observe",
    "poses_ok",
    "resolve",
    "restart",
]
