"""The obstacles of the fault scenarios with collision rows (:func:`collision_scenarios`: those
of :data:`ftik.scenarios.SCENARIOS` that watch collisions): the paper's circle
(``paper-circle``'s path: 0.2 m, 30 s, in the X-Y plane, 1 kHz) with joint 2 locking at 5 s.

On the iiwa7 (from :data:`ftik.scenarios.THETA0`), after the lock the arm swings: the elbow,
which only joint 1 still moves, sweeps sideways on a horizontal circle about the base's axis,
and the wrist dips towards the table while joints 4 and 6 reach their limits. The figures below
come from ``python benchmarks/collision_scenes.py --with-rows``: the clearance of the run
without rows (``ftik.simulate`` with ``QPController(robot, "exact")``), and a reference loop
with the velocity damper's rows (d_s = 0.01 m, d_i = 0.04 m, xi = 0.05 m/s; the controller's QP
plus the rows, solved by quadprog; least squares inside the box and the rows where the path is
blocked). The reference loop is plain Python, not ftik's compiled tick.

* ``table-joint2-lock`` (:data:`TABLE`, a table top in front of the arm, clear of its base:
  x from 0.50 m, top at z = 0.21 m): without rows the wrist enters it by 32.4 mm at 22.84 s
  (``link6|table``), inside from 21.43 to 24.66 s, 42.7 mm clear before the lock (no row active
  then). With rows every tick meets the path (largest error 1.47e-08 m, as without rows) and
  the clearance stays >= 10.00 mm. A table further back or higher is entered where joints 4
  and 6 sit on their limits, and there the rows cannot all be met (``--table 0.30 0.17``: x
  from 0.30 m, top at 0.17 m, blocks the path in the reference loop; see its figures there).
* ``sphere-joint2-lock`` (:data:`BALL`, radius 0.06 m, centred 0.31 m from the base's axis at
  -15 degrees of azimuth, 0.657 m up, on the elbow's way): without rows the elbow enters it by
  65.7 mm at 23.14 s (``link4|ball``), inside from 17.98 to 28.47 s, 69.8 mm clear before the
  lock. With rows the path is blocked
  from 17.34 to 25.01 s (7673 ticks; largest error 0.054 m), tracked again after (3.1e-09 m
  over the last second), the clearance >= 10.00 mm.
* ``self-panda-joint2-lock``: the panda from :data:`ftik.scenarios.HOME`, ``panda_joint2``
  locking at 5 s, self-collision pairs watched: without rows the hand swings into the
  shoulder, ``panda_link2|panda_hand`` overlapping by 0.4 mm at 15.50 s (negative from 15.32
  to 15.69 s; 289.2 mm before the lock; the closest pair at the start is
  ``panda_link3|panda_link5``, 16.3 mm). With rows no tick is blocked (largest error
  1.03e-08 m) and the clearance stays >= 10.07 mm.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .shapes import Box, Sphere

if TYPE_CHECKING:
    from ..scenarios import Scenario

#: The table top (module doc): x in [0.50, 1.10] m, y in [-0.30, 0.70] m, z in [0.17, 0.21] m.
TABLE = Box(np.array([0.80, 0.20, 0.19]), np.array([0.30, 0.50, 0.02]), name="table")

#: A ball of radius 0.06 m that the elbow enters after the lock (module doc).
BALL = Sphere(np.array([0.31 * np.cos(np.radians(-15.0)), 0.31 * np.sin(np.radians(-15.0)), 0.657]), 0.06,
              name="ball")


def collision_scenarios() -> dict[str, Scenario]:
    """The scenarios of :data:`ftik.scenarios.SCENARIOS` that watch collisions (obstacles or the
    arm's self-collision pairs), by name, in the table's order: the three of the module doc."""
    from ..scenarios import SCENARIOS

    return {name: sc for name, sc in SCENARIOS.items() if sc.watches_collisions}
