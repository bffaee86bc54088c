"""A second adversarial audit of every command, run from an installed wheel in an empty
folder (docs/reliability.md): each case below failed before its fix."""

import errno
import os
import subprocess
import sys

import numpy as np
import pytest

from cchsal.cli import main
from cchsal.errors import InputError
from cchsal.io import read, read_values, write_ply
from cchsal.synthetic import sphere_mesh

POINTS, FACES = sphere_mesh(1.0, subdivisions=2)


@pytest.fixture
def mesh_file(tmp_path):
    path = tmp_path / "in.ply"
    write_ply(path, POINTS, FACES)
    return path


def _error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("cchsal: warning:")]
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


# ---------------------------------------------------------------------------- radii that overflow


@pytest.mark.parametrize("command", [["saliency", "-o", "OUT/s.npy"], ["info"], ["keypoints", "-o", "OUT/k.npy"]])
def test_a_radius_whose_square_overflows_is_refused(mesh_file, tmp_path, capsys, command):
    """--radius 1e308: 2 r overflowed to inf in the grid, an internal error (exit 2)."""
    argv = [command[0], str(mesh_file), *[a.replace("OUT", str(tmp_path)) for a in command[1:]], "--radius", "1e308"]
    assert main([*argv, "--quiet"] if command[0] != "info" else argv) == 1
    assert _error(capsys).startswith("cchsal: error: --radius must be at most 1e+150")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


def test_radius_fraction_that_overflows_names_the_option(mesh_file, tmp_path, capsys):
    assert main(["saliency", str(mesh_file), "-o", str(tmp_path / "s.npy"), "--radius-frac", "1e300", "--quiet"]) == 1
    assert _error(capsys).startswith("cchsal: error: --radius-frac 1e+300 x the bounding-box diagonal")


def test_library_kernels_refuse_an_overflowing_radius():
    from cchsal.cch import cch_paper_saliency
    from cchsal.neighbors import build_grid, neighbor_counts

    curvature = POINTS[:, 0].copy()
    for call in (lambda: build_grid(POINTS, 1e300), lambda: neighbor_counts(POINTS, 1e300),
                 lambda: cch_paper_saliency(POINTS, curvature, radius=1e300)):  # fmt: skip
        with pytest.raises(ValueError, match="radius must be at most"):
            call()


# ---------------------------------------------------------------------------- options dropped in silence


@pytest.mark.parametrize(
    "options, option",
    [(["--method", "lee", "--bins", "5"], "--bins"), (["--method", "lee", "--radius", "0.5"], "--radius"),
     (["--method", "absh", "--radius-frac", "0.1"], "--radius-frac"),
     (["--method", "surface-variation", "--quantization", "clipped"], "--quantization")],
)  # fmt: skip
def test_options_the_method_does_not_take_are_refused(mesh_file, tmp_path, capsys, options, option):
    """They were dropped without a word: the user got another method's answer to another question."""
    out = tmp_path / "s.npy"
    assert main(["saliency", str(mesh_file), "-o", str(out), *options, "--quiet"]) == 1
    assert _error(capsys).startswith(f"cchsal: error: {option} applies to --method cch")
    assert not out.exists()
    assert main(["sample", str(mesh_file), "-o", str(tmp_path / "k.ply"), "--keep", "10%", *options, "--quiet"]) == 1
    assert option in _error(capsys)


# ---------------------------------------------------------------------------- special files


