"""Fuzz suite: malformed and extreme input never gives a traceback, nonsense, or a damaged file.

Issue 9, item 4.  The cases (:mod:`fuzz_cases`, several hundred, every
sub-command and every input file format) each run ``covana`` in a fresh
folder.  For every case:

* the exit status is the documented one (0 ok, 1 a check failed, 2 bad
  input; never 3, an internal error), as the case expects;
* no traceback is printed;
* a failed run prints exactly one non-empty line on stderr, ``covana: ...``,
  naming the option, key or file at fault (``Case.mentions``) and no
  internals (``np.float64(...)``, arrays, an empty field, a temporary file);
* a failed run leaves the folder as it was: no output, no temporary file, an
  existing ``--out`` file untouched;
* a run that is allowed to succeed prints no numpy warning and, where the
  case says so, no NaN or inf.

Most cases call :func:`covana.app.cli.main` in this process (captured with
``capfd``), under a time limit (``Case.timeout_s``) and an address-space cap
(+2 GiB), so a regression fails the test instead of taking the shared machine
down.  Cases that could exhaust memory or run for minutes on a build that does
not check its resources first (``Case.guard``) call it in a forked child with
the same limits, so an interrupted run cannot leave this process in a bad state.  A few cases run as real
``python -m covana`` processes, and one interrupts a long run with SIGINT.

Three cases take more than 5 s (a 30 s scheduler connect time-out, two
Monte Carlo campaigns of the stationary scenario) and are marked ``slow``:
``pytest -m slow tests/test_fuzz.py`` runs them, ``-m "slow or not slow"``
everything.  Set ``COVANA_FUZZ_LOG=file.jsonl`` to record every case's exit
status, first stderr line and problems (for a triage table).
"""

from __future__ import annotations

import gc
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
import traceback
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from fuzz_cases import CASES, DIR, SENTINEL, Case, Link

#: Address space a guarded child may add to what it inherits (bytes).
GUARD_MEMORY = 2 << 30

#: Texts that show a message leaks internals (issue 9, "Unclear messages").
INTERNALS = ("np.float64(", "array(", "Qc:", "BaroLoop", ".tmp", ": :", "Traceback")

TRACEBACK = "Traceback (most recent call last)"

_NONFINITE = re.compile(r"(?<![A-Za-z_])[-+]?(nan|inf|infinity)(?![A-Za-z_])", re.IGNORECASE)


@dataclass
class Result:
    rc: int | None
    out: str
    err: str
    warnings: list = field(default_factory=list)
    seconds: float = 0.0
    timed_out: bool = False
    signal: int | None = None


# --------------------------------------------------------------------------------------------
# Running a case
# --------------------------------------------------------------------------------------------


