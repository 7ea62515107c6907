"""
PDNN against the QP solvers on one tick
=======================================

One control tick of the paper's circle: the fault-set QP (6) at θ0 with joints 3 and 7 locked,
handed to every installed backend. Each answer is compared with the exact reference (the
semismooth Newton on the 3-D dual) and checked against the constraints.
"""

# %%
# Build the problem once
# ----------------------
# :func:`ftik.build_qp` is the *build* half (Jacobian, box from locks, velocity and position
# limits); every backend gets the identical :class:`ftik.FaultSetQP`.
import time

import matplotlib.pyplot as plt
import numpy as np

import ftik

robot = ftik.load_robot("iiwa7")
q0 = ftik.scenarios.THETA0
qp = ftik.build_qp(robot, q0, target_velocity=[0.0, 0.04, 0.0], locked=["joint3", "joint7"])
reference = ftik.solve(qp, "exact")
print("exact u* [rad/s]:", np.round(reference.x, 5))

# %%
# Solve it with every backend
# ---------------------------
# A :class:`ftik.Solver` keeps its warm start between calls, as a controller would; the time
# is the median of repeated calls on the same problem (warm, numba kernels compiled).
rows = []
for name in ftik.available_solvers():
    solver = ftik.Solver(name)
    sol = solver.solve(qp)  # first call: compile / set up
    times = []
    for _ in range(50):
        t0 = time.perf_counter()
        sol = solver.solve(qp)
        times.append(time.perf_counter() - t0)
    dev = float(np.max(np.abs(sol.x - reference.x)))
    rows.append((name, 1e6 * float(np.median(times)), dev, sol.equality_residual, sol.status))
    print(
        f"{name:16s} {rows[-1][1]:8.1f} µs  |u - u*| = {dev:.1e}  "
        f"|Ju - v| = {sol.equality_residual:.1e}  {sol.status}"
    )

# %%
# Locked joints are exactly zero in every answer, and every backend agrees with the reference
# to its tolerance. The timings below are of this one problem in this process; the benchmark
# (:doc:`/benchmarks`) measures 30 001 problems of a whole run.
names = [r[0] for r in rows]
fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
left.barh(names, [r[1] for r in rows], color=["C3" if n == "pdnn" else "C0" for n in names])
left.set(xscale="log", xlabel="solve time [µs] (median of 50)", title="time per solve")
colors = ["C3" if n == "pdnn" else "C0" for n in names]
right.barh(names, [max(r[2], 1e-17) for r in rows], color=colors)
right.set(xscale="log", xlabel="max |u - u*| [rad/s] (0 drawn at 1e-17)",
          title="distance to the exact optimum")
right.tick_params(labelleft=False)
plt.show()
