"""The library's public names: importable from `tracker`, the very objects of their home modules, and
loaded lazily so that a submodule import does not pull the whole tracker in."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import tracker


def test_every_public_name_is_its_home_modules_object() -> None:
    assert sorted(tracker.__all__) == sorted(tracker._MODULE_OF)
    for name in tracker.__all__:
        home = importlib.import_module(tracker._MODULE_OF[name])
        assert getattr(tracker, name) is getattr(home, name), name
    assert set(tracker.__all__) <= set(dir(tracker))


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'Tracker'"):
        tracker.Tracker  # noqa: B018


def test_the_readme_example_tracks() -> None:
    import numpy as np

    from tracker import FrameInputs, GraspTracker, preset

    tracked = GraspTracker(preset("ocsort"))
    for frame in range(3):
        result = tracked.update(FrameInputs(np.array([[10.0 + frame, 10, 50, 90, 0.9]])))
    assert result.tracks.shape == (1, 7)  # x1, y1, x2, y2, track id, score, detection row
    assert result.tracks[0, 4] == 1 and result.tracks[0, 6] == 0


def test_a_submodule_import_does_not_load_the_tracker() -> None:
    code = "import sys, tracker.io.mot; print('tracker.grasptrack' in sys.modules, 'scipy' in sys.modules)"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert loaded.stdout.split() == ["False", "False"]
