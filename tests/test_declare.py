"""Declared scenes: one declaration gives the validation, the command-line options with
units in --help, and TOML scene files (foulingjax.declare)."""

import math
import re
from dataclasses import dataclass

import pytest

from foulingjax import declare
from foulingjax.cli import build_parser, main
from foulingjax.declare import Interval, param
from foulingjax.scenes.microchannel import MicrochannelScene
from foulingjax.scenes.pore_clogging import PoreScene
from foulingjax.scenes.column import ColumnScene
from foulingjax.scenes.deposition import DepositionScene
from foulingjax.scenes.resuspension import ResuspensionScene
from foulingjax.scenes.throat import ThroatScene

SCENES = {"microchannel": MicrochannelScene, "pore-clogging": PoreScene, "throat": ThroatScene,
          "column": ColumnScene, "deposition": DepositionScene, "resuspension": ResuspensionScene}


def test_interval_bounds_are_open_or_closed_as_written():
    i = Interval("(0, 1]")
    assert not i.contains(0.0) and i.contains(1.0) and i.contains(1e-300)
    assert not i.contains(float("nan")) and not i.contains(True) and not i.contains(1.0000001)
    j = Interval("[-1, inf)")
    assert j.contains(-1) and j.contains(1e300) and not j.contains(float("inf"))
    with pytest.raises(ValueError, match="not an interval"):
        Interval("0..1")


@dataclass(frozen=True)
class _Toy:
    speed: float = param(1.0, unit="m/s", range="(0, 10]", help="speed")
    count: int = param(3, range="[1, 5]", static=True, help="count")
    mode: str = param("a", choices=("a", "b"), help="mode")


def test_validation_names_the_field_range_unit_and_value():
    declare.validate(_Toy())
    with pytest.raises(ValueError, match=r"speed must be in \(0, 10\] m/s; got 0.0"):
        declare.validate(_Toy(speed=0.0))
    with pytest.raises(ValueError, match=r"speed must be .*got nan"):
        declare.validate(_Toy(speed=math.nan))
    with pytest.raises(ValueError, match=r"count must be an integer in \[1, 5\]; got 2.0"):
        declare.validate(_Toy(count=2.0))
    with pytest.raises(ValueError, match=r"mode must be one of a, b; got 'c'"):
        declare.validate(_Toy(mode="c"))
    with pytest.raises(ValueError, match="unknown key.*sped.*known: count, mode, speed"):
        declare.from_sources(_Toy, {"sped": 1.0})


def _help_of(scene):
    sub = build_parser()._subparsers._group_actions[0].choices["run"]
    return sub._subparsers._group_actions[0].choices[scene].format_help()


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_every_declared_field_is_an_option_with_its_unit(scene):
    text = re.sub(r"\s+", " ", _help_of(scene))
    text = text[text.index("options:"):]
    for name, typ, default, meta in declare.fields_of(SCENES[scene]):
        if meta["cli"] is False:
            continue
        opt = "--" + name.replace("_", "-")
        assert opt in text, opt
        if meta["unit"]:
            # the help paragraph of the option carries the unit before its default
            para = text[text.index(f"{opt} {name.upper()}"):]
            para = para[:para.index("(default")]
            assert para.rstrip().endswith(", " + meta["unit"]), (opt, para)
        if meta["range"] is not None:
            assert f"allowed {meta['range']}" in text


def _bad_value(typ, meta):
    if typ is bool:
        return None
    if typ is int:
        return str(int(meta["range"].hi) + 1) if meta["range"] is not None else None
    return "nan"


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_every_declared_field_is_validated_on_the_command_line(scene, capsys, tmp_path):
    for name, typ, default, meta in declare.fields_of(SCENES[scene]):
        bad = _bad_value(typ, meta)
        if bad is None or meta["cli"] is False:
            continue
        opt = "--" + name.replace("_", "-")
        rc = main(["run", scene, opt, bad, "--out", str(tmp_path / "x.h5"), "--plot", ""])
        err = capsys.readouterr().err
        assert rc == 2, (opt, err)
        assert f"{opt} must be" in err and (bad in err), (opt, err)
        assert not (tmp_path / "x.h5").exists()


def test_scene_files_use_the_same_declaration(tmp_path, capsys):
    f = tmp_path / "scene.toml"
    f.write_text("case = 12\n")
    assert main(["run", "throat", "--scene", str(f)]) == 2
    assert "--case must be an integer in [1, 10]; got 12" in capsys.readouterr().err
    f.write_text("cases = 2\n")
    assert main(["run", "throat", "--scene", str(f)]) == 2
    assert "unknown key(s) cases" in capsys.readouterr().err
