"""Leftovers after a hard kill (red-team class 7): SIGKILL during a tiled run left its tile
folder and the output's temporary file; the next run removes what it can prove is dead,
says so, and never touches a live run's files."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from cchsal import _leftovers
from cchsal.cli import main
from cchsal.errors import LeftoverWarning

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="process stamps read /proc")

# A real tiled run in a child process that stops for good once its tiles are on disk: the
# test kills it there with SIGKILL, as the OOM killer would.
CHILD = textwrap.dedent(
    """
    import sys, time
    import cchsal.tiling.engine as engine
    from cchsal.cli import main

    written = engine.write_tiles

    def write_then_wait(*args, **kwargs):
        result = written(*args, **kwargs)
        open(sys.argv[1], "w").close()  # the tiles are written: kill me now
        while True:
            time.sleep(1)

    engine.write_tiles = write_then_wait
    sys.exit(main(sys.argv[2:]))
    """
)


@pytest.fixture
def cloud(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(6000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    path = tmp_path / "cloud.npy"
    np.save(path, points)
    return path


def _leftover_files(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(("cchsal-tiles-", ".out.npy.")))


def _env():
    env = {k: v for k, v in os.environ.items() if k != "CCHSAL_DEBUG"}
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(os.path.dirname(_leftovers.__file__)), env.get("PYTHONPATH", "")])
    return env


def test_a_run_killed_hard_leaves_files_the_next_run_removes(cloud, tmp_path):
    out = tmp_path / "out.npy"
    marker = tmp_path / "tiles-written"
    argv = ["saliency", str(cloud), "-o", str(out), "--tiles", "2", "--quiet"]
    log = tmp_path / "child.log"
    with open(log, "wb") as stderr, subprocess.Popen([sys.executable, "-c", CHILD, str(marker), *argv], env=_env(),
                                                     stdout=subprocess.DEVNULL, stderr=stderr) as child:  # fmt: skip
        try:
            while not marker.exists():  # bounded by the run itself: it fails or gets there
                assert child.poll() is None, log.read_text()
                time.sleep(0.05)
            child.send_signal(signal.SIGKILL)
            assert child.wait() == -signal.SIGKILL
        finally:
            if child.poll() is None:
                child.kill()
    log.unlink()
    left = _leftover_files(tmp_path)
    assert any(n.startswith("cchsal-tiles-") for n in left) and any(n.endswith(".tmp") for n in left), left
    assert not out.exists()

    proc = subprocess.run([sys.executable, "-m", "cchsal", *argv], env=_env(), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 2, proc.stderr
    for kind in ("cchsal-tiles-", ".out.npy."):
        (line,) = [line for line in lines if f"{tmp_path}{os.sep}{kind}" in line]
        assert line.startswith("cchsal: warning: removed "), line
        assert line.endswith(f"left by an interrupted run (pid {child.pid})"), line
    assert _leftover_files(tmp_path) == []
    assert np.load(out).shape == (6000,)

    again = subprocess.run([sys.executable, "-m", "cchsal", *argv], env=_env(), capture_output=True, text=True)
    assert again.returncode == 0 and again.stderr == "", again.stderr  # nothing left to mention


@pytest.fixture
def sleeper():
    """A live process that is not this one."""
    process = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    yield process
    process.kill()
    process.wait()


def _dead_pid():
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_a_live_runs_files_are_never_removed(tmp_path, sleeper):
    ours = tmp_path / "cchsal-tiles-ours"
    theirs = tmp_path / "cchsal-tiles-theirs"
    for folder, pid in ((ours, os.getpid()), (theirs, sleeper.pid)):
        folder.mkdir()
        (folder / _leftovers.OWNER_FILE).write_text(_leftovers.stamp(pid) + "\n")
    unstamped = tmp_path / "cchsal-tiles-unstamped"  # no owner: nothing proves it is dead
    unstamped.mkdir()
    elsewhere = tmp_path / "cchsal-tiles-elsewhere"  # another host's: cannot be checked from here
    elsewhere.mkdir()
    (elsewhere / _leftovers.OWNER_FILE).write_text(f"{_dead_pid()}-1-000000-x\n")
    target = tmp_path / "out.npy"
    live_tmp = tmp_path / f".out.npy.{_leftovers.stamp(sleeper.pid)}.0a1b.tmp"
    live_tmp.write_bytes(b"x")
    assert _leftovers.remove_stale_tile_folders(str(tmp_path)) == []
    assert _leftovers.remove_stale_temporaries(str(target)) == []
    assert ours.exists() and theirs.exists() and unstamped.exists() and elsewhere.exists() and live_tmp.exists()


def test_dead_owners_are_recognised_by_pid_start_time_and_boot(tmp_path, sleeper):
    pid, start, host, boot = _leftovers.stamp(sleeper.pid).split("-")
    assert _leftovers.owner_if_dead(f"{pid}-{start}-{host}-{boot}") is None  # alive
    assert _leftovers.owner_if_dead(f"{pid}-{int(start) + 1}-{host}-{boot}") == int(pid)  # the pid was reused
    assert _leftovers.owner_if_dead(f"{pid}-{start}-{host}-{'0' * 8 if boot != '0' * 8 else '1' * 8}") == int(pid)
    dead = _dead_pid()
    assert _leftovers.owner_if_dead(_leftovers.stamp(dead).replace(f"{dead}-x", f"{dead}-1")) == dead
    assert _leftovers.owner_if_dead("garbage") is None

    folder = tmp_path / "cchsal-tiles-dead"
    folder.mkdir()
    (folder / _leftovers.OWNER_FILE).write_text(f"{dead}-1-{host}-{boot}\n")
    (folder / "tile.bin").write_bytes(b"\0" * 2_000_000)
    stale = tmp_path / f".out.npy.{dead}-1-{host}-{boot}.0a1b.tmp"
    stale.write_bytes(b"\0" * 10)
    with pytest.warns(LeftoverWarning, match=rf"removed .*cchsal-tiles-dead \(2 MB\) left by an interrupted run \(pid {dead}\)"):
        assert _leftovers.remove_stale_tile_folders(str(tmp_path)) == [str(folder)]
    with pytest.warns(LeftoverWarning, match=rf"\.out\.npy\..*\.tmp \(0 kB\) left by an interrupted run \(pid {dead}\)"):
        from cchsal.io import atomic_open

        with atomic_open(tmp_path / "out.npy") as handle:  # any later write of the same target
            handle.write(b"new")
    assert not folder.exists() and not stale.exists() and (tmp_path / "out.npy").read_bytes() == b"new"


def test_the_cli_says_what_it_removed_in_one_line(tmp_path, capsys):
    dead = _dead_pid()
    _, _, host, boot = _leftovers.stamp().split("-")
    (tmp_path / f".s.npy.{dead}-1-{host}-{boot}.0a1b.tmp").write_bytes(b"\0" * 10)
    cloud = tmp_path / "c.xyz"
    np.savetxt(cloud, np.random.default_rng(1).normal(size=(200, 3)))
    assert main(["saliency", str(cloud), "-o", str(tmp_path / "s.npy"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("cchsal: warning: removed ") and f"(pid {dead})" in err and err.count("\n") == 1, err
