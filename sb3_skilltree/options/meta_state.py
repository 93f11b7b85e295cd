"""The running state of a meta-skill, one row per environment of a batch (a single env is the batch of one)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

#: ``child`` and ``last_child`` of a row with no child running / none run yet.
NONE = -1


class MetaState:
    """Which child runs in each env, which ran last and for how many steps, as integer arrays indexed by env, the
    ``info`` of the running child's first step (for its termination condition) and the last ``info`` observed (for
    the meta observation's extras).

    Rows are added when a batch needs them (a new row starts empty); :meth:`reset` empties rows.
    """

    def __init__(self) -> None:
        self.child: np.ndarray
        self.last_child: np.ndarray
        self.steps: np.ndarray
        self.first_info: list[Mapping[str, Any] | None]
        self.last_info: list[Mapping[str, Any] | None]
        self.reset()

    def ensure(self, n_envs: int) -> None:
        """Have at least ``n_envs`` rows."""
        extra = n_envs - len(self.child)
        if extra > 0:
            self.child = np.concatenate([self.child, np.full(extra, NONE, dtype=np.int64)])
            self.last_child = np.concatenate([self.last_child, np.full(extra, NONE, dtype=np.int64)])
            self.steps = np.concatenate([self.steps, np.zeros(extra, dtype=np.int64)])
            self.first_info.extend([None] * extra)
            self.last_info.extend([None] * extra)

    def reset(self, rows: np.ndarray | None = None, keep_info: bool = False) -> None:
        """Empty ``rows`` (None: forget every row).

        :param rows: the rows to empty
        :param keep_info: keep their last observed info (an episode starts from the reset just observed)
        """
        if rows is None and keep_info:
            rows = np.arange(len(self.child))
        if rows is None:
            self.child = np.zeros(0, dtype=np.int64)
            self.last_child = np.zeros(0, dtype=np.int64)
            self.steps = np.zeros(0, dtype=np.int64)
            self.first_info = []
            self.last_info = []
            return
        self.ensure(int(rows.max(initial=-1)) + 1)
        self.child[rows], self.last_child[rows], self.steps[rows] = NONE, NONE, 0
        for row in rows.tolist():
            self.first_info[row] = None
            if not keep_info:
                self.last_info[row] = None

    def due(self, rows: np.ndarray, limits: np.ndarray) -> np.ndarray:
        """The ``rows`` that need a new child: none runs, or it used its step budget (``limits`` by child)."""
        child = self.child[rows]
        running = child != NONE
        spent = np.zeros(len(rows), dtype=bool)
        spent[running] = self.steps[rows[running]] >= limits[child[running]]
        return rows[~running | spent]

    def start(self, rows: np.ndarray, choices: np.ndarray) -> None:
        """Start child ``choices[i]`` in ``rows[i]``."""
        self.child[rows] = self.last_child[rows] = choices
        self.steps[rows] = 0
        for row in rows.tolist():
            self.first_info[row] = None
