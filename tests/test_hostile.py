"""Hostile input found by a deliberate attempt to break cchsal (issue "Hostile input and
faults"): each case failed before its fix. The fuzz tests (test_fuzz.py) cover the class."""

import struct

import numpy as np
import pytest

from cchsal import _resources
from cchsal.errors import InputError
from cchsal.io import las_header, mesh_problems, read, write_las, write_ply
from cchsal.synthetic import sphere_mesh

POINTS, FACES = sphere_mesh(1.0, subdivisions=2)


def _obj_text(points, faces=None):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in points.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in (faces if faces is not None else [])]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("with_faces", [False, True])
def test_a_utf8_byte_order_mark_loses_no_vertex(tmp_path, with_faces):
    path = tmp_path / "bom.obj"
    path.write_bytes(b"\xef\xbb\xbf" + _obj_text(POINTS, FACES if with_faces else None).encode())
    surface = read(path)
    assert surface.n_points == len(POINTS)
    np.testing.assert_array_equal(surface.points, POINTS)
    if with_faces:
        np.testing.assert_array_equal(surface.faces, FACES)


@pytest.mark.parametrize("suffix", [".xyz", ".csv", ".off"])
def test_byte_order_mark_in_other_text_formats(tmp_path, suffix):
    if suffix == ".off":
        text = f"OFF\n{len(POINTS)} 0 0\n" + "\n".join(" ".join(map(repr, p)) for p in POINTS.tolist()) + "\n"
    else:
        sep = "," if suffix == ".csv" else " "
        text = "\n".join(sep.join(map(repr, p)) for p in POINTS.tolist()) + "\n"
    path = tmp_path / f"bom{suffix}"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert read(path).n_points == len(POINTS)


def test_byte_order_mark_before_a_ply_header(tmp_path):
    path = tmp_path / "plain.ply"
    write_ply(path, POINTS, FACES, binary=False)
    marked = tmp_path / "bom.ply"
    marked.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert read(marked).n_points == len(POINTS)


def test_utf16_text_is_named(tmp_path):
    path = tmp_path / "wide.xyz"
    path.write_bytes("1 2 3\n4 5 6\n".encode("utf-16"))
    with pytest.raises(InputError, match="UTF-16 or UTF-32"):
        read(path)


def test_ascii_ply_with_an_extra_value_per_row_names_the_row(tmp_path):
    path = tmp_path / "plain.ply"
    write_ply(path, POINTS, FACES, binary=False)
    header, body = path.read_bytes().split(b"end_header\n")
    lines = body.split(b"\n")
    lines = [line + b" 7" if k < len(POINTS) else line for k, line in enumerate(lines)]
    bad = tmp_path / "extra.ply"
    bad.write_bytes(header + b"end_header\n" + b"\n".join(lines))
    with pytest.raises(InputError, match=r"PLY vertex 1 has 4 values on its line; the header declares 3 values"):
        read(bad)


def test_ascii_ply_face_row_with_a_missing_index(tmp_path):
    path = tmp_path / "plain.ply"
    write_ply(path, POINTS, FACES, binary=False)
    header, body = path.read_bytes().split(b"end_header\n")
    lines = body.split(b"\n")
    first_face = lines[len(POINTS)]
    lines[len(POINTS)] = first_face.rsplit(b" ", 1)[0]  # drop its last index
    path.write_bytes(header + b"end_header\n" + b"\n".join(lines))
    with pytest.raises(InputError, match=r"PLY face 1 has 3 values on its line"):
        read(path)


def _las_with_count(tmp_path, name, count, version="1.2"):
    laspy = pytest.importorskip("laspy")
    header = laspy.LasHeader(point_format=3, version=version)
    header.scales = [0.001] * 3
    data = laspy.LasData(header)
    data.x, data.y, data.z = (POINTS * 10).T
    path = tmp_path / name
    data.write(str(path))
    raw = bytearray(path.read_bytes())
    struct.pack_into("<I", raw, 107, min(count, 2**32 - 1))
    if version == "1.4":
        struct.pack_into("<Q", raw, 247, count)
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.parametrize("version", ["1.2", "1.4"])
def test_las_header_overstating_its_point_count(tmp_path, version):
    path = _las_with_count(tmp_path, "over.las", 4_000_000_000, version)
    with pytest.raises(InputError, match=r"header declares 4,000,000,000 points .* but the file has"):
        read(path)
    with pytest.raises(InputError, match="header declares"):
        las_header(path)


