"""A heading measurement (magnetometer, dual-antenna GNSS).

z = INS heading - measured heading = d(yaw) + v (rad), with
d(euler) = -E(euler) C_bn phi (eq. 3's E; :func:`covana.sensors.sources.euler_error_matrix`),
undefined at pitch +-90 deg.
"""

from __future__ import annotations

import numpy as np

from covana.aided.measurements.base import Measurement, nav_rows
from covana.errors import CovanaValueError


class Heading(Measurement):
    """Heading (yaw), rad inside; sigma in deg in files."""

    TYPE = "heading"
    AXES = ("heading",)
    UNIT = "deg"
    WHAT = "heading (magnetometer, dual antenna)"

    def H(self, ref, n_states, *, earth):
        return nav_rows(ref, n_states, (11,), earth=earth)

    def check_path(self, path, times_s):
        from covana.nav.frames import euler_defined

        if not len(times_s):
            return
        ref = path.evaluate(np.asarray(times_s, dtype=float))
        bad = np.flatnonzero(~euler_defined(ref.euler_rad[:, 1]))
        if bad.size:
            raise CovanaValueError(f"{self.where}: heading is undefined at pitch +-90 deg, which the path reaches "
                                   f"at t = {times_s[bad[0]]:g} s; limit it with during = [[a, b]]")
