"""Fuzz findings of ``covana gui`` (issue 17 item 3): an ``--address`` that does not resolve or is
not this machine's, and a ``--port`` already in use, are refused before Streamlit starts, in one
``covana: error:`` line with exit status 2 (Streamlit printed a 52-line traceback and exited 1).

The refused cases never start Streamlit: ``subprocess.Popen`` is replaced by a stub that fails
the test, so a regression cannot leave a server running.  Nothing connects anywhere: the check
only resolves the name and binds (then closes) a local socket; binding a non-local address such
as 203.0.113.7 (TEST-NET-3) fails at once with EADDRNOTAVAIL.
"""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from covana.app.cli import main


@pytest.fixture
def no_streamlit(monkeypatch):
    """``covana gui`` may not start its Streamlit child in these tests."""

    def refuse(*args, **kwargs):
        raise AssertionError(f"covana gui started a process: {args[0] if args else kwargs}")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    pytest.importorskip("streamlit")  # without it the command refuses earlier, for another reason


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("covana: error: "), err[:2000]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("address, says", [
    ("999.1.1.1", "does not resolve"),  # no IPv4 literal, and no such name
    ("häst.invalid", "does not resolve"),  # IDNA-encodable, in the reserved .invalid domain
    ("203.0.113.7", "cannot listen on 203.0.113.7"),  # TEST-NET-3: an address, never this machine's
    ("a" * 5000, "at most 253 characters"),
    ("a" * 64 + ".example", "labels of 1..63 characters"),  # IDNA refuses the label
    ("a..b", "labels of 1..63 characters"),  # an empty label
])
def test_an_address_that_is_not_this_machines_is_one_line(address, says, no_streamlit, capsys):
    assert main(["gui", "--headless", "--address", address, "--port", "8501"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("covana: error: --address: ") and says in line, line
    assert len(line) < 300, line  # a 5000-character address is shown shortened


def test_a_port_in_use_is_one_line(no_streamlit, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        assert main(["gui", "--headless", "--address", "127.0.0.1", "--port", str(port)]) == 2
    line = _one_error_line(capsys)
    assert line == (f"covana: error: --port: {port} is already in use on 127.0.0.1; choose another --port "
                    "(or end the server on it)"), line


def test_the_bind_check_passes_a_free_local_port(monkeypatch):
    """The control: a free port on the loopback passes the check and reaches the Streamlit
    command line (stubbed: it records the command and exits at once)."""
    from covana.app import study_commands

    with socket.socket() as s:  # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    study_commands.check_bind("127.0.0.1", port)  # no error
    started = []

    class Child:
        def __init__(self, cmd, *a, **k):
            started.append(cmd)

        def wait(self, timeout=None):
            return 0

        def poll(self):
            return 0

    pytest.importorskip("streamlit")
    monkeypatch.setattr(subprocess, "Popen", Child)
    assert main(["gui", "--headless", "--address", "127.0.0.1", "--port", str(port)]) == 0
    (cmd,) = started
    assert cmd[:4] == [sys.executable, "-m", "streamlit", "run"] and str(port) in cmd


def test_the_command_line_is_one_line_too():
    """As a user runs it: a real ``python -m covana.app.cli gui`` process (Streamlit refused
    before it starts, so the run is short)."""
    pytest.importorskip("streamlit")
    r = subprocess.run([sys.executable, "-m", "covana.app.cli", "gui", "--headless", "--address", "203.0.113.7"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("covana: error: --address: "), r.stderr[-2000:]