def test_laz_count_beyond_memory_is_refused(tmp_path, monkeypatch):
    pytest.importorskip("laspy")
    path = tmp_path / "small.laz"
    write_las(path, POINTS * 10)
    monkeypatch.setattr(_resources, "available_memory", lambda: 1000)  # a tiny machine
    with pytest.raises(InputError, match=r"small.laz: the 162 points its header declares would need .* of memory"):
        read(path)


def test_npy_header_overstating_its_shape(tmp_path):
    from numpy.lib import format as npy_format

    path = tmp_path / "big.npy"
    with open(path, "wb") as handle:
        npy_format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False, "shape": (10**11, 3)})
        handle.write(POINTS.tobytes())
    with pytest.raises(InputError, match=r"truncated .npy: the header declares shape \(100000000000, 3\)"):
        read(path)


def test_npy_with_bytes_beyond_its_shape(tmp_path):
    path = tmp_path / "long.npy"
    np.save(path, POINTS)
    path.write_bytes(path.read_bytes() + b"\0" * 24)
    with pytest.raises(InputError, match="corrupt .npy"):
        read(path)


@pytest.mark.parametrize("scale", [1e300, -1e200])
def test_coordinates_that_overflow_squared_distances(tmp_path, scale):
    path = tmp_path / "huge.xyz"
    path.write_text("\n".join(" ".join(map(repr, p)) for p in (POINTS * scale).tolist()) + "\n")
    with pytest.raises(InputError, match=r"huge.xyz: points have coordinates up to .* rescale the data"):
        read(path)
    from cchsal import cch_paper_saliency

    with pytest.raises(ValueError, match="rescale the data"):
        cch_paper_saliency(POINTS * scale, np.zeros(len(POINTS)))


def test_unwelded_soup_is_counted():
    soup = POINTS[FACES.reshape(-1)]
    faces = np.arange(len(soup)).reshape(-1, 3)
    assert mesh_problems(soup, faces)["coincident_vertices"] == len(soup) - len(POINTS)


def test_allocation_guard_names_what_and_the_limit(monkeypatch):
    monkeypatch.setattr(_resources, "available_memory", lambda: 2**30)
    assert _resources.allocation_problem(2**20, "a histogram") is None
    with pytest.raises(ValueError, match=r"a histogram would need 1 GiB of memory, more than the 512 MiB"):
        _resources.check_allocation(2**30, "a histogram")
    assert _resources.available_memory.__module__  # the real one is restored by monkeypatch


def test_available_memory_is_plausible():
    assert 2**26 < _resources.available_memory() < 2**50


# ----------------------------------------------------------------------------------------
# signals: SIGTERM and SIGHUP clean up like Ctrl-C

