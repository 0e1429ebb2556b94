"""The live planning workbench (``ocl workbench``), built on viser like the 3-D view (the
optional ``view`` extra).

- :mod:`ocl.workbench.controls`: a control per declared parameter, from its rule alone, and
  the widget's value back as the command line reads it (no viewer library);
- :mod:`ocl.workbench.settings`: the groups of parameters in force, the config the values
  make, the config file they are saved to;
- :mod:`ocl.workbench.runs`: a plan or an executed episode (the executor's own), its
  numbers and its lines and points;
- :mod:`ocl.workbench.panel`: the parameter folders as viser widgets;
- :mod:`ocl.workbench.stage`: the 3-D scene: the world, the runs' lines and points, the
  executed run's time slider;
- :mod:`ocl.workbench.server`: the page, the worker thread, plan / execute / stop / compare
  / save;
- the ``ocl workbench`` command lives in :mod:`ocl.cli.workbench`.
"""