def _exit_code(code) -> int:
    """The status ``sys.exit(code)`` gives the shell."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    sys.stderr.write(f"{code}\n")
    return 1


def _call_main(argv) -> int:
    """``covana ARGV`` as a terminal would see it: an escaping exception prints its traceback, exit 1."""
    from covana.app.cli import main

    try:
        return _exit_code(main(list(argv)))
    except SystemExit as exc:
        return _exit_code(exc.code)
    except Exception:  # what Python does with an uncaught exception
        sys.stderr.write(traceback.format_exc())
        return 1


class _CaseTimeout(BaseException):
    """Raised in the main thread when an in-process case overruns its time."""


def _address_space() -> int:
    return int(open("/proc/self/statm").read().split()[0]) * os.sysconf("SC_PAGE_SIZE")


@contextmanager
def _limits(timeout_s: float, memory: int):
    """Address space capped at the current + ``memory`` and a SIGALRM after ``timeout_s``, restored after."""
    def overrun(signum, frame):
        raise _CaseTimeout()

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    old = signal.signal(signal.SIGALRM, overrun)
    resource.setrlimit(resource.RLIMIT_AS, (_address_space() + memory, hard))
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def run_inprocess(argv, capfd, timeout_s: float = 20.0, memory: int = GUARD_MEMORY) -> Result:
    """``covana ARGV`` through :func:`covana.app.cli.main` in this process, with the memory and time
    limits of :func:`_limits`."""
    capfd.readouterr()
    t0 = time.perf_counter()
    timed_out = False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with _limits(timeout_s, memory):
                rc = _call_main(argv)
        except _CaseTimeout:
            rc, timed_out = None, True
    seconds = time.perf_counter() - t0
    cap = capfd.readouterr()
    noisy = [f"{w.category.__name__}: {w.message}" for w in caught if issubclass(w.category, RuntimeWarning)]
    return Result(rc, cap.out, cap.err, noisy, seconds, timed_out=timed_out)


def run_forked(argv, timeout_s: float, memory: int = GUARD_MEMORY) -> Result:
    """``covana ARGV`` in a forked child (this process's imports and compiled kernels), with its
    address space capped at what it inherits + ``memory`` and killed after ``timeout_s``."""
    with tempfile.TemporaryDirectory(prefix="covana-fuzz-io-") as io_dir:
        out_path, err_path = os.path.join(io_dir, "out"), os.path.join(io_dir, "err")
        sys.stdout.flush()
        sys.stderr.flush()
        gc.collect()
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            rc = 1
            try:
                os.setpgid(0, 0)  # its own group: whatever it starts (Dask workers) is ended with it
                fo, fe = os.open(out_path, os.O_WRONLY | os.O_CREAT), os.open(err_path, os.O_WRONLY | os.O_CREAT)
                os.dup2(fo, 1)
                os.dup2(fe, 2)
                sys.stdout = open(1, "w", closefd=False)
                sys.stderr = open(2, "w", closefd=False)
                sys.stdin = open(os.devnull)
                _, hard = resource.getrlimit(resource.RLIMIT_AS)
                resource.setrlimit(resource.RLIMIT_AS, (_address_space() + memory, hard))
                signal.signal(signal.SIGALRM, signal.SIG_DFL)
                signal.signal(signal.SIGINT, signal.default_int_handler)
                signal.alarm(max(1, int(timeout_s)))
                warnings.simplefilter("always")
                rc = _call_main(argv)
            except BaseException:
                try:
                    sys.stderr.write(traceback.format_exc())
                except BaseException:
                    pass
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(rc if 0 <= rc < 256 else 1)
        deadline = time.monotonic() + timeout_s + 15
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:  # a child that ignores SIGALRM (stuck in C code)
                os.kill(pid, signal.SIGKILL)
                _, status = os.waitpid(pid, 0)
                break
            time.sleep(0.02)
        try:  # no orphans: a killed child's worker processes go too
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        seconds = time.perf_counter() - t0
        out = Path(out_path).read_text(errors="replace")
        err = Path(err_path).read_text(errors="replace")
    res = Result(None, out, err, [], seconds)
    if os.WIFSIGNALED(status):
        res.signal = os.WTERMSIG(status)
        res.timed_out = res.signal in (signal.SIGALRM, signal.SIGKILL)
    else:
        res.rc = os.WEXITSTATUS(status)
    return res


def _limit_memory():  # pragma: no cover - runs in the child of subprocess
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, hard))


def run_subprocess(argv, cwd, timeout_s=120.0) -> Result:
    """A real ``python -m covana ARGV`` (stdin closed, not a terminal), address space capped at 6 GiB."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "covana", *argv], cwd=cwd, capture_output=True, text=True,
                           errors="replace", timeout=timeout_s, stdin=subprocess.DEVNULL,
                           preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired as exc:
        return Result(None, str(exc.stdout or ""), str(exc.stderr or ""), [], time.perf_counter() - t0,
                      timed_out=True)
    res = Result(p.returncode, p.stdout, p.stderr, [], time.perf_counter() - t0)
    if p.returncode < 0:
        res.rc, res.signal = None, -p.returncode
    return res


# --------------------------------------------------------------------------------------------
# The folder before and after
# --------------------------------------------------------------------------------------------


def make_files(case: Case, folder: Path) -> None:
    for name, content in case.files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if content is DIR:
            p.mkdir()
        elif isinstance(content, Link):
            os.symlink(content.target, p)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8")
    if case.out and case.existing:
        (folder / case.out).write_bytes(SENTINEL)


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder``: relative path -> file bytes, or None for a folder."""
    snap = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            snap[os.path.relpath(os.path.join(root, d), folder)] = None
        for f in files:
            p = os.path.join(root, f)
            snap[os.path.relpath(p, folder)] = (f"-> {os.readlink(p)}".encode() if os.path.islink(p)
                                                else Path(p).read_bytes())
    return snap


def stderr_lines(err: str) -> list:
    return [line for line in err.splitlines() if line.strip()]


# --------------------------------------------------------------------------------------------
# The verdict
# --------------------------------------------------------------------------------------------


def problems(case: Case, res: Result, before: dict, after: dict) -> list:
    """Everything wrong with one run (empty when the case behaves)."""
    found = []
    lines = stderr_lines(res.err)
    if res.timed_out:
        found.append(f"did not finish within {case.timeout_s:g} s (resources not checked before the work?)")
    elif res.signal is not None:
        found.append(f"killed by signal {res.signal}")
    if TRACEBACK in res.err or TRACEBACK in res.out:
        last = [line for line in lines if line and not line.startswith(" ")]
        found.append(f"traceback ({last[-1].strip()[:160] if last else '?'})")
    if res.rc == 3:
        found.append("exit 3: an internal error (a bug) on this input")
    if res.rc is not None and res.rc not in case.exit:
        found.append(f"exit {res.rc}, expected {'/'.join(map(str, sorted(case.exit)))}")
    if res.timed_out:  # killed by the test's own time limit: what it left is not the command's doing
        after = before
    created = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k])
    if removed:
        found.append(f"removed {removed}")
    if res.rc in (0, 1) and not res.timed_out:
        allowed = {case.out} if case.out else set()
        if set(created) - allowed:
            found.append(f"left files behind: {sorted(set(created) - allowed)}")
        if set(changed) - allowed:
            found.append(f"changed files: {sorted(set(changed) - allowed)}")
        if res.rc == 0 and case.out and case.out not in created and case.out not in changed:
            found.append(f"exit 0 but {case.out} was not written")
        noisy = res.warnings + [line for line in lines if "Warning" in line]
        if noisy:
            found.append(f"warned: {noisy[0][:160]}")
        if len(lines) > 1 and TRACEBACK not in res.err:
            found.append(f"{len(lines)} stderr lines on success")
        if case.note and case.note.lower() not in res.err.lower():
            found.append(f"no note on stderr saying {case.note!r}")
        if case.finite:
            texts = [("stdout", res.out)]
            if case.out and case.out in after and after[case.out] is not None:
                texts.append((case.out, after[case.out].decode(errors="replace")))
            for where, text in texts:
                m = _NONFINITE.search(text)
                if m:
                    found.append(f"{where} holds {m.group(0)!r} with exit {res.rc}")
    else:
        if created:
            found.append(f"left files behind: {created}")
        if changed:
            found.append(f"changed files on failure: {changed}")
        if TRACEBACK not in res.err and not res.timed_out:
            if len(lines) != 1:
                found.append(f"{len(lines)} non-empty stderr lines, expected 1")
            if lines:
                line = lines[-1] if lines[-1].startswith("covana") else lines[0]
                if not line.startswith("covana"):
                    found.append(f"the error line does not start with 'covana:': {line[:120]!r}")
                if case.mentions and not any(m.lower() in line.lower() for m in case.mentions.split("|")):
                    found.append(f"the error does not name {' or '.join(map(repr, case.mentions.split('|')))}")
                leaks = [s for s in INTERNALS if s in line]
                if leaks:
                    found.append(f"the error names internals {leaks}")
    return found


def first_line(res: Result) -> str:
    lines = stderr_lines(res.err)
    if TRACEBACK in res.err:
        tail = [line for line in lines if not line.startswith(" ")]
        return tail[-1].strip() if tail else TRACEBACK
    return lines[0] if lines else ""


def _log(case: Case, res: Result, found: list, mode: str) -> None:
    path = os.environ.get("COVANA_FUZZ_LOG")
    if not path:
        return
    rec = {"id": case.id, "argv": list(case.argv), "fmt": case.fmt, "command": case.command, "mode": mode,
           "rc": res.rc, "signal": res.signal, "timed_out": res.timed_out, "seconds": round(res.seconds, 3),
           "first_line": first_line(res)[:300], "problems": found}
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(rec) + "\n")


def _explain(case: Case, res: Result, found: list) -> str:
    return (f"covana {' '.join(repr(a) if (not a or ' ' in a) else a for a in case.argv)}\n"
            f"  exit {res.rc}{' (timed out)' if res.timed_out else ''} in {res.seconds:.2f} s; "
            f"stderr: {first_line(res)[:300]!r}\n  - " + "\n  - ".join(found))


def _params(cases):
    out = []
    for c in cases:
        marks = [pytest.mark.slow] if c.slow else []
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


# --------------------------------------------------------------------------------------------
# The tests
# --------------------------------------------------------------------------------------------


#: Valid runs made once in this process before the cases, so that forked children inherit the
#: imports, the unit registry and the compiled kernels instead of each building them again.
WARM_UP = (["modes"], ["budget", "stationary", "--imu", "fog-910", "--times", "600", "--format", "csv"],
           ["linearity", "flight", "--imu", "fog-910", "--times", "10", "--format", "csv"],
           ["trajectory", "flight", "--rate-hz", "1", "--duration-s", "10", "--out", "warm.csv"],
           ["simulate", "flight", "--imu", "fog-910", "--seed", "0", "--rate-hz", "10", "--every-s", "60",
            "--out", "warm-sim.csv"],
           # the aided engine's compiled event pass (about 15 s to compile on a fresh cache: a forked
           # case that compiled it itself would spend its 20 s limit on that)
           ["budget", "flight", "--imu", "fog-910", "--times", "10", "--format", "csv", "--aiding",
            str(Path(__file__).resolve().parents[1] / "examples" / "aiding-gnss-outage.toml")])


@pytest.fixture(scope="module", autouse=True)
def _warm(tmp_path_factory):
    import contextlib
    import io

    from covana.app.cli import main

    old = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("warm"))
    try:
        for argv in WARM_UP:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                try:
                    main(list(argv))
                except BaseException:  # a broken build fails the cases themselves, with their own message
                    pass
    finally:
        os.chdir(old)


def test_the_suite_covers_every_command_and_format():
    """At least 150 cases, every sub-command, every file format (issue 9, item 4)."""
    from covana.app.cli import build_parser

    assert len(CASES) >= 150
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    commands = set(sub.choices)
    covered = {c.command for c in CASES}
    assert commands <= covered, f"no fuzz case for {sorted(commands - covered)}"
    formats = {c.fmt for c in CASES}
    assert {"sensor", "trajectory-toml", "trajectory-csv", "study", "cli"} <= formats
    for fmt in ("sensor", "trajectory-toml", "trajectory-csv", "study"):
        damaged = [c for c in CASES if c.fmt == fmt and "-file-" in c.id]
        assert len(damaged) >= 6, fmt  # empty, binary, not UTF-8, folder, missing, ...


@pytest.mark.parametrize("case", _params(CASES))
def test_fuzz(case: Case, tmp_path, monkeypatch, capfd):
    make_files(case, tmp_path)
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    if case.guard:
        res = run_forked(case.argv, case.timeout_s)
    else:
        res = run_inprocess(case.argv, capfd, case.timeout_s)
    after = snapshot(tmp_path)
    found = problems(case, res, before, after)
    _log(case, res, found, "fork" if case.guard else "in-process")
    assert not found, _explain(case, res, found)


#: Cases run again as real processes: a usage error, a NaN option, a resource refusal, a bad seed,
#: a binary input file, a bad CSV.
SUBPROCESS_CASES = ("cli-no-arguments", "issue-modes-h-nan", "issue-trajectory-rate-1e9",
                    "issue-simulate-seed-minus-1", "sensor-file-binary", "issue-csv-lat-twice")


@pytest.mark.parametrize("case", _params([c for c in CASES if c.id in SUBPROCESS_CASES]))
def test_fuzz_real_process(case: Case, tmp_path):
    """No traceback reaches a real terminal: the same checks on ``python -m covana``."""
    make_files(case, tmp_path)
    before = snapshot(tmp_path)
    res = run_subprocess(case.argv, tmp_path)
    after = snapshot(tmp_path)
    found = problems(case, res, before, after)
    _log(case, res, found, "subprocess")
    assert not found, _explain(case, res, found)


def test_subprocess_cases_exist():
    assert set(SUBPROCESS_CASES) <= {c.id for c in CASES}


def test_the_verdict_catches_each_kind_of_misbehaviour():
    """The checks themselves can fail: each kind of misbehaviour is reported."""
    case = Case(id="x", argv=("trajectory", "flight", "--out", "out.csv"), out="out.csv", existing=True,
                mentions="--rate-hz")
    before = {"out.csv": SENTINEL}
    good = Result(2, "", "covana: error: --rate-hz: expected a positive number, found '0'\n")
    assert problems(case, good, before, dict(before)) == []
    bad = {
        "traceback": Result(1, "", f"{TRACEBACK}:\n  File x\nValueError: boom\n"),
        "exit 3": Result(3, "", "covana: error: internal error, a bug in covana: ValueError\n"),
        "exit 0, expected 2": Result(0, "", ""),
        "stderr lines": Result(2, "", "usage: covana trajectory [-h]\ncovana: error: --rate-hz: bad\n"),
        "does not name": Result(2, "", "covana: error: rate: expected a positive number\n"),
        "internals": Result(2, "", "covana: error: --rate-hz: found np.float64(nan)\n"),
        "did not finish": Result(None, "", "", timed_out=True),
    }
    for what, res in bad.items():
        assert any(what in p for p in problems(case, res, before, dict(before))), what
    left = dict(before, **{".out.csv.abc.tmp": b"half"})
    assert any("left files behind" in p for p in problems(case, good, before, left))
    clobbered = {"out.csv": b"half a file"}
    assert any("changed files" in p for p in problems(case, good, before, clobbered))
    ok = Case(id="y", argv=("budget",), exit=frozenset({0}), finite=True)
    assert any("nan" in p for p in problems(ok, Result(0, "horiz_m\nnan\n", ""), {}, {}))
    assert any("warned" in p for p in problems(ok, Result(0, "1\n", "", ["RuntimeWarning: overflow"]), {}, {}))
    assert problems(ok, Result(0, "horiz_m,financial\n1.5,2\n", ""), {}, {}) == []
    noted = Case(id="z", argv=("response",), exit=frozenset({0}), note="undefined")
    assert any("no note" in p for p in problems(noted, Result(0, "roll_arcsec\n\n", ""), {}, {}))
    assert problems(noted, Result(0, "roll_arcsec\n\n", "covana: note: roll is undefined at 90 deg\n"), {}, {}) == []


#: Written into a folder on PYTHONPATH for the SIGINT test: touches $COVANA_FUZZ_READY when the
#: command has started its work (imported the Monte Carlo module).
_READY_HOOK = '''
import os, sys

def _hook(event, args):
    if event == "import" and args[0] == "covana.montecarlo.campaign":
        path = os.environ.get("COVANA_FUZZ_READY")
        if path and not os.path.exists(path):
            open(path, "w").close()

sys.addaudithook(_hook)
'''


def test_sigint_leaves_no_partial_output(tmp_path):
    """Ctrl-C during a long ``simulate`` (41 h at 10 Hz): exit 130 (interrupted), one stderr line,
    no traceback, the existing --out file intact, no temporary file."""
    work = tmp_path / "work"
    work.mkdir()
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_READY_HOOK)
    ready = tmp_path / "ready"
    out = work / "out.csv"
    out.write_bytes(SENTINEL)
    before = snapshot(work)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]).rstrip(
        os.pathsep), COVANA_FUZZ_READY=str(ready))
    argv = ["simulate", "stationary", "--imu", "nav-rlg", "--seed", "0", "--rate-hz", "10", "--every-s", "600",
            "--out", "out.csv"]
    p = subprocess.Popen([sys.executable, "-m", "covana", *argv], cwd=work, env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, errors="replace",
                         preexec_fn=_limit_memory)
    try:
        deadline = time.monotonic() + 90
        while not ready.exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert ready.exists(), f"the command did not start (exit {p.poll()})"
        time.sleep(1.5)  # well inside the integration, which takes minutes
        assert p.poll() is None, "the run ended before it was interrupted; choose a longer one"
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    lines = stderr_lines(stderr)
    assert TRACEBACK not in stderr, stderr[-2000:]
    assert p.returncode == 130, (p.returncode, stderr[-500:])  # covana.app.cli: 130 interrupted
    assert len(lines) == 1 and lines[0].startswith("covana"), lines
    assert snapshot(work) == before, "a file was written, removed or left behind"


# --------------------------------------------------------------------------------------------
# Property-based tests (hypothesis)
# --------------------------------------------------------------------------------------------

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_SETTINGS = dict(derandomize=True, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
#: Each example of a command line is a run: report the first failure as drawn, without shrinking.
_NO_SHRINK = dict(phases=[Phase.explicit, Phase.reuse, Phase.generate])

#: Number-like words: floats in every spelling, integers, and near-misses.
_NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(allow_nan=False, allow_infinity=False).map(lambda x: f"{x:g}"),
    st.integers(-10**12, 10**24).map(str),
    st.sampled_from(["", " ", "nan", "NaN", "-inf", "+inf", "Infinity", "1e400", "-1e400", "1e-400", "-0", "0x10",
                     "1_0", "abc", "1e", ".", "--", "\u00bd", "\uff11", "1,5", "10 min", "1e308", "4.9e-324"]),
    st.text(max_size=6),
)


@settings(max_examples=400, **_SETTINGS)
@given(text=st.one_of(st.text(max_size=40), st.lists(_NUMBER, max_size=6).map(",".join),
                      st.lists(_NUMBER, max_size=6).map(" , ".join)),
       duration=st.one_of(st.none(), st.floats(0, 1e7), st.sampled_from([0.0, 600.0, 147600.0])),
       name=st.sampled_from(["--times", "output times", "--when"]))
def test_parse_times_sorted_finite_or_a_named_error(text, duration, name):
    """Any text: a non-empty, sorted, duplicate-free tuple of finite non-negative floats (within the
    duration when one is given), or a covana error (a ValueError) that names the option."""
    import math

    from covana.app.cli import parse_times
    from covana.errors import CovanaError

    try:
        t = parse_times(text, duration, name=name)
    except CovanaError as exc:
        assert isinstance(exc, ValueError)
        assert name in str(exc), str(exc)
        assert "\n" not in str(exc)
        return
    assert isinstance(t, tuple) and len(t) >= 1
    assert all(isinstance(v, float) and math.isfinite(v) and v >= 0 for v in t), t
    assert list(t) == sorted(set(t)), t
    if duration is not None:
        assert t[-1] <= duration * (1 + 1e-12), (t, duration)


@settings(max_examples=200, **_SETTINGS)
@given(xs=st.lists(st.floats(0, 1e12, allow_nan=False), min_size=1, max_size=8), spaces=st.booleans(),
       bad=st.one_of(st.none(), st.sampled_from(["nan", "inf", "-inf", "-1", "-1e-300", "x", "1e400"])),
       where=st.integers(0, 8))
def test_parse_times_round_trips_the_numbers_written(xs, spaces, bad, where):
    """The times written (repr: exact) come back sorted and unique; one bad entry anywhere is an
    error that names --times."""
    from covana.app.cli import parse_times
    from covana.errors import CovanaError

    words = [repr(x) for x in xs]
    if bad is None:
        assert parse_times((", " if spaces else ",").join(words)) == tuple(sorted(set(xs)))
        return
    words.insert(min(where, len(words)), bad)
    with pytest.raises(CovanaError, match="--times"):
        parse_times((", " if spaces else ",").join(words))


@contextmanager
def _inside(folder):
    old = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(old)


def _check_fragment(argv, timeout_s=20.0):
    """``covana ARGV`` in a forked child in a fresh folder: no traceback, exit 0, 1 or 2, one line on
    a failure, nothing left behind but a complete ``out.csv`` on success."""
    case = Case(id="hypothesis", argv=tuple(argv), exit=frozenset({0, 1, 2}),
                out="out.csv" if "out.csv" in argv and "--list" not in argv else None, timeout_s=timeout_s)
    with tempfile.TemporaryDirectory(prefix="covana-fuzz-") as folder, _inside(folder):
        before = snapshot(Path(folder))
        res = run_forked(argv, timeout_s)
        after = snapshot(Path(folder))
    found = problems(case, res, before, after)
    assert not found, _explain(case, res, found)


_SMALL_RATE = st.floats(1e-3, 2.0).map(repr)  # at most 1200 samples of the flight
_HUGE = st.floats(1e12, 1e308).map(repr)  # far beyond memory: must be refused quickly
_TRAJ_VALUE = st.one_of(_SMALL_RATE, _HUGE, _NUMBER.filter(lambda s: not _mid_range(s)))


def _mid_range(text) -> bool:
    """A number that would make a legitimately long run (not a fuzz target: kept out of the draws)."""
    try:
        x = float(text)
    except ValueError:
        return False
    return 2.0 < abs(x) < 1e12


@settings(max_examples=20, **_SETTINGS, **_NO_SHRINK)
@given(scenario=st.one_of(st.sampled_from(["flight", "ballistic", "stationary", "nowhere", "", "--list"]),
                          st.text(max_size=8)),
       options=st.lists(st.one_of(st.tuples(st.just("--rate-hz"), _TRAJ_VALUE),
                                  st.tuples(st.just("--duration-s"), st.one_of(st.floats(1e-3, 120.0).map(repr),
                                                                                _HUGE, _TRAJ_VALUE)),
                                  st.tuples(st.just("--out"), st.sampled_from(["out.csv", ".", "", "no/out.csv"])),
                                  st.just(("--list",))), max_size=4),
       out=st.booleans())
def test_trajectory_fragments_never_crash(scenario, options, out):
    argv = ["trajectory", scenario] + [w for opt in options for w in opt]
    if out:
        argv += ["--out", "out.csv"]
    # the defaults (100 Hz; 41 h at rest) make legitimate runs of minutes: not fuzz targets
    if "--rate-hz" not in argv:
        argv += ["--rate-hz", "1"]
    if "--duration-s" not in argv:
        argv += ["--duration-s", "600"]
    _check_fragment(argv)


@settings(max_examples=30, **_SETTINGS, **_NO_SHRINK)
@given(options=st.lists(st.one_of(st.tuples(st.sampled_from(["--lat-deg", "--h-m", "--baro-tau-s"]), _NUMBER),
                                  st.just(("--no-baro",)),
                                  st.tuples(st.just("--format"), st.sampled_from(["table", "json", "xml", ""]))),
                        max_size=4))
def test_modes_fragments_never_crash(options):
    _check_fragment(["modes"] + [w for opt in options for w in opt])