def _special_files(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.npy"
    zero.symlink_to("/dev/zero")
    return fifo, zero


@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"), reason="POSIX special files")
def test_fifos_and_devices_are_refused_before_any_read(tmp_path):
    """A FIFO as `evaluate` values hung for ever; /dev/zero as a .csv read until memory ran out;
    read() called both 'empty'."""
    from cchsal.evaluate import load_mask, load_values

    fifo, zero = _special_files(tmp_path)
    for path, kind in ((fifo, "a FIFO"), (zero, "a device")):
        for call in (read, load_values, load_mask, lambda p: read_values(p, 3)):
            with pytest.raises(InputError, match=f"{path.name}: is {kind}"):
                call(path)
    # through the CLI, in a process of its own: the old code blocked in open()
    values = tmp_path / "s.npy"
    np.save(values, np.arange(3.0))
    done = subprocess.run([sys.executable, "-m", "cchsal", "evaluate", str(fifo), str(values)],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 1 and "is a FIFO" in done.stderr, done.stderr


def test_an_empty_npy_values_file_is_input_error(tmp_path, capsys):
    """`cchsal evaluate empty.npy ...` ended in 'internal error: EOFError' (exit 2)."""
    empty = tmp_path / "empty.npy"
    empty.write_bytes(b"")
    truth = tmp_path / "truth.npy"
    np.save(truth, np.arange(5.0))
    assert main(["evaluate", str(empty), str(truth)]) == 1
    assert _error(capsys) == f"cchsal: error: {empty}: the file is empty"
    broken = tmp_path / "broken.npy"
    broken.write_bytes(truth.read_bytes()[:-8])
    assert main(["evaluate", str(broken), str(truth)]) == 1
    assert "truncated .npy" in _error(capsys)


# ---------------------------------------------------------------------------- outputs


def test_a_full_disk_names_the_output(mesh_file, tmp_path, monkeypatch, capsys):
    """ENOSPC carries no file name: the message was only 'No space left on device'."""
    out = tmp_path / "s.npy"

    def full(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    assert main(["saliency", str(mesh_file), "-o", str(out), "--quiet"]) == 1
    assert _error(capsys) == f"cchsal: error: {out}: No space left on device"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


def test_an_immutable_target_is_named_not_the_temporary_file(mesh_file, tmp_path, monkeypatch, capsys):
    """os.replace reports the temporary file first: the message named '.s.npy.<hex>.tmp'."""
    out = tmp_path / "s.npy"

    real_replace = os.replace

    def refuse(src, dst):
        # only the run's own output: numba's cache writes (a kernel compiled during this
        # call) go through os.replace too and must not see the refusal
        if os.path.dirname(os.path.abspath(dst)) != str(tmp_path):
            return real_replace(src, dst)
        raise PermissionError(errno.EPERM, "Operation not permitted", str(src), str(dst))

    monkeypatch.setattr(os, "replace", refuse)
    assert main(["saliency", str(mesh_file), "-o", str(out), "--quiet"]) == 1
    assert _error(capsys) == f"cchsal: error: {out}: Operation not permitted"


def test_an_empty_output_name_is_refused(mesh_file, tmp_path, capsys, monkeypatch):
    """`-o ''` wrote <input>.saliency.ply in the current folder instead."""
    monkeypatch.chdir(tmp_path)
    assert main(["saliency", str(mesh_file), "-o", "", "--quiet"]) == 1
    assert _error(capsys) == "cchsal: error: -o: the output file name is empty"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


# ---------------------------------------------------------------------------- seeds


def test_a_negative_seed_names_the_option(mesh_file, tmp_path, capsys):
    """metro blamed the meshes ('expected non-negative integer'); sample ended in an internal error."""
    assert main(["metro", str(mesh_file), str(mesh_file), "--seed", "-1"]) == 1
    assert _error(capsys) == "cchsal: error: --seed must be a seed >= 0; got -1"
    assert main(["sample", str(mesh_file), "-o", str(tmp_path / "k.ply"), "--keep", "10%", "--seed", "-1", "--quiet"]) == 1
    assert _error(capsys) == "cchsal: error: --seed must be a seed >= 0; got -1"


# ---------------------------------------------------------------------------- the pair budget


def _sphere_cloud(n, seed=0):
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1)[:, None]


@pytest.mark.parametrize("n, radius, tolerance", [(3000, 0.2, 0.0), (3000, 5.0, 0.0), (40_000, 0.1, 0.1), (40_000, 0.5, 0.05)])
def test_estimate_pairs_against_the_exact_count(n, radius, tolerance):
    from cchsal.neighbors import estimate_pairs, neighbor_counts

    points = _sphere_cloud(n)
    exact = float(neighbor_counts(points, radius).sum())
    assert abs(estimate_pairs(points, radius) - exact) <= tolerance * exact
    # from a uniform sample of a cloud 10x larger: ~100x the pairs
    assert abs(estimate_pairs(points, radius, n_total=10 * n) / (100 * exact) - 1.0) <= max(tolerance, 0.01)


def test_a_million_points_in_a_radius_beyond_the_model_are_refused():
    """The brief's case: 1M points, radius 10x the model, 1e12 pairs; it ran for hours and
    ignored SIGTERM (the kernel holds the main thread): refused now from an estimate."""
    from cchsal.neighbors import check_pairs

    points = _sphere_cloud(1_000_000)
    with pytest.raises(ValueError, match=r"^radius 34\.64 \(10 x the bounding-box diagonal\) puts about 1e\+12 neighbor pairs"):
        check_pairs(points, 10 * np.linalg.norm(points.max(0) - points.min(0)))
    check_pairs(points, 0.04 * 3.46)  # the paper's radius: ~6e9 pairs, seconds


@pytest.fixture
def small_budget(monkeypatch):
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "1e5")  # 2000 points hold 4e6 pairs at most


def _no_curvature(monkeypatch):
    import cchsal.curvature as curvature

    def fail(*args, **kwargs):
        raise AssertionError("the curvature was computed before the radius was checked")

    monkeypatch.setattr(curvature, "gaussian_curvature", fail)
    monkeypatch.setattr(curvature, "mean_curvature", fail)


def test_every_entry_point_checks_the_budget_before_the_work(small_budget, monkeypatch):
    import cchsal
    from cchsal.cch import cch_histogram

    points = _sphere_cloud(2000)
    values = points[:, 0].copy()
    huge = 20.0
    calls = {
        "cch_paper_saliency": lambda: cchsal.cch_paper_saliency(points, values, radius=huge),
        "cch_histogram": lambda: cch_histogram(points, values, radius=huge),
        "regional": lambda: cchsal.regional_cch_saliency(points, values, radius=huge),
        "regional spread": lambda: cchsal.regional_cch_saliency(points, values, radius=0.05, spread=200),
        "lee": lambda: cchsal.lee_saliency(points, values, eps=1.0),
        "keypoints": lambda: cchsal.keypoints(points, saliency=values, count=5, radius=huge),
        "keypoints smoothing": lambda: cchsal.keypoints(points, saliency=values, count=5, radius=0.1, smoothing=huge),
    }
    _no_curvature(monkeypatch)
    calls.update({
        "saliency cch": lambda: cchsal.saliency(points, method="cch", radius_fraction=10),
        "saliency cch spread": lambda: cchsal.saliency(points, method="cch", spread=100),
        "saliency cch-paper": lambda: cchsal.saliency(points, method="cch-paper", radius=huge),
        "saliency lee": lambda: cchsal.saliency(points, method="lee", eps=1.0),
        "tiled": lambda: cchsal.tiled_cch_saliency(points, values, radius=huge, tiles=2, scheduler="sync"),
    })  # fmt: skip
    for name, call in calls.items():
        with pytest.raises(ValueError, match="neighbor pairs in the balls of 2,000 points") as caught:
            call()
        assert "CCHSAL_MAX_PAIRS=" in str(caught.value), name
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "inf")  # lifted: the same call runs
    assert cchsal.cch_paper_saliency(points, values, radius=huge).shape == (2000,)


