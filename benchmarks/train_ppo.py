"""Train the learned baseline: parameter-shared PPO over the B x M agents of the vector env.

    .venv/bin/python benchmarks/train_ppo.py --scenario omni4 [--env-steps 3000000] [--seed 0]
    .venv/bin/python benchmarks/train_ppo.py --scenario omni4 --shield     # shield in the loop
    .venv/bin/python benchmarks/train_ppo.py --bank 2000 --shield --intervention-penalty 0.002

Needs torch (``make train-ppo`` installs the CPU wheel). Every agent of every env is one
row of the batch and all rows share one actor and one critic (independent PPO with
parameter sharing); the inputs are the portable features of
:mod:`stt_env.baselines.learned_features`
and the outputs the commands of :mod:`stt_env.baselines.learned_actions`, exactly what
:class:`stt_env.baselines.learned.LearnedPolicy` computes in numpy from the exported ``.npz``.

Algorithm (clipped PPO with GAE):

- the actor's mean ``mu = MLP(features)``, a state-independent ``log_std``; the sample
  ``z ~ N(mu, sigma)`` is stored, ``tanh(z)`` executed (log-probabilities are of ``z``, so the
  tanh's Jacobian cancels in the ratio); the deterministic policy is ``tanh(mu)``;
- rewards are divided by a running standard deviation of the discounted return;
- GAE(gamma, lambda) cut at every episode end. The vector env autoresets in the same step,
  so the next observation of an ended row belongs to a new episode: a *termination* (the
  task's end, time being observed) bootstraps nothing; a *truncation* adds
  ``gamma * V(final_obs)`` to that step's reward, using ``infos["final_obs"]``;
- with ``--shield`` the actions go through :class:`stt_env.shield_wrapper.VectorShieldWrapper`
  with ``learn_from="raw"``: PPO's ratio needs the probability of what the policy sampled,
  and the shield becomes part of the environment the policy acts in; ``--intervention-penalty c``
  subtracts ``c * |shielded - raw|`` from the reward, so the policy can learn to need the shield
  less.

The run is reproducible from ``--seed`` (one torch thread, seeded env and sampler). It logs a
learning curve (CSV, one row per update in which episodes ended: env steps, T-RAS success of
the episodes finished since the last row -- every agent's task met, as in ``evaluate`` -- and of
the agent-episodes, the fraction of agent-steps out of the tube, the fraction of agent-episodes
with any tube violation, mean agent return, the shield's intervention rate, losses) and a JSON
summary under ``benchmarks/results/ppo/``, exports the weights to
``stt_env/data/policies/ppo_<scenario>.npz``
(``--out``) and evaluates the exported numpy policy with :func:`stt_env.evaluate`.

``--bank N`` trains on a task bank instead of one scenario: ``build_bank(BankSpec(size=N))``
(cached; ``--bank-workers`` processes), split into training tasks and the last
``--held-out`` (100) tasks, the vector env over the training view (a fresh task per
episode, its tubes and unsafe boxes in the features), weights exported under
``benchmarks/results/ppo/`` (tagged with the bank, so they load on any of its tasks), and
STT, PPO and shield:PPO evaluated on one seeded episode (seed 1000 + i) of each held-out task
i, with the metrics of :func:`stt_env.evaluate` and the shield's intervention share. The
features of a truncated episode's ``final_obs`` (its value bootstrap) are computed with the
task that replaced it; the shipped recipe's episodes end by termination, which bootstraps
nothing.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from stt_env.baselines.learned import LearnedPolicy  # noqa: E402
from stt_env.baselines.learned_actions import CommandMap  # noqa: E402
from stt_env.baselines.learned_features import FeatureMap  # noqa: E402
from stt_env.baselines.learned_weights import WEIGHTS_DIR, MLPWeights  # noqa: E402

import stt_env  # noqa: E402
from stt_env.policy_registry import resolve_policy  # noqa: E402
from stt_env.results import EvalResult  # noqa: E402
from stt_env.rollout import run_episode  # noqa: E402
from stt_env.shielding import Shield  # noqa: E402
from stt_env.task_bank import BankSpec, build_bank  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "ppo"
EVAL_SEED = 1000  # evaluation seeds are disjoint from the training envs' seeds

try:
    import torch
    from torch import nn
except ImportError:  # the module stays importable (for its docstring and --help) without torch
    torch = None
    nn = None


def _mlp(sizes: list[int], out_gain: float):
    """tanh MLP with orthogonal initialisation; the last layer scaled by ``out_gain``."""
    layers = []
    for k in range(len(sizes) - 1):
        lin = nn.Linear(sizes[k], sizes[k + 1])
        last = k == len(sizes) - 2
        nn.init.orthogonal_(lin.weight, out_gain if last else np.sqrt(2.0))
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def make_agent(features: int, dim: int, hidden: tuple[int, ...] = (64, 64), log_std: float = -0.5):
    """The actor-critic module: ``actor`` (F -> dim mean), ``critic`` (F -> 1), ``log_std``
    (dim,)."""

    class ActorCritic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.actor = _mlp([features, *hidden, dim], 0.01)
            self.critic = _mlp([features, *hidden, 1], 1.0)
            self.log_std = nn.Parameter(torch.full((dim,), float(log_std)))

        def value(self, x):
            return self.critic(x).squeeze(-1)

        def dist(self, x):
            return torch.distributions.Normal(self.actor(x), self.log_std.exp())

    return ActorCritic()


def export_weights(agent, metadata: dict) -> MLPWeights:
    """The actor as :class:`MLPWeights` (``W_k = weight_k^T``), for the numpy policy."""
    linears = [m for m in agent.actor if isinstance(m, nn.Linear)]
    return MLPWeights(
        [m.weight.detach().double().numpy().T.copy() for m in linears],
        [m.bias.detach().double().numpy().copy() for m in linears],
        agent.log_std.detach().double().numpy().copy(),
        metadata,
    )


class RunningStd:
    """Running variance of a stream of numbers (parallel Welford update)."""

    def __init__(self) -> None:
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def update(self, x: np.ndarray) -> None:
        m, v, n = float(np.mean(x)), float(np.var(x)), x.size
        delta, total = m - self.mean, self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + v * n + delta**2 * self.count * n / total) / total
        self.count = total

    @property
    def std(self) -> float:
        return float(np.sqrt(self.var + 1e-8))


def gae(rewards, values, next_values, dones, gamma: float, lam: float):
    """Advantages and returns (T, N) by GAE; ``next_values[t]`` is V(s_{t+1}), cut where
    ``dones[t]``."""
    T = rewards.shape[0]
    adv = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1])
    for t in range(T - 1, -1, -1):
        keep = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_values[t] * keep - values[t]
        last = delta + gamma * lam * keep * last
        adv[t] = last
    return adv, adv + values


def train(args) -> dict:
    if torch is None:
        raise SystemExit(
            "train_ppo.py needs torch: .venv/bin/pip install torch==2.13.0 (or make train-ppo)"
        )
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    bank = held_out = None
    if args.bank:
        spec = BankSpec(size=args.bank)
        bank, held_out = build_bank(spec, workers=args.bank_workers, progress=True).split(
            args.held_out
        )
    venv = stt_env.vector_env(
        bank or args.scenario, num_envs=args.num_envs, seed=args.seed, reward=args.reward
    )
    env = venv
    if args.shield:
        from stt_env.shield_wrapper import VectorShieldWrapper

        env = VectorShieldWrapper(
            venv, learn_from="raw", intervention_penalty=args.intervention_penalty
        )
    sc = venv.scenario
    layout = venv.observation_layout()
    fmap = FeatureMap(sc, venv.tubes, layout)

    def refresh_tasks() -> None:  # a bank: every env's current unsafe boxes in the features
        if bank is not None:
            fmap.use_tasks([venv.scenario_of(b) for b in range(venv.num_envs)])

    cmap = CommandMap(sc, layout, venv.single_action_space.high)
    B, M, dim, F = venv.num_envs, len(sc.agent_names), int(sc.dim), fmap.size_out
    N, T = B * M, args.rollout
    agent = make_agent(F, dim, tuple(args.hidden), args.init_log_std)
    optim = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    updates = max(1, args.env_steps // (B * T))
    rstd, disc_ret = RunningStd(), np.zeros(N)

    buf_x = np.zeros((T, N, F), np.float32)
    buf_z = np.zeros((T, N, dim), np.float32)
    buf_logp, buf_v, buf_r, buf_nv, buf_d = (np.zeros((T, N)) for _ in range(5))

    obs, _ = env.reset(seed=args.seed)
    refresh_tasks()
    x = fmap(obs).reshape(N, F)
    ep_ret = np.zeros(N)
    window = {
        "env_episodes": 0,
        "env_tras": 0,
        "episodes": 0,
        "tras": 0,
        "viol_steps": 0,
        "steps": 0,
        "viol_eps": 0,
        "ret": 0.0,
        "interv": 0,
        "agent_steps": 0,
    }
    rows, start = [], time.time()
    RESULTS.mkdir(parents=True, exist_ok=True)
    tag = (
        ("_shield" + (f"_pen{args.intervention_penalty:g}" if args.intervention_penalty else ""))
        if args.shield
        else ""
    )
    where = f"bank{args.bank}" if bank is not None else args.scenario
    name = args.name or f"{where}_{args.reward}{tag}_s{args.seed}"
    csv_path = RESULTS / f"{name}.csv"
    columns = [
        "update",
        "env_steps",
        "agent_steps",
        "wall_s",
        "episodes",
        "tras_success_rate",
        "tras_agent_share",
        "tube_violation_step_share",
        "violation_agent_share",
        "mean_return",
        "shield_intervention_step_share",
        "policy_loss",
        "value_loss",
        "entropy",
        "std",
    ]
    fh = open(csv_path, "w", newline="")
    writer = csv.DictWriter(fh, columns)
    writer.writeheader()
    losses = (float("nan"),) * 3
    for update in range(1, updates + 1):
        for group in optim.param_groups:  # linear learning-rate decay
            group["lr"] = args.lr * (1.0 - (update - 1) / updates)
        for t in range(T):
            with torch.no_grad():
                xt = torch.as_tensor(x)
                d = agent.dist(xt)
                z = d.sample()
                buf_logp[t] = d.log_prob(z).sum(-1).numpy()
                buf_v[t] = agent.value(xt).numpy()
            z = z.numpy()
            buf_x[t], buf_z[t] = x, z
            actions = cmap(np.tanh(z).reshape(B, M, dim), obs)
            obs, rew, term, trunc, infos = env.step(actions)
            rew, term, trunc = rew.reshape(N), term.reshape(N), trunc.reshape(N)
            done = term | trunc
            if done.any():
                refresh_tasks()
            ep_ret += rew
            disc_ret = disc_ret * args.gamma + rew
            rstd.update(disc_ret)
            disc_ret[done] = 0.0
            buf_r[t] = rew / rstd.std
            buf_d[t] = done
            x = fmap(obs).reshape(N, F)
            with torch.no_grad():
                buf_nv[t] = agent.value(torch.as_tensor(x)).numpy()
            if "shield_intervened" in infos:
                window["interv"] += int(infos["shield_intervened"].sum())
            window["agent_steps"] += N
            if done.any():
                if trunc.any():  # bootstrap the truncated rows from their final observations
                    xf = fmap(infos["final_obs"]).reshape(N, F)
                    with torch.no_grad():
                        vf = agent.value(torch.as_tensor(xf)).numpy()
                    buf_r[t] += args.gamma * vf * (trunc & ~term)
                ended = np.flatnonzero(done)
                flat = {
                    k: np.asarray(infos[k]).reshape(N)[ended]
                    for k in ("tras_satisfied", "tube_violations", "steps")
                }
                env_ok = (
                    np.asarray(infos["tras_satisfied"])
                    .reshape(B, M)[done.reshape(B, M)[:, 0]]
                    .all(axis=1)
                )
                window["env_episodes"] += env_ok.size
                window["env_tras"] += int(env_ok.sum())
                window["episodes"] += ended.size
                window["tras"] += int(flat["tras_satisfied"].sum())
                window["viol_steps"] += int(flat["tube_violations"].sum())
                window["viol_eps"] += int((flat["tube_violations"] > 0).sum())
                window["steps"] += int(flat["steps"].sum())
                window["ret"] += float(ep_ret[ended].sum())
                ep_ret[ended] = 0.0
        adv, ret = gae(buf_r, buf_v, buf_nv, buf_d, args.gamma, args.lam)
        losses = _update(
            agent,
            optim,
            buf_x.reshape(T * N, F),
            buf_z.reshape(T * N, dim),
            buf_logp.reshape(-1),
            adv.reshape(-1),
            ret.reshape(-1),
            args,
            rng,
        )
        if window["episodes"] or update == updates:
            n = max(window["episodes"], 1)
            row = {
                "update": update,
                "env_steps": update * B * T,
                "agent_steps": update * N * T,
                "wall_s": round(time.time() - start, 1),
                "episodes": window["env_episodes"],
                "tras_success_rate": window["env_tras"] / max(window["env_episodes"], 1),
                "tras_agent_share": window["tras"] / n,
                "tube_violation_step_share": window["viol_steps"] / max(window["steps"], 1),
                "violation_agent_share": window["viol_eps"] / n,
                "mean_return": window["ret"] / n,
                "shield_intervention_step_share": window["interv"] / max(window["agent_steps"], 1),
                "policy_loss": losses[0],
                "value_loss": losses[1],
                "entropy": losses[2],
                "std": agent.log_std.exp().mean().item(),
            }
            if window["episodes"]:
                writer.writerow(row)
                fh.flush()
                rows.append(row)
                print(
                    f"[{name}] env steps {row['env_steps']:>9d}  {row['wall_s']:7.1f} s  T-RAS "
                    f"{row['tras_success_rate']:6.1%}"
                    f"  out-of-tube steps {row['tube_violation_step_share']:6.1%}  return "
                    f"{row['mean_return']:8.3f}  std {row['std']:.3f}",
                    flush=True,
                )
            window = dict.fromkeys(window, 0)
            window["ret"] = 0.0
    fh.close()
    wall = time.time() - start
    meta = {
        "format": "stt_env.mlp_policy/1",
        "algorithm": "ppo",
        "scenario": sc.name,
        "scenario_digest": sc.digest(),
        "training_steps": updates * B * T,
        "agent_steps": updates * N * T,
        "seed": args.seed,
        "reward": args.reward,
        "shield": bool(args.shield),
        "intervention_penalty": args.intervention_penalty,
        "num_envs": B,
        "rollout": T,
        "wall_s": round(wall, 1),
    }
    if bank is not None:  # weights for any task of the bank (learned_weights.require)
        meta.update(scenario=where, scenario_digest=spec.digest(), bank=dict(vars(spec)))
        meta["bank_training_tasks"] = len(bank)
    default_out = (
        RESULTS / f"{name}.npz" if bank is not None else WEIGHTS_DIR / f"ppo_{sc.name}.npz"
    )
    out = Path(args.out) if args.out else (None if args.no_export else default_out)
    summary = {
        "name": name,
        "args": vars(args),
        "metadata": meta,
        "curve": str(csv_path.relative_to(ROOT)),
        "final": rows[-1] if rows else None,
    }
    if out is not None:
        weights = export_weights(agent, meta).save(out)
        summary["weights"] = (
            str(weights.relative_to(ROOT)) if weights.is_relative_to(ROOT) else weights.name
        )
        if bank is not None:
            summary["evaluation"] = evaluate_held_out(weights, held_out)
            print(held_out_table(summary["evaluation"], len(held_out)))
        elif args.eval_episodes:
            summary["evaluation"] = evaluate_weights(weights, sc.name, args.eval_episodes)
    (RESULTS / f"{name}.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    print(json.dumps(summary.get("evaluation", {}), indent=1))
    return summary


def _update(agent, optim, x, z, logp_old, adv, ret, args, rng) -> tuple[float, float, float]:
    """``args.epochs`` passes of clipped-PPO minibatch updates; returns the last (policy, value,
    entropy)."""
    x, z = torch.as_tensor(x), torch.as_tensor(z)
    logp_old = torch.as_tensor(logp_old, dtype=torch.float32)
    adv, ret = torch.as_tensor(adv, dtype=torch.float32), torch.as_tensor(ret, dtype=torch.float32)
    n = x.shape[0]
    size = n // args.minibatches
    for _ in range(args.epochs):
        order = torch.as_tensor(rng.permutation(n))
        for k in range(args.minibatches):
            idx = order[k * size : (k + 1) * size]
            d = agent.dist(x[idx])
            logp = d.log_prob(z[idx]).sum(-1)
            ratio = (logp - logp_old[idx]).exp()
            a = adv[idx]
            a = (a - a.mean()) / (a.std() + 1e-8)
            pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
            v_loss = 0.5 * ((agent.value(x[idx]) - ret[idx]) ** 2).mean()
            entropy = d.entropy().sum(-1).mean()
            loss = pg + args.vf_coef * v_loss - args.ent_coef * entropy
            optim.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
            optim.step()
    return pg.item(), v_loss.item(), entropy.item()


def evaluate_weights(path: Path, scenario: str, episodes: int) -> dict:
    """The exported numpy policy, plain and shielded, by :func:`stt_env.evaluate` (seeds
    1000...)."""

    out = {}
    for label, policy in (
        ("ppo", LearnedPolicy(path)),
        ("shield:ppo", Shield(LearnedPolicy(path))),
    ):
        res = stt_env.evaluate(
            policy,
            scenario,
            episodes=episodes,
            seed=EVAL_SEED,
            num_envs=min(episodes, 100),
            label=label,
        )
        out[label] = res.summary
    return out


def evaluate_held_out(path: Path, held_out) -> dict:
    """STT, the exported policy and the shielded policy on one episode (seed 1000 + i) of each
    task i of ``held_out`` (a bank view): :func:`stt_env.evaluate`'s summary, plus the mean
    reward per agent-episode and (shield) the share of agent-steps the shield changed."""
    makers = {
        "stt": resolve_policy("stt"),
        "ppo": lambda: LearnedPolicy(path),
        "shield:ppo": lambda: Shield(LearnedPolicy(path)),
    }
    out = {}
    for label, make in makers.items():
        records, changed, steps = [], 0, 0
        for i in range(len(held_out)):
            scenario, tubes = held_out[i]
            policy = make()
            env = stt_env.parallel_env(scenario, tubes=tubes)
            records.append(run_episode(env, policy, scenario, i, EVAL_SEED + i))
            if isinstance(policy, Shield):
                changed += policy.stats["changed"]
                steps += policy.stats["agent_steps"]
        summary = dict(EvalResult(label, "held-out", records).summary)
        M = len(held_out[0][0].agents)
        summary["reward_mean"] = float(np.mean([r.reward for r in records])) / M
        summary["shield_intervention_step_share"] = changed / steps if steps else None
        out[label] = summary
    return out


def held_out_table(evaluation: dict, tasks: int) -> str:
    """The held-out comparison as a markdown table."""
    lines = [
        f"| policy ({tasks} held-out tasks, one episode each) | T-RAS success | collision rate | "
        "out-of-tube agent-steps | mean reward per agent | shield intervention share |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for label, s in evaluation.items():
        share = s["shield_intervention_step_share"]
        lines.append(
            f"| {label} | {s['tras_success_rate']:.0%} | {s['collision_rate']:.0%} | "
            f"{s['out_of_tube_step_share']:.1%} | {s['reward_mean']:.3f} | "
            f"{'-' if share is None else f'{share:.1%}'} |"
        )
    return "\n".join(lines)


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="omni4")
    p.add_argument(
        "--bank",
        type=int,
        default=0,
        help="train on a task bank of N tasks (BankSpec(size=N)) instead of --scenario",
    )
    p.add_argument("--held-out", type=int, default=100, help="with --bank: tasks held out")
    p.add_argument("--bank-workers", type=int, default=2, help="with --bank: build processes")
    p.add_argument(
        "--env-steps",
        type=int,
        default=2_000_000,
        help="training budget in env steps (B per vector step)",
    )
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--rollout", type=int, default=125, help="vector steps per update")
    p.add_argument("--reward", default="dense", choices=("dense", "shaped", "sparse"))
    p.add_argument(
        "--shield",
        action="store_true",
        help="train with the tube shield in the loop (learn_from='raw')",
    )
    p.add_argument(
        "--intervention-penalty",
        type=float,
        default=0.0,
        help="with --shield: reward minus this times the norm of the shield's action change",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.999)
    p.add_argument("--lam", type=float, default=0.95)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--minibatches", type=int, default=4)
    p.add_argument("--clip", type=float, default=0.2)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    p.add_argument("--init-log-std", type=float, default=-0.5)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--name", default=None, help="run name for the result files")
    p.add_argument(
        "--out",
        default=None,
        help="weights file (default stt_env/data/policies/ppo_<scenario>.npz)",
    )
    p.add_argument(
        "--no-export", action="store_true", help="do not write weights (comparison runs)"
    )
    p.add_argument("--eval-episodes", type=int, default=100)
    args = p.parse_args(argv)
    if args.bank and not args.bank > args.held_out >= 1:
        p.error(f"--bank N needs N > --held-out >= 1, got {args.bank} and {args.held_out}")
    for key in ("env_steps", "num_envs", "rollout", "epochs", "minibatches", "threads"):
        if getattr(args, key) < 1:
            p.error(f"--{key.replace('_', '-')} must be >= 1, got {getattr(args, key)}")
    if args.intervention_penalty and not args.shield or not args.intervention_penalty >= 0:
        p.error(
            "--intervention-penalty must be >= 0 and needs --shield, got "
            f"{args.intervention_penalty}"
        )
    if not 0 < args.gamma <= 1 or not 0 <= args.lam <= 1:
        p.error(f"--gamma must be in (0, 1] and --lam in [0, 1], got {args.gamma} and {args.lam}")
    return args


if __name__ == "__main__":
    train(parse())
