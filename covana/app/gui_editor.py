"""The GUI's sensor editor: every error term of a sensor in edit boxes, per axis, in its
datasheet unit (the paper's Fig. 11), and the edited sensor as a sensor file.

:func:`editable_terms` lists the boxes of a sensor (pure, testable), :func:`edited_model`
applies the boxes' values through `covana.sensors.model.SensorModel.with_term` (so every
value is checked as a sensor file's would be: the key, the unit, the valid range), and
:func:`editor` draws them on the page, each widget keyed by the sensor it edits
(:func:`widget_key`).  The edited sensor is kept in a file named by its
content (:func:`edited_file`) that the page analyses like any sensor file, and offered
for download as the TOML text of `covana.studies.allocate.sensor_toml` (which ``--imu``
loads back to the same model).

A matrix term (scale factor, g-sensitivities) shows its diagonal, one box an axis, and
keeps its off-diagonal entries; a misalignment shows its six off-diagonal entries.  Each
noise term shows its sigma per axis in the unit of its model, and its correlation time for
a Gauss-Markov model.  The datasheet stochastic terms (ARW, RRW, bias instability, VRW,
acceleration random walk) show their value per axis (0: the term absent); a bias
instability keeps its band, and Gauss-Markov lists are kept as they are.
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from covana.sensors.terms import NOISE_UNITS, STOCHASTIC_UNITS, TERM_KINDS, TERM_UNITS
from covana.units import si_factor

AXES = ("x", "y", "z")
OFF_DIAGONAL = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
#: The sections the editor shows, with their headings.
GROUPS = (("gyro", "gyro"), ("accel", "accelerometer"), ("initial", "initial errors"))
#: The prefix of every editor widget's key.
PREFIX = "edit-"


@dataclass(frozen=True)
class Box:
    """One edit box: its widget key, its label and the value it starts with (datasheet unit)."""

    key: str
    label: str
    value: float


@dataclass(frozen=True)
class Term:
    """The boxes of one term: ``path`` (gyro.bias), ``part`` (None, "sigma" or "tau" of a
    noise term), its unit and boxes."""

    path: str
    part: str | None
    unit: str
    boxes: tuple
    note: str = ""


def box_key(path: str, part: str | None, comp: str) -> str:
    """The widget key of one box: ``edit-gyro-bias-x``, ``edit-gyro-random_drift-tau``."""
    return PREFIX + "-".join([*path.split("."), *([part] if part else []), comp])


def _vector_boxes(path, part, values, unit, labels=AXES):
    k = si_factor(unit)
    return tuple(Box(box_key(path, part, c), f"{c} ({unit})", _shown(float(v) / k)) for c, v in zip(labels, values))


def _shown(x: float) -> float:
    """A box's start value: the datasheet number to 12 significant digits (500 ppm is
    499.99999999999994 after SI and back, which the box would show in full)."""
    return float(f"{x:.12g}") + 0.0


def editable_terms(model) -> list:
    """The edit boxes of every term of ``model`` that the editor offers, by section."""
    out = []
    for section, _ in GROUPS:
        obj = getattr(model, section)
        for key, kind in TERM_KINDS[section].items():
            path = f"{section}.{key}"
            if section == "initial":
                unit = TERM_UNITS[path]
                if kind == "scalar":
                    v = model._get(section, key)
                    out.append(Term(path, None, unit, (Box(box_key(path, None, "value"), f"({unit})",
                                                           _shown(v / si_factor(unit))),)))
                else:
                    out.append(Term(path, None, unit, _vector_boxes(path, None, getattr(obj, key), unit)))
                continue
            value = getattr(obj, key)
            if kind == "vec3":
                out.append(Term(path, None, TERM_UNITS[path], _vector_boxes(path, None, value, TERM_UNITS[path])))
            elif kind == "mat3":
                off = np.count_nonzero(value - np.diag(np.diag(value)))
                out.append(Term(path, None, TERM_UNITS[path],
                                _vector_boxes(path, None, np.diag(value), TERM_UNITS[path]),
                                "off-diagonal entries kept" if off else ""))
            elif kind == "misalign":
                out.append(Term(path, None, TERM_UNITS[path],
                                _vector_boxes(path, None, [value[i, j] for i, j in OFF_DIAGONAL], TERM_UNITS[path],
                                              labels=[AXES[i] + AXES[j] for i, j in OFF_DIAGONAL])))
            elif kind == "noise":
                if value is None:
                    continue  # absent: its model and tau would have to be chosen too
                unit = NOISE_UNITS[path][value.model]
                out.append(Term(path, "sigma", unit, _vector_boxes(path, "sigma", value.sigma, unit),
                                f"model {value.model}"))
                if value.model == "gauss-markov":
                    out.append(Term(path, "tau", "s", (Box(box_key(path, "tau", "value"), "tau (s)",
                                                           float(value.tau_s)),)))
            elif kind in ("white", "random-walk", "flicker"):
                unit = STOCHASTIC_UNITS[path]
                v = np.zeros(3) if value is None else (value.value if kind == "flicker" else value.sigma)
                note = "0: absent" if value is None else \
                    (f"band {value.band_s[0]:g}-{value.band_s[1]:g} s kept" if kind == "flicker" else "")
                out.append(Term(path, None, unit, _vector_boxes(path, None, v, unit), note))
    return out


def edited_model(model, values: dict, name: str | None = None):
    """``model`` with every term whose boxes ``values`` (widget key -> number in the box's
    unit) differ from the model's own; named ``name`` when anything changed (default: the
    model's name with ``-edited``).  Raises covana's errors for values a sensor file may not
    hold (the term's dotted name in the message)."""
    out = model
    for term in editable_terms(model):
        new = [float(values.get(b.key, b.value)) for b in term.boxes]
        if all(n == b.value for n, b in zip(new, term.boxes)):
            continue
        section, key = term.path.split(".")
        kind = TERM_KINDS[section][key]
        if term.part is not None:
            out = out.with_term(f"{term.path}.{term.part}", new[0] if term.part == "tau" else new)
        elif kind == "scalar":
            out = out.with_term(term.path, new[0])
        elif kind == "mat3":
            k = si_factor(term.unit)
            m = np.asarray(getattr(getattr(out, section), key)) / k
            m[np.diag_indices(3)] = new
            out = out.with_term(term.path, m.tolist())
        elif kind == "misalign":
            m = np.zeros((3, 3))
            for (i, j), v in zip(OFF_DIAGONAL, new):
                m[i, j] = v
            out = out.with_term(term.path, m.tolist())
        elif kind == "flicker":
            old = getattr(getattr(out, section), key)
            out = out.with_term(term.path, new if old is None else {"value": new, "band": list(old.band_s)})
        else:
            out = out.with_term(term.path, new)
    if out is model:
        return model
    return out.replace(name=name or f"{model.name}-edited")


def sensor_text(model) -> str:
    """The TOML text of a sensor file holding ``model`` (what the download gives)."""
    from covana.studies.allocate import sensor_toml

    return sensor_toml(model)


def edited_file(model) -> str:
    """The path of a sensor file holding ``model``, named by its content in the temporary
    folder the page keeps uploads in (one edit, one file; never shown on the page)."""
    text = sensor_text(model)
    folder = Path(tempfile.gettempdir()) / "covana-gui"
    folder.mkdir(exist_ok=True)
    target = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}-edited.toml"
    if not target.is_file():
        tmp = target.with_suffix(".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(target)
    return str(target)


def sensor_tag(model) -> str:
    """A short digest of ``model``'s sensor file text (:func:`sensor_text`): the editor's widgets
    of one sensor carry it in their keys (:func:`widget_key`), so a widget of one sensor never
    passes its value to another's.  Stable across processes and reruns (not ``hash``)."""
    return hashlib.sha256(sensor_text(model).encode()).hexdigest()[:12]


def widget_key(tag: str, key: str) -> str:
    """The page's widget key of the box ``key`` (:func:`box_key`) for the sensor ``tag``
    (:func:`sensor_tag`): ``edit-<tag>-gyro-bias-x``.

    Streamlit identifies a keyed number box by its key alone and the browser keeps the value
    it last showed under that identity: with one key for every sensor, a sensor picked
    after another kept the other's values in the browser, which sent them back on the next
    rerun (issue 17: tactical-mems analysed with dtg-t100's terms, captioned "edited")."""
    return f"{PREFIX}{tag}-{key[len(PREFIX):]}"


def is_edited(edited, model) -> bool:
    """True when ``edited`` holds another value than ``model`` (the sensor's own file) in any
    field; the name aside."""
    return not (edited is model or edited.replace(name=model.name) == model)


def reset_boxes(st, boxes):
    """Put every box back to its start value through the session state, which Streamlit also
    sends to the browser (deleting the state would leave the browser showing, and later sending
    back, the edited value)."""
    for key, value in boxes:
        st.session_state[key] = value


def editor(st, model, base: str | None = None):
    """Draw the edit boxes of ``model`` (the sidebar's sensor ``base``), their widgets keyed by
    the sensor (:func:`widget_key`), and return the edited model (``model`` itself while no
    value differs from the sensor's own).  A value the sensor may not hold raises covana's
    error after every box is drawn (the page shows it at its top and no numbers)."""
    tag = sensor_tag(model)
    st.write(f"Every error term of **{model.name}** per axis in its datasheet unit; a change is analysed at "
             "once (budget, histories, trade). Download the edited sensor for `--imu`.")
    terms = editable_terms(model)
    boxes = [(widget_key(tag, b.key), b.value) for t in terms for b in t.boxes]
    st.button("reset to the sensor's own values", key=f"editor_reset-{tag}", on_click=reset_boxes, args=(st, boxes))
    values = {}
    for section, heading in GROUPS:
        with st.expander(heading, expanded=section == "gyro"):
            for term in (t for t in terms if t.path.startswith(section + ".")):
                cols = st.columns([2.2, 1, 1, 1, 1, 1, 1])
                title = term.path.split(".", 1)[1] + (f" {term.part}" if term.part else "")
                cols[0].markdown(f"**{title}**  \n{term.unit}" + (f"  \n*{term.note}*" if term.note else ""))
                for col, box in zip(cols[1:], term.boxes):
                    values[box.key] = col.number_input(box.label, value=box.value, key=widget_key(tag, box.key),
                                                       format="%g", step=_step(box.value))
    edited = edited_model(model, values)
    return edited if is_edited(edited, model) else model


def _step(v: float) -> float:
    """A step of about 10 % of the value's order of magnitude (1 for a zero)."""
    v = abs(float(v))
    return 1.0 if v == 0 else float(10.0 ** (np.floor(np.log10(v)) - 1))


__all__ = ["Box", "Term", "box_key", "edited_file", "edited_model", "editable_terms", "editor", "is_edited",
           "sensor_tag", "sensor_text", "widget_key"]
