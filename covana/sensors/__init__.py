"""Sensor layer: the catalogue and sensor files, and every error term of eqs. 22-23 as a source.

Imports only the layers below it (:mod:`covana.nav` and the base modules).

Modules, by concern:

* :mod:`covana.sensors.terms`: term names, datasheet units, valid ranges, parsing one value;
* :mod:`covana.sensors.model`: :class:`SensorModel` and its parts, SI inside;
* :mod:`covana.sensors.files`: sensor TOML files and tables (:func:`load_sensor`, :func:`sensor_from_dict`);
* :mod:`covana.sensors.catalogue`: the built-in sensors (:data:`CATALOGUE`);
* :mod:`covana.sensors.sources`: every error term as a source of the error model.

The public names of all of them are importable from here::

    from covana.sensors import load_sensor

Stochastic terms of a sensor file
---------------------------------
Each sensor type takes any number of stochastic terms, each its own error
source with its own budget row.  Every value is a scalar (all three axes) or a
3-vector; a bare number takes the first unit below, a string may use any unit
of the same dimension (a unit of another dimension is refused naming the key and
the expected unit, e.g. ``gyro.arw: expected a quantity in deg/sqrt(h) ... found
'0.1 deg/h'``).  Values are >= 0.

========================  ==========================================  ===============================
key                       what                                        units (first: the default)
========================  ==========================================  ===============================
``gyro.arw``              angle random walk: white rate noise         deg/sqrt(h), deg/s/sqrt(Hz),
                          (error source ``gyro.arw``)                 deg/h/sqrt(Hz), rad/sqrt(s); any
                                                                      angle / time^0.5 (NOT deg/h)
``gyro.rrw``              rate random walk (``gyro.rrw``)             deg/h/sqrt(h), rad/s/sqrt(s); any
                                                                      angle / time^1.5
``gyro.bias_instability`` flicker (1/f) noise, B: a value or a table  deg/h, rad/s; band in s
                          ``{ value = "0.5 deg/h", band = ["1 s",
                          "1e4 s"] }``
``gyro.gauss_markov``     list of first-order Gauss-Markov terms      sigma deg/h (angle / time);
                          ``[{ sigma = "...", tau = "..." }, ...]``   tau s, h, ...
                          (sources ``gyro.gauss_markov[i]``)
``gyro.bias``             turn-on bias (a random constant)            deg/h
``gyro.random_drift``     Table 1's random drift, one term of any     by model: deg/h, deg/sqrt(h),
                          model ``{ sigma, model, tau }``             deg/h/sqrt(h)
``accel.vrw``             velocity random walk: white specific-force  ug/sqrt(Hz), m/s/sqrt(h),
                          noise (``accel.vrw``)                       m/s^2/sqrt(Hz); any
                                                                      length / time^1.5
``accel.acc_rw``          acceleration random walk (``accel.acc_rw``) ug/sqrt(h), m/s^2/sqrt(s); any
                                                                      length / time^2.5
``accel.bias_instability`` flicker noise, B (as for the gyro)         ug, m/s^2
``accel.gauss_markov``    list of Gauss-Markov terms                  sigma ug (length / time^2); tau
``accel.bias``            turn-on bias (a random constant)            ug
``accel.random_bias``     Table 1's random bias, any model            by model: ug, ug/sqrt(Hz),
                                                                      ug/sqrt(h)
========================  ==========================================  ===============================

In covana "g" is standard gravity (9.80665 m/s^2), so "50 ug" is 50 micro-g and
"60 ug/sqrt(Hz)" a VRW of 5.9e-4 m/s^2/sqrt(Hz) = 0.035 m/s/sqrt(h).  ARW is a
density: 1 deg/sqrt(h) = 60 deg/h/sqrt(Hz) = 1/60 deg/s/sqrt(Hz).

The bias instability B is the datasheet number, the flicker floor of the Allan
deviation being sqrt(2 ln 2 / pi) B = 0.664 B.  Flicker noise has no finite
state model; covana replaces it by the small sum of first-order Gauss-Markov
processes of :func:`covana.sensors.allan.flicker_terms`, whose Allan deviation
stays within 3 % of 0.664 B over ``band`` (2.0 % over the default band, 1 s to
1e4 s: below ~1 s a datasheet's white noise dominates, beyond a few hours its
rate random walk).
Those Gauss-Markov processes are separate noise sources sharing the name
``<type>.bias_instability``; a budget shows them as one row.  Widen the band
for missions longer than 1e4 s without an RRW term.
"""

from covana.sensors.catalogue import (
    CATALOGUE, DEFAULT_NOISE_MODEL, DEFAULT_TAU_S, NOISE_LIMITS, NOISE_MODELS, NOISE_TERMS, NOISE_UNITS, TAU_RANGE_S,
    TERM_LIMITS, TERM_UNITS, AccelModel, BaroModel, GyroModel, InitialErrors, NoiseModel, SensorModel, check_range,
    load_sensor, sensor_from_dict, term_range,
)
from covana.sensors.model import FlickerModel
from covana.sensors.sources import DISPLAY_UNITS, NoiseSource, Parameter, SourceSet, euler_error_matrix
from covana.sensors.terms import FLICKER_BAND_S, STOCHASTIC_UNITS

__all__ = [
    "CATALOGUE", "DEFAULT_NOISE_MODEL", "DEFAULT_TAU_S", "DISPLAY_UNITS", "FLICKER_BAND_S", "STOCHASTIC_UNITS",
    "FlickerModel", "NOISE_LIMITS", "NOISE_MODELS",
    "NOISE_TERMS", "NOISE_UNITS", "TAU_RANGE_S", "TERM_LIMITS", "TERM_UNITS",
    "AccelModel", "BaroModel", "GyroModel", "InitialErrors", "NoiseModel", "NoiseSource", "Parameter",
    "SensorModel", "SourceSet",
    "check_range", "euler_error_matrix", "load_sensor", "sensor_from_dict", "term_range",
]
