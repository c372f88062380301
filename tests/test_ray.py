"""evaluate(backend="ray"): Ray tasks give the records of workers=1; errors before anything runs.

One local Ray (2 CPUs, no dashboard) serves the module, started by a fixture as a user
connecting to a cluster would (``ray.init`` before ``evaluate``) and shut down at the end.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fake_env import fake_env
from stt_env.baselines import GoToGoal

import stt_env
from stt_env.compare import compare
from stt_env.evaluation import evaluate

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def cluster():
    started = not ray.is_initialized()
    if started:
        # as a user would for a cluster: the code of this test folder shipped to the workers
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
            runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).resolve().parent)}},
        )
    yield ray
    if started:
        ray.shutdown()


def dicts(result):
    return [r.to_dict() for r in result.records]


class Explodes:
    """Raises at step 3 of the episodes with an odd seed (a module-level class: it pickles)."""

    def reset(self, env):
        self.k = 0
        self.odd = env.rng.integers(2**31) % 2 == 1

    def act(self, obs):
        self.k += 1
        if self.k == 3 and self.odd:
            raise RuntimeError("boom at step 3")
        return {a: np.zeros(3, np.float32) for a in obs}


def test_stt_records_equal_workers_1_and_the_cluster_is_left_running(cluster):
    one = evaluate("stt", "omni4", episodes=3, seed=11)
    par = evaluate("stt", "omni4", episodes=3, seed=11, backend="ray", workers=2)
    assert dicts(par) == dicts(one)
    assert [r.index for r in par.records] == [0, 1, 2] and [r.seed for r in par.records] == [
        11,
        12,
        13,
    ]
    assert par.summary == one.summary and par.summary["tras_success_rate"] == 1.0
    assert cluster.is_initialized()  # a caller's Ray is used, never shut down
    assert cluster.cluster_resources()["CPU"] == 2  # ... nor replaced by one sized by workers


def test_baseline_records_equal_workers_1_with_more_chunks_than_cpus(cluster):
    one = evaluate("cbf", "omni4_dynamic", episodes=5, seed=4, max_cycles=80)
    par = evaluate(
        "cbf", "omni4_dynamic", episodes=5, seed=4, backend="ray", workers=3, max_cycles=80
    )
    assert dicts(par) == dicts(one) and one.summary["episodes"] == 5


def test_vector_env_inside_the_tasks_gives_the_same_records(cluster):
    one = evaluate("stt", "drone4", episodes=5, seed=2, max_cycles=120, record_trajectories=True)
    vec = evaluate(
        "stt",
        "drone4",
        episodes=5,
        seed=2,
        backend="ray",
        workers=1,
        num_envs=3,
        max_cycles=120,
        record_trajectories=True,
    )
    assert dicts(vec) == dicts(one)
    for a, b in zip(one.records, vec.records):
        np.testing.assert_array_equal(a.trajectory, b.trajectory)


def test_policy_by_name_class_object_and_shielded(cluster):
    kw = dict(scenario="omni4", episodes=2, seed=5, backend="ray", workers=2, max_cycles=60)
    by_name = evaluate("go_to_goal", **kw)
    assert dicts(evaluate(GoToGoal, **kw)) == dicts(by_name)
    assert dicts(evaluate(GoToGoal(), **kw)) == dicts(by_name)
    assert dicts(by_name) == dicts(
        evaluate("go_to_goal", "omni4", episodes=2, seed=5, max_cycles=60)
    )
    shielded = evaluate("shield:go_to_goal", **kw)
    assert dicts(shielded) == dicts(evaluate(stt_env.shield("go_to_goal"), **kw))


def test_env_fn_and_per_episode_errors_travel_back(cluster):
    from test_evaluate import corridor

    one = evaluate(Explodes(), corridor(), episodes=6, env_fn=fake_env)
    par = evaluate(Explodes(), corridor(), episodes=6, env_fn=fake_env, backend="ray", workers=2)
    assert dicts(par) == dicts(one)
    failed = [r for r in par.records if r.error]
    assert failed and len(failed) < 6 and all("boom at step 3" in r.error for r in failed)


def test_compare_passes_the_backend(cluster):
    res = compare(
        ["stt", "go_to_goal"],
        "omni4",
        episodes=2,
        backend="ray",
        workers=2,
        record_trajectories=False,
        max_cycles=40,
    )
    ref = compare(
        ["stt", "go_to_goal"], "omni4", episodes=2, record_trajectories=False, max_cycles=40
    )
    assert list(res) == ["stt", "go_to_goal"] and all(dicts(res[k]) == dicts(ref[k]) for k in res)


def test_unpicklable_policy_is_a_type_error_before_any_task(cluster):
    with pytest.raises(TypeError, match="with backend='ray' the policy must be picklable"):
        evaluate(lambda obs: {}, "omni4", episodes=2, backend="ray")
    with pytest.raises(TypeError, match="env_fn must be picklable"):
        evaluate(
            "go_to_goal",
            "omni4",
            episodes=2,
            backend="ray",
            env_fn=lambda sc, **o: fake_env(sc, **o),
        )


def test_num_envs_with_env_fn_is_refused(cluster):
    with pytest.raises(ValueError, match="num_envs=2"):
        evaluate("go_to_goal", "omni4", episodes=2, backend="ray", num_envs=2, env_fn=fake_env)


def test_plain_script_without_main_guard_starts_its_own_ray(tmp_path):
    """No ``if __name__ == "__main__":``, a policy class defined in the script, Ray not
    initialised."""
    script = tmp_path / "plain_ray.py"
    script.write_text(
        "import numpy as np, ray, stt_env\n"
        "class Still:\n"
        "    def reset(self, env): self.names = env.possible_agents\n"
        "    def act(self, obs): return {a: np.zeros(3, np.float32) for a in obs}\n"
        "r = stt_env.evaluate(Still(), 'omni4', episodes=3, workers=2, backend='ray', "
        "max_cycles=5)\n"
        "print('records', [x.index for x in r.records], r.summary['errors'], "
        "ray.cluster_resources()['CPU'])\n"
    )
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "records [0, 1, 2] 0 2.0" in out.stdout


def test_a_policy_from_a_module_on_the_callers_path_imports_in_the_tasks(tmp_path):
    """The local Ray started by evaluate gives its workers the caller's sys.path."""
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "my_still.py").write_text(
        "import numpy as np\n"
        "class Still:\n"
        "    def reset(self, env): pass\n"
        "    def act(self, obs): return {a: np.zeros(3, np.float32) for a in obs}\n"
    )
    code = (
        "import sys; sys.path.insert(0, 'lib')\n"
        "import stt_env, my_still\n"
        "r = stt_env.evaluate(my_still.Still(), 'omni4', episodes=2, workers=1, backend='ray', "
        "max_cycles=3)\n"
        "print('errors', r.summary['errors'], [x.steps for x in r.records])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "errors 0 [3, 3]" in out.stdout


def test_cli_compare_and_benchmark_with_the_ray_backend(cluster, tmp_path, capsys):
    import csv
    import json

    from stt_env.cli import main

    out = tmp_path / "cmp"
    assert (
        main(
            [
                "compare",
                "omni4",
                "--episodes",
                "2",
                "--policies",
                "stt,go_to_goal",
                "--backend",
                "ray",
                "--workers",
                "2",
                "--no-figures",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "| stt | 100% |" in capsys.readouterr().out
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    local = evaluate("go_to_goal", "omni4", episodes=2)
    assert [float(r["effort"]) for r in rows if r["policy"] == "go_to_goal"] == [
        r.effort for r in local.records
    ]
    lb = tmp_path / "lb"
    assert (
        main(
            [
                "benchmark",
                "--scenarios",
                "rush4",
                "--policies",
                "stt",
                "--episodes",
                "2",
                "--backend",
                "ray",
                "--no-figure",
                "--quiet",
                "--out",
                str(lb),
            ]
        )
        == 0
    )
    data = json.loads((lb / "leaderboard.json").read_text())
    assert data["backend"] == "ray" and data["overall"]["stt"]["solved"] == 1


@pytest.mark.parametrize("command", [["compare", "omni4"], ["benchmark"]])
def test_cli_rejects_an_unknown_backend(command, capsys):
    from stt_env.cli import main

    with pytest.raises(SystemExit) as exc:
        main([*command, "--backend", "dask"])
    assert exc.value.code == 2 and "invalid choice: 'dask'" in capsys.readouterr().err
