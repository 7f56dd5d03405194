"""Tours as sequences of nodes: (point, configuration) pairs.

A point may be reachable in several joint configurations (both elbow branches; joint angles
shifted by 2 pi within the joint limits). The search then picks one configuration per point,
a generalized TSP. Internally every (point, configuration) pair is a *node*; a tour is a
sequence of nodes with exactly one node per point. Without configurations, nodes are points.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class NodeSet:
    """The (point, configuration) nodes of a problem.

    Attributes
    ----------
    q : array (M, n)
        Joint configuration (rad) of each node.
    point : int array (M,)
        Task point of each node.
    config : int array (M,)
        Row of ``configurations[point]`` of each node.
    offset : int array (n_c + 1,)
        Nodes of point ``i`` are ``offset[i] .. offset[i + 1] - 1``.
    multi : bool
        True when some point has more than one configuration.
    """

    q: np.ndarray
    point: np.ndarray
    config: np.ndarray
    offset: np.ndarray
    multi: bool

    @classmethod
    def of(cls, problem) -> NodeSet:
        if problem.configurations is None:
            n = problem.n_points
            ar = np.arange(n)
            return cls(q=problem.points, point=ar, config=np.zeros(n, int),
                       offset=np.arange(n + 1), multi=False)
        counts = np.asarray(problem.n_configurations)
        q = np.concatenate(problem.configurations, axis=0)
        point = np.repeat(np.arange(counts.size), counts)
        offset = np.concatenate([[0], np.cumsum(counts)])
        config = np.arange(q.shape[0]) - offset[point]
        return cls(q=q, point=point, config=config, offset=offset, multi=bool(counts.max() > 1))

    @property
    def n_nodes(self) -> int:
        return self.q.shape[0]

    @property
    def n_points(self) -> int:
        return self.offset.size - 1

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offset)

    def tour(self, order, configs=None) -> tuple[int, ...]:
        """Node sequence of ``order`` with ``configs[i]`` (per point; default 0 each)."""
        order = np.asarray(order, dtype=int)
        conf = np.zeros(self.n_points, int) if configs is None else np.asarray(configs, int)
        return tuple(int(self.offset[p] + conf[p]) for p in order)

    def split(self, tour) -> tuple[list[int], list[int] | None]:
        """(order, configs per point) of a node sequence; configs None without configurations."""
        t = np.asarray(tour, dtype=int)
        order = self.point[t].tolist()
        if not self.multi:
            return order, None
        configs = np.zeros(self.n_points, int)
        configs[self.point[t]] = self.config[t]
        return order, configs.tolist()

    def random_tour(self, rng: np.random.Generator) -> tuple[int, ...]:
        """A uniformly random order; with configurations, a uniformly random choice too."""
        order = rng.permutation(self.n_points)
        if not self.multi:
            return tuple(int(i) for i in order)
        conf = rng.integers(0, self.counts)
        return self.tour(order, conf)

    def other_config(self, node: int, rng: np.random.Generator) -> int:
        """A different node of the same point (the node itself if the point has only one)."""
        p = self.point[node]
        k = int(self.counts[p])
        if k < 2:
            return int(node)
        c = (self.config[node] + rng.integers(1, k)) % k
        return int(self.offset[p] + c)

    def all_configs(self):
        """Every configuration choice (one index per point), as tuples."""
        return itertools.product(*[range(int(k)) for k in self.counts])
