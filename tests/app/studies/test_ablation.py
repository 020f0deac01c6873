"""Ablation studies: the rows switch exactly what tracker/ablation.py documents, and `grasp-viewer ablate`
prints the paper's six-row components table on `demo`, with its CSV, PNG and JSON, or one line for bad
input."""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

import pytest
from PIL import Image

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, run_sequence
from tests.helpers.cli import run_cli
from tests.helpers.shared_data import REPO
from tracker.ablation import STUDIES, study
from tracker.config import GRASPTRACK, OCSORT, TrackerConfig
from tracker.io.sources import open_sequences
from tracker.metrics import evaluate_sequence

FRAMES = 30
BASELINE_CHANGES = {
    "association": "iou2d",
    "appearance": False,
    "danc": False,
    "docm": False,
    "depth_state": False,
}


def differences(a: TrackerConfig, b: TrackerConfig) -> dict[str, object]:
    """Fields where b differs from a, with b's values."""
    first, second = a.to_dict(), b.to_dict()
    return {name: second[name] for name in first if first[name] != second[name]}


def test_components_rows_switch_what_is_documented() -> None:
    components = study("components")
    # The paper's component table, in its order, after the two baselines it may start from (its baseline
    # row is OC-SORT's published no-BYTE run; GRASPTrack keeps BYTE): appearance is on in every row but
    # the baselines.
    assert [row.name for row in components.rows] == [
        "OC-SORT",
        "baseline",
        "+appearance",
        "+appearance+voxel IoU",
        "+appearance+DANC",
        "+appearance+voxel IoU+DANC",
        "all",
    ]
    baseline = components.row("baseline").config
    assert differences(GRASPTRACK, baseline) == BASELINE_CHANGES
    assert baseline.use_byte  # OC-SORT with BYTE: the two stages stay in every row
    danc = {"danc": True, "depth_state": True}
    expected = {
        "+appearance": {"appearance": True},
        "+appearance+voxel IoU": {"appearance": True, "association": "voxel"},
        "+appearance+DANC": {"appearance": True, **danc},
        "+appearance+voxel IoU+DANC": {"appearance": True, "association": "voxel", **danc},
        "all": {"association": "voxel", "appearance": True, "docm": True, **danc},
    }
    for name, changes in expected.items():
        assert differences(baseline, components.row(name).config) == changes, name
    assert components.row("all").config == GRASPTRACK
    assert components.row("OC-SORT").config == OCSORT and not OCSORT.use_byte
    assert components.reference == "OC-SORT"


@pytest.mark.parametrize(
    ("name", "field", "values"),
    [
        ("voxel-size", "voxel_size", [None, 0.02, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]),
        ("voxel-footprint", "voxel_footprint_px", [1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0]),
        ("occlusion-alpha", "occlusion_alpha", [1.0, 2.0, 3.0, 4.0, 5.0]),
        ("projection", "projection", ["mask", "box"]),
    ],
)
def test_one_field_studies_vary_only_their_field(name: str, field: str, values: list[object]) -> None:
    chosen = study(name)
    assert chosen.varied == field
    assert [getattr(row.config, field) for row in chosen.rows] == values
    for row in chosen.rows:
        assert set(differences(GRASPTRACK, row.config)) <= {field}
    # The marked row is GRASPTrack's own value (for the voxel size: none, the default rule).
    assert chosen.row(chosen.reference).config == GRASPTRACK


def test_unknown_study_names_the_known_ones() -> None:
    with pytest.raises(
        ValueError,
        match="components, overview, cues, ocr-cloud, voxel-size, voxel-footprint, occlusion-alpha, "
        "projection",
    ):
        study("everything")
    assert list(STUDIES) == [
        "components",
        "overview",
        "cues",
        "ocr-cloud",
        "voxel-size",
        "voxel-footprint",
        "occlusion-alpha",
        "projection",
    ]


def test_the_overview_puts_the_presets_beside_the_component_rows() -> None:
    overview = study("overview")
    assert [row.name for row in overview.rows] == [
        "ocsort",
        "grasptrack iou2d",
        "grasptrack",
        *(row.name for row in study("components").rows if row.name not in ("OC-SORT", "all")),
    ]
    assert overview.row("ocsort").config == OCSORT
    assert overview.row("grasptrack iou2d").config == GRASPTRACK.replace(association="iou2d")
    assert overview.row("grasptrack").config == GRASPTRACK


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("perception-cache")


@pytest.fixture(autouse=True)
def _isolated_cache(monkeypatch: pytest.MonkeyPatch, cache_dir: Path) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(cache_dir))


