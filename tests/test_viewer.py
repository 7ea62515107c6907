"""Replay viewer: run loading, per-tick scene state, the ``view`` command, and a real page load in
headless Chromium driven over the DevTools protocol (screenshots kept in ``tests/artifacts/``)."""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ftik
from ftik.tools.cli import build_parser, main

viser = pytest.importorskip("viser", reason="the replay viewer needs viser: pip install -e '.[viewer]'")

from ftik.tools import viewer  # noqa: E402  (after the importorskip)

ARTIFACTS = Path(__file__).parent / "artifacts"
WINDOW = (1200, 800)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small real run: paper-experiment (0.1 s ticks, 301 ticks, locks at 3, 6 and 10 s)."""
    out = tmp_path_factory.mktemp("run")
    traj = ftik.run_scenario("paper-experiment")
    traj.to_csv(out / "trajectory.csv")
    traj.write_summary(out / "summary.json")
    return out


@pytest.fixture(scope="module")
def iiwa_robot() -> ftik.Robot:
    return ftik.load_robot("iiwa7")


@pytest.fixture
def replay(run_dir: Path) -> Iterator[viewer.Replay]:
    with viewer.replay(run_dir, port=0, play=False) as r:
        yield r


# --- run loading and per-tick state (no server) ------------------------------------------------


def test_load_run_reads_csv_and_summary(run_dir: Path) -> None:
    run = viewer.load_run(run_dir)
    assert run.robot == "iiwa7"
    assert run.ticks == 301 and run.q.shape == (301, 7) and run.x.shape == run.xd.shape == (301, 3)
    assert run.dt == pytest.approx(0.1)
    assert [(f.joint, f.kind, f.time_s) for f in run.faults] == [
        ("joint7", "lock", 3.0), ("joint3", "lock", 6.0), ("joint6", "lock", 10.0)]
    assert run.tick_at(5.99) == 59 and run.tick_at(-1.0) == 0 and run.tick_at(1e9) == 300


def test_load_run_errors(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(ftik.InvalidInput, match="does not exist"):
        viewer.load_run(tmp_path / "nope")
    with pytest.raises(ftik.InvalidInput, match="no trajectory.csv"):
        viewer.load_run(tmp_path)
    (tmp_path / "trajectory.csv").write_text("t,q1,x,y\n0,0,0,0\n")
    with pytest.raises(ftik.InvalidInput, match="lacks columns"):
        viewer.load_run(tmp_path)


def test_load_run_without_summary_defaults_to_iiwa_and_no_faults(tmp_path: Path, run_dir: Path) -> None:
    shutil.copy(run_dir / "trajectory.csv", tmp_path / "trajectory.csv")
    run = viewer.load_run(tmp_path)
    assert run.robot == "iiwa7" and run.faults == () and run.faults_at(run.ticks - 1) == {}


def test_trajectory_from_csv_inverts_to_csv(tmp_path: Path) -> None:
    traj = ftik.run_scenario("paper-experiment", duration=2.0)
    traj.columns["extra"] = np.linspace(0.0, 1.0, traj.t.size)
    back = ftik.Trajectory.from_csv(traj.to_csv(tmp_path / "t.csv"), joint_names=traj.joint_names)
    for name in ("t", "q", "qd", "x", "xd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name), err_msg=name)  # repr(): exact
    np.testing.assert_array_equal(back.columns["extra"], traj.columns["extra"])
    assert back.joint_names == traj.joint_names and back.header() == traj.header()
    (tmp_path / "bad.csv").write_text("t,q1,x,y\n0,0,0,0\n")
    with pytest.raises(ftik.InvalidInput, match="lacks columns"):
        ftik.Trajectory.from_csv(tmp_path / "bad.csv")


def test_joint_axes_are_the_joint_z_axes_of_the_iiwa(iiwa_robot: ftik.Robot) -> None:
    q = np.zeros(7)
    axes = iiwa_robot.joint_axes(q)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    np.testing.assert_allclose(np.abs(axes[0]), [0.0, 0.0, 1.0], atol=1e-12)  # joint 1 turns about the base z
    np.testing.assert_allclose(np.abs(axes[1]) @ [0.0, 0.0, 1.0], 0.0, atol=1e-12)  # joint 2 is horizontal
    q[0] = 0.7  # joint 1's axis does not move with joint 1; joint 2's turns with it
    turned = iiwa_robot.joint_axes(q)
    np.testing.assert_allclose(turned[0], axes[0], atol=1e-12)
    rot = np.array([[np.cos(0.7), -np.sin(0.7), 0], [np.sin(0.7), np.cos(0.7), 0], [0, 0, 1]])
    np.testing.assert_allclose(turned[1], rot @ axes[1], atol=1e-12)


def test_frame_colours_locked_joints_from_their_onset(run_dir: Path, iiwa_robot: ftik.Robot) -> None:
    run = viewer.load_run(run_dir)
    names = iiwa_robot.joint_names
    before = viewer.frame_at(run, iiwa_robot, 29)  # t = 2.9 s: nothing locked yet
    assert before.faulty == {} and set(before.joint_colors) == {viewer.JOINT_COLOR}
    at = viewer.frame_at(run, iiwa_robot, 30)  # t = 3.0 s: joint7 locks
    assert at.faulty == {"joint7": "lock"}
    assert at.joint_colors[names.index("joint7")] == viewer.LOCK_COLOR
    late = viewer.frame_at(run, iiwa_robot, 120)
    assert set(late.faulty) == {"joint7", "joint3", "joint6"}
    assert [c == viewer.LOCK_COLOR for c in late.joint_colors] == [n in late.faulty for n in names]
    np.testing.assert_allclose(late.points, iiwa_robot.link_positions(run.q[120]))
    np.testing.assert_allclose(late.points[-1], run.x[120], atol=1e-9)  # the CSV's x is the drawn EE
    np.testing.assert_allclose(np.linalg.norm(late.axes, axis=1), 1.0)
    assert late.error_m == pytest.approx(float(np.linalg.norm(run.x[120] - run.xd[120])))
    with pytest.raises(ftik.InvalidInput, match="out of range"):
        viewer.frame_at(run, iiwa_robot, 301)


def test_quat_from_z_maps_z_onto_direction() -> None:
    for d in ([0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.5]):
        w, x, y, z = viewer.quat_from_z(np.array(d, dtype=float))
        v = np.array([x, y, z])
        # rotate e_z by the quaternion: e_z + 2w (v × e_z) + 2 v × (v × e_z)
        ez = np.array([0.0, 0.0, 1.0])
        rotated = ez + 2 * w * np.cross(v, ez) + 2 * np.cross(v, np.cross(v, ez))
        np.testing.assert_allclose(rotated, np.array(d) / np.linalg.norm(d), atol=1e-12)


# --- the server-side scene ----------------------------------------------------------------------


def test_replay_scene_nodes_follow_the_tick(replay: viewer.Replay, iiwa_robot: ftik.Robot) -> None:
    scene = replay.scene
    assert replay.url == f"http://127.0.0.1:{replay.port}/" and replay.server.get_host() == "127.0.0.1"
    assert {"/grid", "/paths/desired", "/paths/actual", "/paths/target", "/arm/ee"} <= set(scene.nodes)
    assert set(scene.joints) == set(iiwa_robot.joint_names) and len(scene.links) == 7
    desired = scene.nodes["/paths/desired"].points  # dashed: about half of a fine resampling
    assert desired.shape[1:] == (2, 3) and len(desired) > 50
    assert np.abs(desired.reshape(-1, 3) - replay.run.xd.mean(axis=0)).max() < 0.25  # on the r=0.2 circle
    np.testing.assert_allclose(scene.nodes["/paths/actual"].points[:, 0], replay.run.x[:-1], atol=1e-6)
    assert replay.tick == 0 and all(tuple(h.color) == viewer.JOINT_COLOR for h in scene.joints.values())

    frame = replay.show(120)
    assert replay.tick == 120 and replay._slider.value == 120
    for name, hub in scene.joints.items():
        locked = name in {"joint3", "joint6", "joint7"}
        assert tuple(hub.color) == (viewer.LOCK_COLOR if locked else viewer.JOINT_COLOR)
    np.testing.assert_allclose(scene.ee.position, frame.points[-1], atol=1e-6)
    np.testing.assert_allclose(scene.joints["joint4"].position, frame.points[3], atol=1e-6)
    # the iiwa's joint origins pairwise coincide (2-3, 4-5, 6-7): those links are hidden
    lengths = np.linalg.norm(np.diff(frame.points, axis=0), axis=1)
    assert [bool(link.visible) for link in scene.links] == [bool(v > 1e-6) for v in lengths]
    link = scene.links[int(np.argmax(lengths))]
    assert link.height == pytest.approx(lengths.max())

    replay.show_time(4.0)  # only joint7 locked by then
    assert [n for n, h in scene.joints.items() if tuple(h.color) == viewer.LOCK_COLOR] == ["joint7"]


def test_playback_advances_and_pauses(run_dir: Path) -> None:
    with viewer.replay(run_dir, port=0, play=True, speed=50.0, loop=False) as r:
        deadline = time.monotonic() + 10.0
        while r.tick < 50 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert r.tick >= 50 and r.playing
        r.pause()
        time.sleep(0.2)
        held = r.tick
        time.sleep(0.3)
        assert r.tick == held
        r.show(290)
        r.play()
        deadline = time.monotonic() + 10.0
        while r.playing and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not r.playing and r.tick == 300  # loop off: stops on the last tick


def test_replay_rejects_a_robot_of_another_size(run_dir: Path) -> None:
    with pytest.raises(ftik.InvalidInput, match="joints"):
        urdf = Path(__file__).parent.parent / "robots" / "iiwa7.urdf"
        two_joints = ftik.load_robot(urdf, ee_frame="ee", joints=["joint1", "joint2"])
        viewer.replay(run_dir, port=0, robot=two_joints)


def test_view_command_parses_and_reports_a_missing_run(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    args = build_parser().parse_args(["view", str(tmp_path), "--port", "0", "--speed", "2", "--no-browser"])
    assert args.port == 0 and args.speed == 2.0 and args.no_browser and args.func.__name__ == "cmd_view"
    assert main(["view", str(tmp_path / "missing"), "--no-browser"]) == 2
    assert "does not exist" in " ".join(capsys.readouterr().out.split())  # rich wraps lines


# --- a real browser ------------------------------------------------------------------------------


def _chromium() -> str | None:
    for candidate in (os.environ.get("FTIK_CHROMIUM"), "chromium", "chromium-browser", "/usr/bin/chromium"):
        if candidate and (path := shutil.which(candidate)):
            return path
    return None


class DevTools:
    """Minimal Chrome DevTools Protocol client over one page target (websockets' sync client)."""

    def __init__(self, ws_url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(ws_url, max_size=None, open_timeout=10)
        self._id = 0

    def call(self, method: str, timeout: float = 20.0, **params: Any) -> dict[str, Any]:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))

    def text(self) -> str:
        res = self.call("Runtime.evaluate", expression="document.body ? document.body.innerText : ''")
        return str(res["result"].get("value", ""))

    def screenshot(self, path: Path) -> np.ndarray:
        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        path.write_bytes(data)
        import matplotlib.image as mpimg

        return np.asarray(mpimg.imread(path)[..., :3] * 255, dtype=np.int32)


