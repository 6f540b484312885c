"""Sensor files (TOML) and their tables: reading, ``base`` resolution, building a model.

a bare number takes the term's datasheet unit of :data:`~covana.sensors.terms.TERM_UNITS`.  In
covana "g" is standard gravity, so "50 ug" is 50 micro-g.  Absent terms are
zero, absent noise terms are ``None``::

    name = "my-imu"
    base = "dtg-t100"          # optional: start from a catalogue entry (or a file)
    [gyro]
    bias = "0.01 deg/h"        # scalar -> all three axes, or a 3-vector
    scale_factor = "300 ppm"   # scalar or 3-vector -> diagonal, or a full 3x3
    random_drift = { sigma = "0.02 deg/h", model = "gauss-markov", tau = "1 h" }

Shapes: vector terms take a scalar (all three axes) or a 3-vector; matrix
terms take a scalar or a 3-vector (the diagonal) or a 3x3 matrix.  The
misalignment matrices take a 3x3 matrix only (or 0): a diagonal misalignment
would be a scale-factor error.

Noise terms (``gyro.random_drift``, ``accel.random_bias``, ``baro.noise``) are a
table ``{ sigma, model, tau }`` or, as a shorthand, just the sigma.  The model
is one of :data:`~covana.sensors.terms.NOISE_MODELS`; the unit of sigma depends on it
(:data:`~covana.sensors.terms.NOISE_UNITS`): white noise is a density (gyro deg/sqrt(h) = ARW, accel
ug/sqrt(Hz) = VRW, baro m/sqrt(Hz)), a random walk is the growth per
sqrt(time) (deg/h/sqrt(h), ug/sqrt(h), m/sqrt(h)), a random constant and a
Gauss-Markov process are a 1-sigma value (deg/h, ug, m).  ``tau`` is the
Gauss-Markov correlation time and is required when the model is given as
"gauss-markov".  When the model is omitted (the shorthand, or a table without
``model``) the documented default applies: first-order Gauss-Markov with
tau = 1 h (:data:`~covana.sensors.terms.DEFAULT_NOISE_MODEL`,
:data:`~covana.sensors.terms.DEFAULT_TAU_S`), the reading
of Table 1's random drift and random bias used by the catalogue.

The datasheet stochastic terms, any number per sensor type, each its own error
source (``gyro.arw``, ``gyro.rrw``, ``gyro.bias_instability``,
``gyro.gauss_markov = [{ sigma, tau }, ...]``; ``accel.vrw``, ``accel.acc_rw``,
``accel.bias_instability``, ``accel.gauss_markov``), with their accepted units,
are listed in the :mod:`covana.sensors` package docstring; they add to
``random_drift`` / ``random_bias``, which keep their meaning::

    [gyro]
    arw = "0.15 deg/sqrt(h)"
    bias_instability = { value = "1 deg/h", band = ["1 s", "1e4 s"] }
    rrw = "0.5 deg/h/sqrt(h)"
    [accel]
    vrw = "60 ug/sqrt(Hz)"
    gauss_markov = [{ sigma = "30 ug", tau = "300 s" }]

With ``base``, each term given in the file replaces the base's term as a
whole (a noise table replaces the whole noise term; ``"none"`` removes it).


Every value is checked against its term's valid range
(:mod:`covana.sensors.terms`); a message names the file, the key
(``gyro.bias``), the value found with its unit and the valid range.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from covana.io import read_toml, toml_text
from covana.errors import CovanaError, CovanaTypeError, CovanaValueError, choice_error
from covana.sensors.model import (
    AccelModel, BaroModel, FlickerModel, GyroModel, InitialErrors, NoiseModel, SensorModel,
)
from covana.sensors.terms import (
    _ATTITUDE, _NOISE_KEYS, _TERMS, DEFAULT_NOISE_MODEL, DEFAULT_TAU_S, FLICKER_BAND_S, NOISE_MODELS, NOISE_UNITS,
    STOCHASTIC_UNITS, TERM_UNITS, _parse_mat, _parse_scalar, _parse_tau, _parse_vec, _show, check_range,
)

_TOP_KEYS = ("name", "description", "base", "gyro", "accel", "initial", "baro")


def _check_keys(d: dict, valid, where: str) -> None:
    for k in d:
        if k not in valid:
            raise CovanaValueError(f"{where}{k}: unknown key; valid keys{' in ' + where[:-1] if where else ''}: "
                                   f"{', '.join(valid)}")


def _build(d: dict, source: str, default_name: str, default_description: str) -> SensorModel:
    sections = {}
    for section, keys in _TERMS.items():
        raw = d.get(section, {})
        if not isinstance(raw, dict):
            raise CovanaTypeError(f"{section}: expected a table ([{section}]), found {type(raw).__name__} {_show(raw)}")
        _check_keys(raw, list(keys), f"{section}.")
        sections[section] = {k: _parse_term(section, k, v, f"{section}.{k}") for k, v in raw.items()}
    g, a, i, b = (sections[s] for s in ("gyro", "accel", "initial", "baro"))
    att = np.array([i.get(k, 0.0) for k in _ATTITUDE])
    initial = InitialErrors(attitude=att, **{k: i[k] for k in ("velocity", "position") if k in i})
    name = d.get("name", default_name)
    description = d.get("description", default_description)
    for key, v in (("name", name), ("description", description)):
        if not isinstance(v, str):
            raise CovanaTypeError(f"{key}: expected a string, found {type(v).__name__} {_show(v)}")
    return SensorModel(name=name, description=description, gyro=GyroModel(**g), accel=AccelModel(**a),
                       initial=initial, baro=BaroModel(**b))


def _with_source(exc: CovanaError, source: str) -> CovanaError:
    msg = str(exc)
    if source and source != "<dict>" and not msg.startswith(source):
        msg = f"{source}: {msg}"
    return type(exc)(msg)


def _resolve(d: dict, source: str, folder: Path | None, stack: tuple) -> tuple[dict, str | None]:
    """Merge ``d`` over its ``base`` (recursively); return the merged dict and the base's name."""
    if not isinstance(d, dict):
        raise CovanaTypeError(f"expected a table of sensor terms, found {type(d).__name__}")
    _check_keys(d, _TOP_KEYS, "")
    if "base" not in d:
        return d, None
    ref = d["base"]
    if not isinstance(ref, str):
        raise CovanaTypeError(f"base: expected a catalogue name or a file path, found {_show(ref)}")
    base_raw, base_source, base_folder = _read_ref(ref, folder, "base")
    key = _source_key(base_source, is_file=base_folder is not None)
    if key in stack:
        raise CovanaValueError(f"base: {ref!r} is its own base (a cycle through {base_source})")
    try:
        merged_base, _ = _resolve(base_raw, base_source, base_folder, stack + (key,))
        _build(merged_base, base_source, "base", "")  # validate the base on its own
    except CovanaError as exc:
        raise _with_source(exc, base_source) from None
    merged = {k: (dict(v) if isinstance(v, dict) else v) for k, v in merged_base.items()
              if k not in ("name", "description")}
    for k, v in d.items():
        if k == "base":
            continue
        if k in _TERMS and isinstance(v, dict) and isinstance(merged.get(k), dict):
            merged[k] = {**merged[k], **v}
        else:
            merged[k] = v
    base_name = merged_base.get("name", ref)
    return merged, base_name


