"""One realisation of the free-inertial navigator: the true and the computed trajectory
side by side (``covana simulate``; the paper's Fig. 7), from the campaign's machinery
(:func:`covana.montecarlo.campaign.run_chunk` with its history).  The aided one is
:func:`covana.montecarlo.aided_simulate.simulate_aided`.
"""

from __future__ import annotations

import numpy as np

from covana.errors import CovanaValueError
from covana.lincov.propagate import QUANTITIES
from covana.montecarlo import campaign as _cp
from covana.montecarlo.campaign import Campaign


def trajectory_columns(df, prefix: str, traj, *, run: int | None = None) -> None:
    """Add ``<prefix>_lat_deg``, ``_lon_deg``, ``_h_m``, ``_vn_mps``, ``_ve_mps``, ``_vd_mps``,
    ``_roll_deg``, ``_pitch_deg``, ``_yaw_deg`` of a trajectory (``lat_rad`` (T,) ...,
    ``v_n`` and ``euler_rad`` (T, 3); with ``run``, the batch's run of arrays (T, N, ...))
    to the DataFrame ``df``."""
    pick = (lambda a: a) if run is None else (lambda a: a[:, run])
    df[f"{prefix}_lat_deg"] = np.degrees(pick(traj.lat_rad))
    df[f"{prefix}_lon_deg"] = np.degrees(pick(traj.lon_rad))
    df[f"{prefix}_h_m"] = pick(traj.h_m)
    v = pick(traj.v_n)
    for i, c in enumerate(("vn_mps", "ve_mps", "vd_mps")):
        df[f"{prefix}_{c}"] = v[:, i]
    e = np.degrees(pick(traj.euler_rad))
    for i, c in enumerate(("roll_deg", "pitch_deg", "yaw_deg")):
        df[f"{prefix}_{c}"] = e[:, i]


def simulate(scenario: str, sensor, *, seed: int, rate_hz: float = 100.0, every_s: float = 1.0,
             baro_tau_s: float | None = 100.0, duration_s: float | None = None,
             max_memory_gb: float | None = None):
    """One realisation: the true and the computed trajectory side by side (the paper's Fig. 7).

    Parameters
    ----------
    scenario, sensor
        As :class:`~covana.montecarlo.campaign.Campaign`.
    seed : int
        Non-negative; the run draws from ``SeedSequence(seed).spawn(1)[0]``.
    rate_hz : float
    every_s : float
        Output interval (a multiple of the IMU interval, at most the duration).
    baro_tau_s : float or None
    duration_s : float, optional
        End of the simulation (truncates or extends the scenario); the path is
        integrated to the last output time only.
    max_memory_gb : float, optional
        As :func:`~covana.montecarlo.campaign.run_campaign`.

    Returns
    -------
    pandas.DataFrame
        ``time_s``; ``true_*`` and ``nav_*`` for lat_deg, lon_deg, h_m, vn_mps,
        ve_mps, vd_mps, roll_deg, pitch_deg, yaw_deg; and the errors in the
        quantities of ``covana response``.
    """
    import pandas as pd

    from covana.nav.trajectory import load_path

    _cp._check_int("seed", seed, 0, "a non-negative integer")
    path = load_path(scenario)
    if duration_s is not None:
        path = path.with_duration(duration_s)
    duration = path.duration_s
    if not (np.isfinite(every_s) and 0 < every_s <= duration):
        raise CovanaValueError(f"every_s: expected an interval within (0, {duration:g}] s (the duration), "
                               f"found {every_s!r}")
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise CovanaValueError(f"rate_hz: expected a positive rate, found {rate_hz!r}")
    k = max(1, int(round(every_s * rate_hz)))
    probe = Campaign(scenario, sensor, (0.0, duration), rate_hz=rate_hz, baro_tau_s=baro_tau_s,
                     duration_s=duration_s)
    _cp._plan(probe, 1, 1, True, max_memory_gb=max_memory_gb)  # the samples, before the output times exist
    times = tuple(np.arange(0.0, duration + 1e-9, k / rate_hz))
    campaign = Campaign(scenario, sensor, times, rate_hz=rate_hz, baro_tau_s=baro_tau_s, duration_s=duration_s)
    _cp._plan(campaign, 1, 1, True, max_memory_gb=max_memory_gb)  # and with its outputs
    hist = {}
    errs = _cp.run_chunk(campaign, np.random.SeedSequence(seed).spawn(1)[0], 1, history=hist)
    nav, ref = hist["nav"], hist["ref"]
    df = pd.DataFrame({"time_s": np.asarray(times)})
    trajectory_columns(df, "true", ref)
    trajectory_columns(df, "nav", nav, run=0)
    for q in QUANTITIES:
        df[q] = errs[q][:, 0]
    return df


__all__ = ["simulate", "trajectory_columns"]
