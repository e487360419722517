"""The robot model: Model and Geometry (model.py), ModelBuilder (builder.py), inertial parameters
(inertia.py), joint types (joints.py), the packed buffers the kernels read (layout.py) and the
numpy spatial algebra used to build models (spatial.py)."""
