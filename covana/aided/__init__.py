"""Aided navigation layer: measurements, the aiding file, and the Kalman filter's
true-versus-design covariance with exact per-source budgets.

Imports only the layers below it (:mod:`covana.lincov`, :mod:`covana.sensors`,
:mod:`covana.nav` and the base modules).

Modules, by concern:

* :mod:`covana.aided.measurements`: one object per aiding type (a name, a dimension,
  an H on the navigation error state, an R, a schedule), one file each;
* :mod:`covana.aided.aiding`: aiding files (TOML): measurements and the filter's
  specification (:func:`load_aiding`);
* :mod:`covana.aided.design`: the filter's design model (its states, its assumed
  sensor, its discrete Phi and Qd along the trajectory);
* :mod:`covana.aided.riccati`: the filter's gain and Joseph-form update;
* :mod:`covana.aided.closed_loop`: the closed-loop propagation of every error source
  and the filter together (:func:`analyse_aided`), giving the true covariance of the
  estimation error per source beside the design covariance.

The filter is these three modules (design, riccati, closed_loop); a new aiding type
is one file in :mod:`covana.aided.measurements`.
"""