def _source_key(source: str, *, is_file: bool) -> str:
    return os.path.realpath(source) if is_file else source


def _changed(d: dict) -> str:
    keys = [f"{s}.{k}" for s in _TERMS if isinstance(d.get(s), dict) for k in d[s]]
    return ", ".join(keys) if keys else "no changes"


def sensor_from_dict(d: dict, *, source: str = "<dict>") -> SensorModel:
    """Build a :class:`SensorModel` from a sensor-file table (the TOML as a dict).

    Parameters
    ----------
    d : dict
        Keys as in a sensor file: ``name``, ``description``, ``base``, and the
        tables ``gyro``, ``accel``, ``initial``, ``baro`` (see the module
        docstring).  :meth:`SensorModel.to_dict` output is accepted.
    source : str
        Where ``d`` came from, prefixed to error messages.  A relative
        ``base`` path is taken relative to the folder of ``source`` when that
        is a file.

    Raises
    ------
    CovanaValueError, CovanaTypeError
        One line naming the key (``gyro.bias``), what was expected and what
        was found.
    """
    src_path = Path(source) if source and not source.startswith("<") and not source.startswith("catalogue:") else None
    folder = src_path.parent if src_path is not None else None
    try:
        merged, base_name = _resolve(d, source, folder, (_source_key(source, is_file=src_path is not None),))
        if base_name is None:
            default_name = src_path.stem if src_path is not None else "custom"
            default_description = ""
        else:
            default_name = src_path.stem if src_path is not None else f"{base_name}-modified"
            default_description = f"{base_name} with {_changed(d)} changed"
        return _build(merged, source, default_name, default_description)
    except CovanaError as exc:
        raise _with_source(exc, source) from None


