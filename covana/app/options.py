"""Argument types and the parser class of the ``covana`` command.

Every option is checked where it is parsed, with the valid range in the
message; argparse's own errors (an unknown option, a missing argument, a bad
value) become one line, ``covana: error: <what> (see covana COMMAND --help)``,
and exit status 2, as every other input error.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

from covana.errors import CovanaValueError

#: Exit statuses of the ``covana`` command.
EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL_ERROR = 3
EXIT_INTERRUPTED = 130

#: The ``--help`` epilog and the module docstrings' table of exit statuses.
EXIT_CODES_TEXT = (
    "exit status: 0 success (also when the reader of the output has gone: covana ... | head); "
    "1 a check failed (validate, check, linearity, allocate, modes); "
    "2 bad input, or a run refused before it starts (memory, time); "
    "3 an internal error (a bug in covana: --debug shows the traceback); 130 interrupted (Ctrl-C)"
)

#: The pages that document the input files; ``--help`` names them.
STUDY_FORMAT_DOC = "docs/study-format.md"
SENSOR_FORMAT_DOC = "docs/sensor-format.md"
AIDING_FORMAT_DOC = "docs/aiding.md"

#: What each ``--format`` choice writes (the help of every ``--format`` option).
FORMAT_MEANING = {"table": "aligned text for people", "csv": "CSV", "json": "JSON", "md": "a Markdown table"}

#: Baro-inertial loop time constants the model and the Monte Carlo represent (s).
BARO_TAU_RANGE_S = (1.0, 1e6)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2.

    Every parser of the command (the sub-commands' too: argparse makes them of
    the same class) lists the exit statuses in its ``--help`` and takes
    ``--debug``, before or after the sub-command.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("epilog", EXIT_CODES_TEXT)
        super().__init__(*args, **kwargs)
        self.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                          help="print the traceback of an error (for a bug report)")

    def add_argument(self, *args, **kwargs):
        """argparse's ``add_argument``; a ``--format`` without a help gets the common one
        (its choices, what each writes, its default)."""
        if "--format" in args and kwargs.get("help") is None and kwargs.get("choices"):
            kwargs["help"] = format_help(kwargs["choices"], kwargs.get("default"))
        return super().add_argument(*args, **kwargs)

    def parse_args(self, args=None, namespace=None):
        """argparse's ``parse_args``; an unknown argument is reported by the sub-command's parser
        (its ``--help`` is the one to read), not by the top-level one."""
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            (self._sub_parser(ns) or self).error(f"unrecognized arguments: {' '.join(extras)}")
        return ns

    def _sub_parser(self, ns):
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices.get(getattr(ns, action.dest, None))
        return None

    def error(self, message):  # noqa: D401 - argparse's hook
        # "argument --rate-hz: --rate-hz: expected ..." -> "--rate-hz: expected ..."
        m = re.match(r"argument ([^:]+): (.*)$", message, re.S)
        if m:
            opts = m.group(1).split("/")
            rest = m.group(2)
            message = rest if any(rest.startswith(o + ":") for o in opts) else f"{opts[-1]}: {rest}"
        message = " ".join(message.split())
        prog = self.prog.split(" ", 1)
        hint = f"covana {prog[1]} --help" if len(prog) > 1 else "covana --help"
        sys.stderr.write(f"covana: error: {message} (see {hint})\n")
        sys.exit(EXIT_BAD_INPUT)


def format_help(choices, default) -> str:
    """The help of a ``--format`` option: each choice with what it writes, and the default."""
    what = "; ".join(f"{c}: {FORMAT_MEANING.get(c, c)}" for c in choices)
    return f"output format ({what}; default {default})"


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected a number, found {text!r}") from None


def positive(name: str, *, upper: float | None = None, unit: str = ""):
    """An argparse type: a finite number > 0 (and <= ``upper``)."""
    u = f" {unit}" if unit else ""

    def parse(text: str) -> float:
        x = _number(name, text)
        if not math.isfinite(x) or x <= 0 or (upper is not None and x > upper):
            rng = "a positive number" if upper is None else f"a number within (0, {upper:g}]{u}"
            raise argparse.ArgumentTypeError(f"{name}: expected {rng}, found {text!r}")
        return x

    return parse


def in_range(name: str, lo: float, hi: float, unit: str):
    """An argparse type: a finite number within [lo, hi] ``unit``."""

    def parse(text: str) -> float:
        x = _number(name, text)
        if not (math.isfinite(x) and lo <= x <= hi):
            raise argparse.ArgumentTypeError(f"{name}: expected a number within [{lo:g}, {hi:g}] {unit}, "
                                             f"found {text!r}")
        return x

    return parse


def finite(name: str):
    """An argparse type: a finite number (its range is checked where it is used)."""

    def parse(text: str) -> float:
        x = _number(name, text)
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"{name}: expected a finite number, found {text!r}")
        return x

    return parse


def integer(name: str, lo: int, what: str = "integer"):
    """An argparse type: an integer >= ``lo``."""

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected an integer, found {text!r}") from None
        if x < lo:
            raise argparse.ArgumentTypeError(f"{name}: expected {what} >= {lo}, found {text!r}")
        return x

    return parse


def probability(name: str):
    """An argparse type: a number strictly between 0 and 1."""

    def parse(text: str) -> float:
        x = _number(name, text)
        if not (0.0 < x < 1.0):
            raise argparse.ArgumentTypeError(f"{name}: expected a number strictly between 0 and 1, found {text!r}")
        return x

    return parse


def path_arg(name: str, *, empty: bool = False, what: str = "a file name"):
    """An argparse type: a file or folder name that can exist (:func:`covana.io.path_problem`:
    not empty, no name longer than the file system allows, no file where a folder must be),
    refused with one line naming ``name`` and the problem.  ``empty=True`` leaves an empty
    text to the command's own check (SCENARIO: a built-in name or a file); ``what`` is what
    an empty text should have been ("a catalogue sensor or a sensor file")."""
    from covana.io import path_problem

    def parse(text: str) -> str:
        if not text.strip():
            if empty:
                return text
            raise argparse.ArgumentTypeError(f"{name}: expected {what}, found {text!r}")
        problem = path_problem(text)
        if problem:
            raise argparse.ArgumentTypeError(f"{name}: {problem}")
        return text

    return parse


_ADDRESS = re.compile(r"^(?:(tcp|tls|ucx|ws|wss)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?)"
                      r":(\d{1,5})/?$")


def scheduler_address(text: str) -> str:
    """An argparse type: a Dask scheduler address ``[tcp|tls|ucx|ws|wss://]host:port``."""
    m = _ADDRESS.match(text.strip())
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise argparse.ArgumentTypeError(
            f"--scheduler: expected a Dask scheduler address such as tcp://host:8786 "
            f"(protocol tcp, tls, ucx, ws or wss; port 1..65535), found {text!r}")
    return text.strip()


def parse_times(text: str, duration_s: float | None = None, *, name: str = "--times") -> tuple:
    """Output times from "100,300,600" (s), sorted and unique; within 0..duration_s when
    that is given.  Bad input raises CovanaValueError naming ``name``."""
    try:
        vals = sorted({float(x) for x in text.replace(" ", "").split(",") if x})
    except ValueError:
        raise CovanaValueError(f"{name}: expected comma-separated seconds such as 100,300,600, "
                               f"found {text!r}") from None
    if not vals:
        raise CovanaValueError(f"{name}: expected at least one time in s")
    if duration_s is None:
        bad = [v for v in vals if not math.isfinite(v) or v < 0]
        if bad:
            raise CovanaValueError(f"{name}: expected finite non-negative times in s, found {bad[0]:g}")
    else:
        bad = [v for v in vals if not math.isfinite(v) or v < 0 or v > duration_s * (1 + 1e-12)]
        if bad:
            raise CovanaValueError(f"{name}: expected times within 0..{duration_s:g} s (the trajectory), "
                                   f"found {bad[0]:g} s")
    return tuple(vals)


def times(text: str) -> list:
    """An argparse type: :func:`parse_times`."""
    try:
        return list(parse_times(text))
    except CovanaValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def default_times(duration_s: float):
    """Quarter, half and end of a scenario, on a whole-second grid."""
    return sorted({float(math.floor(duration_s / 4)), float(math.floor(duration_s / 2)), float(duration_s)} - {0.0})


def add_limit_args(p) -> None:
    """``--max-memory-gb`` and ``--force`` of a command whose run is estimated first."""
    p.add_argument("--max-memory-gb", type=positive("--max-memory-gb"), default=None, metavar="GB",
                   help="memory a run may use, in GB (default: half of the available memory, the least of the "
                        "free memory, the address-space limit (ulimit -v) and the cgroup's limit)")
    p.add_argument("--force", action="store_true",
                   help="run even when the estimated work exceeds a day (memory is always checked)")


__all__ = ["AIDING_FORMAT_DOC", "BARO_TAU_RANGE_S", "EXIT_BAD_INPUT", "EXIT_CHECK_FAILED", "EXIT_CODES_TEXT",
           "EXIT_INTERNAL_ERROR", "EXIT_INTERRUPTED", "EXIT_OK", "FORMAT_MEANING", "OneLineParser",
           "SENSOR_FORMAT_DOC", "STUDY_FORMAT_DOC", "add_limit_args", "default_times", "finite", "format_help",
           "in_range", "integer", "parse_times", "path_arg", "positive", "probability", "scheduler_address", "times"]
