"""An offline HTML replay of a run with Pinocchio's ``MeshcatVisualizer``.

meshcat normally streams its scene from a ZMQ/websocket server to a browser, and its
``static_html()`` asks that server for the scene. Here nothing is served: the visualizer talks to
a :class:`RecordingWindow`, an in-process stand-in for meshcat's ``ViewerWindow`` that keeps the
scene tree exactly as meshcat's server does (objects, properties, transforms, animation per
path) and writes the same self-contained page (meshcat's viewer script inlined, every command
embedded as base64 msgpack). The file opens from disk, without a network or a server.

The robot is drawn from the URDF's visual geometry (meshes included) through
``MeshcatVisualizer.loadViewerModel``; a URDF without visual geometry gets a stick model built
here (a cylinder per link between consecutive joint origins, a sphere per joint). Each frame of
the replay is recorded as a meshcat animation keyframe by letting the visualizer's own
``display(q)`` write into meshcat's ``AnimationFrameVisualizer``. The human, the delayed
reference and the barrier box ``p_hT +- k_m`` are animated alongside; play, pause and scrub from
the viewer's "Animations" panel.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from safesync.exceptions import InputError
from safesync.model.pinocchio_loading import locked_joint_reference, reduced_model
from safesync.visualization.replay import ReplayRobot, RunReplay

if TYPE_CHECKING:
    from safesync.model.robot_model import RobotModel

ROBOT_NODE = "robot"
SCENE_NODE = "safesync"
STICK_RGBA = np.array([0.878, 0.482, 0.0, 1.0])
"""Colour of the stick model's links (the orange of the GIF's arm)."""
JOINT_RGBA = np.array([0.25, 0.25, 0.25, 1.0])
HUMAN_RGB = 0x2A9D3C
DELAYED_RGB = 0x1F5FBF
BOUND_RGB = 0xC0392B


class MeshcatUnavailableError(InputError):
    """meshcat (the optional ``animate`` extra) is not installed."""


def _require_meshcat() -> None:
    """Raises a clear error when meshcat (the ``animate`` extra) is missing."""
    try:
        import meshcat  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer  # noqa: F401
    except ImportError as exc:
        raise MeshcatUnavailableError(
            f"the HTML replay needs meshcat ({exc}); install it with "
            "`pip install 'safesync[animate]'` (or use --format gif)"
        ) from exc


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title></head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#safesync-caption {{ position: absolute; left: 8px; bottom: 8px; font: 13px sans-serif;
  background: rgba(255, 255, 255, 0.8); padding: 4px 8px; }}
</style>
<div id="safesync-caption">{caption}</div>
</body>
</html>
"""


class RecordingWindow:
    """Stands in for ``meshcat.visualizer.ViewerWindow``: keeps the scene, serves nothing.

    ``send`` stores each command in a scene tree by path with the rules of meshcat's server
    (``set_object`` replaces the object and clears its properties, ``delete`` removes a
    subtree); :meth:`static_html` writes the page that meshcat's server would answer to
    ``get_scene``.
    """

    def __init__(self) -> None:
        _require_meshcat()
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node, walk
        from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

        self._pack = umsgpack.packb
        self._find_node = find_node
        self._walk = walk
        self._create_command = create_command
        self._viewer_root = Path(VIEWER_ROOT)
        self._new_tree = SceneTree
        self.tree = SceneTree()
        self.web_url = None

    def send(self, command) -> None:
        """Records one meshcat command (anything with ``lower()`` giving type, path, data)."""
        data = command.lower()
        kind = data["type"]
        path = [part for part in data["path"].split("/") if part]
        blob = self._pack(data)
        if kind == "delete":
            if path:
                parent = self._find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
            return
        # meshcat has no annotations: its TreeNode's fields, None at first, take bytes
        node: Any = self._find_node(self.tree, path)
        if kind == "set_object":
            node.object = blob
            node.properties = []
        elif kind == "set_transform":
            node.transform = blob
        elif kind == "set_property":
            node.properties.append(blob)
        elif kind == "set_animation":
            node.animation = blob
        else:  # pragma: no cover - meshcat's commands are the five above
            raise ValueError(f"unknown meshcat command {kind!r}")

    def static_html(self, title: str = "safesync replay", caption: str = "") -> str:
        """The self-contained page of the current scene."""
        commands = []
        for node in self._walk(self.tree):
            if node.object is not None:
                commands.append(self._create_command(node.object))
            commands.extend(self._create_command(p) for p in node.properties)
            if node.transform is not None:
                commands.append(self._create_command(node.transform))
            if node.animation is not None:
                commands.append(self._create_command(node.animation))
        script = (self._viewer_root / "main.min.js").read_text(encoding="utf-8")
        return _PAGE.format(
            title=title, viewer_script=script, commands="".join(commands), caption=caption
        )

    # meshcat.Visualizer and Pinocchio's MeshcatVisualizer may call these on a window:
    def get_image(self):  # pragma: no cover - there is no browser to capture from
        raise MeshcatUnavailableError("a recorded scene has no browser to capture an image from")


