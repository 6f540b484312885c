"""Campaigns that survive faults (issue 9, item 5).

* A Dask worker killed (SIGKILL, by its PID) while it runs a task: the scheduler
  runs the lost task again on the other worker and the campaign ends with the
  numbers of an undisturbed run, bit for bit.
* ``checkpoint=``: every finished chunk is saved; a campaign interrupted by
  KeyboardInterrupt (serially and in local processes) or by a crash resumes with
  the same folder, runs only the missing chunks and gives the numbers of an
  uninterrupted run, bit for bit.  A folder of another campaign is refused with the
  setting that differs; a damaged chunk file is found and run again; an interrupt
  in the middle of writing a chunk leaves no partial file.

The reference in every test is a campaign run without any fault (no checkpoint,
serially): the truth does not come from the code path under test.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from covana.errors import CovanaValueError
from covana.lincov.propagate import QUANTITIES
from covana.montecarlo import campaign as cm
from covana.montecarlo import checkpoint as ck
from covana.montecarlo.campaign import Campaign, run_campaign
from covana.sensors.catalogue import load_sensor

#: A small campaign: 10 s of the ballistic boost at 25 Hz, 230 runs = 9 chunks of 25 and one of 5.
SMALL = Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=25.0, duration_s=10.0)
N_SMALL = 230
SEED = 21


def same(a, b) -> bool:
    """Bit for bit: both are this machine's computation of the same seeded chunks (in another
    process, batch or order, or read back from a checkpoint); never numbers from another machine."""
    return all(np.array_equal(a.errors[q], b.errors[q], equal_nan=True) for q in QUANTITIES)


@pytest.fixture(scope="module")
def reference():
    """The undisturbed campaign: serial, no checkpoint."""
    return run_campaign(SMALL, N_SMALL, seed=SEED, workers=1)


def chunk_files(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("chunk-"))


class Interrupt:
    """A stand-in for run_chunks that counts the chunks it runs and raises `exc` on call `at`."""

    def __init__(self, monkeypatch, at=None, exc=KeyboardInterrupt):
        self.calls, self.chunks, self.at, self.exc = 0, 0, at, exc
        self.real = cm.run_chunks
        monkeypatch.setattr(cm, "run_chunks", self)

    def __call__(self, campaign, seeds, sizes, **kw):
        self.calls += 1
        if self.calls == self.at:
            raise self.exc("interrupted by the test")
        self.chunks += len(sizes)
        return self.real(campaign, seeds, sizes, **kw)


# -- checkpoints ------------------------------------------------------------------------
@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupted_campaign_resumes_running_only_the_missing_chunks(tmp_path, monkeypatch, reference, exc):
    """Serially the chunks run in groups of 4: an interrupt (or a crash) at the second group
    leaves chunks 0-3 saved; the resumed campaign runs the other 6 and equals the undisturbed
    one bit for bit."""
    folder = tmp_path / "ck"
    first = Interrupt(monkeypatch, at=2, exc=exc)
    with pytest.raises(exc):
        run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    assert first.chunks == 4
    assert chunk_files(folder) == [f"chunk-{i:06d}.npz" for i in range(4)]
    assert (folder / ck.MANIFEST).is_file()

    again = Interrupt(monkeypatch)
    resumed = run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    assert again.chunks == 6
    assert resumed.info["chunks_run"] == 6 and resumed.info["chunks_loaded"] == 4
    assert resumed.info["damaged"] == []
    assert same(resumed, reference)
    assert len(chunk_files(folder)) == 10

    done = Interrupt(monkeypatch)  # complete: nothing runs
    assert same(run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder), reference)
    assert done.chunks == 0


def test_interrupt_in_local_processes_then_resume(tmp_path, reference):
    """With 2 local processes a KeyboardInterrupt in the parent (here from the progress
    callback, after the first group is saved) ends the campaign promptly; the resumed
    campaign runs only the chunks not saved and equals the undisturbed one."""
    folder = tmp_path / "ck"
    seen = []

    def stop(done, total):
        seen.append(done)
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_campaign(SMALL, N_SMALL, seed=SEED, workers=2, checkpoint=folder, progress=stop)
    assert time.perf_counter() - t0 < 60  # the pending groups were cancelled, not waited for
    saved = len(chunk_files(folder))
    assert len(seen) == 1 and saved == seen[0] // 25 + (seen[0] % 25 > 0) and 0 < saved < 10
    resumed = run_campaign(SMALL, N_SMALL, seed=SEED, workers=2, checkpoint=folder)
    assert resumed.info["chunks_loaded"] == saved and resumed.info["chunks_run"] == 10 - saved
    assert same(resumed, reference)


SIGINT_SCRIPT = """
import signal, sys
from covana.montecarlo.campaign import Campaign, run_campaign
from covana.sensors.catalogue import load_sensor
signal.signal(signal.SIGINT, signal.default_int_handler)
c = Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=25.0, duration_s=10.0)
run_campaign(c, int(sys.argv[2]), seed=int(sys.argv[3]), workers=2, checkpoint=sys.argv[1],
             progress=lambda done, total: print(done, flush=True))
