"""The benchmark's executors: local processes and Ray actors, worker deaths, lost episodes and resuming."""

import functools
import json
import os
import signal
from pathlib import Path

import pytest

from egonav.bench.executors import LocalExecutor, Outcome, RayExecutor, make_executor
from egonav.bench.report import write_reports
from egonav.bench.runner import EpisodeSpec, RunOptions, read_results, run_benchmark, simulate

from .executor_tasks import always_die, die_once, double

TIMING = ("stage_ms", "setup_s")


def _without_timing(records):
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in records),
                  key=lambda r: (r["preset"], r["level"], r["seed"]))


def _killed_mid_episode(spec, options, *, marker_dir, victim_seed, at_step):
    """The benchmark's episode, whose first run for seed ``victim_seed`` kills its worker at step ``at_step``."""
    marker = Path(marker_dir) / f"died-{spec.seed}"
    steps = []

    def on_step(observation, trace):
        steps.append(trace)
        if spec.seed == victim_seed and len(steps) == at_step and not marker.exists():
            marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)

    return simulate(spec, options, on_step).record


def test_make_executor_names_the_executor_and_its_extra(monkeypatch):
    assert make_executor("local", workers=3, threads=2) == LocalExecutor(3, 2)
    with pytest.raises(ValueError, match="unknown executor 'slurm'; allowed: local, ray"):
        make_executor("slurm", workers=1, threads=1)
    with pytest.raises(ValueError, match="--address names a Ray cluster"):
        make_executor("local", workers=1, threads=1, address="auto")
    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # Ray not installed
    with pytest.raises(ImportError, match=r"pip install 'egonav\[ray\]'"):
        make_executor("ray", workers=2, threads=1)


def test_the_local_executor_in_this_process_yields_every_outcome_by_index():
    outcomes = list(LocalExecutor(1, 1).run(double, [3, 5], 1))
    assert outcomes == [Outcome(0, {"spec": 3, "value": 7}), Outcome(1, {"spec": 5, "value": 11})]


class _LosingExecutor:
    """Finishes every episode but those of ``lost_seeds``, which come back lost."""

    def __init__(self, lost_seeds):
        self.lost_seeds = lost_seeds

    def run(self, task, specs, options):
        for index, spec in enumerate(specs):
            yield Outcome(index, None, "its worker died 2 times") if spec.seed in self.lost_seeds \
                else Outcome(index, _stub_record(spec, options))


def _stub_record(spec, options):
    from egonav.bench.runner import lost_record

    record = lost_record(spec, options, "")
    del record["lost"]
    return {**record, "success": spec.seed % 2 == 0, "spl": 0.5, "success_radius_m": 1.0, "collisions": 0,
            "stage_ms": {}, "failure_cause": None if spec.seed % 2 == 0 else "stalled"}


def test_a_lost_episode_is_recorded_left_out_of_the_tables_and_run_again_on_resume(tmp_path):
    specs = [EpisodeSpec("placenav", "short", seed) for seed in (0, 1, 2)]
    out = tmp_path / "results.jsonl"
    run_benchmark(specs, RunOptions(), out, progress=False, executor=_LosingExecutor({2}))
    lost = [r for r in read_results(out) if "lost" in r]
    assert len(lost) == 1 and lost[0]["seed"] == 2 and lost[0]["lost"] == "its worker died 2 times"
    text = write_reports(read_results(out), tmp_path)
    assert "(n=2)" in text and "Lost episodes (1," in text and "placenav, short, seed 2: its worker died" in text
    run_benchmark(specs, RunOptions(), out, progress=False, resume=True, executor=_LosingExecutor(set()))
    records = read_results(out)
    assert [r["seed"] for r in records] == [0, 1, 2, 2]  # only the lost episode ran again
    assert "Lost episodes" not in write_reports(records, tmp_path) and "(n=3)" in (tmp_path / "tables.md").read_text()


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


@pytest.fixture(params=["local", "ray"])
def two_workers(request):
    """Two workers of each executor (Ray: on the module's local instance)."""
    if request.param == "ray":
        request.getfixturevalue("local_ray")
        return RayExecutor(workers=2)
    return LocalExecutor(workers=2)


def test_an_episode_whose_worker_was_killed_runs_again_on_a_new_worker(two_workers, tmp_path):
    task = functools.partial(die_once, marker_dir=str(tmp_path), victim=4)
    outcomes = list(two_workers.run(task, [1, 4, 7], 10))
    assert sorted((o.index, o.record["value"]) for o in outcomes) == [(0, 12), (1, 18), (2, 24)]
    assert (tmp_path / "died-4").exists()  # the first worker that ran spec 4 did die
    assert all(o.lost is None for o in outcomes)


def test_an_episode_is_given_up_as_lost_after_its_second_worker_dies(two_workers):
    task = functools.partial(always_die, victim=4)
    outcomes = sorted(two_workers.run(task, [1, 4, 7], 0), key=lambda o: o.index)
    assert [o.record for o in outcomes] == [{"spec": 1, "value": 2}, None, {"spec": 7, "value": 14}]
    assert outcomes[1].lost.startswith("its worker died 2 times (last: ")


def test_ray_and_local_give_the_same_records_with_a_worker_killed_mid_episode_and_across_a_resume(local_ray, tmp_path):
    from click.testing import CliRunner

    from egonav.cli import main

    options = RunOptions(cache_dir=str(tmp_path / "cache"))  # the cache of `egonav bench --out tmp_path` too
    specs = [EpisodeSpec("placenav", "short", seed) for seed in (0, 3)]  # one scene, quick episodes
    local = run_benchmark(specs, options, tmp_path / "local.jsonl", progress=False)
    task = functools.partial(_killed_mid_episode, marker_dir=str(tmp_path), victim_seed=3, at_step=15)
    outcomes = list(RayExecutor(workers=2).run(task, specs, options))
    assert (tmp_path / "died-3").exists()
    assert _without_timing([o.record for o in outcomes]) == _without_timing(local)
    json.dumps([o.record for o in outcomes])  # records cross the cluster as they are written: JSON
    # a run begun locally (seed 0 done) and resumed on Ray from the command line
    (tmp_path / "results.jsonl").write_text((tmp_path / "local.jsonl").read_text().splitlines()[0] + "\n")
    result = CliRunner().invoke(main, ["bench", "--presets", "placenav", "--levels", "short", "--seeds", "0,3",
                                       "--episodes", "2", "--executor", "ray", "--workers", "2", "--resume",
                                       "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    records = read_results(tmp_path / "results.jsonl")
    assert [r["seed"] for r in records] == [0, 3]  # only the missing episode ran
    assert _without_timing(records) == _without_timing(local)
    assert local_ray.is_initialized()  # a cluster the run joined is left running