def _package_dirs(urdf: Path) -> list[str]:
    """Folders where ``package://NAME/...`` mesh URIs may resolve: every ancestor of the URDF."""
    return [str(p) for p in urdf.resolve().parents]


def visual_geometry(robot: ReplayRobot | RobotModel) -> pin.GeometryModel:
    """The URDF's visual geometry, reduced with the robot's locked joints.

    The kinematic model is rebuilt from the same URDF and reduced with the same joints and
    reference configuration as :func:`safesync.model.pinocchio_loading.load_pinocchio_model`, so
    the geometry's parent joints are those of ``robot.loaded.model``.
    """
    urdf = Path(robot.loaded.urdf_path)
    full = pin.buildModelFromUrdf(str(urdf))
    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        geometry = pin.buildGeomFromUrdf(
            full, str(urdf), pin.GeometryType.VISUAL, package_dirs=_package_dirs(urdf)
        )
    locked = dict(robot.description.locked_joints)
    if not locked:
        return geometry
    ids, reference = locked_joint_reference(full, locked, urdf)
    _, (reduced,) = reduced_model(full, ids, reference, (geometry,))
    return reduced


def stick_geometry(
    robot: ReplayRobot | RobotModel, radius: float | None = None
) -> pin.GeometryModel:
    """A stick model for URDFs without visual geometry: a cylinder from each joint's origin to
    the next joint's (or the task point), and a sphere at every joint.

    Args:
        robot: The robot (its true model gives the link lengths: this is a drawing).
        radius: Cylinder radius [m] (default: 2.5 % of the summed link lengths, at least
            1 cm); spheres are 1.6 x larger.
    """
    import coal

    model = robot.loaded.model
    geometry = pin.GeometryModel()
    task_frame = model.frames[robot.loaded.task_frame_id]
    children: dict[int, list[np.ndarray]] = {j: [] for j in range(1, model.njoints)}
    for j in range(2, model.njoints):
        children[model.parents[j]].append(model.jointPlacements[j].translation)
    children[task_frame.parentJoint].append(task_frame.placement.translation)
    if radius is None:
        total = sum(float(np.linalg.norm(end)) for ends in children.values() for end in ends)
        radius = max(0.01, 0.025 * total)
    for j in range(1, model.njoints):
        sphere = pin.GeometryObject(
            f"joint_{model.names[j]}", j, pin.SE3.Identity(), coal.Sphere(1.6 * radius)
        )
        sphere.meshColor = JOINT_RGBA
        geometry.addGeometryObject(sphere)
        for c, end in enumerate(children[j]):
            length = float(np.linalg.norm(end))
            if length < 1e-9:
                continue
            axis = end / length
            rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).matrix()
            link = pin.GeometryObject(
                f"link_{model.names[j]}_{c}",
                j,
                pin.SE3(rotation, end / 2.0),
                coal.Cylinder(radius, length),
            )
            link.meshColor = STICK_RGBA
            geometry.addGeometryObject(link)
    return geometry


