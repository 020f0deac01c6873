"""The sweep runner: picklable jobs, perception computed once before the fan-out, search parameters and
trials, and `grasp-viewer tune` on the process pool."""

from __future__ import annotations

import csv
import pickle
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, run_sequence
from grasp_viewer.studies.jobs import (
    Job,
    expand_sequences,
    perception_config,
    prepare_perception,
    run_job,
    summarise,
)
from grasp_viewer.studies.searches import SearchParam, parse_param, search_trials
from tests.helpers.cli import run_cli
from tracker.ablation import study
from tracker.config import GRASPTRACK, OCSORT
from tracker.errors import InputError

FRAMES = 20


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("perception-cache")


@pytest.fixture(autouse=True)
def _isolated_cache(monkeypatch: pytest.MonkeyPatch, cache_dir: Path) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(cache_dir))


def test_perception_is_computed_once_and_jobs_only_read_it(cache_dir: Path) -> None:
    sequences = expand_sequences(["demo"], None, FRAMES)
    configs = [row.config for row in study("components").rows]
    choice = prepare_perception(sequences, PerceptionChoice(recompute=True), configs, progress=False)
    assert choice.cache_dir == cache_dir.resolve() and not choice.recompute
    spec, _ = sequences[0]
    for config in configs:
        sequence = spec.open()
        perception = build_perception(sequence, choice, config)
        run_sequence(RunRequest(sequence, config, choice, progress=False), perception)
        for component in ("detections", "depth", "masks", "embeddings"):
            assert perception.stats[component].computed == 0, component


def test_jobs_and_results_pickle() -> None:
    sequences = expand_sequences(["demo"], 3, FRAMES)
    spec, _ = sequences[0]
    assert spec.source == "scenario:demo" and spec.seed == 3
    job = Job("baseline", spec, GRASPTRACK.to_dict(), PerceptionChoice(no_cache=True))
    assert pickle.loads(pickle.dumps(job)) == job
    result = pickle.loads(pickle.dumps(run_job(job)))
    assert result.sequence == "demo" and result.frames == FRAMES
    assert summarise("baseline", [result]).metrics["HOTA"] == result.metrics["HOTA"]


def test_sequence_paths_become_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "Seq"
    folder.mkdir()
    (folder / "seqinfo.ini").write_text(
        "[Sequence]\nname=Seq\nimDir=img1\nframeRate=25\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    monkeypatch.chdir(tmp_path)
    ((spec, _),) = expand_sequences(["Seq"], None, None)
    assert spec.source == str(folder.resolve())
    with pytest.raises(InputError, match="given twice"):
        expand_sequences(["Seq", str(folder)], None, None)


def test_perception_config_covers_every_need() -> None:
    two_d = OCSORT
    assert not perception_config([two_d]).needs_depth
    union = perception_config([two_d, GRASPTRACK.replace(projection="box", appearance=False)])
    assert union.needs_depth and union.projection == "box" and not union.appearance
    union = perception_config([two_d.replace(appearance=True), GRASPTRACK])
    assert union.needs_depth and union.projection == "mask" and union.appearance


def test_parse_param_types_ranges_and_choices() -> None:
    assert parse_param("iou_threshold=0.2:0.5", GRASPTRACK) == SearchParam("iou_threshold", low=0.2, high=0.5)
    assert parse_param("max-age=10:40", GRASPTRACK) == SearchParam("max_age", low=10, high=40, integer=True)
    assert parse_param("association=iou2d,voxel", GRASPTRACK).choices == ("iou2d", "voxel")
    assert parse_param("danc=true,false", GRASPTRACK).choices == (True, False)
    assert parse_param("voxel_size=0.2,0.6", GRASPTRACK).choices == (0.2, 0.6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("iou_threshold", "expected FIELD=LOW:HIGH"),
        ("speed=1:2", "expected FIELD=LOW:HIGH"),
        ("iou_threshold=0.5:0.2", "must be below HIGH"),
        ("iou_threshold=0.2:1.5", "iou_threshold must be in [0, 1]"),
        ("iou_threshold=a:b", "'a' is not a valid float"),
        ("association=iou2d:voxel", "is a str field"),
        ("association=iou2d,cuboid", "association must be one of"),
        ("danc=maybe", "'maybe' is not a valid bool"),
    ],
)
def test_parse_param_rejects_bad_params(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")) as raised:
        parse_param(text, GRASPTRACK)
    assert str(raised.value).startswith(f"--param {text!r}")


def test_search_trials_are_seeded_and_inside_the_space() -> None:
    params = [
        SearchParam("iou_threshold", low=0.2, high=0.5),
        SearchParam("max_age", low=10, high=12, integer=True),
        SearchParam("association", choices=("iou2d", "voxel")),
    ]
    trials = search_trials(params, search="random", samples=20, seed=7, grid_points=3)
    assert trials == search_trials(params, search="random", samples=20, seed=7, grid_points=3)
    assert trials != search_trials(params, search="random", samples=20, seed=8, grid_points=3)
    assert all(0.2 <= t["iou_threshold"] <= 0.5 and t["max_age"] in (10, 11, 12) for t in trials)
    assert {t["association"] for t in trials} == {"iou2d", "voxel"}
    assert all(type(t["max_age"]) is int and type(t["iou_threshold"]) is float for t in trials)
    grid = search_trials(params, search="grid", samples=1, seed=0, grid_points=3)
    assert len(grid) == 3 * 3 * 2
    assert sorted({t["iou_threshold"] for t in grid}) == [0.2, 0.35, 0.5]
    np.testing.assert_array_equal(sorted({t["max_age"] for t in grid}), [10, 11, 12])
    with pytest.raises(InputError, match="searched once"):
        search_trials(params + params[:1], search="random", samples=1, seed=0, grid_points=3)


def test_tune_on_the_process_pool(capsys, tmp_path: Path) -> None:
    code, out, err = run_cli(
        capsys,
        "tune",
        "demo",
        "--frames",
        FRAMES,
        "--param",
        "iou_threshold=0.2:0.5",
        "--param",
        "association=iou2d,voxel",
        "--samples",
        3,
        "--workers",
        2,
        "--out",
        tmp_path,
        "--no-progress",
    )
    assert code == 0, err
    with (tmp_path / f"demo__frames-{FRAMES}__tune.csv").open() as handle:
        trials = list(csv.DictReader(handle))
    assert [t["trial"] for t in trials] == ["1", "2", "3"]
    best = max(trials, key=lambda t: (float(t["HOTA"]), -int(t["trial"])))
    assert f"best: trial {best['trial']} (HOTA {best['HOTA']})" in out
    assert f"--set iou_threshold={best['iou_threshold']}" in out
    assert "grasp-viewer run demo --preset grasptrack" in out


def test_tune_bad_param_is_one_line(capsys, tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "tune", "demo", "--param", "voxel_size=1:0.5", "--out", tmp_path)
    assert code == 2
    assert err.count("\n") == 1 and "--param 'voxel_size=1:0.5'" in err
