"""``gpc bench sweep`` on a robot that is not shipped: the grid's cells carry the robot, both runs agree."""
from __future__ import annotations

import shutil

import pytest

from gp_control.experiments.config import ConfigError
from gp_control.sweep import bench as B


@pytest.fixture()
def bare_arm(tmp_path):
    import robots

    path = tmp_path / "arm4.urdf"
    shutil.copy(robots.DESCRIPTIONS / "wam4.urdf", path)
    return str(path)


def test_robot_is_any_description_gpc_sim_takes(bare_arm, tmp_path):
    assert B.Config(robot=bare_arm).robot == bare_arm
    with pytest.raises(ConfigError, match="robot must be a shipped robot"):
        B.Config(robot=str(tmp_path / "missing.urdf"))
    grid = B.bench_grid(B.Config(cells=3, seconds=0.1, robot=bare_arm))
    assert len(grid.cells) == 3 and {c.overrides["robot"] for c in grid.cells} == {bare_arm}


def test_serial_and_parallel_runs_of_an_unshipped_robot_agree(bare_arm):
    res = B.run(B.Config(cells=2, seconds=0.1, robot=bare_arm))
    m = res.metrics
    assert m["cells"] == 2 and m["robot"] == bare_arm
    assert m["cells_ok"] == {"serial": 2, "parallel": 2}
    assert m["identical"] is True
