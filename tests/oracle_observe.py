"""The numpy observations that :mod:`stt_env.kernels.observe` replaced: the test oracle.

``observe(core, env_ids)`` is the former ``BatchCore.observe``.
"""

from __future__ import annotations

import numpy as np

from stt_env.geometry import last_axis_clip


def observe(self, env_ids=None) -> np.ndarray:
    """Observations of envs ``env_ids`` (default all): float32 (n, M, obs_dim), clipped to the
    space."""
    ids = slice(None) if env_ids is None else np.asarray(env_ids, dtype=int).reshape(-1)
    lay = self.layout
    n, M = (self.num_envs if env_ids is None else ids.size), self.n_agents
    obs = np.empty((n,) + self._obs_template.shape, dtype=np.float32)
    obs[:] = self._obs_template
    pos = self.positions[ids]
    vel = self.velocities[ids]
    obs[..., lay["position"]] = pos
    if "heading" in lay:
        h = self.headings[ids]
        h0 = lay["heading"].start
        obs[..., h0] = np.sin(h)
        obs[..., h0 + 1] = np.cos(h)
    obs[..., lay["velocity"]] = vel
    obs[..., lay["time"]] = (self.steps[ids] * self.dt / self.scenario.horizon)[:, None, None]
    if M > 1:
        pairs = self.scorer.geometry.agent_pairs
        obs[..., lay["others_rel_pos"]] = pairs.relative_to_others(pos).reshape(n, M, -1)
        obs[..., lay["others_rel_vel"]] = pairs.relative_to_others(vel).reshape(n, M, -1)
    if self._clearance.shape[-1]:
        obs[..., lay["obstacle_clearance"]] = np.where(
            self._active[ids][:, None, :], self._clearance[ids], self._diag
        )
    if self.options.obs_tube:
        obs[..., lay["tube_lower"]] = self._tubes[ids, 0]
        obs[..., lay["tube_upper"]] = self._tubes[ids, 1]
    if self.options.obs_obstacles and self._clearance.shape[-1]:
        g = self.scorer.geometry
        lo, hi, active = g.boxes_at(self.steps[ids] * self.dt)
        p = pos[:, :, None]  # (n, M, 1, dim) against (n or 1, 1, K, dim)
        on = active[:, None, :, None]
        nearest = np.where(on, last_axis_clip(p, lo[:, None], hi[:, None]) - p, 0.0)
        obs[..., lay["obstacle_vector"]] = nearest.reshape(n, M, -1)
        moving = np.where(on, g.box_vel, 0.0)  # (n, 1, K, dim)
        obs[..., lay["obstacle_velocity"]] = np.broadcast_to(
            moving, (n, M) + g.box_vel.shape
        ).reshape(n, M, -1)
    np.minimum(obs, self.obs_high, out=obs)
    np.maximum(obs, self.obs_low, out=obs)
    return obs