# --------------------------------------------------------------------------
# files and catalogue names
# --------------------------------------------------------------------------

def _read_file(path: Path, key: str = "sensor") -> dict:
    return read_toml(path, what="sensor file", key=key)


def _looks_like_path(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or "\\" in ref


def _read_ref(ref: str, folder: Path | None, key: str = "sensor"):
    """A catalogue name or file path -> (raw dict, source, folder for its own relative bases)."""
    from covana.sensors.catalogue import CATALOGUE, _catalogue_file  # the catalogue's entries are files

    if ref in CATALOGUE and not _looks_like_path(ref):
        source = f"catalogue:{ref}"
        return toml_text(_catalogue_file(ref).read_text(encoding="utf-8"), source), source, None
    path = Path(ref).expanduser()
    if folder is not None and not path.is_absolute():
        path = folder / path
    if _looks_like_path(ref) or path.exists():
        return _read_file(path, key), str(path), path.parent
    valid = ", ".join(sorted(CATALOGUE))
    raise CovanaValueError(f"{key}: unknown catalogue name {ref!r}; valid names: {valid}; "
                           f"or give the path of a .toml sensor file")


def load_sensor(name_or_path) -> SensorModel:
    """A catalogue entry (by name) or a sensor TOML file (by path).

    Parameters
    ----------
    name_or_path : str or os.PathLike or SensorModel
        A key of :data:`CATALOGUE` ("dtg-t100"), or the path of a TOML file.
        A :class:`SensorModel` is returned as it is.

    Raises
    ------
    CovanaValueError
        Unknown name (the valid ones are listed), missing file, invalid TOML
        (the file is named) or an invalid term.
    """
    if isinstance(name_or_path, SensorModel):
        return name_or_path
    if isinstance(name_or_path, Path) or hasattr(name_or_path, "__fspath__"):
        path = Path(name_or_path)
        return sensor_from_dict(_read_file(path), source=str(path))
    if not isinstance(name_or_path, str):
        raise CovanaTypeError(f"sensor: expected a catalogue name or a file path, found {_show(name_or_path)}")
    raw, source, _ = _read_ref(name_or_path, None)
    return sensor_from_dict(raw, source=source)


# --------------------------------------------------------------------------
# one term from a sensor-file value
# --------------------------------------------------------------------------

def _parse_noise(value, path: str, size: int):
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        return None
    if isinstance(value, dict):
        table = value
    elif isinstance(value, (str, int, float, list, tuple, np.ndarray)) and not isinstance(value, bool):
        table = {"sigma": value}  # shorthand: just the sigma
    else:
        raise CovanaTypeError(f"{path}: expected a table {{ sigma, model, tau }} or a sigma, "
                              f"found {type(value).__name__} {_show(value)}")
    unknown = [k for k in table if k not in _NOISE_KEYS]
    if unknown:
        raise CovanaValueError(f"{path}: unknown key {unknown[0]!r}; valid keys: {', '.join(_NOISE_KEYS)}")
    if "sigma" not in table:
        raise CovanaValueError(f"{path}: missing key 'sigma' (e.g. sigma = '1 {TERM_UNITS[path]}'); "
                               f"found keys {', '.join(table) or 'none'}")
    if "model" in table:
        model = table["model"]
        if not isinstance(model, str):
            raise CovanaTypeError(f"{path}.model: expected a string, one of {', '.join(NOISE_MODELS)}; "
                                  f"found {_show(model)}")
        model_n = model.strip().lower().replace("_", "-")
        if model_n not in NOISE_MODELS:
            raise choice_error(f"{path}.model", model, NOISE_MODELS)
        model = model_n
        tau_raw = table.get("tau")
    else:
        model = DEFAULT_NOISE_MODEL
        tau_raw = table.get("tau", DEFAULT_TAU_S)
    if model == "gauss-markov":
        if tau_raw is None:
            raise CovanaValueError(f"{path}.tau: model 'gauss-markov' needs a correlation time "
                                   f"(e.g. tau = '1 h'), found none")
        tau = _parse_tau(tau_raw, f"{path}.tau")
    else:
        if "tau" in table:
            raise CovanaValueError(f"{path}.tau: only model 'gauss-markov' has a correlation time; "
                                   f"model is {model!r}, found tau = {_show(table['tau'])}")
        tau = None
    unit = NOISE_UNITS[path][model]
    sigma = _parse_vec(table["sigma"], unit, f"{path}.sigma (model {model!r})", size=size)
    check_range(sigma, path, model=model, raw=table["sigma"])
    return NoiseModel(sigma, model, tau)


def _parse_term(section: str, key: str, value, name: str):
    """One term of a sensor file to its SI value."""
    path = f"{section}.{key}"
    kind = _TERMS[section][key]
    if kind == "noise":
        return _parse_noise(value, path, 1 if section == "baro" else 3)
    if kind in ("white", "random-walk", "flicker", "gm-list"):
        return _parse_stochastic(value, path, kind)
    unit = TERM_UNITS[path]
    if kind == "scalar":
        x = _parse_scalar(value, unit, name)
    elif kind == "vec3":
        x = _parse_vec(value, unit, name)
    else:
        x = _parse_mat(value, unit, name, allow_diag=(kind == "mat3"))
    check_range(x, path, name=name, raw=value)
    return x



def _none(value) -> bool:
    return value is None or (isinstance(value, str) and value.strip().lower() == "none")


def _parse_sigma(value, path: str, name: str) -> np.ndarray:
    unit = STOCHASTIC_UNITS[path]
    x = _parse_vec(value, unit, name)
    check_range(x, path, name=name, raw=value)
    return x


def _parse_stochastic(value, path: str, kind: str):
    """A datasheet stochastic term (``gyro.arw``, ``accel.gauss_markov``, ...) to its model."""
    unit = STOCHASTIC_UNITS[path]
    if kind in ("white", "random-walk"):
        if _none(value):
            return None
        if isinstance(value, (dict, bool)):
            raise CovanaTypeError(f"{path}: expected a value in {unit} (a scalar or a 3-vector), "
                                  f"found {type(value).__name__} {_show(value)}")
        return NoiseModel(_parse_sigma(value, path, path), kind)
    if kind == "flicker":
        if _none(value):
            return None
        if isinstance(value, dict):
            unknown = [k for k in value if k not in ("value", "band")]
            if unknown:
                raise CovanaValueError(f"{path}: unknown key {unknown[0]!r}; valid keys: value, band")
            if "value" not in value:
                raise CovanaValueError(f"{path}: missing key 'value' (e.g. value = '1 {unit}')")
            raw, band_raw = value["value"], value.get("band", None)
        else:
            raw, band_raw = value, None
        B = _parse_sigma(raw, path, f"{path}.value" if isinstance(value, dict) else path)
        if band_raw is None:
            band = FLICKER_BAND_S
        else:
            if not isinstance(band_raw, (list, tuple)) or len(band_raw) != 2:
                raise CovanaValueError(f"{path}.band: expected two times [low, high] (e.g. ['1 s', '1e4 s']), "
                                       f"found {_show(band_raw)}")
            band = tuple(_parse_tau(t, f"{path}.band[{i}]") for i, t in enumerate(band_raw))
        try:
            term = FlickerModel(B, band)
            term.gauss_markov()  # refuse a band the approximation cannot hold now, named
        except CovanaValueError as exc:
            msg = str(exc)
            raise CovanaValueError(path + msg[len("bias_instability"):] if msg.startswith("bias_instability")
                                   else f"{path}: {msg}") from None
        return term
    # gm-list
    if _none(value):
        return ()
    single = isinstance(value, dict)  # one term: a table instead of a list of one (docs/sensor-format.md)
    if single:
        value = [value]
    if not isinstance(value, (list, tuple)):
        raise CovanaTypeError(f"{path}: expected a list of tables [{{ sigma, tau }}, ...] (or one table "
                              f"{{ sigma, tau }}), found {type(value).__name__} {_show(value)}")
    out = []
    for i, t in enumerate(value):
        name = path if single else f"{path}[{i}]"
        if not isinstance(t, dict):
            raise CovanaTypeError(f"{name}: expected a table {{ sigma, tau }}, found {type(t).__name__} {_show(t)}")
        unknown = [k for k in t if k not in ("sigma", "tau")]
        if unknown:
            raise CovanaValueError(f"{name}: unknown key {unknown[0]!r}; valid keys: sigma, tau")
        for k in ("sigma", "tau"):
            if k not in t:
                raise CovanaValueError(f"{name}: missing key {k!r} (e.g. sigma = '1 {unit}', tau = '100 s')")
        out.append(NoiseModel(_parse_sigma(t["sigma"], path, f"{name}.sigma"), "gauss-markov",
                              _parse_tau(t["tau"], f"{name}.tau")))
    return tuple(out)