_SLOW_WRITE = """
import os, sys, time
import cchsal.cli
real_fsync = os.fsync
def slow_fsync(fd):
    print("writing", flush=True)
    time.sleep(60)
os.fsync = slow_fsync
sys.exit(cchsal.cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signame, code", [("SIGTERM", 143), ("SIGHUP", 129), ("SIGINT", 130)])
def test_a_signal_during_a_write_leaves_nothing_behind(tmp_path, signame, code):
    import signal
    import subprocess
    import sys

    source = tmp_path / "in.xyz"
    source.write_text("\n".join(" ".join(map(repr, p)) for p in POINTS.tolist()) + "\n")
    out = tmp_path / "out.npy"
    process = subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITE, "saliency", str(source), "-o", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
    )
    try:
        assert process.stdout.readline().strip() == "writing"  # inside the atomic write
        process.send_signal(getattr(signal, signame))
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == code, stderr
    assert "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.xyz"]  # no output, no .tmp file


def test_file_system_errors_exit_1(tmp_path, monkeypatch, capsys):
    """An immutable target (chattr +i), a full disk: the OS refuses, the run exits 1 and says why."""
    import errno
    import os

    from cchsal.cli import main

    source = tmp_path / "in.xyz"
    source.write_text("\n".join(" ".join(map(repr, p)) for p in POINTS.tolist()) + "\n")
    out = tmp_path / "out.npy"

    real_replace = os.replace

    def refuse(src, dst):
        # only the run's own output: numba's cache writes (a kernel compiled during this
        # call) go through os.replace too and must not see the refusal
        if os.path.dirname(os.path.abspath(dst)) != str(tmp_path):
            return real_replace(src, dst)
        raise PermissionError(errno.EPERM, "Operation not permitted", str(dst))

    monkeypatch.setattr(os, "replace", refuse)
    assert main(["saliency", str(source), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "Operation not permitted" in err and str(out) in err and "internal error" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.xyz"]


# ----------------------------------------------------------------------------------------
# warnings where the output means less than it seems


def _run_cli(tmp_path, capsys, points, faces=None, *options):
    from cchsal.cli import main

    source = tmp_path / ("in.ply" if faces is not None else "in.xyz")
    if faces is not None:
        write_ply(source, points, faces)
    else:
        source.write_text("\n".join(" ".join(map(repr, p)) for p in np.asarray(points).tolist()) + "\n")
    code = main(["saliency", str(source), "-o", str(tmp_path / "out.npy"), "--quiet", *options])
    return code, capsys.readouterr().err


def test_plane_warns_of_zero_curvature_and_saliency(tmp_path, capsys):
    g = np.linspace(0, 1, 30)
    x, y = np.meshgrid(g, g)
    plane = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    code, err = _run_cli(tmp_path, capsys, plane)
    assert code == 0
    assert "coplanar" in err
    assert np.all(np.load(tmp_path / "out.npy") == 0)


def test_collinear_points_warn(tmp_path, capsys):
    line = np.column_stack([np.linspace(0, 1, 200), np.zeros(200), np.zeros(200)])
    code, err = _run_cli(tmp_path, capsys, line, None, "--curvature", "quadric")
    assert "collinear" in err or code == 1  # the quadric fit may refuse a line outright
    code, err = _run_cli(tmp_path, capsys, line, None, "--method", "lee")
    assert "collinear" in err or code == 1


def test_one_bin_warns_that_everything_is_zero(tmp_path, capsys):
    from cchsal.synthetic import bumpy_sphere

    points, faces, _ = bumpy_sphere(subdivisions=3, rng=0)
    code, err = _run_cli(tmp_path, capsys, points, faces, "--bins", "1")
    assert code == 0
    assert "the saliency values are 0: with 1 bin" in err


def test_tiny_radius_warns_of_lonely_balls(tmp_path, capsys):
    code, err = _run_cli(tmp_path, capsys, POINTS, FACES, "--radius", "1e-300")
    assert code == 0
    assert "hold only their own point" in err


def test_unwelded_soup_warns(tmp_path, capsys):
    soup = POINTS[FACES.reshape(-1)]
    faces = np.arange(len(soup)).reshape(-1, 3)
    code, err = _run_cli(tmp_path, capsys, soup, faces)
    assert "repeat the coordinates of another vertex (an unwelded triangle soup?)" in err


def test_ordinary_input_has_no_warnings(tmp_path, capsys):
    from cchsal.diagnostics import result_warnings
    from cchsal.pipeline import saliency_details
    from cchsal.synthetic import bumpy_sphere

    points, faces, _ = bumpy_sphere(subdivisions=4, rng=0)
    code, err = _run_cli(tmp_path, capsys, points, faces)
    assert code == 0 and "warning" not in err
    assert result_warnings(points, faces, saliency_details(points, faces)) == []


# ----------------------------------------------------------------------------------------
# the tiled engine: counts, schedulers, workers, folders, file modes


@pytest.fixture
def cloud_file(tmp_path):
    from cchsal.synthetic import bumpy_sphere_cloud

    points = bumpy_sphere_cloud(3000, rng=0)
    points = points[0] if isinstance(points, tuple) else points
    path = tmp_path / "cloud.npy"
    np.save(path, points)
    return path, points


def _cli(*argv):
    from cchsal.cli import main

    return main([*map(str, argv), "--quiet"])


def test_tiled_las_with_an_overstated_count_is_refused(tmp_path, capsys):
    path = _las_with_count(tmp_path, "over.las", 4_000_000_000)
    assert _cli("saliency", path, "-o", tmp_path / "out.npy", "--tiles", "2", "--workers", "1") == 1
    assert "header declares 4,000,000,000 points" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["over.las"]


@pytest.mark.parametrize("tiles, message", [(1_000_000, "more than the 10,000 tiles"), (100, "at most 6 tiles")])
def test_too_many_tiles_are_refused_before_any_file(cloud_file, tmp_path, capsys, tiles, message):
    path, _ = cloud_file
    assert _cli("saliency", path, "-o", tmp_path / "out.npy", "--tiles", tiles, "--workers", "1") == 1
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy"]


def test_workers_far_beyond_the_cores_are_refused(cloud_file, tmp_path, capsys):
    path, _ = cloud_file
    assert _cli("saliency", path, "-o", tmp_path / "out.npy", "--workers", "1000") == 1
    err = capsys.readouterr().err
    assert "--workers=1000 local workers" in err and "Traceback" not in err


def test_a_missing_work_dir_is_input_error(cloud_file, tmp_path, capsys):
    path, _ = cloud_file
    code = _cli("saliency", path, "-o", tmp_path / "out.npy", "--tiles", "2", "--workers", "1",
                "--work-dir", tmp_path / "nowhere")  # fmt: skip
    assert code == 1
    assert "--work-dir " + str(tmp_path / "nowhere") + ": the folder does not exist" in capsys.readouterr().err


def test_tiled_output_has_the_mode_of_a_normal_file(cloud_file, tmp_path):
    import os

    path, _ = cloud_file
    assert _cli("saliency", path, "-o", tmp_path / "tiled.npy", "--tiles", "2", "--scheduler", "sync") == 0
    assert _cli("saliency", path, "-o", tmp_path / "plain.npy") == 0
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "tiled.npy").stat().st_mode & 0o777 == 0o666 & ~umask
    assert (tmp_path / "plain.npy").stat().st_mode & 0o777 == 0o666 & ~umask


def _serve(handler):
    """A TCP server on a free loopback port running ``handler(connection)`` per client."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def loop():
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            threading.Thread(target=handler, args=(connection,), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()
    return server, f"tcp://127.0.0.1:{server.getsockname()[1]}"


def test_scheduler_that_is_an_http_server_is_refused_quickly():
    from cchsal.tiling import check_scheduler

    def http(connection):  # waits for a request, as an HTTP server does
        connection.recv(1024)
        connection.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
        connection.close()

    server, address = _serve(http)
    try:
        # the server never answers a silent client, so only the client's own socket timeout
        # can end this: the message says it fired (no wall-clock bound, which a loaded
        # machine would break)
        with pytest.raises(InputError, match="no Dask scheduler answered within 0.5 s"):
            check_scheduler(address, timeout=0.5)
    finally:
        server.close()


def test_scheduler_that_answers_garbage_is_refused():
    from cchsal.tiling import check_scheduler

    def garbage(connection):  # the first 8 bytes read as an absurd frame length
        connection.sendall(b"\xff" * 64)
        connection.close()

    server, address = _serve(garbage)
    try:
        with pytest.raises(InputError, match="not with a Dask handshake"):
            check_scheduler(address, timeout=2)
    finally:
        server.close()


def test_closed_port_and_bad_addresses(capsys, cloud_file, tmp_path):
    import socket

    from cchsal.tiling import check_scheduler

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    with pytest.raises(InputError, match="cannot connect"):
        check_scheduler(f"tcp://127.0.0.1:{port}")
    with pytest.raises(InputError, match="expected an address like tcp://host:8786"):
        check_scheduler("tcp://example")
    path, _ = cloud_file
    assert _cli("saliency", path, "-o", tmp_path / "out.npy", "--scheduler", f"tcp://127.0.0.1:{port}") == 1
    assert "cannot connect" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy"]


def test_a_real_scheduler_passes_the_check():
    distributed = pytest.importorskip("distributed")
    from cchsal.tiling import check_scheduler

    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=":0") as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        check_scheduler(cluster.scheduler_address)


