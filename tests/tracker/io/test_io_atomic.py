"""Atomic writes and output claims between real processes: unique exclusive temporaries, no planted
symlink followed, complete files only, one line when another run owns an output, stale leftovers removed."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.shared_data import REPO
from tracker.errors import InputError
from tracker.io import atomic
from tracker.io.atomic import (
    atomic_file,
    create_temporary,
    remove_stale_temporaries,
    scratch_folder,
    staging_folder,
    temporary_target,
)
from tracker.io.outputs import OutputBusyError, check_output, claim_output, claim_outputs, lock_path

PAYLOAD_BYTES = 1 << 20


def python(script: str, *args: str, **kwargs) -> subprocess.Popen[str]:
    """A Python child that imports this checkout's tracker."""
    code = f"import sys; sys.path.insert(0, {str(REPO)!r})\n" + textwrap.dedent(script)
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


WRITER = """
from pathlib import Path
from tracker.io.atomic import atomic_file
target, letter, rounds = Path(sys.argv[1]), sys.argv[2].encode(), int(sys.argv[3])
print("ready", flush=True)
sys.stdin.readline()  # both writers start together
for _ in range(rounds):
    with atomic_file(target) as out:
        for _ in range(16):  # written in pieces, so a reader of a shared name would catch it half-done
            out.write(letter * ({size} // 16))
print("done", flush=True)
"""


def test_two_processes_writing_one_file_publish_only_complete_files(tmp_path: Path) -> None:
    target = tmp_path / "same" / "demo.txt"
    writers = [python(WRITER.format(size=PAYLOAD_BYTES), str(target), letter, "40") for letter in "ab"]
    for writer in writers:
        assert writer.stdout.readline().strip() == "ready"
    for writer in writers:
        writer.stdin.write("go\n")
        writer.stdin.flush()
    seen = set()
    while any(w.poll() is None for w in writers):
        try:
            content = target.read_bytes()
        except FileNotFoundError:
            continue
        assert len(content) == PAYLOAD_BYTES and len(set(content)) == 1, "a half-written file was published"
        seen.add(content[:1])
    for writer in writers:
        out, err = writer.communicate(timeout=120)
        assert writer.returncode == 0 and out.strip() == "done", err
    content = target.read_bytes()
    assert len(content) == PAYLOAD_BYTES and content[:1] in (b"a", b"b") and len(set(content)) == 1
    assert sorted(p.name for p in target.parent.iterdir()) == ["demo.txt"]  # no temporary left behind


PARTIAL = """
from pathlib import Path
from tracker.io.atomic import create_temporary
path, _ = create_temporary(Path(sys.argv[1]), suffix=".partial", hidden=False)
print(path, flush=True)
"""


def test_two_processes_recording_one_target_get_partial_files_of_their_own(tmp_path: Path) -> None:
    target = tmp_path / "demo__grasptrack.rrd"
    children = [python(PARTIAL, str(target)) for _ in range(2)]
    names = [Path(child.communicate(timeout=60)[0].strip()) for child in children]
    assert names[0] != names[1] and all(p.is_file() for p in names)
    assert all(p.name.startswith(f"{target.name}.{c.pid}-") for p, c in zip(names, children, strict=True))
    assert all(p.name.endswith(".partial") for p in names)


