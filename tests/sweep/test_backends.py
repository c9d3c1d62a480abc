"""serial == process == ray, bit for bit, on a tiny grid of real `gpc sim` cells (one local Ray instance: its
start-up is slow)."""
import pytest

from gp_control.experiments import sim
from gp_control.sweep import run_sweep
from gp_control.sweep.backends import BackendError, make_backend
from gp_control.sweep.command import find_grid
from gp_control.sweep.grid import load_grid
from gp_control.sweep.store import CellStore


def _tiny():
    return load_grid(find_grid("tiny"), sim.Config, experiment="sim")


def _metrics(out, grid):
    recs = CellStore(out, "sim").records(grid.cells)
    assert len(recs) == len(grid.cells) and all(r["status"] == "ok" for r in recs.values())
    return {name: r["metrics"] for name, r in recs.items()}


def test_serial_process_and_ray_give_identical_numbers(tmp_path):
    ray = pytest.importorskip("ray")
    g = _tiny()
    got = {}
    for backend in ("serial", "process", "ray"):
        out = tmp_path / backend
        run_sweep("sim", g, out, backend=backend, workers=2, progress=False)
        got[backend] = _metrics(out, g)
    assert not ray.is_initialized()                      # the backend shut down the instance it started
    assert got["process"] == got["serial"]               # == on floats parsed from JSON: bit for bit
    assert got["ray"] == got["serial"]
    workers = {b: {r["worker"] for r in CellStore(tmp_path / b, "sim").records(g.cells).values()}
               for b in got}
    assert len(workers["serial"]) == 1 and len(workers["process"]) == 2   # really run elsewhere
    assert not workers["ray"] & workers["serial"]
    # and the cells differ among themselves: the equality above is not that of constants
    assert len({m["rms_error_norm"] for m in got["serial"].values()}) == len(g.cells)


def test_backend_arguments_are_checked():
    with pytest.raises(BackendError, match="--backend must be one of serial, process, ray"):
        make_backend("mpi")
    with pytest.raises(BackendError, match="--workers must be an integer >= 1"):
        make_backend("process", 0)
    with pytest.raises(BackendError, match="--address is for the ray backend"):
        make_backend("process", 2, "127.0.0.1:6379")
