"""docs/aiding.md's installation section cannot drift: its TOML example parses into the terms it
describes, the names it lists are the filter's and the budget's, and every measurement type has
a row in its type table."""

from __future__ import annotations

import re
import tomllib

from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import aided_design
from covana.aided.consider import installation_terms
from covana.aided.measurements import TYPES
from covana.sensors.catalogue import load_sensor

from conftest import ROOT

TEXT = (ROOT / "docs" / "aiding.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    return TEXT.split(title, 1)[1].split("\n## ", 1)[0]


def test_the_installation_example_parses_into_what_the_section_says():
    section = _section("## The installation")
    block = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    aiding = aiding_from_dict(tomllib.loads(block), source="docs/aiding.md")
    assert [m.TYPE for m in aiding.measurements] == ["gnss_position", "odometer", "nhc"]
    assert set(installation_terms(aiding)) == {"gnss_position.lever_arm", "odometer.lever_arm",
                                               "odometer.scale_factor", "vehicle.mount_misalignment"}
    _, design = aided_design(load_sensor("tactical-mems"), aiding, 9)
    assert design.considered == ("gnss_position.lever_arm",)
    # the budget rows and quantities the section names
    rows = {p.source for p in design.install.parameters} | {m.source for m in aiding.measurements}
    for name in ("aiding.gnss_position.lever_arm", "aiding.odometer.lever_arm", "aiding.odometer.scale_factor",
                 "vehicle.mount_misalignment", "aiding.odometer", "aiding.nhc"):
        assert name in rows and f"`{name}`" in section, name
    quantities = {q for q, _, _ in design.quantities()}
    for q in ("gnss_position.lever_arm.x_m", "odometer.scale_factor_ppm", "vehicle.mount_misalignment.x_arcsec"):
        assert q in quantities and q in section, q


def test_every_measurement_type_has_a_row_in_the_type_table():
    table = TEXT.split("| `type` | what |", 1)[1].split("\n\n", 1)[0]
    listed = re.findall(r"^\| `([a-z_]+)` \|", table, re.M)
    assert sorted(listed) == sorted(TYPES)