def test_components_table_on_demo(capsys, tmp_path: Path) -> None:
    out = tmp_path / "ablations"
    code, stdout, err = run_cli(
        capsys,
        "ablate",
        "demo",
        "--study",
        "components",
        "--frames",
        FRAMES,
        "--workers",
        2,
        "--out",
        out,
        "--json",
        tmp_path / "components.json",
        "--no-progress",
    )
    assert code == 0, err
    # Named by the sequences and frames: a study of other sequences does not overwrite it.
    with (out / f"demo__frames-{FRAMES}__components.csv").open() as handle:
        lines = list(csv.DictReader(handle))
    names = [line["row"] for line in lines]
    assert names == [row.name for row in study("components").rows]
    # The printed table holds the CSV's numbers (percent, 3 decimals), uncut on an 80-column terminal
    # (a long row name wraps instead), in the CSV's order on the first line of each row.
    printed_rows = [text for text in stdout.splitlines() if re.search(r"│ +\d+\.\d{3} │", text)]
    assert len(printed_rows) == len(lines)
    for line, printed in zip(lines, printed_rows, strict=True):
        for column in ("HOTA", "AssA", "IDF1", "IDSW"):
            assert f" {line[column]} " in printed, (line["row"], column)
        for column in ("HOTA", "AssA", "IDF1"):
            assert 50.0 < float(line[column]) <= 100.0, (line["row"], column)
        assert line["sequences"] == "demo" and int(line["frames"]) == FRAMES
        assert float(line["tracker_fps"]) > 0
    assert lines[1]["changes"] == "; ".join(f"{k}={v}" for k, v in BASELINE_CHANGES.items())
    with Image.open(out / f"demo__frames-{FRAMES}__components.png") as image:
        image.verify()
        assert image.format == "PNG" and image.size[0] > 400
    rows = json.loads((tmp_path / "components.json").read_text())["rows"]
    assert [row["name"] for row in rows] == names
    assert set(rows[0]["metrics"]) == {"demo", "COMBINED_SEQ"}

    # The `all` row equals a plain run of GRASPTrack on freshly opened perception.
    (sequence,) = open_sequences("demo", frames=FRAMES)
    outcome = run_sequence(
        RunRequest(sequence, GRASPTRACK, PerceptionChoice(), progress=False),
        build_perception(sequence, PerceptionChoice(), GRASPTRACK),
    )
    direct = evaluate_sequence(sequence.ground_truth, outcome.results, sequence.info)
    assert rows[-1]["metrics"]["demo"] == json.loads(json.dumps(dict(direct)))


def test_sequence_without_ground_truth_is_one_line(capsys, tmp_path: Path) -> None:
    folder = tmp_path / "NoGT"
    (folder / "det").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(
        "[Sequence]\nname=NoGT\nimDir=img1\nframeRate=25\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    (folder / "det" / "det.txt").write_text("1,-1,1,1,10,20,0.9\n2,-1,2,1,10,20,0.9\n")
    code, _, err = run_cli(capsys, "ablate", folder, "--out", tmp_path / "out", "--no-progress")
    assert code == 2
    assert err.count("\n") == 1 and "no ground truth" in err and str(folder) in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (("--study", "everything"), "--study: unknown study 'everything'"),
        (("--backend", "slurm"), "--backend must be one of process, ray"),
        (("--address", "auto"), "--address is the Ray cluster's address"),
        (("nowhere-scenario",), "nowhere-scenario: no such folder or file"),
    ],
)
def test_bad_input_is_one_line(capsys, tmp_path: Path, flags: tuple[str, ...], message: str) -> None:
    sequences = () if flags[0].startswith("-") else flags
    options = flags if flags[0].startswith("-") else ()
    args = ("ablate", *(sequences or ("demo",)), *options, "--out", tmp_path, "--no-progress")
    code, _, err = run_cli(capsys, *args)
    assert code == 2
    assert err.count("\n") == 1 and message in err, err


def test_ray_backend_without_ray_says_how_to_install(capsys, monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    code, _, err = run_cli(capsys, "ablate", "demo", "--backend", "ray", "--out", tmp_path, "--no-progress")
    assert code == 2
    assert err.count("\n") == 1 and 'pip install "grasp-viewer[ray]"' in err


def test_voxel_size_rows_name_each_units_default() -> None:
    from grasp_viewer.commands.ablate import _display_name

    chosen = study("voxel-size")
    assert chosen.notes == {
        "0.4": "the paper's",
        "default": "voxel_size none",
    }
    assert _display_name(chosen, "0.4") == "0.4 (the paper's)"
    assert _display_name(chosen, "0.2") == "0.2" and _display_name(chosen, "0.02") == "0.02"


def test_the_voxel_size_plot_draws_the_default_rule_beside_the_fixed_edges(capsys, tmp_path: Path) -> None:
    """The default is no value on the axis (the edge is chosen per frame): it is drawn as the default's
    scores across the fixed edges, and the table marks it, not 0.4, as the default."""
    out = tmp_path / "out"
    code, stdout, err = run_cli(
        capsys, "ablate", "demo", "--study", "voxel-size", "--frames", 8, "--out", out, "--no-progress"
    )
    assert code == 0, err
    with Image.open(out / "demo__frames-8__voxel-size.png") as image:
        image.verify()
    lines = list(csv.DictReader((out / "demo__frames-8__voxel-size.csv").open()))
    assert [line["row"] for line in lines][:2] == ["default", "0.02"]
    first_row = next(line for line in stdout.splitlines() if line.startswith("│ "))
    assert first_row.startswith("│ default")


def test_the_readmes_overview_table_has_the_rows_the_study_prints() -> None:
    """Issue 25, item 13: the README's table had a row (`all (+DOCM) = grasptrack`) the CLI never prints."""
    readme = (REPO / "README.md").read_text()
    table = readme[readme.index("The paper's rows (`--study overview`") :].split("\n\n")[1]
    rows = [line.split("|")[1].strip() for line in table.splitlines()[2:]]
    assert [row.split("`")[1] for row in rows] == [row.name for row in study("overview").rows]
