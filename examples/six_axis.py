"""Drill ten holes with a six-axis (UR5-like) arm: from a URDF and Cartesian points to a traversal.

    python examples/six_axis.py            # needs the [urdf] extra: pip install 'toptour[urdf]'

The data (URDF, holes, drill orientation, reference posture, tool speed limit) are those of
:func:`toptour.six_axis_example`; the steps are spelled out here as a user would write them for
their own robot. Torque and joint speed limits come from the URDF.
"""

from __future__ import annotations

import numpy as np

import toptour
from toptour import examples as ex


def main():
    # 1. the robot: URDF file + tool frame (limits are read from the URDF)
    robot = toptour.UrdfRobot.from_urdf(ex.six_axis_urdf_path(), tool_frame="drill_tip")
    print(robot, "effort", robot.effort_limit, "N·m, speed", robot.velocity_limit, "rad/s")

    # 2. Cartesian task points (m) with the drill pointing down; every IK solution per hole
    holes = ex.six_axis_task_points()
    configs = toptour.task_configurations(robot, holes, ex.SIX_AXIS_ORIENTATION,
                                          reference=ex.SIX_AXIS_REFERENCE,
                                          rng=np.random.default_rng(0))
    print("IK solutions per hole:", [len(c) for c in configs])

    # 3. one configuration per hole (the closest to the reference posture) -> the problem
    points = toptour.select_configurations(configs, ex.SIX_AXIS_REFERENCE)
    prob = toptour.TraversalProblem(robot, points, tool_speed_limit=ex.SIX_AXIS_TOOL_SPEED,
                                    task_points=holes)

    # 4. one visiting order: the convex optimum and toppra on the same path and grid
    order = [4, 0, 1, 3, 2, 5, 6, 7, 8, 9]
    for method in ("convex", "toppra"):
        res = prob.evaluate(order, method=method, n_grid=200, scheme="interpolation")
        print(f"{method:7s} (interpolation, N = 200): {res.status}, T = {res.duration:.4f} s, "
              f"{res.stats.total_time * 1e3:.1f} ms")
    res = prob.evaluate(order, n_grid=200)  # default scheme "hull": limits hold between points
    ratios = res.limit_ratios()
    print(f"convex  (hull, N = 200): T = {res.duration:.4f} s; worst limit use on a dense "
          f"resampling: " + ", ".join(f"{k} {v:.4f}" for k, v in ratios.items()))
    traj = res.sample(0.004)
    print(f"trajectory: {traj.t.size} samples at 250 Hz, peak tool speed "
          f"{traj.tool_speed.max():.3f} m/s")


if __name__ == "__main__":
    main()