def _camera(viewer, replay: RunReplay, chain: np.ndarray) -> None:
    """Places the camera so that the whole scene is in view.

    meshcat's orbit controls look at the world origin (the robot's base here), so only the
    camera's position is set: facing the task plane (planar tasks) or obliquely (spatial), at a
    distance that fits the farthest point of the arm and the bounds box in the 75 degree view.
    """
    half = np.zeros(3)
    half[list(replay.axis_indices)] = replay.bounds
    delayed = replay.world_points(replay.delayed_reference, chain)
    points = np.concatenate([chain.reshape(-1, 3), delayed + half, delayed - half], axis=0)
    radius = float(np.max(np.linalg.norm(points[np.all(np.isfinite(points), axis=1)], axis=1)))
    distance = 1.5 * max(radius, 0.3)
    if len(replay.task_axes) == 2:
        # Face the task plane, tilted a little along its second axis so that axis points up
        # in the image (the camera's up is world z; straight down it would be undefined).
        normal = np.zeros(3)
        normal[3 - sum(replay.axis_indices)] = 1.0  # the axis that is not a task axis
        second = np.zeros(3)
        second[replay.axis_indices[1]] = 1.0
        direction = normal - 0.12 * second
    else:
        direction = np.array([0.9, -1.2, 0.7])
    offset = distance * direction / np.linalg.norm(direction)
    # the camera object lives in meshcat's y-up frame: (x, y, z)_world -> (x, z, -y)
    viewer["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )


def build_scene(replay: RunReplay) -> tuple[RecordingWindow, dict[str, int]]:
    """Records the whole replay into a meshcat scene.

    Returns:
        The window holding the scene and counts of what it holds (``visuals``: robot geometry
        objects, ``frames``: animation keyframes, ``meshes``: objects loaded from mesh files).
    """
    _require_meshcat()
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg
    import meshcat.transformations as tf
    from pinocchio.visualize import MeshcatVisualizer

    robot = replay.robot
    model = robot.loaded.model
    geometry = visual_geometry(robot)
    meshes = sum(1 for g in geometry.geometryObjects if g.meshPath)
    if geometry.ngeoms == 0:
        geometry = stick_geometry(robot)
    window = RecordingWindow()
    viewer = meshcat.Visualizer(window=window)
    visualizer = MeshcatVisualizer(model, None, geometry)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        visualizer.initViewer(viewer=viewer)
        visualizer.loadViewerModel(rootNodeName=ROBOT_NODE)
    chain = replay.chain_points()
    human = replay.world_points(replay.human_position, chain)
    delayed = replay.world_points(replay.delayed_reference, chain)
    half = np.full(3, 0.004)
    half[list(replay.axis_indices)] = replay.bounds
    scene = viewer[SCENE_NODE]
    scene["human"].set_object(mg.Sphere(0.03), mg.MeshLambertMaterial(color=HUMAN_RGB))
    scene["delayed_human"].set_object(mg.Sphere(0.028), mg.MeshLambertMaterial(color=DELAYED_RGB))
    scene["bounds"].set_object(
        mg.Box(2 * half),
        mg.MeshLambertMaterial(color=BOUND_RGB, transparent=True, opacity=0.15),
    )
    # meshcat has no annotations: its Line's material and the frame rate are typed from their
    # defaults (a MeshPhongMaterial, an int); a line material and a float rate are what it takes
    line: Any = mg.Line
    scene["human_path"].set_object(
        line(mg.PointsGeometry(human.T.astype(np.float32)), mg.LineBasicMaterial(color=HUMAN_RGB))
    )
    scene["robot_path"].set_object(
        line(mg.PointsGeometry(chain[:, -1, :].T.astype(np.float32)),
             mg.LineBasicMaterial(color=0xE07B00))
    )
    frame_rate: Any = replay.frame_rate
    animation = meshcat.animation.Animation(default_framerate=frame_rate)

    for k, q in enumerate(replay.q):
        with animation.at_frame(viewer, k) as frame:
            visualizer.viewer = frame  # the visualizer's own display() writes the keyframe
            visualizer.display(q)
            frame[SCENE_NODE]["human"].set_transform(tf.translation_matrix(human[k]))
            frame[SCENE_NODE]["delayed_human"].set_transform(tf.translation_matrix(delayed[k]))
            frame[SCENE_NODE]["bounds"].set_transform(tf.translation_matrix(delayed[k]))
    visualizer.viewer = viewer
    visualizer.display(replay.q[0])
    scene["human"].set_transform(tf.translation_matrix(human[0]))
    scene["delayed_human"].set_transform(tf.translation_matrix(delayed[0]))
    scene["bounds"].set_transform(tf.translation_matrix(delayed[0]))
    _camera(viewer, replay, chain)
    viewer.set_animation(animation, play=True, repetitions=1)
    return window, {"visuals": geometry.ngeoms, "frames": replay.frames, "meshes": meshes}


def write_html(replay: RunReplay, path: Path | str) -> Path:
    """Writes the offline HTML replay of a run.

    Args:
        replay: The frames.
        path: Output ``.html`` file (written atomically).

    Returns:
        The file written.
    """
    from safesync.results.run_folder import write_text

    window, _ = build_scene(replay)
    fault = ""
    if replay.fault is not None:
        fault = f" &mdash; fault: {replay.fault.get('kind')} at t = {replay.fault.get('time_s')} s"
    caption = (
        f"{replay.name}: T = {replay.delay_s:g} s, t = {replay.time_s[0]:.2f} .. "
        f"{replay.time_s[-1]:.2f} s. Orange/robot: the arm; green: human p<sub>h</sub>(t); blue: "
        f"delayed p<sub>h</sub>(t&minus;T); red box: bounds p<sub>hT</sub> &plusmn; k<sub>m</sub>"
        f"{fault}. Open Controls &rarr; Animations to play or scrub."
    )
    path = Path(path)
    write_text(path, window.static_html(title=f"safesync: {replay.name}", caption=caption))
    return path
