"""Browser replay of a trajectory with meshcat: one self-contained HTML file, or a live server.

Pinocchio's `MeshcatVisualizer` places the URDFs' visual geometry of the combined model
q = (p, psi) (VMS and satellite side by side), frame by frame, into a meshcat `Animation`; the
end-effector's path is a line, the impact point a red sphere, and the simulated time is shown in
a corner. `static_html()` then packs scene and animation into one file that opens with no server
and no network. meshcat's server runs meanwhile (`vmscap.meshcat_server`: loopback only, and gone
with vmscap however vmscap ends).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .safeio import atomic_write

#: At most this many animation frames (a longer trajectory is subsampled).
MAX_FRAMES = 400

_CLOCK = """
<div id="vmscap-clock" style="position:fixed;left:12px;top:10px;font:16px monospace;color:#222;
  background:rgba(255,255,255,0.75);padding:4px 8px;border-radius:4px;z-index:10">t = 0.00 s</div>
<div style="position:fixed;left:12px;bottom:10px;font:12px sans-serif;color:#333;
  background:rgba(255,255,255,0.75);padding:3px 6px;border-radius:4px;z-index:10">%(title)s</div>
<script>
setInterval(function () {
  var el = document.getElementById("vmscap-clock");
  try { el.textContent = "t = " + (viewer.animator.time * %(scale)r).toFixed(2) + " s"; } catch (e) {}
}, 50);
</script>
"""


@dataclass(frozen=True, eq=False)
class Motion:
    """What a replay shows: times and configurations of the system's combined model (VMS, then
    satellite); `planar` asks for the top-down view of the plane of motion."""

    t: np.ndarray
    q: np.ndarray
    planar: bool = True


def _motion(traj) -> Motion:
    """A trajectory's configurations of the combined model (VMS, then satellite)."""
    if isinstance(traj, Motion):
        return traj
    return Motion(np.asarray(traj.t), np.hstack([traj.vms_position, traj.satellite_position]), traj.kinematics.planar)


def _frames(motion: Motion, max_frames: int) -> np.ndarray:
    n = len(motion.t)
    return np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int))


#: How long the server may take to start (import tornado and zmq, bind two ports).
SERVER_START_S = 60.0


def start_server() -> tuple:
    """vmscap's meshcat server (`vmscap.meshcat_server`: every socket on 127.0.0.1, dying with this
    process), in a session of its own so that the terminal's signals reach vmscap, which stops it.
    Returns the process and its ZMQ address."""
    import os
    import selectors
    import subprocess
    import sys
    import time

    from .errors import VmscapError

    env = dict(os.environ)
    here = str(Path(__file__).resolve().parent.parent)  # the child imports this vmscap, not another
    env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.Popen([sys.executable, "-u", "-m", "vmscap.meshcat_server", str(os.getpid())],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            env=env, start_new_session=True)
    urls: dict[str, str] = {}
    deadline = time.monotonic() + SERVER_START_S
    assert proc.stdout is not None  # stdout=PIPE
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            while len(urls) < 2 and time.monotonic() < deadline:
                if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                    continue
                line = proc.stdout.readline().decode("utf-8", "replace").strip()
                if not line:
                    break  # it exited
                key, _, value = line.partition("=")
                urls[key] = value
        if "zmq_url" not in urls:
            raise VmscapError("the replay's meshcat server did not start")
        return proc, urls["zmq_url"]
    except BaseException:
        stop_server(proc)
        raise


def stop_server(proc) -> None:
    with contextlib.suppress(Exception):
        proc.kill()
        proc.wait(timeout=10)
    with contextlib.suppress(Exception):
        proc.stdout.close()


@contextlib.contextmanager
def _viewer():
    """A meshcat viewer on vmscap's own loopback server, stopped afterwards; meshcat's banner muted."""
    import meshcat

    proc, zmq_url = start_server()
    vis = None
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            vis = meshcat.Visualizer(zmq_url=zmq_url)
        yield vis
    finally:  # the server first, then the socket with linger 0: nothing waits on a dead peer
        stop_server(proc)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)


