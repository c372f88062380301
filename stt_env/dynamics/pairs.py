"""The agent pairs of a scenario, as column gathers over a batch of envs.

Quantities between agents (separations, contact pushes, relative observations) are taken
over the P = M (M - 1) / 2 pairs (i, j), i < j, in a fixed order. An array ``x`` of shape
(S, M, dim) is read as (S, M * dim) columns and gathered with precomputed column indices:
one contiguous copy per operand, where broadcasting (S, 1, M, dim) against (S, M, 1, dim)
would loop over inner axes of length dim (measured 4-5x slower at S = 1,024). Every row is
computed by the same operations whatever S is, so an env's result never depends on its batch.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AgentPairs"]


class AgentPairs:
    """Pair and neighbour index tables of M agents in ``dim`` dimensions.

    Attributes
    ----------
    first, second : ndarray of int, shape (P,)
        The pairs (first[k], second[k]), first < second, in ``np.triu_indices`` order.
    """

    def __init__(self, n_agents: int, dim: int) -> None:
        M = self.n_agents = int(n_agents)
        self.dim = int(dim)
        self.first, self.second = np.triu_indices(M, k=1)
        self.size = self.first.size
        axes = np.arange(dim)
        self._first_cols = (self.first[:, None] * dim + axes).ravel()
        self._second_cols = (self.second[:, None] * dim + axes).ravel()
        others = np.array([[j for j in range(M) if j != i] for i in range(M)], dtype=int).reshape(
            M, M - 1
        )
        self._own_cols = (np.repeat(np.arange(M), M - 1)[:, None] * dim + axes).ravel()
        self._other_cols = (others.reshape(-1, 1) * dim + axes).ravel()
        index = np.full((M, M), -1, dtype=int)
        index[self.first, self.second] = index[self.second, self.first] = np.arange(self.size)
        self._agent_pairs = index[
            np.arange(M)[:, None], others
        ]  # (M, M - 1): the pairs of each agent

    def members(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each pair's first and second agent's rows of ``x`` (S, M, dim): two (S, P, dim)
        arrays."""
        flat = x.reshape(x.shape[0], -1)
        shape = (x.shape[0], self.size, x.shape[-1])
        return flat[:, self._first_cols].reshape(shape), flat[:, self._second_cols].reshape(shape)

    def differences(self, x: np.ndarray) -> np.ndarray:
        """``x[:, j] - x[:, i]`` for every pair (i, j): (S, M, dim) -> (S, P, dim)."""
        first, second = self.members(x)
        return second - first

    def relative_to_others(self, x: np.ndarray) -> np.ndarray:
        """``x[:, j] - x[:, i]`` for every agent i and every other agent j in index order:
        (S, M, dim) -> (S, M, M - 1, dim)."""
        flat = x.reshape(x.shape[0], -1)
        rel = flat[:, self._other_cols] - flat[:, self._own_cols]
        return rel.reshape(x.shape[0], self.n_agents, self.n_agents - 1, x.shape[-1])

    def nearest(self, values: np.ndarray) -> np.ndarray:
        """Per agent, the least of ``values`` (S, P) over its pairs: (S, M); +inf for M = 1."""
        if self.n_agents < 2:
            return np.full((values.shape[0], self.n_agents), np.inf)
        by_pair = np.ascontiguousarray(values.T)  # (P, S): reduce with S as the inner axis
        return by_pair[self._agent_pairs].min(axis=1).T

    def gather(self, like: np.ndarray, to_first: np.ndarray, to_second: np.ndarray) -> np.ndarray:
        """Per-agent sums (S, M, dim) of per-pair vectors (S, P, dim), added in pair order."""
        out = np.zeros_like(like)
        for k in range(self.size):
            out[:, self.first[k]] += to_first[:, k]
            out[:, self.second[k]] += to_second[:, k]
        return out