def test_temporaries_are_unique_per_process_and_never_follow_a_planted_symlink(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "demo__grasptrack.rrd"
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("precious")
    tokens: Iterator[str] = iter(["deadbeef", "cafef00d"])
    monkeypatch.setattr(atomic.secrets, "token_hex", lambda _: next(tokens))
    planted = tmp_path / f"demo__grasptrack.rrd.{os.getpid()}-deadbeef.partial"
    planted.symlink_to(victim)
    path, handle = create_temporary(target, suffix=".partial", hidden=False)
    os.write(handle, b"recording")
    os.close(handle)
    assert path.name == f"demo__grasptrack.rrd.{os.getpid()}-cafef00d.partial"
    assert victim.read_text() == "precious" and planted.is_symlink()
    assert path.read_bytes() == b"recording"


def test_a_temporary_names_the_file_it_was_to_become(tmp_path: Path) -> None:
    target = tmp_path / "demo__grasptrack.rrd"
    partial, handle = create_temporary(target, suffix=".partial", hidden=False)
    os.close(handle)
    hidden, handle = create_temporary(target)
    os.close(handle)
    assert temporary_target(partial, suffix=".partial", hidden=False) == target
    assert temporary_target(hidden) == target
    for other in (target, tmp_path / "demo__grasptrack.rrd.partial", tmp_path / "x.rrd.12-cafe.partial"):
        assert temporary_target(other, suffix=".partial", hidden=False) is None
    assert temporary_target(partial) is None  # not a hidden .tmp


def test_a_scratch_folder_goes_when_its_block_ends_and_a_killed_ones_with_the_next_run(
    tmp_path: Path,
) -> None:
    with scratch_folder(tmp_path / "out" / "demo__diff.rrd") as scratch:
        (scratch / "voxel.rrd").write_text("a run")
        assert scratch.parent == tmp_path / "out" and scratch.name.startswith(
            f".demo__diff.rrd.{os.getpid()}-"
        )
    assert list((tmp_path / "out").iterdir()) == []
    killed = tmp_path / "out" / f".demo__diff.rrd.{2**22 + 1}-deadbeef.staging"  # no process has that pid
    killed.mkdir()
    assert remove_stale_temporaries(tmp_path / "out") == [killed] and not killed.exists()


def test_atomic_file_leaves_the_old_version_when_the_block_fails(tmp_path: Path) -> None:
    target = tmp_path / "results.txt"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_file(target, text=True) as out:
        out.write("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]


HOLDER = """
from pathlib import Path
from tracker.io.outputs import claim_output
with claim_output(Path(sys.argv[1])):
    print("claimed", flush=True)
    sys.stdin.readline()
print("released", flush=True)
"""


def test_a_second_run_on_a_claimed_output_gets_one_line_naming_the_owner(tmp_path: Path) -> None:
    target = tmp_path / "out" / "demo.txt"
    holder = python(HOLDER, str(target))
    try:
        assert holder.stdout.readline().strip() == "claimed"
        with pytest.raises(OutputBusyError) as busy, claim_output(target):
            pass
        message = str(busy.value)
        assert message == (
            f"{target}: another run (pid {holder.pid}) is writing this output; wait for it or choose "
            "another output folder"
        )
        assert isinstance(busy.value, InputError)
        holder.stdin.write("\n")
        holder.stdin.flush()
        assert holder.stdout.readline().strip() == "released"
    finally:
        holder.communicate(timeout=60)
    assert not lock_path(target).exists()
    with claim_output(target):
        assert lock_path(target).read_text().strip() == str(os.getpid())


def test_a_killed_owner_leaves_no_claim_behind(tmp_path: Path) -> None:
    target = tmp_path / "demo.txt"
    holder = python(HOLDER, str(target))
    assert holder.stdout.readline().strip() == "claimed"
    holder.send_signal(signal.SIGKILL)
    holder.communicate(timeout=60)
    assert lock_path(target).exists()  # the file stays, the kernel's lock does not
    with claim_outputs(target, None, tmp_path / "demo__grasptrack.rrd"):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_claim_removes_the_folders_it_made_unless_something_was_written_there(tmp_path: Path) -> None:
    with claim_outputs(tmp_path / "new" / "deeper" / "demo.txt"):
        assert (tmp_path / "new" / "deeper").is_dir()
    assert list(tmp_path.iterdir()) == []  # a run refused before writing leaves nothing
    with claim_outputs(tmp_path / "new" / "demo.txt"):
        (tmp_path / "new" / "demo.txt").write_text("results")
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["demo.txt"]


def test_claims_within_one_process_conflict_too(tmp_path: Path) -> None:
    target = tmp_path / "demo.txt"
    with claim_output(target), pytest.raises(OutputBusyError), claim_output(target):
        pass


KILLED_WRITER = """
from pathlib import Path
from tracker.io.atomic import atomic_file, staging_folder
folder = Path(sys.argv[1])
with atomic_file(folder / "demo.txt") as out, staging_folder(folder / "demo") as staging:
    out.write(b"half")
    (staging / "seqinfo.ini").write_text("[Sequence]")
    print("writing", flush=True)
    sys.stdin.readline()
"""


def test_leftovers_of_a_killed_writer_are_removed_and_a_live_ones_kept(tmp_path: Path) -> None:
    writer = python(KILLED_WRITER, str(tmp_path))
    assert writer.stdout.readline().strip() == "writing"
    writer.send_signal(signal.SIGKILL)
    writer.communicate(timeout=60)
    leftovers = sorted(p.name for p in tmp_path.iterdir())
    assert len(leftovers) == 2 and all(name.startswith((".demo.txt.", ".demo.")) for name in leftovers)
    mine, handle = create_temporary(tmp_path / "mine.txt")
    os.close(handle)
    (tmp_path / "user.txt.tmp").write_text("not ours")
    removed = remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, "user.txt.tmp"])


def test_a_staging_folder_replaces_the_old_folder_only_when_complete(tmp_path: Path) -> None:
    target = tmp_path / "demo"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), staging_folder(target) as staging:
        (staging / "new.txt").write_text("new")
        raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"] and (target / "old.txt").is_file()
    with staging_folder(target) as staging:
        (staging / "new.txt").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]


def test_check_output_names_the_problem_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    (tmp_path / "folder.txt").mkdir()
    cases = {
        tmp_path / "file" / "demo.txt": f"{tmp_path / 'file'}: is a file, not a folder for outputs",
        tmp_path / "folder.txt": f"{tmp_path / 'folder.txt'}: is a folder; the output file cannot be written",
        tmp_path / "file" / "sub" / "demo.txt": f"{tmp_path / 'file'}: is a file, not a folder for outputs",
    }
    for path, message in cases.items():
        with pytest.raises(InputError) as error:
            check_output(path)
        assert str(error.value).startswith(message) and "\n" not in str(error.value)
    check_output(tmp_path / "new" / "demo.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "folder.txt"]  # nothing was created


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EFBIG])
def test_a_write_that_finds_no_room_names_the_file_and_keeps_the_old_one(tmp_path: Path, code: int) -> None:
    """Issue 25, item 6: a full disk, a quota or a size limit is bad luck, not a bug: one line."""
    target = tmp_path / "results.txt"
    target.write_text("previous")
    with pytest.raises(InputError) as error, atomic_file(target, text=True) as out:
        out.write("new")
        raise OSError(code, os.strerror(code))
    assert str(error.value) == f"{target}: cannot write ({os.strerror(code)})"
    assert target.read_text() == "previous" and sorted(p.name for p in tmp_path.iterdir()) == ["results.txt"]
