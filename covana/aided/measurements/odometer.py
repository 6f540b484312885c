"""Wheel speed (odometer): the forward speed of the vehicle at the wheel's reference point.

z = (INS forward speed of the point at the lever arm, nominal mounting) - (measured
wheel speed, (1 + s) u_v,x) = H dx - u_x s + (lever arm, mounting terms) + v (m/s);
:mod:`.vehicle_frame` has the kinematics and the first-order terms.  The scale-factor
error s (1-sigma ``scale_factor``) is a random constant: it is learnt only while the
vehicle moves, and through a GNSS outage it makes the along-track drift grow as
sigma_s times the distance driven.
"""

from __future__ import annotations

import numpy as np

from covana.aided.measurements.base import Measurement
from covana.aided.measurements.vehicle_frame import STILL_MPS, body_velocity, install_rows, velocity_rows
from covana.errors import CovanaValueError


class Odometer(Measurement):
    """Forward speed of the vehicle frame at the wheel (m/s)."""

    TYPE = "odometer"
    AXES = ("x",)
    UNIT = "m/s"
    WHAT = "wheel speed, the vehicle frame's forward speed"
    LEVER_ARM = True
    VEHICLE_FRAME = True

    def H(self, ref, n_states, *, earth):
        return velocity_rows(ref, n_states, self.lever_arm_b, (0,), earth=earth)

    def install_H(self, ref, *, earth):
        out = install_rows(ref, self.lever_arm_b, (0,), earth=earth, lever_arm=self.lever_arm_sigma is not None)
        if self.scale_factor_sigma is not None:
            out["scale_factor"] = -body_velocity(ref, self.lever_arm_b, earth=earth)[:, 0:1, None]
        return out

    def check_path(self, path, times_s):
        """Refuse an odometer on a path that never moves (its scale factor and its speed
        would tell nothing; a ZUPT is the aid at rest)."""
        t = np.linspace(0.0, float(path.duration_s), 2001)
        speed = np.linalg.norm(path.evaluate(t).v_n, axis=1)
        if not np.any(speed > STILL_MPS):
            raise CovanaValueError(f"{self.where}: an odometer needs a path that moves, but {path.name!r} stands "
                                   f"still for all its {float(path.duration_s):g} s; use a zupt at rest")
