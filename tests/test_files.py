"""Atomic writes leave either the old file or the new one, and clean up what an interrupted write left."""

import pytest

from egonav.files import atomic_path, atomic_write, require_writable


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as f:
        f.write("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_a_completed_write_replaces_the_file(tmp_path):
    with atomic_write(tmp_path / "sub" / "a.bin") as f:
        f.write(b"new")
    assert (tmp_path / "sub" / "a.bin").read_bytes() == b"new"


def test_debris_of_a_killed_write_is_removed_by_the_next(tmp_path):
    (tmp_path / ".a.txt.0badc0de.tmp").write_text("left by a killed process")
    (tmp_path / ".b.txt.12345678.tmp").write_text("another file's: kept")
    with atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("done")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".b.txt.12345678.tmp", "a.txt"]


def test_an_interrupted_map_write_leaves_no_hidden_folders_after_the_next(loop_map, tmp_path):
    from egonav.topomap import save_topomap

    (tmp_path / ".map.writing-abc123").mkdir()  # what a killed save_topomap leaves (loop_map has rec/ here)
    (tmp_path / ".map.old-def456").mkdir()
    save_topomap(loop_map, tmp_path / "map")
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] and (tmp_path / "map").is_dir()


def test_an_output_below_a_file_is_refused_before_work_starts(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(PermissionError, match="is a file, not a folder"):
        require_writable(tmp_path / "file" / "out")
    require_writable(tmp_path / "new" / "deeper")  # a folder that can be made
