"""The Ray backend on a real local Ray of 2 CPUs: the same tables as the process pool.

One Ray for the module (starting it takes about 10 s), started the way `--backend ray` starts its own;
the commands find it running and use it.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
ray = pytest.importorskip("ray", reason='Ray is not installed (pip install "grasp-viewer[ray]")')

from grasp_viewer.sweep import ray_session  # noqa: E402
from tests.cli import run_cli  # noqa: E402

FRAMES = 20
TIMING_COLUMNS = ("tracker_seconds", "tracker_fps")


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    with ray_session(None, workers=2):
        yield
    assert not ray.is_initialized()


@pytest.fixture(autouse=True)
def _isolated_cache(monkeypatch: pytest.MonkeyPatch, tmp_path_factory: pytest.TempPathFactory) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "perception-cache"))


def without_timings(path: Path) -> list[dict[str, str]]:
    with path.open() as handle:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(handle)]


def test_local_ray_has_two_cpus(local_ray: None) -> None:
    assert ray.cluster_resources()["CPU"] == 2


def test_ablate_ray_equals_process(capsys, local_ray: None, tmp_path: Path) -> None:
    outputs = {}
    for backend in ("process", "ray"):
        out = tmp_path / backend
        code, _, err = run_cli(
            capsys,
            "ablate",
            "demo",
            "crossing",
            "--study",
            "projection",
            "--frames",
            FRAMES,
            "--backend",
            backend,
            "--workers",
            2,
            "--out",
            out,
            "--json",
            out / "projection.json",
            "--no-progress",
        )
        assert code == 0, err
        outputs[backend] = out
    process, ray_out = outputs["process"], outputs["ray"]
    assert without_timings(process / "projection.csv") == without_timings(ray_out / "projection.csv")
    # Every TrackEval field of every row, per sequence and combined, to the last bit.
    metrics = [
        [row["metrics"] for row in json.loads((folder / "projection.json").read_text())["rows"]]
        for folder in (process, ray_out)
    ]
    assert metrics[0] == metrics[1]
    assert ray.is_initialized()  # the command used the running Ray and left it running


def test_tune_ray_equals_process(capsys, local_ray: None, tmp_path: Path) -> None:
    tables = []
    for backend in ("process", "ray"):
        code, out, err = run_cli(
            capsys,
            "tune",
            "demo",
            "--frames",
            FRAMES,
            "--param",
            "iou_threshold=0.2:0.5",
            "--param",
            "voxel_size=0.2:1.0",
            "--samples",
            3,
            "--backend",
            backend,
            "--workers",
            2,
            "--out",
            tmp_path / backend,
            "--no-progress",
        )
        assert code == 0, err
        tables.append(without_timings(tmp_path / backend / "tune.csv"))
        best = next(line for line in out.splitlines() if line.startswith("best:"))
        tables[-1].append({"best": best})
    assert tables[0] == tables[1]