def test_bins_and_samples_beyond_memory(capsys, tmp_path):
    from cchsal.cch import cch_paper_saliency

    with pytest.raises(ValueError, match=r"bins=1,000,000,000 .* would need .* of memory"):
        cch_paper_saliency(POINTS, np.arange(len(POINTS), dtype=float), bins=10**9)
    source = tmp_path / "s.ply"
    write_ply(source, POINTS, FACES)
    assert _cli("saliency", source, "-o", tmp_path / "o.npy", "--bins", "100000") == 1
    assert "bins=100,000" in capsys.readouterr().err
    pytest.importorskip("igl")
    assert _cli("metro", source, source, "--samples", "1000000000") == 1
    assert "samples=1,000,000,000 would need" in capsys.readouterr().err


def _tagged_processes(tag):
    """Live processes whose environment carries ``CCHSAL_TEST_RUN=tag`` (a run's children,
    orphaned or not), after a grace period for those already exiting."""
    import time

    psutil = pytest.importorskip("psutil")

    def alive():
        found = []
        for process in psutil.process_iter(["pid", "cmdline", "status"]):
            try:
                if process.info["status"] != psutil.STATUS_ZOMBIE and process.environ().get("CCHSAL_TEST_RUN") == tag:
                    found.append((process.info["pid"], " ".join(process.info["cmdline"] or [])[:120]))
            except (psutil.Error, OSError):
                continue
        return found

    deadline = time.monotonic() + 120  # a grace period, not a bound: it ends when they are gone
    while (left := alive()) and time.monotonic() < deadline:
        time.sleep(0.2)
    return left


