"""GNSS position and velocity, and a one-off position fix.

z = (INS position - GNSS position) in metres north, east, down:
dN = (R_N + h) dlat, dE = (R_E + h) cos(lat) dlon, dD = -dh
(Titterton & Weston 2004, sec. 14.3; the lever arm is taken as zero).
"""

from __future__ import annotations

from covana.aided.measurements.base import Measurement, nav_rows


class GnssPosition(Measurement):
    """GNSS position in the navigation frame (north, east, down; m)."""

    TYPE = "gnss_position"
    AXES = ("n", "e", "d")
    UNIT = "m"
    WHAT = "GNSS position, north/east/down"
    CORRELATED = True

    def H(self, ref, n_states, *, earth):
        return nav_rows(ref, n_states, (0, 1, 2), earth=earth)


class GnssVelocity(Measurement):
    """GNSS velocity in the navigation frame (north, east, down; m/s)."""

    TYPE = "gnss_velocity"
    AXES = ("n", "e", "d")
    UNIT = "m/s"
    WHAT = "GNSS velocity, north/east/down"
    CORRELATED = True

    def H(self, ref, n_states, *, earth):
        return nav_rows(ref, n_states, (3, 4, 5), earth=earth)


class PositionFix(Measurement):
    """A position fix (a surveyed point, a landmark) at listed times (north, east, down; m)."""

    TYPE = "position_fix"
    AXES = ("n", "e", "d")
    UNIT = "m"
    WHAT = "position fix at listed times, north/east/down"

    def H(self, ref, n_states, *, earth):
        return nav_rows(ref, n_states, (0, 1, 2), earth=earth)
