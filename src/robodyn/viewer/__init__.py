"""Self-contained HTML replays of runs, scenes and calibrations (three.js inlined, no network).

    robodyn.viewer.animate(model, traj, "run.html")        # or traj.animate("run.html", model)
    robodyn.viewer.calibration_view(result, "calibration.html")

The page shows the bodies (URDF visuals, collision primitives, meshes found on disk; capsules
between joint frames where a body has no shape) with play, pause, a time slider and a speed
control, and toggleable overlays: body frames, contact points with force arrows, friction cones
at loaded contacts, the end-effector path against its reference.
"""

from .calibration import calibration_view
from .meshes import TriMesh, read_mesh
from .replay import animate, end_effector, scene_data
from .scene import SceneGeometry, ViewerWarning, scene_geometry

__all__ = ["SceneGeometry", "TriMesh", "ViewerWarning", "animate", "calibration_view", "end_effector", "read_mesh",
           "scene_data", "scene_geometry"]