def _interrupted_tiled_run(tmp_path, signame, *, script=None, ready=None, where=("--workers", "2")):
    """Run the tiled CLI on a 60k cloud in ``tmp_path``, send ``signame`` once ``ready``
    (lines the script prints) or once the tile folder exists; ``(returncode, stderr, leftover processes)``."""
    import os
    import signal
    import subprocess
    import sys
    import time
    import uuid

    pytest.importorskip("distributed")
    from cchsal.synthetic import bumpy_sphere_cloud

    points = bumpy_sphere_cloud(60_000, rng=1)
    np.save(tmp_path / "cloud.npy", points[0] if isinstance(points, tuple) else points)
    work = tmp_path / "work"
    work.mkdir()
    tag = uuid.uuid4().hex
    command = [sys.executable, "-c", script] if script else [sys.executable, "-m", "cchsal"]
    process = subprocess.Popen(
        [*command, "saliency", "cloud.npy", "-o", "out.npy", "--tiles", "2", *where, "--work-dir", "work"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "CCHSAL_TEST_RUN": tag},
    )  # fmt: skip
    try:
        if ready:
            waiting = set(ready)
            while waiting:
                line = process.stdout.readline()
                assert line, "the run ended before it could be interrupted"
                waiting.discard(line.strip())
        else:
            deadline = time.monotonic() + 120
            while not any(work.iterdir()) and time.monotonic() < deadline and process.poll() is None:
                time.sleep(0.05)
            time.sleep(0.5)
        assert process.poll() is None, "the run ended before it could be interrupted"
        process.send_signal(getattr(signal, signame))
        _, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    return process.returncode, stderr, _tagged_processes(tag)


