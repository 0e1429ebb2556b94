"""The interactive 3-D browser view (``ocl view``), built on viser (the optional ``view``
extra).

- :mod:`ocl.view.scene3d`: what is drawn (bodies with a pose per step, paths, points, the
  panel), as plain numpy, with no viewer library;
- :mod:`ocl.view.server`: the live view with viser (time slider, play/pause, panel);
- :mod:`ocl.view.export`: one self-contained HTML file that plays the episode;
- the ``ocl view`` command and ``ocl --view`` live in :mod:`ocl.cli.view`.
"""
