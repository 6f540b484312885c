"""The page's installation inputs (issue 18): an aiding's lever-arm sigmas, the odometer's
scale factor and the mounting as sidebar boxes, the filter's choice per term, and the
aiding they make (:mod:`covana.app.gui` draws the page; docs/aiding.md, "The installation").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from covana.app.gui_editor import reset_boxes
from covana.errors import CovanaValueError


#: Per installation term (the last part of its filter name): the aiding-file key of its
#: 1-sigma and the unit the page shows it in (that of the key's range,
#: `covana.aided.aiding.KEY_RANGES`: m, ppm, deg).
INSTALL_KEYS = {"lever_arm": "lever_arm_sigma", "scale_factor": "scale_factor",
                "mount_misalignment": "mount_misalignment"}


@dataclass(frozen=True)
class InstallTerm:
    """One installation term of an aiding as the page offers it.

    Attributes
    ----------
    term : str
        Its filter name (``gnss_position.lever_arm``, ``odometer.scale_factor``,
        ``vehicle.mount_misalignment``).
    key : str
        The aiding-file key of its 1-sigma (``lever_arm_sigma``, ``scale_factor``,
        ``mount_misalignment``).
    unit : str
        The unit of its boxes (the key's range unit).
    axes : tuple of str
        ``("x", "y", "z")``, or ``("",)`` for the scale factor.
    values : tuple of float
        The file's 1-sigma per axis in ``unit`` (12 significant digits: the box's start value).
    si : tuple of float
        The file's 1-sigma per axis in SI (m, 1, rad).
    choice : str
        The file's filter choice: ``estimate``, ``consider`` or ``ignore``.
    """

    term: str
    key: str
    unit: str
    axes: tuple
    values: tuple
    si: tuple
    choice: str


def installation_inputs(aiding) -> tuple:
    """The :class:`InstallTerm` of each installation term of ``aiding`` that has a 1-sigma
    (a measurement's ``lever_arm_sigma``, the odometer's ``scale_factor``, ``[vehicle]
    mount_misalignment``), in the order of `covana.aided.consider.installation_terms`."""
    from covana.aided.aiding import KEY_RANGES
    from covana.aided.consider import installation_terms
    from covana.units import si_factor

    sigma = {}
    for m in aiding.measurements:
        if m.lever_arm_sigma is not None:
            sigma[f"{m.label}.lever_arm"] = np.asarray(m.lever_arm_sigma, float)
        if getattr(m, "scale_factor_sigma", None) is not None:
            sigma[f"{m.label}.scale_factor"] = np.array([float(m.scale_factor_sigma)])
    if aiding.mount_sigma_rad is not None:
        sigma["vehicle.mount_misalignment"] = np.asarray(aiding.mount_sigma_rad, float)
    f = aiding.filter
    out = []
    for term in installation_terms(aiding):
        key = INSTALL_KEYS[term.rsplit(".", 1)[-1]]
        unit = KEY_RANGES[key].unit
        si = sigma[term]
        choice = "estimate" if term in f.estimate else "consider" if term in f.consider else "ignore"
        out.append(InstallTerm(term, key, unit, ("x", "y", "z") if si.size == 3 else ("",),
                               tuple(float(f"{v / si_factor(unit):.12g}") + 0.0 for v in si),
                               tuple(float(v) for v in si), choice))
    return tuple(out)


def installation_edit(terms, values: dict, choices: dict) -> tuple:
    """The page's edits of the installation ``terms`` (:func:`installation_inputs`):
    ``values`` maps (term, axis) to a box's number in the term's unit, ``choices`` a term to
    its choice; a box or choice missing is the file's.  Returns ``(installation, choices)``
    for :class:`Case`, each holding only what differs from the file (SI values), so an
    unedited page is the file's case.

    Raises
    ------
    CovanaValueError
        A value <= 0 or outside the key's range (`covana.aided.aiding.KEY_RANGES`), naming
        the term, the key, the axis, the range and the value; an unknown choice.
    """
    from covana.aided.aiding import KEY_RANGES, in_range
    from covana.aided.consider import CHOICES

    edited, chosen = [], []
    for t in terms:
        new = []
        for ax, v0, s0 in zip(t.axes, t.values, t.si):
            v = float(values.get((t.term, ax), v0))
            name = f"installation: {t.term.rsplit('.', 1)[0]}.{t.key}" + (f" {ax}" if ax else "")
            x = in_range(v, KEY_RANGES[t.key], name)  # the aiding file's own check of the key (SI)
            new.append(s0 if v == v0 else x)
        if tuple(new) != t.si:
            edited.append((t.term, tuple(new)))
        c = choices.get(t.term, t.choice)
        if c not in CHOICES:
            raise CovanaValueError(f"installation: {t.term}: expected a choice of {', '.join(CHOICES)}, found {c!r}")
        if c != t.choice:
            chosen.append((t.term, c))
    return tuple(edited), tuple(chosen)


def edited_aiding(aiding, installation: tuple = (), choices: tuple = ()):
    """``aiding`` with the installation's 1-sigmas ``installation`` ((term, SI values)) on its
    measurements (``lever_arm_sigma``, ``scale_factor_sigma``) and vehicle
    (``mount_sigma_rad``), then each term of ``choices`` ((term, choice)) estimated,
    considered or ignored (`covana.aided.consider.with_choice`); ``aiding`` itself when
    both are empty."""
    import dataclasses

    from covana.aided.consider import with_choice

    if not installation and not choices:
        return aiding
    ms = list(aiding.measurements)
    mount = aiding.mount_sigma_rad
    for term, si in installation:
        owner, kind = term.rsplit(".", 1)
        if term == "vehicle.mount_misalignment":
            mount = np.array(si, dtype=float)
            continue
        at = [i for i, m in enumerate(ms) if m.label == owner]
        if kind not in ("lever_arm", "scale_factor") or not at:
            raise CovanaValueError(f"installation: expected a term of {aiding.source} such as "
                                   f"gnss_position.lever_arm, found {term!r}")
        i, field = at[0], {"lever_arm": "lever_arm_sigma", "scale_factor": "scale_factor_sigma"}[kind]
        ms[i] = dataclasses.replace(ms[i], **{field: float(si[0]) if kind == "scale_factor" else np.array(si)})
    out = dataclasses.replace(aiding, measurements=tuple(ms), mount_sigma_rad=mount)
    for term, choice in choices:
        out = with_choice(out, term, choice)
    return out



# -------------------------------------------------------------------------------------------------
# the sidebar's boxes

def installation_tag(ref: str) -> str:
    """A short digest of the aiding file ``ref``'s bytes: the installation's widgets carry it in
    their keys (:func:`installation_key`), so a box of one file never passes its value to
    another file's (as the sensor editor's, `covana.app.gui_editor.widget_key`)."""
    import hashlib

    return hashlib.sha256(Path(ref).read_bytes()).hexdigest()[:12]


def installation_key(tag: str, term: str, part: str) -> str:
    """The widget key of an installation box (``part``: an axis x, y, z, or "value" for the
    scale factor) or of its filter choice (``part`` "choice"): ``install-<tag>-odometer.scale_factor-value``."""
    return f"install-{tag}-{term}-{part or 'value'}"


def installation_sidebar(st, aiding, ref: str):
    """The sidebar's "Installation": each installation term's 1-sigma per axis in its file
    unit and its filter choice (estimate, consider, ignore), prefilled from the aiding file
    ``ref``; returns ``(terms, values, choices)`` for :func:`installation_edit` (nothing
    for an aiding without installation terms)."""
    from covana.aided.consider import CHOICES

    terms = installation_inputs(aiding)
    if not terms:
        return terms, {}, {}
    tag = installation_tag(ref)
    start = [(installation_key(tag, t.term, ax), v) for t in terms for ax, v in zip(t.axes, t.values)]
    start += [(installation_key(tag, t.term, "choice"), t.choice) for t in terms]
    values, choices = {}, {}
    with st.sidebar.expander("Installation", expanded=True):
        st.caption("Each term's 1-sigma as the aiding file gives it, and what the filter does with it: "
                   "estimate (a state, corrected), consider (carried, never corrected) or ignore "
                   "(docs/aiding.md)")
        st.button("reset to the file's values", key=f"install-{tag}-reset", on_click=reset_boxes, args=(st, start))
        for t in terms:
            st.markdown(f"**{t.term}**  \n{t.key} ({t.unit})")
            cols = st.columns(len(t.axes))
            for col, ax, v in zip(cols, t.axes, t.values):
                step = float(10.0 ** (np.floor(np.log10(v)) - 1))  # about a tenth of the value
                values[(t.term, ax)] = col.number_input(f"{ax} ({t.unit})" if ax else f"({t.unit})", value=v,
                                                        step=step, format="%g", key=installation_key(tag, t.term, ax))
            choices[t.term] = st.radio(f"{t.term}: the filter", CHOICES, index=CHOICES.index(t.choice),
                                       horizontal=True, key=installation_key(tag, t.term, "choice"),
                                       label_visibility="collapsed")
    return terms, values, choices
