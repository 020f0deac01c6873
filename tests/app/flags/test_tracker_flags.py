"""The tracker flags come from TrackerConfig itself: every field is a documented flag of every command
that runs the tracker, a new field becomes one with no other edit, and FIELD=VALUE is parsed once."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from grasp_viewer.flags.options import expand_options
from grasp_viewer.flags.tracker_flags import field_help
from grasp_viewer.run.choices import TrackerChoice
from grasp_viewer.run.config_fields import config_field, config_fields, parse_value
from tests.helpers.cli import run_cli
from tests.helpers.shared_data import REPO
from tracker.config import GRASPTRACK, OCSORT, TrackerConfig
from tracker.errors import InputError

TRACKER_COMMANDS = ("run", "diff", "replay", "ablate", "tune")


def resolve(*args: str) -> TrackerChoice:
    """The TrackerChoice the tracker flags make of `args`, through Typer as a command gets it."""
    got: list[TrackerChoice] = []

    def command(*, tracker: TrackerChoice) -> None:
        got.append(tracker)

    app = typer.Typer()
    app.command()(expand_options(command))
    result = CliRunner().invoke(app, list(args), catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return got[0]


def test_every_config_field_is_a_documented_flag() -> None:
    names = [f.name for f in dataclasses.fields(TrackerConfig)]
    assert [f.name for f in config_fields()] == names
    for target in config_fields():
        assert target.doc, f"TrackerConfig.{target.name} has no docstring: its flag would have no help"
        assert target.has_flag, f"TrackerConfig.{target.name}: a {target.kind} cannot be written as a flag"
        assert "(default: " in field_help(target)
    assert config_field("use_byte").flag == "--byte/--no-byte"
    assert config_field("voxel-size").flag == "--voxel-size"
    assert config_field("association").choices == ("iou2d", "mask_iou", "voxel")
    assert config_field("voxel_size").optional and config_field("voxel_size").kind is float
    assert not config_field("cloud_stride").optional and config_field("cloud_stride").kind is int


def test_help_gives_each_presets_value_where_they_differ() -> None:
    assert field_help(config_field("association")).endswith(
        "One of: `iou2d`, `mask_iou`, `voxel`. (default: voxel, ocsort: iou2d)"
    )
    # The unit and the per-unit defaults, from the docstring.
    voxel_help = field_help(config_field("voxel_size"))
    assert "in the depth's unit" in voxel_help and "0.4 for relative [0, 255] depth" in voxel_help
    assert "voxel_footprint_px pixels at the median depth" in voxel_help
    assert voxel_help.endswith("A number, or `none`. (default: none)")
    assert field_help(config_field("cloud_stride")).endswith("(default: 1)")


def test_the_papers_named_flags_work_as_before() -> None:
    choice = resolve(
        "--association", "iou2d", "--no-appearance", "--no-danc", "--no-docm", "--projection", "box",
        "--voxel-size", "0.5", "--occlusion-alpha", "2", "--no-byte", "--det-thresh", "0.5",
        "--iou-threshold", "0.25", "--max-age", "10", "--min-hits", "2",
    )  # fmt: skip
    assert choice.config == GRASPTRACK.replace(
        association="iou2d",
        appearance=False,
        danc=False,
        docm=False,
        projection="box",
        voxel_size=0.5,
        occlusion_alpha=2.0,
        use_byte=False,
        det_thresh=0.5,
        iou_threshold=0.25,
        max_age=10,
        min_hits=2,
    )
    assert choice.run_name == (
        "grasptrack__appearance-off_association-iou2d_danc-off_det-thresh-0.5_docm-off_iou-threshold-0.25_"
        "max-age-10_min-hits-2_occlusion-alpha-2_projection-box_use-byte-off_voxel-size-0.5"
    )
    assert resolve().run_name == "grasptrack" and resolve("--preset", "ocsort").config == OCSORT
    # A flag set to the preset's own value changes nothing, so it does not name the run.
    assert resolve("--association", "voxel").run_name == "grasptrack"


def test_set_reaches_every_field_and_wins_over_its_flag() -> None:
    choice = resolve("--voxel-size", "0.5", "--set", "voxel_size=0.6", "--set", "cloud-stride=2")
    assert choice.config.voxel_size == 0.6 and choice.config.cloud_stride == 2
    assert resolve("--voxel-size", "0.5", "--set", "voxel_size=none").config.voxel_size is None
    assert resolve("--voxel-size", "none").config.voxel_size is None
    assert resolve("--cloud-stride", "4").config.cloud_stride == 4
    assert resolve("--set", "principal_point=box_center").config.principal_point == "box_center"
    assert resolve("--set", "use_byte=off").config.use_byte is False


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "nope=1"], "--set 'nope=1': expected FIELD=VALUE with FIELD one of appearance, "),
        (["--set", "voxel_size=abc"], "--set 'voxel_size=abc': 'abc' is not a valid float"),
        (["--set", "danc=maybe"], "--set 'danc=maybe': 'maybe' is not a valid bool"),
        (["--voxel-size", "many"], "--voxel-size 'many': 'many' is not a valid float"),
        (
            ["--association", "chamfer"],
            "tracker settings: association must be one of ['iou2d', 'mask_iou', 'voxel']",
        ),
        (["--preset", "sort"], "unknown preset 'sort'; known: ocsort, grasptrack"),
    ],
)
def test_bad_tracker_flags_are_one_line(capsys, args: list[str], message: str) -> None:
    code, _, err = run_cli(capsys, "run", "demo", *args)
    assert code == 2 and err.startswith(f"grasp-viewer: error: {message}") and err.count("\n") == 1


def test_parse_value_is_the_fields_type() -> None:
    assert parse_value(config_field("max_age"), "12") == 12
    assert parse_value(config_field("danc"), "On") is True
    assert parse_value(config_field("association"), "voxel") == "voxel"
    with pytest.raises(ValueError, match="'none' is not a valid int"):
        parse_value(config_field("max_age"), "none")
    assert isinstance(InputError("x"), ValueError)


NEW_FIELD = '''
    halo_px: int = 2
    """Pixels of halo grown around each mask before back-projection (a field added by a test). Unit: px."""

'''

CHILD = """
import sys
import tracker.config
from grasp_viewer.cli import main

