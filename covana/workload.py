"""Work and memory a run needs, estimated before anything is allocated.

A run that cannot fit in memory or would take absurdly long is refused with one
line that names the option that drives it, what the run needs and the limit,
before any array is allocated (issue 9, item 2)::

    --rate-hz: 1e+09 Hz on 'flight' needs 6e+11 samples (873 TiB); at most ~7.9e+06
    fit in the 11 GiB allowed (--max-memory-gb), lower --rate-hz

The estimates are linear in the counts a run is made of (samples, model steps,
output times, Monte Carlo run-samples) with constants measured on the
development machine (2 cores, numpy 2, tracemalloc peaks; see the constants
below).  They are meant to be right within a factor of about two: enough to
tell a run of seconds from one of days, or one that fits in memory from one
that needs terabytes.

Limits
------
memory
    The smallest of :data:`MEMORY_FRACTION` of the memory available now
    (``MemAvailable`` of /proc/meminfo, else ``os.sysconf`` free pages), of the
    cgroup's headroom (``memory.max - memory.current``) and
    :data:`ADDRESS_SPACE_FRACTION` of the address-space headroom (RLIMIT_AS,
    ``ulimit -v``, less the process's virtual size; :func:`memory_headroom`), or
    what the user allows (``max_memory_gb``, the ``--max-memory-gb``
    option).  Not overridable by ``force``: the alternative is a
    ``MemoryError`` or the kernel's out-of-memory killer.
time
    :data:`MAX_SECONDS` (24 h) of estimated work; ``force`` (``--force``) runs
    it anyway.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from covana.errors import CovanaValueError

#: Fraction of the available memory a run may plan to use (the rest: the interpreter,
#: the libraries, numpy temporaries the estimate does not see, other programs).
MEMORY_FRACTION = 0.5
#: Fraction of the address-space headroom (RLIMIT_AS, ``ulimit -v``, less the virtual size)
#: a run may plan to use: the limit is the process's own, not shared with other programs,
#: so more of it than of the machine's memory (the rest: numpy temporaries, the threads'
#: arenas and stacks the estimate does not see).
ADDRESS_SPACE_FRACTION = 0.75
#: Estimated work above which a run is refused unless forced (s): one day.
MAX_SECONDS = 24 * 3600.0
#: Memory assumed when the machine's cannot be read (bytes): 4 GiB.
FALLBACK_MEMORY = 4 * 2**30

#: ``covana trajectory``: peak bytes per sample of the trajectory table (the reference,
#: the ideal IMU and the DataFrame; 1584 B measured on flight at 100 Hz).
TRAJECTORY_BYTES_PER_SAMPLE = 1600.0
#: ``covana trajectory``: seconds per sample, table (29 us) plus CSV (26 us).
TRAJECTORY_SECONDS_PER_SAMPLE = 60e-6

#: Linear analysis: bytes per model step (the grid and its index arrays; 155 B measured
#: over 30 days at rest).  The model of a chunk of steps is bounded by the chunk size.
ANALYSIS_BYTES_PER_STEP = 160.0
#: Linear analysis: fixed memory (a chunk's model and work arrays, the libraries) (bytes).
ANALYSIS_BASE_BYTES = 256 * 2**20
#: Linear analysis: bytes per output time per stored float, peak over the analysis and its
#: sigmas: 2.4 copies of S (n x P), P_noise (J x n x n) and H (12 x n) (17.7 kB measured
#: for fog-910, n = 10, P = 61, J = 2, at 14761 output times at rest, 14.9 kB at 6001
#: moving); 2.5.
ANALYSIS_COPIES_PER_OUTPUT = 2.5
#: Linear analysis: seconds per model step of a moving vehicle (every step differs:
#: its model, the compiled recursions; 90 us measured on flight and ballistic).
SECONDS_PER_MOVING_STEP = 90e-6
#: Linear analysis: seconds per model step at rest (runs of identical steps squared at
#: once; the chunk loop's overhead: 20 us measured over 30 days).
SECONDS_PER_REST_STEP = 20e-6
#: Linear analysis: seconds per output time (it breaks a run of identical steps and is
#: walked in Python; 1.1 ms measured at rest, 0.6 ms moving, with the sigmas).  An evenly
#: sampled history at rest of 128 outputs or more takes the time-invariant path instead
#: (issue 17: 25 to 35 us an output with the sigmas, nav-rlg over 30 days every minute, CPU
#: time), for which this and SECONDS_PER_REST_STEP are upper bounds.
SECONDS_PER_OUTPUT = 1.2e-3

#: Aided analysis (:func:`aided_work`): fixed memory, the libraries and the model of the
#: chunks of steps the engine holds that does not grow with the sources (the nav model,
#: the design's Phi_f and Qd_f; 76 MiB measured with 16 filter states and 61 parameters) (bytes).
AIDED_BASE_BYTES = 128 * 2**20
#: Aided analysis: bytes per joint source (the sensor's noise sources and the measurements)
#: per step of a chunk of the engine's model (its Qa, Gamma, alpha for the chunk composed
#: and the two built ahead: 4.4 kB measured); the chunk is ``AIDED_CHUNK_STEPS`` steps.
AIDED_BYTES_PER_SOURCE_STEP = 5000.0
#: Aided analysis: bytes per joint source per interval between events composed at once in
#: a chunk (its augmented Qx and transition, D, Q M^T, M Q M^T: 9 to 12 kB measured).
AIDED_BYTES_PER_SOURCE_INTERVAL = 12000.0
#: Aided analysis: steps of a chunk (``covana.aided.engine._CHUNK_STEPS``).
AIDED_CHUNK_STEPS = 2048
#: Aided analysis: bytes per measurement update at the peak of planning the events (the
#: reference at every update time, the 12-row output map there, the H rows kept and the
#: engine's schedule entry: 1440 B measured for ZUPT and GNSS at 10 Hz with 36000 and
#: 360000 updates at rest, of which 600 B are kept; before, 1024 B let a 10-day ZUPT run
#: pass and fail on its (updates, 12, 10) output map).
AIDED_BYTES_PER_UPDATE = 1600.0
#: Aided analysis: floats per measurement entry ([[measurement]]) and joint source of the
#: engine's per-measurement maps (L: 3 x na, R: 3 x 3; na = the navigation states + 3);
#: an entry is also a joint source, so they grow as the square of the entries.
AIDED_FLOATS_PER_MEASUREMENT_SOURCE = 3.0 * 13 + 9.0
#: Aided analysis: copies of the outputs (P_out (T, Jt, nf, nf), S (T, nf, P), the design
#: covariance and H) at the peak over the analysis and its true and design sigmas (0.9
#: measured with 6001 and 3601 output times); 1.5.
AIDED_COPIES_PER_OUTPUT = 1.5
#: Aided analysis: seconds per model step, fixed part (the truth's and the design's model,
#: moving or at rest alike: the steps are not squared; 21 us measured with 3 joint sources
#: on flight, 32 us at a 0.01 s step); 25 us.
AIDED_SECONDS_PER_STEP = 25e-6
#: Aided analysis: seconds per model step and joint source (the composition of its 13 x 13
#: augmented blocks; (70 - 21) / 12 = 4.1 us measured); 6 us.
AIDED_SECONDS_PER_STEP_SOURCE = 6e-6
#: Aided analysis: seconds per measurement update, fixed part (the gain, the Joseph update,
#: the event's interval; 83 us measured with 3 joint sources, GNSS at 10 Hz on flight); 60 us.
AIDED_SECONDS_PER_UPDATE = 60e-6
#: Aided analysis: seconds per measurement update and joint source (the event pass's
#: per-source covariance updates; (263 - 83) / 12 = 15 us measured); 20 us.
AIDED_SECONDS_PER_UPDATE_SOURCE = 20e-6
#: Aided analysis: seconds per output time, fixed part and per joint source (the event, the
#: copy of P_out and the true and design sigmas: 0.37 ms measured with 3 joint sources and
#: 3601 output times, 0.3 ms with 15 and 601, 0.93 ms with 15 and 6001: the sigmas grow a
#: little faster than the outputs); 0.1 ms + 0.1 ms a source.
AIDED_SECONDS_PER_OUTPUT = 0.1e-3
AIDED_SECONDS_PER_OUTPUT_SOURCE = 0.1e-3

#: Monte Carlo: seconds per run and IMU sample, per worker process (1000 flight runs of
#: 60001 samples at 100 Hz took 115 s on 2 processes).
MC_SECONDS_PER_RUN_SAMPLE = 4e-6


def format_bytes(n: float) -> str:
    """A byte count with a binary prefix, 3 significant digits: ``format_bytes(4.4e12) == '4 TiB'``."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def format_seconds(s: float) -> str:
    """A duration in the largest unit that keeps it >= 1: '3.2 h', '12 days'."""
    s = float(s)
    for unit, k in (("years", 365.25 * 86400), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= k:
            return f"{s / k:.3g} {unit}"
    return f"{s:.3g} s"


#: The files the memory is read from; module attributes so that a test can point them at
#: files of its own (``monkeypatch.setattr(workload, "MEMINFO", ...)``).
MEMINFO = "/proc/meminfo"
#: The process's status (``VmSize``: its virtual size, what RLIMIT_AS bounds).
PROC_STATUS = "/proc/self/status"
#: Fallback for the virtual size: the first field of statm, in pages.
PROC_STATM = "/proc/self/statm"
#: The process's control groups (``0::/path`` for cgroup v2, ``N:memory:/path`` for v1).
PROC_CGROUP = "/proc/self/cgroup"
#: Where the control groups are mounted.
CGROUP_ROOT = "/sys/fs/cgroup"
#: A cgroup limit at or above this is "no limit" (v1 writes 2^63 rounded to a page).
_NO_LIMIT = 2**60


def _read(path: str) -> str | None:
    try:
        with open(path, encoding="ascii", errors="replace") as fh:
            return fh.read()
    except OSError:
        return None


def _meminfo_available():
    text = _read(MEMINFO)
    if text is None:
        return None
    for line in text.splitlines():
        if line.startswith("MemAvailable:"):
            try:
                return int(line.split()[1]) * 1024
            except (ValueError, IndexError):
                return None
    return None


def virtual_size() -> int | None:
    """The process's virtual size now (bytes): ``VmSize`` of /proc/self/status, else the
    first field of /proc/self/statm; None when neither can be read."""
    text = _read(PROC_STATUS)
    if text is not None:
        for line in text.splitlines():
            if line.startswith("VmSize:"):
                try:
                    return int(line.split()[1]) * 1024
                except (ValueError, IndexError):
                    break
    text = _read(PROC_STATM)
    try:
        return int(text.split()[0]) * os.sysconf("SC_PAGE_SIZE") if text else None
    except (ValueError, IndexError, OSError, AttributeError):
        return None


def _address_space_headroom():
    """RLIMIT_AS's soft limit less the virtual size (bytes, >= 0); None without a limit."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = virtual_size()
    return max(0, int(soft) - (used or 0))


def _cgroup_dirs():
    """(version, folder) of the process's memory cgroup and its ancestors, deepest first."""
    text = _read(PROC_CGROUP) or ""
    out = []
    for line in text.splitlines():
        parts = line.strip().split(":", 2)
        if len(parts) != 3:
            continue
        hid, controllers, rel = parts
        if hid == "0" and controllers == "":
            version, base = 2, CGROUP_ROOT
        elif "memory" in controllers.split(","):
            version, base = 1, os.path.join(CGROUP_ROOT, "memory")
        else:
            continue
        rel = rel.strip().strip("/")
        pieces = rel.split("/") if rel else []
        for k in range(len(pieces), -1, -1):
            out.append((version, os.path.join(base, *pieces[:k])))
    # no /proc/self/cgroup (or a path not mounted here): the mount points themselves
    out += [(2, CGROUP_ROOT), (1, os.path.join(CGROUP_ROOT, "memory"))]
    return list(dict.fromkeys(out))


def _cgroup_headroom():
    """The smallest ``memory.max - memory.current`` (v2) or ``memory.limit_in_bytes -
    memory.usage_in_bytes`` (v1) over the process's memory cgroup and its ancestors
    (bytes, >= 0); None when no limit is set or none can be read."""
    best = None
    for version, folder in _cgroup_dirs():
        names = ("memory.max", "memory.current") if version == 2 else ("memory.limit_in_bytes",
                                                                        "memory.usage_in_bytes")
        limit = _read(os.path.join(folder, names[0]))
        if limit is None:
            continue
        limit = limit.strip()
        if not limit.isdigit() or int(limit) >= _NO_LIMIT:
            continue  # "max", or v1's "no limit"
        usage = (_read(os.path.join(folder, names[1])) or "0").strip()
        room = max(0, int(limit) - (int(usage) if usage.isdigit() else 0))
        best = room if best is None else min(best, room)
    return best


@dataclass(frozen=True)
class Headroom:
    """The memory a run may plan to use now, and what sets it.

    Attributes
    ----------
    bytes : float
        The limit: :data:`MEMORY_FRACTION` of the memory available, or
        :data:`ADDRESS_SPACE_FRACTION` of the address-space headroom, the smaller.
    source : str
        "the available memory", "the cgroup's memory limit" or "the address-space limit
        (ulimit -v)", for messages.
    """

    bytes: float
    source: str


def _machine_memory():
    """(bytes, source) of the machine's memory available now: ``MemAvailable`` (else the
    free pages of ``os.sysconf``), capped by the cgroup's headroom; None when unknown."""
    avail = _meminfo_available()
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    cgroup = _cgroup_headroom()
    if cgroup is not None and (avail is None or cgroup < avail):
        return int(cgroup), "the cgroup's memory limit"
    return (None, None) if avail is None else (int(avail), "the available memory")


def available_memory() -> int:
    """Bytes of memory available to a new allocation now, shared with every other program:
    the smaller of ``MemAvailable`` of /proc/meminfo (else ``os.sysconf`` free pages) and the
    cgroup's headroom (``memory.max - memory.current``, v1 ``limit_in_bytes -
    usage_in_bytes``, over the process's cgroup and its ancestors); :data:`FALLBACK_MEMORY`
    when none can be read.  The process's own address-space limit is
    :func:`address_space_headroom`; :func:`memory_limit` takes both."""
    b, _ = _machine_memory()
    return int(FALLBACK_MEMORY) if b is None else b


def address_space_headroom() -> int | None:
    """What RLIMIT_AS (``ulimit -v``) leaves this process: its soft limit less the virtual
    size now (bytes, >= 0); None without a limit."""
    return _address_space_headroom()


def memory_headroom() -> Headroom:
    """The memory a run may plan to use and what sets it: the smallest of
    :data:`MEMORY_FRACTION` of :func:`available_memory` (the machine's, capped by the
    cgroup's) and :data:`ADDRESS_SPACE_FRACTION` of :func:`address_space_headroom`."""
    _, source = _machine_memory()
    limit = Headroom(MEMORY_FRACTION * available_memory(), source or "the assumed memory (none could be read)")
    room = address_space_headroom()
    if room is not None and ADDRESS_SPACE_FRACTION * room < limit.bytes:
        limit = Headroom(ADDRESS_SPACE_FRACTION * room, "the address-space limit (ulimit -v)")
    return limit


def memory_limit(max_memory_gb: float | None = None) -> float:
    """The bytes a run may plan to use: ``max_memory_gb`` GiB when given, else
    :func:`memory_headroom`."""
    if max_memory_gb is not None:
        if not (math.isfinite(max_memory_gb) and max_memory_gb > 0):
            raise CovanaValueError(f"--max-memory-gb: expected a positive number of GiB, found {max_memory_gb!r}")
        return float(max_memory_gb) * 2**30
    return memory_headroom().bytes


def _limit_source() -> str:
    """What sets the default memory limit, for messages: "50 % of the available memory",
    or of what a lower cgroup or address-space limit leaves."""
    h = memory_headroom()
    fraction = ADDRESS_SPACE_FRACTION if h.source.startswith("the address-space") else MEMORY_FRACTION
    what = h.source if h.source.startswith(("the available", "the assumed")) else f"what {h.source} leaves"
    return f"{100 * fraction:g} % of {what}"


@dataclass(frozen=True)
class Workload:
    """What a run needs: ``count`` units of ``per_unit_bytes`` each on top of ``fixed_bytes``.

    Attributes
    ----------
    what : str
        The run, for messages ("1e+09 Hz on 'flight'").
    unit : str
        What ``count`` counts ("samples", "model steps", "output times").
    count : float
        The number of those units (the driver of the memory).
    per_unit_bytes : float
        Memory per unit.
    fixed_bytes : float
        Memory that does not grow with ``count``.
    seconds : float
        Estimated work (s, wall time).
    """

    what: str
    unit: str
    count: float
    per_unit_bytes: float
    fixed_bytes: float
    seconds: float

    @property
    def bytes(self) -> float:
        """Estimated peak memory."""
        return self.fixed_bytes + self.count * self.per_unit_bytes


def check(work: Workload, *, option: str, advice: str, max_memory_gb: float | None = None,
          force: bool = False, memory_note: str | None = "--max-memory-gb sets it",
          force_note: str | None = "or give --force to run it anyway") -> Workload:
    """Refuse ``work`` when it does not fit in memory or takes longer than :data:`MAX_SECONDS`.

    Parameters
    ----------
    work : Workload
    option : str
        The option that drives the run's size ("--rate-hz"); the message starts with it.
    advice : str
        What to change ("lower --rate-hz").
    max_memory_gb : float, optional
        The memory allowed (GiB); default :func:`memory_limit`.
    force : bool
        Run work longer than :data:`MAX_SECONDS` anyway (memory is never forced).
    memory_note, force_note : str or None
        How the caller's user changes the memory limit and forces a long run (the CLI's
        options by default; None leaves the hint out, as the GUI, which has neither).

    Raises
    ------
    CovanaValueError
        One line: the option, the need, the limit and the advice.
    """
    limit = memory_limit(max_memory_gb)
    if work.bytes > limit:
        fit = max(0.0, (limit - work.fixed_bytes) / work.per_unit_bytes) if work.per_unit_bytes > 0 else 0.0
        allowed = "set by --max-memory-gb" if max_memory_gb is not None else \
            _limit_source() + (f"; {memory_note}" if memory_note else "")
        raise CovanaValueError(
            f"{option}: {work.what} needs {work.count:.3g} {work.unit} ({format_bytes(work.bytes)}); "
            f"at most ~{fit:.2g} fit in the {format_bytes(limit)} allowed ({allowed}), {advice}")
    if work.seconds > MAX_SECONDS and not force:
        raise CovanaValueError(
            f"{option}: {work.what} needs {work.count:.3g} {work.unit}, about {format_seconds(work.seconds)} "
            f"of work (the limit is {format_seconds(MAX_SECONDS)}); {advice}"
            + (f", {force_note}" if force_note else ""))
    return work


def trajectory_work(what: str, duration_s: float, rate_hz: float) -> Workload:
    """``covana trajectory``: duration x rate + 1 samples of
    :data:`TRAJECTORY_BYTES_PER_SAMPLE` and :data:`TRAJECTORY_SECONDS_PER_SAMPLE`."""
    n = math.floor(duration_s * rate_hz) + 1.0
    return Workload(what, "samples", n, TRAJECTORY_BYTES_PER_SAMPLE, 0.0, n * TRAJECTORY_SECONDS_PER_SAMPLE)


def analysis_work(what: str, duration_s: float, dt_s: float, n_outputs: int, *, moving: bool,
                  n_states: int, n_params: int, n_noise: int) -> Workload:
    """A linear analysis of K model steps and T output times.

    K = ceil(duration / dt) + T.  Memory::

        ANALYSIS_BASE_BYTES + K ANALYSIS_BYTES_PER_STEP + T 8 c (n P + J n^2 + 12 n)

    (c = :data:`ANALYSIS_COPIES_PER_OUTPUT`, n states, P parameters, J noise
    sources); work ``K SECONDS_PER_MOVING_STEP`` (or ``SECONDS_PER_REST_STEP``)
    ``+ T SECONDS_PER_OUTPUT``.  The workload is counted in the unit whose memory
    dominates ("model steps" or "output times"), the other part is fixed.
    """
    grid = float(math.ceil(duration_s / dt_s))
    steps = grid + n_outputs  # every output time is a node of the model grid
    per_out = 8.0 * ANALYSIS_COPIES_PER_OUTPUT * (n_states * n_params + n_noise * n_states**2 + 12 * n_states)
    seconds = steps * (SECONDS_PER_MOVING_STEP if moving else SECONDS_PER_REST_STEP) + n_outputs * SECONDS_PER_OUTPUT
    if grid * ANALYSIS_BYTES_PER_STEP >= n_outputs * per_out:
        return Workload(what, "model steps", steps, ANALYSIS_BYTES_PER_STEP,
                        ANALYSIS_BASE_BYTES + n_outputs * per_out, seconds)
    return Workload(what, "output times", float(n_outputs), per_out + ANALYSIS_BYTES_PER_STEP,
                    ANALYSIS_BASE_BYTES + grid * ANALYSIS_BYTES_PER_STEP, seconds)


def aided_work(what: str, duration_s: float, dt_s: float, n_outputs: int, n_updates: int, *, n_nav: int,
               n_filter: int, n_params: int, n_sources: int, n_events: int | None = None,
               by: str = "memory", n_measurements: int = 0) -> Workload:
    """An aided analysis (:func:`covana.aided.closed_loop.analyse_aided`) of K model steps,
    U measurement updates and T output times.

    K = ceil(duration / dt) + T, Jt = ``n_sources`` joint sources (the sensor's noise
    sources and the measurements), nf = ``n_filter`` filter states, P parameters.  Memory::

        AIDED_BASE_BYTES + Jt C (AIDED_BYTES_PER_SOURCE_STEP + s AIDED_BYTES_PER_SOURCE_INTERVAL)
        + K ANALYSIS_BYTES_PER_STEP + U AIDED_BYTES_PER_UPDATE
        + 8 M Jt AIDED_FLOATS_PER_MEASUREMENT_SOURCE
        + T 8 c (Jt nf^2 + nf P + nf^2 + (12 + nf - n_nav) nf)

    (C = :data:`AIDED_CHUNK_STEPS` or K when fewer, M = ``n_measurements`` entries, s = the share of a chunk's steps that end an
    interval: events (updates, outputs, at least one a 16 steps) over K;
    c = :data:`AIDED_COPIES_PER_OUTPUT`); work::

        K (AIDED_SECONDS_PER_STEP + Jt AIDED_SECONDS_PER_STEP_SOURCE)
        + U (AIDED_SECONDS_PER_UPDATE + Jt AIDED_SECONDS_PER_UPDATE_SOURCE)
        + T (AIDED_SECONDS_PER_OUTPUT + Jt AIDED_SECONDS_PER_OUTPUT_SOURCE)

    Parameters
    ----------
    n_events : int, optional
        Distinct event times (updates and outputs); default U + T (an upper bound).
    n_measurements : int
        The aiding's measurement entries (each a joint source too: its maps grow as M Jt).
    by : {"memory", "seconds"}
        Count the workload in the unit ("model steps", "measurement updates" or
        "output times") whose memory, or whose work, is the largest; the other parts
        are fixed memory.
    """
    if by not in ("memory", "seconds"):
        raise CovanaValueError(f"by: expected 'memory' or 'seconds', found {by!r}")
    grid = float(math.ceil(duration_s / dt_s))
    steps = grid + n_outputs
    Jt, nf, P = float(n_sources), float(n_filter), float(n_params)
    events = float(n_updates + n_outputs if n_events is None else n_events)
    share = min(1.0, max(events, steps / 16.0) / max(steps, 1.0))
    chunk = min(float(AIDED_CHUNK_STEPS), steps) * Jt * (AIDED_BYTES_PER_SOURCE_STEP
                                                         + share * AIDED_BYTES_PER_SOURCE_INTERVAL)
    chunk += 8.0 * n_measurements * Jt * AIDED_FLOATS_PER_MEASUREMENT_SOURCE
    per_out = 8.0 * AIDED_COPIES_PER_OUTPUT * (Jt * nf**2 + nf * P + nf**2 + (12 + nf - n_nav) * nf)
    mem = {"model steps": (steps, ANALYSIS_BYTES_PER_STEP),
           "measurement updates": (float(n_updates), AIDED_BYTES_PER_UPDATE),
           "output times": (float(n_outputs), per_out)}
    sec = {"model steps": steps * (AIDED_SECONDS_PER_STEP + Jt * AIDED_SECONDS_PER_STEP_SOURCE),
           "measurement updates": n_updates * (AIDED_SECONDS_PER_UPDATE + Jt * AIDED_SECONDS_PER_UPDATE_SOURCE),
           "output times": n_outputs * (AIDED_SECONDS_PER_OUTPUT + Jt * AIDED_SECONDS_PER_OUTPUT_SOURCE)}
    if by == "memory":
        unit = max(mem, key=lambda u: mem[u][0] * mem[u][1])
    else:
        unit = max(sec, key=sec.get)
    count, per_unit = mem[unit]
    fixed = AIDED_BASE_BYTES + chunk + sum(c * b for u, (c, b) in mem.items() if u != unit)
    return Workload(what, unit, count, per_unit, fixed, sum(sec.values()))


__all__ = ["ADDRESS_SPACE_FRACTION", "Headroom", "MAX_SECONDS", "MEMORY_FRACTION", "Workload", "aided_work", "analysis_work", "available_memory",
           "address_space_headroom", "check", "format_bytes", "format_seconds", "memory_headroom", "memory_limit", "trajectory_work",
           "virtual_size"]