@pytest.mark.parametrize(
    "argv, option",
    [(["info"], "--radius-frac"), (["saliency", "-o", "OUT/s.npy", "--spread", "100"], "--spread"),
     (["saliency", "-o", "OUT/s.npy", "--method", "cch-paper", "--radius", "20"], "--radius"),
     (["saliency", "-o", "OUT/s.npy", "--tiles", "2", "--scheduler", "sync"], "--radius-frac"),
     (["keypoints", "-o", "OUT/k.npy", "--count", "5", "--radius", "20"], "--radius")],
)  # fmt: skip
def test_the_cli_refuses_a_radius_beyond_the_budget(small_budget, tmp_path, capsys, argv, option):
    source = tmp_path / "in.npy"
    np.save(source, _sphere_cloud(2000))
    extra = ["--radius-frac", "10"] if option == "--radius-frac" else []
    args = [argv[0], str(source), *[a.replace("OUT", str(tmp_path)) for a in argv[1:]], *extra]
    assert main([*args, "--quiet"]) == 1
    error = _error(capsys)
    assert error.startswith(f"cchsal: error: {option} ") and f"give a smaller {option}," in error, error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.npy"]


@pytest.mark.parametrize("text", ["abc", "0", "-5", "nan"])
def test_a_bad_pair_budget_variable_is_named(monkeypatch, text):
    from cchsal.neighbors import max_pairs

    monkeypatch.setenv("CCHSAL_MAX_PAIRS", text)
    with pytest.raises(ValueError, match="CCHSAL_MAX_PAIRS must be a number > 0"):
        max_pairs()


def test_an_overflowing_lambda_names_the_option(mesh_file, tmp_path, capsys):
    """--lam 1e308 printed numpy's RuntimeWarning and blamed the mesh ('weights has 12 NaN ...')."""
    out = tmp_path / "m.ply"
    argv = ["simplify", str(mesh_file), "-o", str(out), "--faces", "100", "--weight-mode", "paper", "--lam", "1e308"]
    assert main([*argv, "--quiet"]) == 1
    line = _error(capsys)
    assert line.startswith("cchsal: error: --lam 1e+308 x the largest saliency") and "RuntimeWarning" not in line
    assert line.endswith("give a smaller --lam")
    assert not out.exists()


def test_a_read_only_target_is_not_replaced(tmp_path, monkeypatch):
    """The atomic rename replaced a file the user had made read-only (open() would refuse)."""
    from cchsal.io import write

    target = tmp_path / "keep.npy"
    target.write_bytes(b"precious")
    target.chmod(0o444)
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(target) else real_access(p, mode))
    with pytest.raises(InputError, match="keep.npy: the file exists and is read-only"):
        write(target, POINTS)
    assert target.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.npy"]


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="POSIX devices")
def test_a_device_as_output_is_refused(tmp_path):
    """-o a symlink to /dev/null.npy: the rename would have replaced the link with a file."""
    from cchsal.io import write

    link = tmp_path / "sink.npy"
    link.symlink_to("/dev/null")
    with pytest.raises(InputError, match="sink.npy: exists and is not a regular file"):
        write(link, POINTS)
    assert link.is_symlink()


