"""OCL's physics engine adapters, installed as ``ocl.backends``.

Each module implements :class:`ocl.backend.PhysicsBackend` for one engine and is registered
through the ``ocl.backends`` entry-point group in ``pyproject.toml``.
"""