def _scene(vis, system, motion: Motion, frames: np.ndarray):
    """Load the geometry, the end-effector path, the impact marker and the camera: top-down on
    the plane of motion, or from the side of a 3D scene."""
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(system.pinocchio_model, system.visual, system.visual)
    with contextlib.redirect_stdout(io.StringIO()):
        viz.initViewer(viewer=vis)
        viz.loadViewerModel("vmscap")
    q = motion.q
    ee = np.array([system.frame_placement(system.ee_frame, x)[0] for x in q[frames]])  # decimated as the frames
    vis["path/ee"].set_object(g.Line(g.PointsGeometry(ee.T.astype(np.float32)),
                                     g.LineBasicMaterial(color=0xD02020, linewidth=2)))
    contact = ee[0]
    vis["impact"].set_object(g.Sphere(0.25 if motion.planar else 0.05),
                             g.MeshLambertMaterial(color=0xFF2020, opacity=0.8, transparent=True))
    vis["impact"].set_transform(tf.translation_matrix(contact))
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    # the Pinocchio model's configurations: a reduced system's (assumed-modes links) mapped to its chain
    shown = system.full(q) if hasattr(system, "full") else q
    if not motion.planar:  # a 3D scene: centred on the grasp, seen from the side and above
        vis.set_transform(tf.translation_matrix(-contact))
        vis["/Cameras/default/rotated/<object>"].set_property("position", [2.5, 1.5, 2.5])
        return viz, shown
    # Look down on the plane of motion from above its centre.
    lo, hi = ee.min(axis=0), ee.max(axis=0)
    base = q[0, :2]
    centre = 0.5 * (np.minimum(lo[:2], base) + np.maximum(hi[:2], base))
    span = float(max(np.ptp(np.vstack([ee[:, :2], base]), axis=0).max(), 5.0))
    # meshcat's camera orbits the world origin: move the scene so that its centre sits there.
    vis.set_transform(tf.translation_matrix([-centre[0], -centre[1], 0.0]))
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 1.3 * span, 0.001 * span])
    return viz, shown


def _animate(vis, system, traj, max_frames: int) -> None:
    """Scene and animation (real time, looping) into a meshcat viewer."""
    import meshcat.animation as ma

    motion = _motion(traj)
    frames = _frames(motion, max_frames)
    dt = float(np.median(np.diff(motion.t[frames]))) if len(frames) > 1 else 1.0
    viz, q = _scene(vis, system, motion, frames)
    anim = ma.Animation(default_framerate=1.0 / dt)
    for k, i in enumerate(frames):
        with anim.at_frame(vis, k) as frame:
            viz.viewer = frame  # record the placements into the animation, not the live scene
            viz.display(q[i])
    viz.viewer = vis
    viz.display(q[0])
    vis.set_animation(anim, play=True, repetitions=1000)


def to_html(traj, system, title: str = "vmscap replay", max_frames: int = MAX_FRAMES) -> str:
    """The trajectory as a self-contained HTML animation (playing in real time, looping)."""
    with _viewer() as vis:
        _animate(vis, system, traj, max_frames)
        html = vis.static_html()
    clock = _CLOCK % {"title": title.replace("<", "&lt;"), "scale": 1.0}
    return html.replace("</body>", clock + "</body>", 1)


def serve(traj, system, on_ready=print, max_frames: int = MAX_FRAMES, stop=None) -> None:
    """Play the trajectory on a live meshcat server bound to 127.0.0.1 until Ctrl-C, SIGTERM or
    SIGHUP (or until `stop()` returns true); the server is stopped on the way out, and dies with
    this process if it is killed outright."""
    import time

    from .procs import stop_signals

    with stop_signals(), _viewer() as vis:
        _animate(vis, system, traj, max_frames)
        on_ready(vis.url())
        try:
            while not (stop and stop()):
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass


def write_html(traj, system, path, title: str = "vmscap replay") -> Path:
    return atomic_write(Path(path), to_html(traj, system, title))