def test_a_refused_experiment_leaves_no_folder_and_names_the_flag(tmp_path, capsys):
    """--out was created before the flags were checked (an empty folder stayed), and a bad
    --models was blamed on --out."""
    out = tmp_path / "report"
    assert main(["experiment", "registration", "--quick", "--out", str(out), "--trials", "0", "--quiet"]) == 1
    assert _error(capsys).startswith("cchsal: error: --trials must")
    assert main(["experiment", "simplification", "--quick", "--out", str(out), "--models", "dragon", "--quiet"]) == 1
    assert _error(capsys) == "cchsal: error: dragon: not one of cow, bunny, horse and no such file"
    assert not out.exists()
    kept = tmp_path / "mine"
    kept.mkdir()
    assert main(["experiment", "simplification", "--quick", "--out", str(kept), "--targets", "0", "--quiet"]) == 1
    assert kept.is_dir()  # a folder that was there before stays


def test_an_unwritable_output_is_refused_before_the_work(mesh_file, tmp_path, monkeypatch, capsys):
    """A read-only folder or target was found out by the atomic write, after the whole run."""
    folder = tmp_path / "locked"
    folder.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(folder) else real_access(p, mode))
    _no_curvature(monkeypatch)
    assert main(["saliency", str(mesh_file), "-o", str(folder / "s.npy"), "--quiet"]) == 1
    assert _error(capsys) == f"cchsal: error: {folder / 's.npy'}: cannot write in the folder {folder} (permission denied)"


class _InterruptFromFirstTask:
    """A kernel whose first task sends SIGINT (no timer that a loaded machine could delay);
    no task ends before the main thread has the interrupt, and each then lasts 1 s, so that
    even a main thread starved for seconds stops the pool long before 20 calls (a bound
    that failed once at 0.2 s, load 10)."""

    def __init__(self):
        import threading

        self.calls = []
        self.interrupted = threading.Event()

    def handler(self, signum, frame):
        self.interrupted.set()
        raise KeyboardInterrupt

    def kernel(self, start, stop):
        import signal
        import time

        self.calls.append(start)
        if start == 0:
            os.kill(os.getpid(), signal.SIGINT)
        self.interrupted.wait(120)
        time.sleep(1.0)


def test_an_interrupt_stops_the_kernel_threads_at_the_next_task():
    """Ctrl-C (and SIGTERM, which the CLI turns into one) reached the main thread while the
    worker threads went on through every remaining task of the pass before it took effect."""
    import signal

    from cchsal._threads import run_tasks

    probe = _InterruptFromFirstTask()
    previous = signal.signal(signal.SIGINT, probe.handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_tasks(probe.kernel, np.arange(41), 2, ())
    finally:
        signal.signal(signal.SIGINT, previous)
    assert probe.interrupted.is_set()
    assert len(probe.calls) < 20  # 40 before: the interrupt waited for all of them


def test_an_interrupt_stops_the_kernels_of_running_tile_tasks():
    """SIGTERM during a 10^8-point tiled run waited minutes: the tile tasks run in threads of
    their own, where the signal never arrives, and each ran its curvature pass to its end."""
    import signal

    from cchsal._threads import run_tasks
    from cchsal.tiling.executors import ThreadExecutor

    probe = _InterruptFromFirstTask()

    def tile_task(item):
        run_tasks(probe.kernel, np.arange(41), 1, ())
        return item

    executor = ThreadExecutor(1)
    previous = signal.signal(signal.SIGINT, probe.handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            executor.map(tile_task, [0])
    finally:
        signal.signal(signal.SIGINT, previous)
        executor.close()  # returns once the tile's kernels stopped: not after 40 of them
    assert probe.interrupted.is_set()
    assert len(probe.calls) < 20  # 41 before: the tile task ran its whole pass


def test_a_cancelled_pass_raises_instead_of_returning_partial_sums():
    import threading

    from cchsal._threads import run_cancellable, run_tasks

    cancel = threading.Event()
    calls = []

    def kernel(start, stop):
        calls.append(start)
        cancel.set()

    with pytest.raises(KeyboardInterrupt, match="cancelled"):
        run_cancellable(cancel, run_tasks, kernel, np.arange(41), 1, ())
    assert calls == [0]
    run_tasks(kernel, np.arange(41), 1, ())  # outside an executor task: no cancel event
    assert len(calls) == 41
