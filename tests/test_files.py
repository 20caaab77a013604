"""Atomic writes leave either the old file or the new one, and clean up what an interrupted write left."""

import os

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


DEAD_PID = 2**31 - 2  # above any process id the kernel hands out


def test_debris_of_a_killed_write_is_removed_by_the_next(tmp_path):
    (tmp_path / f".a.txt.{DEAD_PID}-0badc0de.tmp").write_text("left by a killed process")
    (tmp_path / f".a.txt.{os.getpid()}-12345678.tmp").write_text("a write in progress in a live process: kept")
    (tmp_path / f".b.txt.{DEAD_PID}-12345678.tmp").write_text("another file's: kept")
    with atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("done")
    assert sorted(p.name for p in tmp_path.iterdir()) == [f".a.txt.{os.getpid()}-12345678.tmp",
                                                          f".b.txt.{DEAD_PID}-12345678.tmp", "a.txt"]


def test_an_interrupted_map_write_leaves_no_hidden_folders_after_the_next(loop_map, tmp_path):
    from egonav.topomap import save_topomap

    (tmp_path / f".map.writing-{DEAD_PID}-abc123").mkdir()  # what a killed save_topomap leaves
    (tmp_path / f".map.old-{DEAD_PID}-def456").mkdir()
    save_topomap(loop_map, tmp_path / "map")
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] and (tmp_path / "map").is_dir()


def test_an_output_below_a_file_is_refused_before_work_starts(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(PermissionError, match="is a file, not a folder"):
        require_writable(tmp_path / "file" / "out")
    require_writable(tmp_path / "new" / "deeper")  # a folder that can be made


def _save_repeatedly(topomap, target, times):
    from egonav.topomap import save_topomap

    for _ in range(times):
        save_topomap(topomap, target)


def test_two_processes_writing_one_map_do_not_remove_each_others_work(loop_map, tmp_path):
    """Benchmark workers may collect the same scene's map at once: neither may take the other's staging
    folder for debris."""
    import multiprocessing as mp

    from egonav.topomap import load_topomap

    ctx = mp.get_context("fork")
    workers = [ctx.Process(target=_save_repeatedly, args=(loop_map, tmp_path / "map", 4)) for _ in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
    assert [w.exitcode for w in workers] == [0, 0]
    assert load_topomap(tmp_path / "map").num_nodes == loop_map.num_nodes
