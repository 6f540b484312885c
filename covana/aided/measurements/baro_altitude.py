"""Barometric altitude as an aiding measurement.

z = INS height - baro height = dh + v (m).  Its error is the aiding file's
(``sigma``, optionally Gauss-Markov with ``tau``), independent of the sensor
file's ``baro`` terms, which belong to the baro-inertial loop of the vertical
channel; with the loop on, the two are separate instruments.
"""

from __future__ import annotations

from covana.aided.measurements.base import Measurement, nav_rows


class BaroAltitude(Measurement):
    """Barometric height (m), positive up."""

    TYPE = "baro_altitude"
    AXES = ("h",)
    UNIT = "m"
    WHAT = "barometric altitude"
    CORRELATED = True

    def H(self, ref, n_states, *, earth):
        return -nav_rows(ref, n_states, (2,), earth=earth)  # dh = -dD
