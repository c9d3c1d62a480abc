"""Grid files: expansion (product × listed blocks), canonical cell names, and errors that name what is wrong."""
import hashlib
import json

import pytest
import yaml

from gp_control.experiments import sim
from gp_control.sweep.command import find_grid, shipped_grids
from gp_control.sweep.grid import GridError, load_grid

from . import fake_experiment as fake


def test_product_times_blocks_in_order_without_duplicates():
    g = load_grid({"base": {"scale": 2.0},
                   "product": {"method": ["a", "b"], "seed": [0, 1, 2]},
                   "cells": [{}, {"noise": [0.5, 1.0]}, {"noise": 0.5}, {"noise": 1.0, "delay": [3]}]},
                  fake.Config)
    # blocks: {} (1) + noise 2 values (2) + a repeat of noise=0.5 (dropped) + noise=1,delay=3 (1) = 4 points
    assert len(g.cells) == 4 * 2 * 3
    first = [c.overrides for c in g.cells[:6]]
    assert first == [{"method": m, "scale": 2.0, "seed": s} for m in "ab" for s in range(3)]   # last key fastest
    assert g.cells[6].overrides == {"method": "a", "noise": 0.5, "scale": 2.0, "seed": 0}
    assert g.cells[-1].overrides == {"delay": 3, "method": "b", "noise": 1.0, "scale": 2.0, "seed": 2}
    assert len({c.name for c in g.cells}) == len(g.cells)


def test_cell_name_is_a_readable_slug_and_the_hash_of_the_canonical_overrides():
    g = load_grid({"base": {"scale": 2.0}, "product": {"noise": [0.25], "seed": [3]}}, fake.Config)
    (cell,) = g.cells
    slug, h = cell.name.rsplit("-", 1)
    assert slug == "noise=0.25,seed=3"                      # base values are not repeated in the slug
    canon = json.dumps({"noise": 0.25, "scale": 2.0, "seed": 3}, sort_keys=True, separators=(",", ":"))
    assert h == hashlib.sha256(canon.encode()).hexdigest()[:10]


def test_equal_configs_give_equal_names_whatever_the_spelling():
    a = load_grid({"product": {"noise": [1], "delay": [2], "seed": [0]}}, fake.Config).cells[0]
    b = load_grid({"product": {"seed": [0.0], "delay": ["2"], "noise": [1.0]}}, fake.Config).cells[0]
    assert a.name == b.name and a.overrides == {"delay": 2, "noise": 1.0, "seed": 0}
    c = load_grid({"base": {"scale": 3.0}, "product": {"noise": [1], "delay": [2], "seed": [0]}},
                  fake.Config).cells[0]
    assert c.name.split("-")[0] == a.name.split("-")[0] and c.hash != a.hash   # base enters the hash


def test_a_block_may_override_the_base_value():
    g = load_grid({"base": {"delay": 1}, "product": {"seed": [0]}, "cells": [{}, {"delay": [0, 5]}]}, fake.Config)
    assert [c.overrides["delay"] for c in g.cells] == [1, 0, 5]
    assert g.cells[0].name.startswith("seed=0-") and g.cells[2].name.startswith("delay=5,seed=0-")


def test_slug_is_file_safe_and_bounded():
    g = load_grid({"product": {"label": ["a b/c" + "x" * 300], "scale": [1.0 / 3.0], "seed": [0]}}, fake.Config)
    name = g.cells[0].name
    assert name.startswith("label=a_b_cxxx") and "/" not in name and " " not in name
    assert len(name) == 120 + 1 + 10
    g = load_grid({"product": {"scale": [1.0 / 3.0], "seed": [0]}}, fake.Config)
    assert g.cells[0].name.startswith("scale=0.333333,seed=0-")


@pytest.mark.parametrize("spec,match", [
    ({"product": {"nosuch": [1]}}, "'nosuch' is not a setting of this experiment"),
    ({"product": {"noise": [-1.0]}}, r"noise must be >= 0 N·m; got -1.0 \(cell noise=-1\)"),
    ({"product": {"method": ["z"]}}, "method must be one of a, b, c"),
    ({"product": {"noise": []}}, "empty list"),
    ({"product": {"noise": [1.0]}, "cells": [{"noise": [2.0]}]}, "in 'product' and in 'cells'"),
    ({"product": {}, "colour": "red"}, "unknown entry 'colour'"),
    ({"product": {}, "faults": {"f": ["seed"]}}, "'seed' is what results are aggregated over"),
    ({"product": {}, "faults": {"f": ["nosuch"]}}, "faults.f: 'nosuch' is not a setting"),
    ({"product": {}, "success": {"metric": "err"}}, "exactly one of max/min/equals"),
    ({"product": {}, "success": {"metric": "err", "max": "small"}}, "success.max must be a finite number"),
    ({"product": {}, "experiment": "controllers"}, "is for experiment 'controllers', not 'fake'"),
    ({"product": {"noise": [1.0]}, "cells": "not a list"}, "'cells' must be a list of mappings"),
])
def test_bad_grids_are_refused_with_a_message_naming_the_entry(spec, match):
    with pytest.raises(GridError, match=match):
        load_grid(spec, fake.Config, experiment="fake")


def test_unreadable_and_invalid_yaml_files(tmp_path):
    with pytest.raises(GridError, match="cannot read it"):
        load_grid(tmp_path / "missing.yaml", fake.Config)
    p = tmp_path / "bad.yaml"
    p.write_text("product: {noise: [1, 2\n")
    with pytest.raises(GridError, match="not valid YAML"):
        load_grid(p, fake.Config)
    p.write_text("- a\n- b\n")
    with pytest.raises(GridError, match="expected a mapping"):
        load_grid(p, fake.Config)


def test_shipped_grids_load_against_their_experiment():
    from gp_control.sweep.engine import resolve_experiment

    assert {"controllers", "tiny"} <= set(shipped_grids())
    for name in shipped_grids():
        path = find_grid(name)
        exp = yaml.safe_load(path.read_text())["experiment"]
        exp_name, module = resolve_experiment(exp)
        g = load_grid(path, module.Config, experiment=exp_name)
        assert g.cells and g.success and g.faults, name
        if name == "tiny":
            assert len(g.cells) == 2 * 2 * 4


def test_controllers_grid_is_one_at_a_time_around_the_nominal_point():
    from gp_control.sweep.robustness import fault_axes_of

    g = load_grid(find_grid("controllers"), sim.Config, experiment="sim")
    assert len(g.cells) == 7 * 3 * 20                      # as its header and the README say
    nominal = sim.Config.from_dict(g.base).to_dict()
    axes = [fault_axes_of(sim.Config.from_dict(c.overrides).to_dict(), nominal, g.faults) for c in g.cells]
    assert all(len(a) <= 1 for a in axes)                   # no cell varies two fault axes at once
    assert set(g.faults) == {"parameter_error", "encoder", "torque_noise", "delay", "payload"}
    assert {a[0] for a in axes if a} == set(g.faults)       # every axis has cells
    assert sum(not a for a in axes) == len({c.overrides["controller"] for c in g.cells}) * \
        len({c.overrides["seed"] for c in g.cells})         # nominal cells: one per method and seed