@pytest.mark.slow
@pytest.mark.parametrize(
    "signame, code, where",
    [("SIGTERM", 143, ("--workers", "2")), ("SIGINT", 130, ("--workers", "2")), ("SIGTERM", 143, ("--scheduler", "processes")),
     ("SIGINT", 130, ("--scheduler", "processes"))],
)
def test_a_signal_during_a_tiled_run_leaves_nothing_behind(tmp_path, signame, code, where):
    """Tile folder, .part output and Dask cluster (or tile threads) cleaned up; no asyncio or Dask tracebacks."""
    returncode, stderr, left = _interrupted_tiled_run(tmp_path, signame, where=where)
    assert returncode == code, stderr
    assert "Traceback" not in stderr and "never retrieved" not in stderr, stderr
    assert list((tmp_path / "work").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy", "work"]
    assert left == []  # no worker, nanny or helper process outlives the run


# A local Dask cluster starts in a background thread while the driver scans and tiles; the
# driver then waits for it. Here the start is held up (before its workers exist, or once
# they are up and warmed), and the signal arrives while the driver waits.
_SLOW_CLUSTER_START = """
import os, sys, time
import cchsal.cli
from cchsal.tiling import executors

real_local_cluster, real_get = executors.local_cluster, executors.StartingExecutor.get

def slow_local_cluster(*args, **kwargs):
    if os.environ["HOLD"] == "before":
        time.sleep(3)
    made = real_local_cluster(*args, **kwargs)
    print("workers up", flush=True)
    if os.environ["HOLD"] == "after":
        time.sleep(3)
    return made

def get(self):
    print("waiting", flush=True)
    return real_get(self)

executors.local_cluster, executors.StartingExecutor.get = slow_local_cluster, get
if __name__ == "__main__":
    sys.exit(cchsal.cli.main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("signame, code, hold", [("SIGTERM", 143, "before"), ("SIGINT", 130, "after")])
def test_a_signal_during_the_cluster_start_leaves_nothing_behind(tmp_path, monkeypatch, signame, code, hold):
    monkeypatch.setenv("HOLD", hold)
    ready = {"waiting"} if hold == "before" else {"waiting", "workers up"}
    returncode, stderr, left = _interrupted_tiled_run(
        tmp_path, signame, script=_SLOW_CLUSTER_START, ready=ready, where=("--scheduler", "processes")
    )
    assert returncode == code, stderr
    assert "Traceback" not in stderr and "never retrieved" not in stderr, stderr
    assert list((tmp_path / "work").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy", "work"]
    assert left == []


_INTERRUPT_IN_A_GC_CALLBACK = """
import gc, os, signal, sys, time
from cchsal._signals import exit_code, terminate_like_interrupt

sent = []

def callback(phase, info):  # as Dask's scheduler installs one (distributed.gc)
    if phase == "start" and not sent:
        sent.append(signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here: Python can only report its exception

try:
    with terminate_like_interrupt():
        gc.callbacks.append(callback)
        gc.collect(0)  # the youngest generation: quick, before the signal comes again
        gc.callbacks.remove(callback)
        print("collected", flush=True)  # the interrupt did not come out of gc.collect()
        time.sleep(20)
        print("slept", flush=True)  # only if the interrupt was not delivered during the sleep
except KeyboardInterrupt as interrupt:
    sys.exit(exit_code(interrupt))
"""


def test_an_interrupt_swallowed_by_a_gc_callback_is_delivered_again():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _INTERRUPT_IN_A_GC_CALLBACK], capture_output=True, text=True, timeout=300)
    # the first raise was swallowed, and the second came during the sleep, not after it
    assert done.stdout.strip() == "collected", (done.stdout, done.stderr)
    assert done.returncode == 143, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr


@pytest.mark.parametrize("damage", ["cut", "overwrite"])
def test_damaged_laz_in_the_tiled_path_is_input_error(tmp_path, capsys, damage):
    pytest.importorskip("laspy")
    from cchsal.synthetic import bumpy_sphere_cloud

    points = bumpy_sphere_cloud(4000, rng=0)
    points = points[0] if isinstance(points, tuple) else points
    whole = tmp_path / "whole.laz"
    write_las(whole, points * 100)
    data = bytearray(whole.read_bytes())
    if damage == "cut":
        data = data[: len(data) // 2]
    else:  # same length, so the chunk table is still found: the points themselves are garbage
        middle = len(data) // 2
        data[middle : middle + 256] = bytes(range(256))
    bad = tmp_path / "bad.laz"
    bad.write_bytes(bytes(data))
    whole.unlink()
    code = _cli("saliency", bad, "-o", tmp_path / "out.laz", "--tiles", "2", "--scheduler", "sync")
    err = capsys.readouterr().err
    assert code in (0, 1), err  # garbage coordinates may still decode; never a crash
    if code == 1:
        assert "bad.laz" in err and "internal error" not in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.laz"]


def _die(item):
    import os

    os._exit(3)  # as the kernel's OOM killer would end a worker


@pytest.mark.slow
def test_a_worker_killed_mid_run_is_one_clear_error():
    pytest.importorskip("distributed")
    from cchsal.tiling.executors import DaskExecutor

    executor = DaskExecutor(None, 1, False)
    try:
        with pytest.raises(InputError, match="the Dask cluster failed: workers died while computing a tile"):
            executor.map(_die, [0])
    finally:
        executor.close()


def test_an_interrupt_inside_an_import_s_class_definition_is_an_interrupt(tmp_path, monkeypatch, capsys):
    # Ctrl-C that lands while a module defines a dataclass (scipy imports some lazily):
    # Python wraps what __set_name__ raises in RuntimeError; that said "internal error"
    # (exit 2, seen in CI with NUMBA_NUM_THREADS=4), now it is the interrupt (130)
    import cchsal.cli.saliency as saliency_cli
    from cchsal.cli import main

    class Descriptor:
        def __set_name__(self, owner, name):
            raise KeyboardInterrupt

    def interrupted_read(*args, **kwargs):
        type("Lazy", (), {"field": Descriptor()})  # RuntimeError from KeyboardInterrupt
        raise AssertionError("not reached")

    monkeypatch.setattr(saliency_cli, "read_surface", interrupted_read)
    source = tmp_path / "in.xyz"
    source.write_text("0 0 0\n1 0 0\n0 1 0\n")
    assert main(["saliency", str(source), "-o", str(tmp_path / "out.npy")]) == 130
    err = capsys.readouterr().err
    assert "internal error" not in err and err.startswith("cchsal: ")
