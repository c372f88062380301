"""evaluate(): seeded episodes, worker-count independence, errors per episode, summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fake_env import FakeEnv, fake_env

from stt_env.evaluation import EvalResult, evaluate, resolve_policy, summarize
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Scenario


def corridor(horizon: float = 4.0) -> Scenario:
    """One omni robot, no obstacles: go-to-goal must solve it."""
    return Scenario(
        name="corridor",
        dynamics="omni",
        arena=Box((0, 0), (3, 1)),
        horizon=horizon,
        dt=0.05,
        agents=(AgentSpec("a", Box((0.2, 0.3), (0.6, 0.7)), Box((2.4, 0.3), (2.8, 0.7))),),
        agent_radius=0.1,
        disturbance=0.05,
    )


class Explodes:
    """A policy that raises at step 3 of odd-seeded episodes."""

    def reset(self, env):
        self.k = 0
        self.odd = env.rng.integers(2**31) % 2 == 1 if hasattr(env, "rng") else False

    def act(self, obs):
        self.k += 1
        if self.k == 3 and self.odd:
            raise RuntimeError("boom at step 3")
        return {a: np.zeros(3, np.float32) for a in obs}


def wrong_shape(obs):
    return {a: np.zeros(7, np.float32) for a in obs}


def test_go_to_goal_solves_an_open_task_and_random_does_not():
    ok = evaluate("go_to_goal", corridor(), episodes=3, seed=5, env_fn=fake_env)
    assert [r.seed for r in ok.records] == [5, 6, 7]
    assert ok.summary["tras_success_rate"] == 1.0
    assert ok.summary["reach_agent_share"] == 1.0
    assert all(r.started_in_start and r.error is None for r in ok.records)
    assert all(0 < t <= 4.0 + 1e-9 for r in ok.records for t in r.reach_time.values())
    bad = evaluate("random", corridor(), episodes=2, env_fn=fake_env)
    assert bad.summary["tras_success_rate"] == 0.0


def test_policy_error_and_malformed_action_fail_only_their_episode():
    res = evaluate(Explodes(), corridor(), episodes=6, env_fn=fake_env)
    failed = [r for r in res.records if r.error]
    assert failed and len(failed) < 6
    assert all("boom at step 3" in r.error and r.steps == 2 and not r.tras_success for r in failed)
    assert res.summary["errors"] == len(failed)
    malformed = evaluate(wrong_shape, corridor(), episodes=2, env_fn=fake_env)
    assert all(r.error.startswith("env.step (step 0): ValueError") for r in malformed.records)
    assert malformed.summary["tras_success_rate"] == 0.0


def test_policy_copies_are_fresh_each_episode():
    class Counter:
        def __init__(self):
            self.episodes = 0

        def reset(self, env):
            self.episodes += 1
            if self.episodes > 1:
                raise RuntimeError("state leaked between episodes")

        def act(self, obs):
            return {a: np.zeros(3, np.float32) for a in obs}

    res = evaluate(Counter(), corridor(), episodes=3, env_fn=fake_env)
    assert res.summary["errors"] == 0


def test_trajectories_summary_and_json():
    res = evaluate("go_to_goal", corridor(), episodes=2, env_fn=fake_env, record_trajectories=True)
    rec = res.records[0]
    assert rec.trajectory.shape == (rec.steps + 1, 1, 2)
    assert Box((0.2, 0.3), (0.6, 0.7)).contains(rec.trajectory[0, 0])
    assert Box((2.4, 0.3), (2.8, 0.7)).contains(rec.trajectory[-1, 0])
    data = json.loads(res.to_json())
    assert data["summary"]["episodes"] == 2 and len(data["records"]) == 2
    assert "trajectory" not in data["records"][0]
    assert isinstance(res, EvalResult) and "go_to_goal" in repr(res)
    assert summarize(res.records) == res.summary
    assert math.isnan(summarize([type(rec)(0, 0)])["reach_time_mean"])


def test_progress_bar_goes_to_stderr(capsys):
    evaluate("go_to_goal", corridor(1.0), episodes=2, env_fn=fake_env, progress=True)
    err = capsys.readouterr().err
    assert "2/2 episodes" in err and "#" in err


def test_policies_by_import_path_and_object():
    from stt_env.baselines import GoToGoal

    by_path = evaluate(
        "stt_env.baselines.go_to_goal:GoToGoal", corridor(1.0), episodes=1, env_fn=fake_env
    )
    by_obj = evaluate(GoToGoal(), corridor(1.0), episodes=1, env_fn=fake_env)
    by_name = evaluate("go_to_goal", corridor(1.0), episodes=1, env_fn=fake_env)
    assert (
        by_path.records[0].to_dict() == by_obj.records[0].to_dict() == by_name.records[0].to_dict()
    )
    assert by_path.policy == "stt_env.baselines.go_to_goal:GoToGoal" and by_obj.policy == "GoToGoal"


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(episodes=0), ValueError, "episodes"),
        (dict(workers=0), ValueError, "workers"),
        (dict(seed=-1), ValueError, "seed"),
        (dict(policy="no_such_policy"), KeyError, "no_such_policy"),
        (dict(policy="stt_env.baselines.go_to_goal:Nope"), ValueError, "Nope"),
        (dict(policy="no_such_module_xyz:P"), ValueError, "no_such_module_xyz"),
        (dict(policy=42), TypeError, "int"),
        (dict(scenario="no_such_scenario"), KeyError, "no_such_scenario"),
    ],
)
def test_bad_input_raises_named_errors(kwargs, error, match):
    args = dict(policy="go_to_goal", scenario=corridor(), env_fn=fake_env) | kwargs
    with pytest.raises(error, match=match):
        evaluate(**args)


def test_unpicklable_policy_with_workers_is_a_clear_type_error():
    with pytest.raises(TypeError, match="must be picklable"):
        evaluate(lambda obs: {}, corridor(), episodes=2, workers=2, env_fn=fake_env)
    assert evaluate(wrong_shape, corridor(1.0), episodes=1, env_fn=fake_env).policy == "wrong_shape"


def test_resolve_policy_returns_fresh_objects():
    factory = resolve_policy("random")
    assert factory() is not factory()
    assert isinstance(FakeEnv(corridor()).scenario, Scenario)


# -- on the real environment ------------------------------------------------------------
def test_real_env_stt_satisfies_tras_and_go_to_goal_does_not():
    stt = evaluate("stt", "omni4", episodes=1, seed=3)
    ggl = evaluate("go_to_goal", "omni4", episodes=1, seed=3)
    s, g = stt.summary, ggl.summary
    assert (
        s["tras_success_rate"] == 1.0
        and s["out_of_tube_step_share"] == 0.0
        and s["min_separation"] > 0
    )
    assert g["tras_success_rate"] == 0.0 and g["unsafe_rate"] == 1.0
    assert stt.records[0].steps == 500 and all(stt.records[0].reached.values())


def test_real_env_workers_give_identical_records():
    one = evaluate("cbf", "omni4_dynamic", episodes=3, seed=7)
    two = evaluate("cbf", "omni4_dynamic", episodes=3, seed=7, workers=2)
    assert [r.to_dict() for r in one.records] == [r.to_dict() for r in two.records]
    assert one.summary == two.summary


def test_real_env_rejected_action_is_recorded():
    res = evaluate(
        lambda obs: {a: np.full(3, np.nan, np.float32) for a in obs}, "omni4", episodes=1
    )
    assert (
        res.records[0].error.startswith("env.step (step 0): ValueError")
        and res.summary["errors"] == 1
    )


def test_worker_processes_from_a_script_without_a_main_guard(tmp_path):
    """A plain script (no __main__ guard) with a policy class defined in it runs with workers=2."""
    import subprocess
    import sys

    script = tmp_path / "plain.py"
    script.write_text(
        "import numpy as np, stt_env\n"
        "class Still:\n"
        "    def reset(self, env): self.names = env.possible_agents\n"
        "    def act(self, obs): return {a: np.zeros(3, np.float32) for a in obs}\n"
        "r = stt_env.evaluate(Still(), 'omni4', episodes=2, workers=2, max_cycles=5)\n"
        "print('records', len(r.records), r.summary['errors'])\n"
    )
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "records 2 0" in out.stdout


# -- backends (the Ray runs are in test_ray.py) -------------------------------------------
@pytest.mark.parametrize("backend", ["dask", "", None, "Ray"])
def test_unknown_backend_is_a_value_error_naming_it(backend):
    with pytest.raises(ValueError, match=f"unknown backend {backend!r}"):
        evaluate("go_to_goal", corridor(), episodes=1, env_fn=fake_env, backend=backend)


def test_ray_backend_without_ray_names_the_install_command(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r"pip install ray .*stt_env\[ray\]"):
        evaluate("go_to_goal", corridor(), episodes=1, env_fn=fake_env, backend="ray")


def test_num_envs_with_workers_on_the_local_backend_points_to_ray():
    with pytest.raises(ValueError, match="backend='ray'"):
        evaluate("go_to_goal", "omni4", episodes=2, workers=2, num_envs=2)