@pytest.fixture
def browser() -> Iterator[DevTools]:
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium; CI installs it in .ci/run)")
    profile = Path(tempfile.mkdtemp(prefix="ftik-chromium-"))
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--disable-dev-shm-usage", "--hide-scrollbars",
             f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--user-data-dir={profile}",
             "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]
    proc = subprocess.Popen([exe, *flags, "about:blank"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    client: DevTools | None = None
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30.0
        while not (port_file.exists() and port_file.read_text().strip()) and time.monotonic() < deadline:
            assert proc.poll() is None, f"chromium exited with {proc.returncode}"
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as resp:
            pages = [t for t in json.load(resp) if t.get("type") == "page"]
        client = DevTools(pages[0]["webSocketDebuggerUrl"])
        client.call("Page.enable")
        client.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1],
                    deviceScaleFactor=1, mobile=False)
        yield client
    finally:
        if client is not None:
            client.ws.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)


def _scene_pixels(img: np.ndarray) -> dict[str, int]:
    """Counts of red (locked joint), green (desired path) and purple (actual path / EE) pixels in
    the 3-D area, i.e. outside the control panel (right) and the software-WebGL notice (top left)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    area = np.ones(r.shape, bool)
    area[:, -340:] = False
    area[:170, :340] = False
    return {
        "red": int(((r > 150) & (r - g > 70) & (r - b > 60) & area).sum()),
        "green": int(((g - r > 40) & (g - b > 30) & area).sum()),
        "purple": int(((r - g > 50) & (b - g > 50) & area).sum()),
        "drawn": int(((np.abs(img - 255).sum(axis=-1) > 30) & area).sum()),
    }


def _wait_for_text(page: DevTools, needle: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    text = ""
    while time.monotonic() < deadline:
        text = page.text()
        if needle in text:
            return text
        time.sleep(0.25)
    raise AssertionError(f"page never showed {needle!r}; it shows: {text[:500]!r}")


def test_page_renders_arm_paths_and_locked_joints_in_chromium(replay: viewer.Replay,
                                                              browser: DevTools) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    replay.show(20)  # t = 2.0 s, before the first lock
    browser.call("Page.navigate", url=replay.url)
    assert replay.wait_for_client(30.0), "the page never opened the viewer's websocket"
    text = _wait_for_text(browser, "t = 2.00 s", 30.0)
    assert "paper-experiment" in text and "faulty: none" in text
    time.sleep(3.0)  # let the software renderer draw a few frames
    before = _scene_pixels(browser.screenshot(ARTIFACTS / "viewer-before-lock.png"))

    replay.show(120)  # t = 12 s: joint7, joint3 and joint6 locked; pushed to the open page
    _wait_for_text(browser, "t = 12.00 s", 15.0)
    time.sleep(3.0)
    after = _scene_pixels(browser.screenshot(ARTIFACTS / "viewer.png"))

    assert before["drawn"] > 20_000, f"3-D area looks blank: {before}"
    assert before["green"] > 150 and after["green"] > 150, f"no desired path: {before} {after}"
    assert after["purple"] > 150, f"no actual path / end effector: {after}"
    assert before["red"] < 100, f"red before any lock: {before}"
    assert after["red"] > before["red"] + 300, f"locked joints not red: {before} -> {after}"


def test_server_binds_loopback_only(replay: viewer.Replay) -> None:
    with socket.create_connection(("127.0.0.1", replay.port), timeout=5):
        pass
    tables = [Path("/proc/net/tcp"), Path("/proc/net/tcp6")]
    if not tables[0].exists():
        pytest.skip("no /proc/net/tcp to read listening sockets from")
    listening = []
    for table in tables:
        if table.exists():
            for line in table.read_text().splitlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, port = local.split(":")
                if state == "0A" and int(port, 16) == replay.port:  # 0A = LISTEN
                    listening.append(addr)
    assert listening == ["0100007F"], f"listening on {listening} (hex), expected 127.0.0.1 only"
