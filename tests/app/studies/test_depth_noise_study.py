"""`ablate --study depth-noise` on a small scene, and `--depth synthetic-mono` from the command line."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from tests.helpers.cli import run_cli

pytestmark = pytest.mark.slow


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_the_study_runs_both_associations_at_every_level(capsys, tmp_path: Path, cache: Path) -> None:
    code, out, err = run_cli(capsys, "ablate", "demo", "--study", "depth-noise", "--frames", "10", "--seeds",
                             "0,1", "--out", tmp_path, "--no-progress", "--workers", "1")  # fmt: skip
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "demo__frames-10_seeds-0-1__depth-noise.csv").open()))
    combined = [(r["noise"], r["association"]) for r in rows if r["sequence"] == "COMBINED"]
    assert combined == [(level, a) for level in ("0", "0.5", "1", "2", "4") for a in ("iou2d", "voxel")]
    per_sequence = {r["sequence"] for r in rows if r["sequence"] != "COMBINED"}
    assert per_sequence == {"demo seed 0", "demo seed 1"}
    assert all(0 <= float(r["HOTA"]) <= 100 and int(r["IDSW"]) >= 0 for r in rows)
    assert (tmp_path / "demo__frames-10_seeds-0-1__depth-noise.png").read_bytes().startswith(b"\x89PNG")
    assert "IDSW" in out and "voxel" in out and "seeds 0, 1" in out


def test_the_study_varies_association_itself(capsys, tmp_path: Path, cache: Path) -> None:
    code, _, err = run_cli(capsys, "ablate", "demo", "--study", "depth-noise", "--association", "iou2d",
                           "--frames", "5", "--out", tmp_path, "--no-progress")  # fmt: skip
    assert code == 2 and "varies association itself" in err and err.count("\n") == 1


@pytest.mark.parametrize("seeds", ["a,b", "-1", ""])
def test_bad_seeds_are_one_line(capsys, tmp_path: Path, cache: Path, seeds: str) -> None:
    code, _, err = run_cli(capsys, "ablate", "demo", "--study", "depth-noise", "--seeds", seeds, "--out",
                           tmp_path, "--no-progress")  # fmt: skip
    assert code == 2 and "--seeds" in err and err.count("\n") == 1


def test_monocular_depth_runs_in_relative_units(capsys, tmp_path: Path, cache: Path) -> None:
    code, out, err = run_cli(capsys, "run", "demo", "--frames", "6", "--depth", "synthetic-mono",
                             "--depth-noise", "2", "--no-record", "--out", tmp_path,
                             "--no-progress")  # fmt: skip
    assert code == 0, err
    assert "voxels 0.4 relative units (the paper's; voxel_size none)" in " ".join(out.split())


def test_monocular_depth_needs_a_scenario(capsys, tmp_path: Path, cache: Path) -> None:
    sequence = tmp_path / "seq"
    sequence.mkdir()
    (sequence / "seqinfo.ini").write_text(
        "[Sequence]\nname=seq\nimDir=img1\nframeRate=25\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    dets = tmp_path / "det.txt"
    dets.write_text("1,-1,10,5,12,30,0.9,-1,-1,-1\n")
    code, _, err = run_cli(capsys, "run", sequence, "--detections", dets, "--depth", "synthetic-mono",
                           "--no-record", "--out", tmp_path / "o", "--no-progress")  # fmt: skip
    assert code == 2 and "--depth synthetic-mono works on synthetic scenarios only" in err


def test_a_bad_noise_level_is_one_line(capsys, tmp_path: Path, cache: Path) -> None:
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "3", "--depth", "synthetic-mono",
                           "--depth-noise", "-1", "--no-record", "--out", tmp_path,
                           "--no-progress")  # fmt: skip
    assert code == 2 and "--depth-noise" in err and err.count("\n") == 1
