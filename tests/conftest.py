"""Shared fixtures and small robots for the tests."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import toptour
from toptour.model.robot import Robot, as_rows

# property tests draw the same examples on every run (a CI failure is then reproducible, and
# a pass is not luck); run with HYPOTHESIS_PROFILE=explore to draw fresh ones
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: test data (URDFs) shared by the test folders
DATA_DIR = Path(__file__).resolve().parent / "data"

#: the paper example as a minimal problem file (points by preset, torque limit only)
PAPER_TOML = """[robot]
type = "planar_two_link"
[points]
space = "cartesian"
preset = "paper"
[limits]
torque = 140.0
"""

#: an order of the paper example that is feasible with the paper's 2 m/s knot speeds
#: (found by random sampling; about 0.5% of random orders are feasible)
KNOT_FEASIBLE_ORDER = [4, 3, 7, 2, 9, 10, 8, 5, 0, 6, 1]


def solved_directly(result) -> bool:
    """The back end itself solved it to tolerance (no careful retry, no fallback)."""
    extra = result.stats.extra
    if result.stats.solver == "ipm":
        return "fallback" not in extra
    return extra.get("clarabel_status") == "Solved" and not extra.get("retried")


class DoubleIntegrator(Robot):
    """Unit-mass double integrator: ``tau = qdd``; the tool is the joint vector itself."""

    def __init__(self, n: int = 1, mass: float = 1.0):
        self.n_dof = n
        self.mass = mass

    def inverse_dynamics(self, q, qd, qdd):
        qdd, single = as_rows(qdd, self.n_dof, "qdd")
        out = self.mass * qdd
        return out[0] if single else out

    def forward_kinematics(self, q):
        q, single = as_rows(q, self.n_dof)
        return q[0] if single else q.copy()

    def jacobian(self, q):
        q, single = as_rows(q, self.n_dof)
        J = np.broadcast_to(np.eye(self.n_dof), (q.shape[0], self.n_dof, self.n_dof)).copy()
        return J[0] if single else J


@pytest.fixture(scope="session")
def paper():
    return toptour.paper_example()


@pytest.fixture(scope="session")
def paper_knots():
    return toptour.paper_example(knot_speed=2.0)


@pytest.fixture(scope="session")
def orders():
    rng = np.random.default_rng(12345)
    return [np.arange(11)] + [rng.permutation(11) for _ in range(11)]
