"""Faults: sweeps killed at random points and resumed, concurrent runs, a full disk (issue #16, cases 1, 5).

The sweeps run in child processes (``python -c DRIVER``) on a small quasi-steady model; the
parent kills them with SIGKILL or SIGINT after a random number of finished points, resumes and
checks that every point written before the kill is still there, unchanged, and that the final
file has every point exactly once.
"""
from __future__ import annotations

import csv
import errno
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from helisym.analysis import sweep as sw
from helisym.analysis.sweep import KEY_COLUMNS, read_sweep, run_sweep, sweep_grid
from helisym.cli import main
from helisym.io import LOCK_NAME, OutputDir, OutputLock, OutputLockedError, atomic_write_text

OPTS = {"aero": "quasi_steady", "n_modes": 3, "n_aero_stations": 8}
# 13 speeds x 3 weights, and the driver spends ROW_S per written row (``on_point``): two kills at
# random moments (at most a few rows each) cannot let the sweep finish, however fast the machine
SPEEDS = [60.0 + 7.5 * k for k in range(13)]
WEIGHTS = [14000.0, 16000.0, 18000.0]
ROW_S = 0.05

# The driver takes SIGINT as a terminal's ctrl-C (Python's own handler): a child inherits an
# ignored SIGINT from a test run started as a background job of a non-interactive shell.
DRIVER = textwrap.dedent("""
    import signal
    import sys
    import time
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from helisym.analysis.sweep import run_sweep, sweep_grid
    out, workers = sys.argv[1], int(sys.argv[2])
    pts = sweep_grid({speeds!r}, weight_lb={weights!r})
    run_sweep(pts, model_options={opts!r}, out=out, workers=workers, on_point=lambda row: time.sleep({row_s!r}))
""").format(speeds=SPEEDS, weights=WEIGHTS, opts=OPTS, row_s=ROW_S)


def start(out: Path, workers: int = 0) -> subprocess.Popen:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-c", DRIVER, str(out), str(workers)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def rows_on_disk(out: Path) -> list[list[str]]:
    """Complete data rows of a sweep file (a partial last line excluded)."""
    if not out.exists():
        return []
    text = out.read_text()
    lines = text.split("\n")[2:-1] if text.endswith("\n") else text.split("\n")[2:-1]
    return list(csv.reader(lines))


def wait_rows(out: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while len(rows_on_disk(out)) < n:
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert time.monotonic() - t0 < timeout, "the sweep made no progress"
        time.sleep(0.02)


def keys_of(rows) -> list[tuple]:
    return [tuple(round(float(v), 9) for v in r[:len(KEY_COLUMNS)]) for r in rows]


@pytest.mark.parametrize("sig, seed", [(signal.SIGKILL, 1), (signal.SIGINT, 2), (signal.SIGKILL, 3)])
def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path, sig, seed):
    rng = random.Random(seed)
    out = tmp_path / "margins.csv"
    n_total = len(SPEEDS) * len(WEIGHTS)
    before: list[list[str]] = []
    for round_ in range(2):                                   # killed twice, at random points
        proc = start(out)
        k = len(before) + rng.randint(1, 3)
        wait_rows(out, k, proc)
        time.sleep(rng.uniform(0.0, 0.3))                     # anywhere in the next point, or a write
        proc.send_signal(sig)
        proc.wait(30)
        now = rows_on_disk(out)
        assert now[:len(before)] == before                    # nothing finished earlier was lost or changed
        assert len(set(keys_of(now))) == len(now)             # no duplicate
        before = now
    assert len(before) < n_total
    # resume in this process: only the missing points are solved
    t = run_sweep(sweep_grid(SPEEDS, weight_lb=WEIGHTS), model_options=OPTS, out=out, workers=0)
    assert t.n_skipped == len(before) and t.n_computed == n_total - len(before)
    final = rows_on_disk(out)
    assert final[:len(before)] == before
    assert len(final) == n_total and len(set(keys_of(final))) == n_total
    assert all(r["status"] == "ok" for r in read_sweep(out).rows)


def test_a_sigint_that_casadi_turns_into_an_error_stops_the_sweep(tmp_path, monkeypatch):
    """A SIGINT that lands while CasADi's SWIG layer converts arguments is dropped there, or comes
    out as ``NotImplementedError`` ("Wrong number or type of arguments"): a killed sweep above once
    took it for a failed point and finished all 39. The sweep must stop at once, with nothing of
    the interrupted point written, and resume from where it stopped."""
    real = sw._model_and_system
    calls = []

    def casadi_like(spec, point, prebuilt=None):
        calls.append(point.key)
        if len(calls) == 2:
            try:
                signal.raise_signal(signal.SIGINT)       # the handler raises before this returns
            except KeyboardInterrupt:
                pass                                     # ... and CasADi swallows it
            raise NotImplementedError("Wrong number or type of arguments for overloaded function 'plus'")
        return real(spec, point, prebuilt)

    monkeypatch.setattr(sw, "_model_and_system", casadi_like)
    out = tmp_path / "margins.csv"
    grid = sweep_grid(SPEEDS[:3], weight_lb=WEIGHTS[:1])
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)   # CI may start with it ignored
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(grid, model_options=OPTS, out=out, workers=0)
    finally:
        signal.signal(signal.SIGINT, inherited)
    rows = rows_on_disk(out)
    assert len(calls) == 2 and len(rows) == 1                 # the first point, and nothing after
    assert read_sweep(out).rows[0]["status"] == "ok"
    t = run_sweep(grid, model_options=OPTS, out=out, workers=0)
    assert t.n_skipped == 1 and t.n_computed == 2 and all(r["status"] == "ok" for r in t.rows)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid and b"spawn_main" in cmd:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_pool_workers_exit_with_a_killed_parent(tmp_path):
    out = tmp_path / "margins.csv"
    proc = start(out, workers=2)
    try:
        t0 = time.monotonic()
        while len(_children(proc.pid)) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() - t0 < 60
            time.sleep(0.05)
        workers = _children(proc.pid)
        wait_rows(out, 1, proc)                                # the workers are busy with trims
        proc.kill()
        proc.wait(10)
        t0 = time.monotonic()
        while any(_alive(p) for p in workers) and time.monotonic() - t0 < 3:
            time.sleep(0.05)
        assert not [p for p in workers if _alive(p)], "workers outlived their killed parent"
    finally:
        if proc.poll() is None:
            proc.kill()
    # and the sweep resumes from what the killed pool had written
    n = len(rows_on_disk(out))
    t = run_sweep(sweep_grid(SPEEDS, weight_lb=WEIGHTS), model_options=OPTS, out=out, workers=0)
    assert t.n_skipped == n and len(set(keys_of(rows_on_disk(out)))) == len(SPEEDS) * len(WEIGHTS)


