"""The velocity of a point of the vehicle in the vehicle frame: what a wheel-speed sensor
and the non-holonomic constraints measure (shared by :mod:`.odometer` and :mod:`.nhc`).

The point at the lever arm l (body frame) moves, relative to the Earth, at
u = C_bn v_n + omega_eb_b x l in body axes (Titterton & Weston 2004, eq. 3.32 for
omega_eb_b); in the vehicle frame, with the IMU mounted at the small angles m,
u_v = (I - [m x]) u.  The INS forms u with its own attitude,
C_bn' = C_bn (I + [phi x]) (phi-angle error, computed minus true), its own
omega_eb_b' = omega_ib_b - C_bn' omega_ie_n, the nominal arm and the nominal mounting
(identity).  To first order the INS's u minus the true u_v is (Shin 2001, sec. 4.3;
Groves 2013, sec. 16.2.1 and 16.2.3)::

    du = C_bn dv - C_bn [v_n x] phi - [l x] C_bn [omega_ie_n x] phi - [omega_eb_b x] dl - [u x] m

and an odometer of scale-factor error s measures (1 + s) u_v,x: its row has - u_x s more.
"""

from __future__ import annotations

import numpy as np

from covana.aided.installation import omega_eb_b
from covana.nav.frames import skew


def body_velocity(ref, l_b, *, earth) -> np.ndarray:
    """u (T, 3): the Earth-relative velocity of the point at ``l_b`` in body axes."""
    v_b = np.einsum("kji,kj->ki", ref.C_nb, ref.v_n)
    return v_b + np.cross(omega_eb_b(ref, earth), l_b)


def velocity_rows(ref, n_states: int, l_b, rows, *, earth) -> np.ndarray:
    """H of du's ``rows`` (0 x forward, 1 y right, 2 z down) on the navigation error state,
    shape (T, len(rows), n_states)."""
    C_bn = np.swapaxes(ref.C_nb, 1, 2)
    H = np.zeros((len(ref.time_s), 3, n_states))
    H[:, :, 3:6] = C_bn
    phi = -C_bn @ skew(ref.v_n)
    if np.any(l_b):
        phi -= skew(np.broadcast_to(l_b, (len(ref.time_s), 3))) @ C_bn @ skew(
            earth.omega_ie_n(ref.lat_rad))
    H[:, :, 0:3] = phi
    return H[:, list(rows)]


def install_rows(ref, l_b, rows, *, earth, lever_arm: bool) -> dict:
    """du's sensitivity to the lever arm's error and to the mounting, rows ``rows``."""
    out = {"mount_misalignment": -skew(body_velocity(ref, l_b, earth=earth))[:, list(rows)]}
    if lever_arm:
        out["lever_arm"] = -skew(omega_eb_b(ref, earth))[:, list(rows)]
    return out


#: Largest reference speed (m/s) counted as standing still (as a ZUPT's).
STILL_MPS = 1e-6
