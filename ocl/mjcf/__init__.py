"""Scenes from and to MuJoCo's MJCF worlds.

:mod:`~ocl.mjcf.importer` turns a world into a scene (``ocl scene import-mjcf``): the world
compiled by MuJoCo (:mod:`~ocl.mjcf.world`), its bodies sorted by role
(:mod:`~ocl.mjcf.bodies`), free bodies as objects (:mod:`~ocl.mjcf.objects`), the static
boxes as the shelf and obstacles (:mod:`~ocl.mjcf.static`). :mod:`~ocl.mjcf.export` writes a
scene as the world OCL's MuJoCo backend simulates (``ocl scene export --mjcf``). These
modules need MuJoCo and sit above the scene, robot and task layers they combine; nothing
here is imported by ``import ocl``. See ``docs/design.md``, "Scenes from and to MuJoCo
worlds".
"""
