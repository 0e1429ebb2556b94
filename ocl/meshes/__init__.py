"""Mesh objects: import (repair, decomposition, mass properties), the decomposition cache,
mesh geometry and resting poses. Needs the ``meshes`` extra; simulating an imported scene
does not."""
