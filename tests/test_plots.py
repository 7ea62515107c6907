"""The run figures: ``joints.png`` has the joint angles and, under them, the commanded
acceleration the smoothness figures are computed from."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.figure
import numpy as np
import pytest

from ftik.tools import plots
from tests.test_smoothness import QDD_MAX, _trajectory


def test_joints_figure_plots_the_commanded_acceleration(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    traj = _trajectory({"faults": [{"joint": "c", "kind": "lock", "time_s": 0.5}], "scenario": "synthetic"})
    saved: list[Any] = []
    original = matplotlib.figure.Figure.savefig

    def keep(fig: Any, *args: Any, **kwargs: Any) -> None:
        saved.append(fig)
        original(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    out = plots.plot_joints(traj, tmp_path / "joints.png", qdd_max=QDD_MAX)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    angles, accel = saved[0].axes
    assert "acceleration" in accel.get_title() and accel.get_yscale() == "symlog"
    expected = np.diff(traj.qd_cmd, axis=0) / np.diff(traj.t)[:, None]
    lines = [ln for ln in accel.get_lines() if len(ln.get_xdata()) == traj.t.size - 1]
    assert len(lines) == 3
    for j, line in enumerate(lines):
        assert np.array_equal(line.get_xdata(), traj.t[1:])
        assert np.allclose(line.get_ydata(), expected[:, j], rtol=0, atol=1e-12)
    limits = [ln.get_ydata()[0] for ln in accel.get_lines() if len(ln.get_xdata()) == 2 and ln.get_linestyle() == ":"]
    assert sorted(limits) == [-QDD_MAX.max(), QDD_MAX.max()]
    assert accel.patches or accel.collections  # the unreachable stretch is shaded
