"""Zero-velocity update: the vehicle is known to be at rest.

z = INS velocity - 0 = dv_n + v (m/s), valid only while the vehicle is at rest
(Titterton & Weston 2004, sec. 13.2).
"""

from __future__ import annotations

import numpy as np

from covana.aided.measurements.base import Measurement, nav_rows
from covana.errors import CovanaValueError

#: Largest reference speed (m/s) accepted as "at rest" for a ZUPT.
ZUPT_MAX_SPEED_MPS = 1e-6


class Zupt(Measurement):
    """Zero velocity, north/east/down (m/s)."""

    TYPE = "zupt"
    AXES = ("n", "e", "d")
    UNIT = "m/s"
    WHAT = "zero velocity while at rest, north/east/down"

    def H(self, ref, n_states, *, earth):
        return nav_rows(ref, n_states, (3, 4, 5), earth=earth)

    def check_path(self, path, times_s):
        if not len(times_s):
            return
        ref = path.evaluate(np.asarray(times_s, dtype=float))
        speed = np.linalg.norm(ref.v_n, axis=1)
        bad = np.flatnonzero(speed > ZUPT_MAX_SPEED_MPS)
        if bad.size:
            k = bad[0]
            raise CovanaValueError(
                f"{self.where}: a zupt needs the vehicle at rest, but it moves at {speed[k]:.3g} m/s at "
                f"t = {times_s[k]:g} s; limit it to the stationary stretch with during = [[a, b]]")
