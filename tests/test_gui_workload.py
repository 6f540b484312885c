"""The GUI refuses an oversized analysis before it runs (covana.app.case_check.check_case in the
page's words) and stays usable: a 41 h stationary case at a 1 ms model step (1.5e8 steps, about
24 GB of grid) and an aided flight with 100 Hz GNSS under a lowered time limit each show one red
line naming the page's control, no analysis is started, and a normal request then runs.

Driven headless with Streamlit's AppTest; the widgets are set before the first run so that each
test runs the page as few times as it can.
"""

import pytest

from covana import workload
from covana.app.gui import APP, FILE_CHOICE

AppTest = pytest.importorskip("streamlit.testing.v1").AppTest


@pytest.fixture
def analyses(monkeypatch):
    """Every analysis the page starts (free inertial, aided, linearity), by name."""
    import covana.aided.closed_loop as cl
    import covana.lincov.linearity as lin
    import covana.lincov.propagate as prop

    calls = []

    def counted(module, name):
        real = getattr(module, name)

        def run(*args, **kwargs):
            calls.append(name)
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, run)

    counted(prop, "analyse")
    counted(cl, "analyse_aided")
    counted(lin, "check_linearity")
    # 8 GiB free whatever the machine: 24 GB never fits, a normal case always does
    monkeypatch.setattr(workload, "available_memory", lambda: 8 * 2**30)
    return calls


def _page(**widgets):
    at = AppTest.from_file(str(APP), default_timeout=180)
    for key, value in widgets.items():
        at.session_state[key] = value
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def test_a_tiny_model_step_is_refused_and_the_page_recovers(analyses):
    at = _page(scenario="stationary", dt_s=0.001)
    (err,) = at.error
    assert err.value.startswith("the model step: 3 output times over 147600 s of 'stationary' at a 0.001 s "
                                "model step needs 1.48e+08 model steps"), err.value
    assert "raise the model step" in err.value and "--" not in err.value  # the page's words, no CLI option
    assert analyses == [] and not at.metric
    at.number_input(key="dt_s").set_value(0.0).run()  # back to the default 10 s step
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert "analyse" in analyses and [m.label for m in at.metric][0] == "horizontal DRMS (m) at 147600 s"


def test_an_aided_case_with_100_hz_updates_is_refused(analyses, monkeypatch, tmp_path):
    monkeypatch.setattr(workload, "MAX_SECONDS", 5.0)  # 60000 updates: about 7 s estimated
    aiding = tmp_path / "gnss-100hz.toml"
    aiding.write_text('name = "gnss-100hz"\n[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\n'
                      'rate = "100 Hz"\n[filter]\nestimate = ["gyro.bias", "accel.bias"]\n')
    at = _page(aiding=FILE_CHOICE, aiding_path=str(aiding), dt_s=0.01)
    (err,) = at.error
    assert err.value.startswith("aiding: 3 output times with 60000 measurement updates of 'gnss-100hz' over 600 s "
                                "of 'flight' at a 0.01 s model step needs"), err.value
    assert err.value.endswith("lower the measurement rates of the aiding file (rate) or limit them (during)")
    assert analyses == [] and not at.metric