assert tracker.config.__file__.startswith({copy!r}), tracker.config.__file__
for command in {commands!r}:
    print("=== " + command, flush=True)
    try:
        main([command, "--help"])
    except SystemExit:
        pass
main(["run", "demo", "--frames", "2", "--no-record", "--no-progress", "--halo-px", "5"])
"""


def test_a_new_config_field_is_a_flag_of_every_tracker_command(tmp_path: Path) -> None:
    """A copy of the tracker whose config.py has one field more, and nothing else changed: the field is
    a flag of run, diff, replay (for --rerun-tracker), ablate and tune, with its docstring as help, and a
    run given it names its change."""
    copy = tmp_path / "packages"
    shutil.copytree(REPO / "tracker", copy / "tracker", ignore=shutil.ignore_patterns("__pycache__"))
    config = copy / "tracker" / "config.py"
    source = config.read_text()
    anchor = "    def __post_init__(self) -> None:"
    assert source.count(anchor) == 1
    config.write_text(source.replace(anchor, NEW_FIELD.lstrip("\n") + anchor))
    script = CHILD.format(copy=str(copy), commands=TRACKER_COMMANDS)
    env = {
        **os.environ,
        "PYTHONPATH": str(copy),
        "COLUMNS": "250",
        "GRASP_CACHE_DIR": str(tmp_path / "cache"),
    }
    # The child runs in tmp_path, so the checkout's own tracker/ is not the first on its path.
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    helps = dict(part.split("\n", 1) for part in done.stdout.split("=== ")[1:])
    assert set(helps) == set(TRACKER_COMMANDS)
    for command, text in helps.items():
        words = " ".join(text.replace("│", " ").split())
        assert "--halo-px" in words and "Pixels of halo grown around each mask" in words, command
        assert "Unit: px. (default: 2)" in words, command
    assert (tmp_path / "recordings" / "demo__grasptrack__halo-px-5__frames-2.txt").is_file()
