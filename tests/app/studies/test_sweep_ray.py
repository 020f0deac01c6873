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

from grasp_viewer.run.choices import PerceptionChoice  # noqa: E402
from grasp_viewer.run.service import SequenceSpec  # noqa: E402
from grasp_viewer.studies.backends import ray_session, run_jobs  # noqa: E402
from grasp_viewer.studies.jobs import Job  # noqa: E402
from tests.helpers.cli import run_cli  # noqa: E402
from tests.helpers.split_scenes import PERCEPTION as SPLIT_PERCEPTION  # noqa: E402
from tests.helpers.split_scenes import SCENES as SPLIT_SCENES  # noqa: E402
from tracker.config import OCSORT  # noqa: E402
from tracker.errors import InputError  # noqa: E402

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
    table = f"demo+crossing__frames-{FRAMES}__projection.csv"
    assert without_timings(process / table) == without_timings(ray_out / table)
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
        tables.append(without_timings(tmp_path / backend / f"demo__frames-{FRAMES}__tune.csv"))
        best = next(line for line in out.splitlines() if line.startswith("best:"))
        tables[-1].append({"best": best})
    assert tables[0] == tables[1]


def test_diff_of_a_split_on_ray_equals_the_process_pool(capsys, local_ray: None, tmp_path: Path) -> None:
    split = tmp_path / "synthetic-train"
    for scene in SPLIT_SCENES:
        code, _, err = run_cli(
            capsys, "scenarios", "export", scene, split, "--frames", FRAMES, "--no-progress"
        )
        assert code == 0, err
    indexes = {}
    for backend in ("process", "ray"):
        out = tmp_path / backend
        code, _, err = run_cli(
            capsys, "diff", split, "--out", out, "--backend", backend, "--workers", 2, "--record", "light",
            "--json", out / "index.json", "--no-progress", *SPLIT_PERCEPTION,
        )  # fmt: skip
        assert code == 0, err
        index = json.loads((out / "index.json").read_text())
        for sequence in index["sequences"]:
            for kind in ("report", "recording"):
                assert Path(sequence[kind]).parent == out and Path(sequence[kind]).is_file()
                sequence[kind] = Path(sequence[kind]).name
        indexes[backend] = index
    assert indexes["ray"] == indexes["process"]
    assert sum(s["idsw"]["iou2d"] + s["idsw"]["voxel"] for s in indexes["ray"]["sequences"]) > 0
    assert ray.is_initialized()


def test_a_workers_input_error_stays_one_line(local_ray: None, tmp_path: Path) -> None:
    """A job failing on bad input in a Ray worker raises the InputError itself, without Ray's remote
    traceback (here: a sequence without ground truth, which the commands reject before the fan-out)."""
    folder = tmp_path / "NoGT"
    (folder / "det").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(
        "[Sequence]\nname=NoGT\nimDir=img1\nframeRate=25\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    (folder / "det" / "det.txt").write_text("1,-1,1,1,10,20,0.9\n2,-1,2,1,10,20,0.9\n")
    job = Job("row", SequenceSpec(str(folder)), OCSORT.to_dict(), PerceptionChoice(no_cache=True))
    with pytest.raises(InputError) as raised:
        run_jobs([job], backend="ray", progress=False)
    assert type(raised.value) is InputError
    assert str(raised.value) == f"{folder}: no ground truth to evaluate against"


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("127.0.0.1:1", "--address 127.0.0.1:1: cannot reach a Ray head there"),
        ("head-without-port", "expected HOST:PORT, ray://HOST:PORT or auto"),
    ],
)
def test_an_unreachable_address_fails_fast(capsys, tmp_path: Path, address: str, message: str) -> None:
    code, _, err = run_cli(
        capsys, "ablate", "demo", "--backend", "ray", "--address", address, "--out", tmp_path, "--no-progress"
    )
    assert code == 2
    assert err.count("\n") == 1 and message in err, err