def test_concurrent_sweep_into_the_same_file_is_refused(tmp_path):
    out = tmp_path / "margins.csv"
    proc = start(out)
    try:
        wait_rows(out, 1, proc)
        snapshot = out.read_bytes()
        with pytest.raises(OutputLockedError, match=r"sweep file .*margins.csv.* is in use by another helisym run "
                                                    rf"\(process {proc.pid}\)"):
            run_sweep(sweep_grid(SPEEDS, weight_lb=WEIGHTS), model_options=OPTS, out=out, workers=0)
        assert out.read_bytes().startswith(snapshot)           # the second run wrote nothing
    finally:
        proc.kill()
        proc.wait(10)
    keys = keys_of(rows_on_disk(out))
    assert len(set(keys)) == len(keys)


HOLD = "import sys, time; from helisym.io import OutputLock; lock = OutputLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"


def test_second_cli_run_into_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "margins.csv").write_text("theirs\n")
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out / LOCK_NAME)], stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == b"held"
        status = main(["margins", "--out", str(out), "--airspeed-kn", "60,90", "--workers", "0", "--quiet"])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1
        assert f"is in use by another helisym run (process {holder.pid})" in err
        assert (out / "margins.csv").read_text() == "theirs\n"
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME, "margins.csv"]
    finally:
        holder.kill()
        holder.wait(10)
    # released by the kernel when the holder died: the folder is usable again
    with OutputLock(out / LOCK_NAME):
        pass


def test_lock_is_shared_within_a_process(tmp_path):
    a, b = OutputDir(tmp_path), OutputDir(tmp_path)
    a.check_free([])
    b.check_free([])                      # the same process may open a folder twice
    a.close()
    b.close()


def test_foreign_margins_csv_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    foreign = b"a,b\n1,2"                 # no final newline: it used to be 'repaired' before the refusal
    (out / "margins.csv").write_bytes(foreign)
    status = main(["margins", "--out", str(out), "--airspeed-kn", "60,90", "--workers", "0", "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "is not a helisym sweep file" in err
    assert (out / "margins.csv").read_bytes() == foreign


def test_sweep_of_another_configuration_is_refused_untouched(tmp_path):
    out = tmp_path / "m.csv"
    pts = sweep_grid([60.0], weight_lb=[16000.0])
    run_sweep(pts, model_options=OPTS, out=out, workers=0)
    data = out.read_bytes()[:-7]          # a partial last row
    out.write_bytes(data)
    with pytest.raises(sw.SweepFileError, match="another configuration"):
        run_sweep(pts, model_options=OPTS, out=out, workers=0, harmonics=1)
    assert out.read_bytes() == data


# ---- a full disk ---------------------------------------------------------------------------------
def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_leaves_previous_outputs_intact(tmp_path, monkeypatch, capsys):
    p = tmp_path / "summary.json"
    atomic_write_text(p, "previous\n")
    monkeypatch.setattr(os, "fsync", _enospc)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_text(p, "new\n", overwrite=True)
    assert p.read_text() == "previous\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["summary.json"]      # no temporary left


def test_full_disk_during_a_sweep_keeps_the_written_points(tmp_path, monkeypatch):
    out = tmp_path / "m.csv"
    pts = sweep_grid([60.0, 90.0, 120.0], weight_lb=[16000.0])
    real = sw._Writer.write
    n = {"rows": 0}

    def write(self, row):
        if n["rows"] == 2:
            _enospc()
        n["rows"] += 1
        real(self, row)

    monkeypatch.setattr(sw._Writer, "write", write)
    with pytest.raises(OSError, match="No space left"):
        run_sweep(pts, model_options=OPTS, out=out, workers=0)
    before = rows_on_disk(out)
    assert len(before) == 2
    monkeypatch.setattr(sw._Writer, "write", real)           # space again: the sweep resumes
    t = run_sweep(pts, model_options=OPTS, out=out, workers=0)
    assert t.n_skipped == 2 and t.n_computed == 1
    assert rows_on_disk(out)[:2] == before and len(set(keys_of(rows_on_disk(out)))) == 3


def test_full_disk_in_the_cli_is_one_line_status_1(tmp_path, monkeypatch, capsys):
    import helisym.cli as cli

    def full(args):
        atomic_write_text(tmp_path / "x.txt", "data")
        return 0

    monkeypatch.setattr(os, "fsync", _enospc)
    monkeypatch.setattr(cli, "_cmd_aircraft", full)
    status = main(["aircraft"])
    err = capsys.readouterr().err
    assert status == 1 and err.count("\n") == 1 and "No space left on device" in err
    assert not list(tmp_path.iterdir())
