"""Default output names that say what made the output, so that runs which differ never share a name.

A run's name is `<run>` (the preset plus every tracker flag that changed it, TrackerChoice.run_name) and,
where the perception or the frames are not the defaults, `__<inputs>`: each provider chosen other than
`auto` (`detector-public_masks-box`), the frames and the scenario seed when given (`frames-10`,
`seed-3`), and where any other perception setting was given (a file, a model, --fov, --depth-noise), a
digest of them all (`_3fa9c2`, six hex digits of SHA-256), which only those settings give. Settings
that cannot change a result (the cache folder, --recompute, --no-cache) are left out. A sweep's tables
are named by their sequence set the same way (sequence_set).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from typing import Any

from grasp_viewer.run.choices import DEFAULT_PRESET, PerceptionChoice

PROVIDERS = ("detector", "depth", "masks", "reid", "camera")
"""The choice fields named in full: short words, each a provider."""
NOT_RESULTS = ("cache_dir", "recompute", "no_cache")
"""Choice fields that cannot change a result."""
SET_NAMES = 5
"""Sequence names spelled out in a sweep's file names; more are counted and digested."""


def digest(values: Any) -> str:
    """Six hex digits of SHA-256 over the values as sorted JSON."""
    text = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:6]


def inputs_label(choice: PerceptionChoice, frames: int | None = None, seeds: Sequence[int] = ()) -> str:
    """What the perception flags, --frames and the scenario seeds changed, as a name part ("" for none;
    see the module). seeds: those given (none, or seed 0 alone, is the default)."""
    given = choice.to_json()
    default = PerceptionChoice().to_json()
    changed = {k: v for k, v in given.items() if v != default[k] and k not in NOT_RESULTS}
    parts = [f"{k}-{changed.pop(k)}" for k in PROVIDERS if k in changed]
    if frames is not None:
        parts.append(f"frames-{frames}")
    if list(seeds) not in ([], [0]):
        parts.append(f"seed{'s' if len(seeds) > 1 else ''}-{'-'.join(map(str, seeds))}")
    label = "_".join(parts)
    if changed:
        label = f"{label}_{digest(changed)}" if label else digest(changed)
    return label


def run_label(run_name: str, choice: PerceptionChoice, frames: int | None, seed: int | None) -> str:
    """`<run>[__<inputs>]`: the part of a run's output names after `<seq>__`."""
    inputs = inputs_label(choice, frames, () if seed is None else (seed,))
    return f"{run_name}__{inputs}" if inputs else run_name


def sweep_stem(
    names: Sequence[str], run_name: str, choice: PerceptionChoice, frames: int | None, seeds: Sequence[int]
) -> str:
    """`<sequence set>[__<run>][__<inputs>]`: what a sweep's tables are named by, before `__<study>`; the
    run named only where it is not GRASPTrack as it is (the rows change it)."""
    parts = [sequence_set(names)]
    if run_name != DEFAULT_PRESET:
        parts.append(run_name)
    inputs = inputs_label(choice, frames, seeds)
    if inputs:
        parts.append(inputs)
    return "__".join(parts)


def sequence_set(names: Sequence[str]) -> str:
    """A sweep's sequences as a name part: `TUD-Campus`, `TUD-Campus+TUD-Stadtmitte`; beyond SET_NAMES
    names the first ones, how many more, and a digest of all (`a+b+c+d+e+3-more-1f2e3d`)."""
    unique = list(dict.fromkeys(names))
    if len(unique) <= SET_NAMES:
        return "+".join(unique)
    shown = "+".join(unique[:SET_NAMES])
    return f"{shown}+{len(unique) - SET_NAMES}-more-{digest(unique)}"
