"""Replay buffers for R independent runs stepped in lockstep (one ring buffer per member).

Each member has its own ring buffer and its own :class:`numpy.random.Generator` for
sampling, so what a run samples depends only on its own seed and its own transitions.
Only ``terminated`` is stored as "done": a time-limit truncation is not the end of the task,
and its next state is bootstrapped as usual (as SB3's ``handle_timeout_termination``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class BatchedReplayBuffer:
    """``n_members`` ring buffers of ``capacity`` transitions ``(obs, action, reward, next_obs,
    terminated)``.

    Parameters
    ----------
    n_members : int
    capacity : int
    obs_shape : tuple of int
    rngs : sequence of numpy.random.Generator
        One per member, used only by :meth:`sample`.
    obs_dtype : numpy dtype
        ``float32`` for encoded vectors, ``uint8`` for frames.
    """

    def __init__(
        self,
        n_members: int,
        capacity: int,
        obs_shape: tuple[int, ...],
        rngs: Sequence[np.random.Generator],
        obs_dtype: np.dtype | type = np.float32,
    ) -> None:
        if len(rngs) != n_members:
            raise ValueError("need one generator per member")
        self.n_members, self.capacity = n_members, int(capacity)
        self.obs = np.zeros((n_members, capacity, *obs_shape), dtype=obs_dtype)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros((n_members, capacity), dtype=np.int64)
        self.rewards = np.zeros((n_members, capacity), dtype=np.float32)
        self.aux = np.zeros((n_members, capacity), dtype=np.float32)
        """Auxiliary reward weighed when read (``ShapingSettings.beta_at = "replay"``)."""
        self.aux_weight = np.zeros(n_members, dtype=np.float32)
        """Each member's weight of :attr:`aux` now (the trainer sets it every episode)."""
        self.terminated = np.zeros((n_members, capacity), dtype=np.float32)
        self.pos = np.zeros(n_members, dtype=np.int64)
        self.size = np.zeros(n_members, dtype=np.int64)
        self.n_added = np.zeros(n_members, dtype=np.int64)
        """Transitions ever added per member (including overwritten ones)."""
        self.rngs = list(rngs)

    def add(
        self,
        member: int,
        obs: np.ndarray,
        action: int,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        aux: float = 0.0,
    ) -> None:
        """Store one transition of ``member``, overwriting its oldest when full; ``aux`` is
        added to ``reward`` when read, times the member's :attr:`aux_weight` at that time."""
        i = self.pos[member]
        self.aux[member, i] = aux
        self.obs[member, i] = obs
        self.next_obs[member, i] = next_obs
        self.actions[member, i] = action
        self.rewards[member, i] = reward
        self.terminated[member, i] = float(terminated)
        self.pos[member] = (i + 1) % self.capacity
        self.size[member] = min(self.size[member] + 1, self.capacity)
        self.n_added[member] += 1

    def keep_members(self, keep: Sequence[int]) -> None:
        """Drop every member not in ``keep`` (their transitions and generators)."""
        idx = np.asarray(list(keep), dtype=np.int64)
        for name in (
            "obs",
            "next_obs",
            "actions",
            "rewards",
            "aux",
            "aux_weight",
            "terminated",
            "pos",
            "size",
            "n_added",
        ):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[idx]))
        self.rngs = [self.rngs[i] for i in idx]
        self.n_members = len(idx)

    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """``batch_size`` transitions per member, uniformly with replacement.

        Returns
        -------
        batch : dict of ndarray
            ``obs``, ``next_obs`` (R, B, *obs_shape), ``actions`` (R, B) int64, ``rewards`` and
            ``terminated`` (R, B) float32. A member with an empty buffer gets index 0 (zeros).
        """
        idx = np.empty((self.n_members, batch_size), dtype=np.int64)
        for member, rng in enumerate(self.rngs):
            size = max(int(self.size[member]), 1)
            idx[member] = rng.integers(0, size, batch_size)
        rows = np.arange(self.n_members)[:, None]
        return {
            "obs": self.obs[rows, idx],
            "actions": self.actions[rows, idx],
            "rewards": self._read_rewards(rows, idx),
            "next_obs": self.next_obs[rows, idx],
            "terminated": self.terminated[rows, idx],
        }

    def contents(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Every stored transition of every member, padded to the largest size.

        Returns
        -------
        data : dict of ndarray
            As :meth:`sample` with ``B = max(size)``.
        valid : ndarray of bool, shape (R, B)
            Which entries hold a stored transition.
        """
        n = int(self.size.max()) if self.n_members else 0
        valid = np.arange(n)[None, :] < self.size[:, None]
        return {
            "obs": self.obs[:, :n],
            "actions": self.actions[:, :n],
            "rewards": self.rewards_now(n),
            "next_obs": self.next_obs[:, :n],
            "terminated": self.terminated[:, :n],
        }, valid

    def rewards_now(self, n: int) -> np.ndarray:
        """The first ``n`` stored rewards of every member as the learner reads them now,
        shape (R, n) float32: ``reward + aux_weight * aux``."""
        if not self.aux_weight.any():
            return self.rewards[:, :n]
        return self.rewards[:, :n] + self.aux_weight[:, None] * self.aux[:, :n]

    def _read_rewards(self, rows: np.ndarray, idx: np.ndarray) -> np.ndarray:
        if not self.aux_weight.any():
            return self.rewards[rows, idx]
        return self.rewards[rows, idx] + self.aux_weight[:, None] * self.aux[rows, idx]
