"""Experiment configs: one declaration gives validation, quick defaults, overrides and CLI options."""
from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest

from gp_control.experiments.config import ConfigError, ExperimentConfig, add_arguments, from_args, param


@dataclass(frozen=True)
class Demo(ExperimentConfig):
    seconds: float = param(10.0, "duration", unit="s", lo=0.0, lo_open=True, quick=1.0)
    budget: int = param(300, "GP budget", lo=1)
    names: tuple[str, ...] = param(("a", "b"), "names", choices=("a", "b", "c"))
    gain: float | None = param(None, "optional gain", lo=0.0, nullable=True)
    on: bool = param(True, "switch")


def test_quick_defaults_resolve_and_explicit_values_win():
    assert Demo().seconds == 10.0 and Demo(quick=True).seconds == 1.0
    assert Demo(quick=True, seconds=3).seconds == 3.0
    assert Demo.from_dict({"quick": True}).seconds == 1.0
    assert Demo().to_dict()["names"] == ["a", "b"]


@pytest.mark.parametrize("kw,match", [
    ({"seconds": 0.0}, "seconds must be > 0 s; got 0.0"),
    ({"seconds": float("nan")}, "seconds must be a finite number"),
    ({"budget": 2.5}, "budget must be an integer"),
    ({"budget": 0}, "budget must be >= 1"),
    ({"seed": -1}, "seed must be >= 0"),
    ({"names": ("a", "z")}, "names must be one of a, b, c"),
    ({"names": ()}, "names must not be empty"),
    ({"gain": -1.0}, "gain must be >= 0"),
    ({"on": "maybe"}, "on must be true or false"),
])
def test_invalid_values_name_the_field_and_the_range(kw, match):
    with pytest.raises(ConfigError, match=match.replace("(", r"\(").replace(")", r"\)")):
        Demo(**kw)


def test_unknown_override_keys_are_named():
    with pytest.raises(ConfigError, match="budgte is not a setting"):
        Demo.from_dict({"budgte": 3})


def test_cli_options_from_the_declaration():
    p = argparse.ArgumentParser()
    add_arguments(p, Demo)
    text = p.format_help()
    assert "--seconds" in text and "with --quick 1" in text and "--no-on" in text
    c = from_args(Demo, p.parse_args(["--quick", "--names", "a,c", "--budget", "50", "--no-on"]))
    assert c.quick and c.seconds == 1.0 and c.names == ("a", "c") and c.budget == 50 and c.on is False
    c = from_args(Demo, p.parse_args([]))
    assert c == Demo()