print("finished", flush=True)
"""


def test_sigint_to_a_real_process_then_resume(tmp_path):
    """A real SIGINT to a process running a checkpointed campaign on 2 local processes (sent
    when the first group is saved): it stops, leaves only whole chunk files and no worker
    behind; the campaign resumed here equals the undisturbed one."""
    import subprocess
    import sys

    psutil = pytest.importorskip("psutil")
    folder, n = tmp_path / "ck", 2000  # 80 chunks in 20 groups
    proc = subprocess.Popen([sys.executable, "-c", SIGINT_SCRIPT, str(folder), str(n), str(SEED)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        first = proc.stdout.readline()
        children = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert first.strip().isdigit(), (first, err)
    assert children  # the worker processes, which must not outlive the interrupt
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, alive
    assert "finished" not in out and proc.returncode != 0 and "KeyboardInterrupt" in err
    names = sorted(p.name for p in folder.iterdir())
    assert all(x == ck.MANIFEST or (x.startswith("chunk-") and x.endswith(".npz")) for x in names), names
    saved = len(names) - 1
    assert 4 <= saved < 80, saved
    resumed = run_campaign(SMALL, n, seed=SEED, workers=1, checkpoint=folder)
    assert resumed.info["chunks_loaded"] == saved and resumed.info["damaged"] == []
    assert same(resumed, run_campaign(SMALL, n, seed=SEED, workers=1))


def test_interrupt_while_writing_a_chunk_leaves_no_partial_file(tmp_path, monkeypatch, reference):
    """KeyboardInterrupt half-way through writing chunk 2: chunks 0 and 1 are whole, no file of
    chunk 2 (nor a temporary one) is left, and the resumed campaign is the undisturbed one."""
    folder = tmp_path / "ck"
    real = ck._write_chunk
    writes = []

    def half_then_interrupt(fh, arrays):
        writes.append(1)
        if len(writes) == 3:
            import io

            buf = io.BytesIO()
            real(buf, arrays)
            fh.write(buf.getvalue()[: len(buf.getvalue()) // 2])
            fh.flush()
            raise KeyboardInterrupt
        real(fh, arrays)

    monkeypatch.setattr(ck, "_write_chunk", half_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    monkeypatch.setattr(ck, "_write_chunk", real)
    assert sorted(p.name for p in folder.iterdir()) == sorted([ck.MANIFEST, "chunk-000000.npz", "chunk-000001.npz"])
    store = ck.Checkpoint(folder, ck.manifest(SMALL, cm._grid(SMALL).sources, SEED, cm.CHUNK_RUNS))
    for i in (0, 1):
        assert store.load(i, 25) is not None
    resumed = run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    assert resumed.info["chunks_loaded"] == 2 and same(resumed, reference)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "flipped byte", "other chunk"])
def test_damaged_chunk_file_is_found_and_run_again(tmp_path, reference, damage):
    folder = tmp_path / "ck"
    run_campaign(SMALL, 50, seed=SEED, workers=1, checkpoint=folder)  # chunks 0 and 1
    p = folder / "chunk-000001.npz"
    data = p.read_bytes()
    if damage == "truncated":
        p.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        p.write_bytes(b"not a zip file")
    elif damage == "flipped byte":  # inside the first array's data: the zip CRC fails
        b = bytearray(data)
        b[200] ^= 0xFF
        p.write_bytes(bytes(b))
    else:
        p.write_bytes((folder / "chunk-000000.npz").read_bytes())
    resumed = run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    assert resumed.info["damaged"] == [1]
    assert resumed.info["chunks_loaded"] == 1 and resumed.info["chunks_run"] == 9
    assert same(resumed, reference)


@pytest.mark.parametrize("change, key", [
    (dict(seed=22), "seed"),
    (dict(campaign=Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=50.0, duration_s=10.0)),
     "rate_hz"),
    (dict(campaign=Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 8.0), rate_hz=25.0, duration_s=10.0)),
     "times_s"),
    (dict(campaign=Campaign("ballistic", load_sensor("dtg-t100").scaled(0.5), (5.0, 10.0), rate_hz=25.0,
                            duration_s=10.0)), "sensor.parameters."),
    (dict(campaign=Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=25.0, duration_s=10.0,
                            baro_tau_s=None)), "baro_tau_s"),
])
def test_checkpoint_of_another_campaign_is_refused(tmp_path, change, key):
    folder = tmp_path / "ck"
    run_campaign(SMALL, 30, seed=SEED, workers=1, checkpoint=folder)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    campaign = change.get("campaign", SMALL)
    with pytest.raises(CovanaValueError) as err:
        run_campaign(campaign, 30, seed=change.get("seed", SEED), workers=1, checkpoint=folder)
    msg = str(err.value)
    assert msg.startswith("--checkpoint:") and key in msg and "\n" not in msg, msg
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # nothing touched


def test_more_runs_extend_a_checkpoint(tmp_path):
    """Chunk i's seed does not depend on the number of chunks: a campaign of 260 runs on the
    folder of 230 loads the 9 full chunks and runs the last two (the old last chunk had 5 runs)."""
    folder = tmp_path / "ck"
    run_campaign(SMALL, N_SMALL, seed=SEED, workers=1, checkpoint=folder)
    more = run_campaign(SMALL, 260, seed=SEED, workers=1, checkpoint=folder)
    assert more.info["chunks_loaded"] == 9 and more.info["chunks_run"] == 2
    assert same(more, run_campaign(SMALL, 260, seed=SEED, workers=1))


def test_checkpoint_folder_must_be_a_checkpoint(tmp_path):
    other = tmp_path / "notes"
    other.mkdir()
    (other / "readme.txt").write_text("mine")
    with pytest.raises(CovanaValueError, match="not empty and has no manifest.json"):
        run_campaign(SMALL, 30, seed=SEED, workers=1, checkpoint=other)
    assert sorted(p.name for p in other.iterdir()) == ["readme.txt"]
    with pytest.raises(CovanaValueError, match="expected a folder, found the file"):
        run_campaign(SMALL, 30, seed=SEED, workers=1, checkpoint=other / "readme.txt")
    with pytest.raises(CovanaValueError, match="does not exist"):
        run_campaign(SMALL, 30, seed=SEED, workers=1, checkpoint=tmp_path / "no" / "such")


# -- a Dask worker killed half-way ------------------------------------------------------------
@pytest.mark.slow  # a Dask cluster with a worker killed half-way (about 35 s, 60 s in CI); the default run keeps Dask equals local (test_montecarlo, test_aiding_file)
def test_dask_campaign_survives_a_killed_worker():
    """2 worker processes of 1 thread; 4 tasks of ~1-2 s each.  Once the first task is done,
    the worker running another task is killed (SIGKILL by its PID).  The scheduler notices,
    the nanny starts a new worker, the lost task runs again, and the numbers are those of
    the undisturbed serial campaign, bit for bit."""
    from distributed import Client, LocalCluster

    c = Campaign("flight", load_sensor("fog-910"), (30.0, 60.0), rate_hz=50.0, duration_s=60.0)
    n = 400  # 16 chunks in 4 tasks of 100 runs
    undisturbed = run_campaign(c, n, seed=3, workers=1)
    first_done = threading.Event()
    out = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        assert len(pids) == 2 and os.getpid() not in pids.values()

        def campaign():
            try:
                out["result"] = run_campaign(c, n, seed=3, scheduler=client,
                                             progress=lambda done, total: first_done.set())
            except BaseException as exc:  # noqa: BLE001 - reported by the test thread below
                out["error"] = exc

        thread = threading.Thread(target=campaign, daemon=True)
        thread.start()
        assert first_done.wait(90), "no task finished in 90 s"
        victim, lost = None, ()
        t_end = time.monotonic() + 30
        while victim is None and time.monotonic() < t_end:
            busy = [(addr, keys) for addr, keys in client.processing().items() if keys and addr in pids]
            victim, lost = busy[0] if busy else (None, ())
            if victim is None:
                time.sleep(0.05)
        assert victim is not None, "no worker was running a task after the first finished"
        os.kill(pids[victim], signal.SIGKILL)
        thread.join(120)
        assert not thread.is_alive(), "the campaign did not finish within 120 s of the kill"
        with pytest.raises(ProcessLookupError):
            os.kill(pids[victim], 0)  # that worker is gone
        # the scheduler's record of the task it was running: lost with the worker, run again
        story = [s[1:3] for s in cluster.scheduler.story(lost[0])]
        assert ("processing", "released") in story, story
        # run again: a second transition to processing, then memory (the key may be forgotten
        # afterwards, once the campaign has its result: a fast campaign releases it first)
        runs = [i for i, t in enumerate(story) if t[1] == "processing"]
        assert len(runs) >= 2 and ("processing", "memory") in story[runs[1]:], story
    assert "error" not in out, out.get("error")
    assert same(out["result"], undisturbed)
