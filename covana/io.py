"""Output at the package's edge: atomic file writes and tables as text.

Every file covana writes goes through :func:`write_atomic`: it is written
under a temporary name in the destination folder and renamed into place when
complete, so an interrupted or failed run never leaves a half-written file and
never destroys an earlier good one.  The file gets the mode a newly created one
would (0o666 less the umask: 0644 by default), not the temporary file's 0600.  Tables (pandas DataFrames) become text in
one of :data:`FORMATS` through :func:`format_table`.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path

from covana.errors import CovanaValueError

#: Text formats of a table: aligned text, CSV, JSON records, Markdown.
FORMATS = ("table", "csv", "json", "md")


def _short(text: str, limit: int = 60) -> str:
    return repr(text) if len(text) <= limit else repr(text[:limit - 3] + "...")


def path_problem(path: str | os.PathLike) -> str | None:
    """What makes ``path`` unusable as a file or folder name before anything is read or
    written, in words (None: nothing): an empty name, a NUL character, a name or a path
    longer than the file system allows (the OS says only "File name too long"), or a
    folder on the way that is a file."""
    text = os.fspath(path)
    if not isinstance(text, str):
        text = os.fsdecode(text)
    if not text.strip():
        return f"expected a file name, found {text!r}"
    if "\0" in text:
        return f"a file name cannot hold a NUL character, found {_short(text)}"
    p = Path(text)
    anchor = next((a for a in [*reversed(p.parents), Path(".")] if a.is_dir()), Path("."))
    try:
        name_max = os.pathconf(anchor, "PC_NAME_MAX")
        path_max = os.pathconf(anchor, "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):
        name_max, path_max = 255, 4096
    for part in p.parts:
        n = len(os.fsencode(part))
        if n > name_max:
            return (f"the name {_short(part)} is {n} bytes long; a file or folder name may have at most "
                    f"{name_max} bytes here")
    n = len(os.fsencode(text))
    if n > path_max:
        return f"the path is {n} bytes long; at most {path_max} bytes are allowed here"
    for parent in reversed(p.parents):
        if str(parent) in ("", ".") or parent == Path(parent.anchor):
            continue
        try:
            if parent.exists() and not parent.is_dir():
                return f"{str(parent)!r} is a file, not a folder (in {_short(text)})"
        except OSError:
            return None  # the OS names its own problem where the path is used
    return None


def write_atomic(path: str | os.PathLike, write, *, flag: str = "--out") -> Path:
    """Write a file through ``write(tmp_path)`` and rename it into place.

    Parameters
    ----------
    path : path-like
        The destination file.
    write : callable
        ``write(tmp_path)`` writes the whole content to ``tmp_path``.
    flag : str
        The option or key that named ``path``, for the error messages.

    Raises
    ------
    CovanaValueError
        When the folder does not exist or ``path`` is a folder.
    """
    problem = path_problem(path)
    if problem:
        raise CovanaValueError(f"{flag}: {problem}")
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise CovanaValueError(f"{flag}: the folder {str(folder)!r} does not exist")
    if path.is_dir():
        raise CovanaValueError(f"{flag}: expected a file name, found the folder {str(path)!r}")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp made it 0600; a new file honours the umask
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def current_umask() -> int:
    """The process's umask (0o022 gives files 0o644): from /proc/self/status on Linux, else by
    setting it and putting it back (os.umask is process-wide: not atomic against a thread that
    changes the umask at the same instant; covana never does)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike, text: str, *, flag: str = "--out") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_atomic`)."""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    return write_atomic(path, write, flag=flag)


def toml_text(text: str, source: str) -> dict:
    """Parse TOML text; a syntax error is one line naming ``source`` (file name or label)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CovanaValueError(f"{source}: not a valid TOML file ({_one_line(exc)})") from None


def read_toml(path: str | os.PathLike, *, what: str = "file", key: str | None = None) -> dict:
    """Read a TOML file as a dict.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is ("sensor file", "study file", ...), for the messages.
    key : str, optional
        The option or file key that named the file; the messages start with it.

    Raises
    ------
    CovanaValueError
        One line naming the file, when it does not exist, is not a regular file,
        cannot be read, is not UTF-8 text or is not valid TOML.
    """
    head = f"{key}: " if key else ""
    problem = path_problem(path)
    if problem:
        raise CovanaValueError(f"{head}{what}: {problem}")
    path = Path(path)
    if not path.exists():
        raise CovanaValueError(f"{head}{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise CovanaValueError(f"{head}{what} {str(path)!r} is not a file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CovanaValueError(f"{head}{what} {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CovanaValueError(f"{path}: not a valid TOML file (not UTF-8 text: {_one_line(exc)})") from None
    return toml_text(text, str(path))


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (parsers put the offending line under it)."""
    return " ".join(str(exc).split())


def format_table(df, fmt: str, *, float_format: str | None = None) -> str:
    """A DataFrame as text: an aligned table, CSV, JSON records or Markdown.

    CSV and JSON are exact: every float is written by ``repr``, the shortest text that
    reads back as the same double (with Python's ``float``, ``json``, or
    ``pandas.read_csv(..., float_precision="round_trip")``); NaN is an empty CSV field,
    an infinity ``inf``; both are JSON ``null`` (as pandas writes them). Markdown and the
    aligned table are for reading (4 and 6 significant figures).

    Parameters
    ----------
    df : pandas.DataFrame
    fmt : {"table", "csv", "json", "md"}
    float_format : str, optional
        printf format of the floats in CSV; default None, exact (``repr``).
    """
    import pandas as pd

    if fmt == "csv":
        return df.to_csv(index=False, float_format=float_format)
    if fmt == "json":
        return json_records(df) + "\n"
    if fmt == "md":
        return df.to_markdown(index=False, floatfmt=".4g") + "\n"
    with pd.option_context("display.width", 250, "display.max_columns", 60, "display.max_colwidth", 80,
                           "display.float_format", "{:.6g}".format):
        return df.to_string(index=False) + "\n"


def json_records(df) -> str:
    """A DataFrame as one JSON array of records, every float exact (``repr``, which
    ``json.loads`` reads back as the same double; pandas' ``to_json`` keeps at most 15
    digits), NaN and infinities as ``null``, numpy scalars as their Python values."""
    import json
    import math

    def plain(v):
        if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # numpy scalar
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    records = [{str(k): plain(v) for k, v in rec.items()} for rec in df.to_dict(orient="records")]
    return json.dumps(records, separators=(",", ":"), allow_nan=False, default=str)


def csv_text(df, float_format: str | None = None) -> str:
    """``df.to_csv(index=False, float_format=float_format)``, the same text, two to four
    times as fast for a frame of floats (a 43201 x 16 history at %.17g: 0.29 s against
    1.09 s, 0.9 s against 1.8 s on a loaded machine; benchmarks/bench_history.py).

    pandas formats each value in Python; here one printf-style pass formats them all
    (``float_format``, default ``%r``: repr, pandas' own default), and NaN becomes the
    empty field pandas writes.  Other frames (non-float columns, names that need quoting)
    go to pandas.  Lines end in a line feed (written in text mode they become the
    platform's, as pandas writes a file).  The one place the fast path lives (issue 17).
    """
    import re

    import numpy as np
    from pandas.api.types import is_float_dtype

    names = [str(c) for c in df.columns]
    if (len(names) == 0 or not all(is_float_dtype(t) for t in df.dtypes)
            or any(set(c) & set(',"\r\n') or c != c.strip() for c in names)):
        return df.to_csv(index=False, float_format=float_format)
    X = df.to_numpy(dtype=float, na_value=np.nan)
    row = ",".join([float_format or "%r"] * X.shape[1]) + "\n"
    body = (row * X.shape[0]) % tuple(X.ravel().tolist())
    if np.isnan(X).any():
        body = re.sub(r"(?<![^,\n])nan(?![^,\n])", "", body)
    return ",".join(names) + "\n" + body


__all__ = ["FORMATS", "csv_text", "current_umask", "format_table", "json_records", "path_problem", "read_toml",
           "toml_text", "write_atomic", "write_text_atomic"]
