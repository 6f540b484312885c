"""Non-holonomic constraints: a ground vehicle does not slide sideways or leave the road.

Pseudo-measurements of zero lateral and vertical velocity of the vehicle frame at the
IMU (Sukkarieh 2000; Shin 2001, sec. 4.3; Groves 2013, sec. 16.2.3):
z = (INS velocity in the nominal vehicle frame, y and z) - 0 = H dx - [u x] m + v (m/s),
:mod:`.vehicle_frame` has the first-order terms.  ``sigma`` is how well the
constraint holds (wheel slip, suspension, the road's bumps): 0.1 m/s is typical.
The reference path is taken to obey the constraint; on one that does not (a banked or
climbing flight) the analysis runs and :meth:`Nhc.path_note` says where it fails.
"""

from __future__ import annotations

import numpy as np

from covana.aided.measurements.base import Measurement
from covana.aided.measurements.vehicle_frame import body_velocity, install_rows, velocity_rows
from covana.units import DEG

#: A path obeys the constraints while its body-frame lateral and vertical speed stay
#: below this (m/s) and its roll and climb angle below :data:`GROUND_MAX_DEG`.
GROUND_MAX_SIDE_MPS = 0.05
GROUND_MAX_DEG = 10.0


class Nhc(Measurement):
    """Zero lateral (y) and vertical (z) velocity of the vehicle frame (m/s)."""

    TYPE = "nhc"
    AXES = ("y", "z")
    UNIT = "m/s"
    WHAT = "non-holonomic constraints: zero lateral and vertical velocity"
    VEHICLE_FRAME = True

    def H(self, ref, n_states, *, earth):
        return velocity_rows(ref, n_states, np.zeros(3), (1, 2), earth=earth)

    def install_H(self, ref, *, earth):
        return install_rows(ref, np.zeros(3), (1, 2), earth=earth, lever_arm=False)

    def path_note(self, path, times_s):
        """"nhc: the path is not a ground vehicle's at 120 s (roll 45 deg)" where the
        constraint fails first, or None."""
        t = np.asarray(times_s, dtype=float)
        if not t.size:
            return None
        ref = path.evaluate(t)
        side = np.abs(body_velocity(ref, np.zeros(3), earth=path.earth)[:, 1:])
        speed = np.linalg.norm(ref.v_n, axis=1)
        climb = np.degrees(np.arctan2(-ref.v_n[:, 2], np.maximum(np.linalg.norm(ref.v_n[:, :2], axis=1), 1e-12)))
        climb = np.where(speed > 0.1, climb, 0.0)
        roll = ref.euler_rad[:, 0] / DEG
        bad = (side.max(axis=1) > GROUND_MAX_SIDE_MPS) | (np.abs(roll) > GROUND_MAX_DEG) | (
            np.abs(climb) > GROUND_MAX_DEG)
        if not bad.any():
            return None
        k = int(np.flatnonzero(bad)[0])
        return (f"{self.label}: the path is not a ground vehicle's at {t[k]:g} s (roll {roll[k]:.2f} deg, climb "
                f"{climb[k]:.2f} deg, sideways {side[k].max():.3g} m/s): the constraints are taken as true there")
