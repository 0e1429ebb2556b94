"""The live workbench: every setting a control, a plan or an episode at a click, drawn
as ``ocl view`` draws it.

:class:`Workbench` serves a viser page with a panel of

- the run's choices: the scene (a shipped one or a file), the method, the planning and
  execution engines (the engine registry's), the seed and the preset;
- one folder per group of parameters (:mod:`ocl.workbench.settings`), each control
  generated from the parameter's declared rule (:mod:`ocl.workbench.controls`); the task's
  weights and the optimiser's parameters are rebuilt from their own declarations when the
  scene's task type or the optimiser changes; the scene or the preset resets every value
  (the preset under the scene's ``planner:`` section, as the command line does);
- **plan**, **execute**, **stop**, **keep as A**; the check of the settings (the rules'
  one-line error, which keeps the buttons from running), the progress, and the runs'
  numbers side by side;
- what is shown (the latest run, the kept one, the sampled positions), the time slider and
  play button of an executed run (the 3-D scene is :class:`ocl.workbench.stage.Stage`'s),
  and **save config**.

Threads. viser runs the websocket and the controls' callbacks in its own threads; the
callbacks only check settings, rebuild folders and start jobs, under one lock. A plan or
an execution runs in one worker thread at a time (a click on plan or execute while one
runs is ignored, with a note); its progress callback updates the panel and raises
:class:`Cancelled` once stop is pressed or the workbench closes, which unwinds the planner
and the episode through their own cleanup. An executed run's playback has its player
thread. :meth:`Workbench.close` stops and joins them all.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ocl import catalog
from ocl.config import PRESETS, PlannerConfig, resolve_config
from ocl.engines import available_backends, default_exec_backend
from ocl.errors import OCLError
from ocl.execution.progress_events import ActionTaken, Event, PlanIteration, SegmentsPlanned
from ocl.methods import METHODS
from ocl.scene import Scene
from ocl.view.server import make_server, serve_until, server_url, stop_server
from ocl.workbench.panel import ParameterFolder
from ocl.workbench.runs import Job, Run, compare, execute_run, plan_run
from ocl.workbench.settings import build_config, groups, save_config
from ocl.workbench.stage import Stage

Configure = Callable[[Scene, str, int], PlannerConfig]
"""The config a scene starts from, given the preset and the seed."""
PROGRESS_EVERY = 0.1
"""s: the least time between two progress lines of planner iterations."""


class Cancelled(Exception):  # noqa: N818 - what happened, not an error
    """Raised in the worker by its progress callback once stop is pressed or the workbench
    closes."""


def scene_config(scene: Scene, preset: str, seed: int) -> PlannerConfig:
    """The scene's own config: its ``planner:`` section over ``preset``."""
    return resolve_config(scene.planner_overrides(), scene_source=str(scene.source or scene.name),
                          task=scene.task.type, preset=preset, seed=seed)


def shipped_scenes() -> list[str]:
    return sorted(p.stem for p in catalog.shipped_scenes_dir().glob("*.yaml"))


class Workbench:
    """The workbench of scene ``scene`` (named ``source``: a shipped name or a file), served
    on ``host``:``port`` (the next free port if taken); see the module docstring.
    ``configure`` gives a scene's starting config (default: :func:`scene_config`; the CLI
    adds its ``--config`` and ``--set``); ``yes`` lets runaway runs start."""

    def __init__(self, scene: Scene, source: str, *, method: str = "ocl",
                 plan_backend: str = "mujoco", exec_backend: str | None = None,
                 preset: str = "default", seed: int = 0, configure: Configure = scene_config,
                 host: str = "127.0.0.1", port: int = 8080,
                 save_path: str | Path = "workbench.yaml", yes: bool = False) -> None:
        self.scene, self.source, self.host, self.yes = scene, source, host, yes
        self._configure = configure
        self._lock = threading.RLock()
        self._cancel = threading.Event()
        self._closed = threading.Event()
        self._job: threading.Thread | None = None
        self.latest: Run | None = None
        self.kept: Run | None = None
        self.message = ""
        self._shown = 0.0
        self._iterations = self._actions = 0
        self.folders: dict[str, ParameterFolder] = {}
        self.server = make_server(host, port)
        self.stage = Stage(self.server)
        config = self._starting_config(scene, preset, seed)
        self._build_panel(config, method, plan_backend,
                          exec_backend or default_exec_backend(plan_backend), save_path)
        self._set_parameters(config)
        self._draw_scene()

    # ------------------------------------------------------------------------------ panel

    def _build_panel(self, config: PlannerConfig, method: str, plan_backend: str,
                     exec_backend: str, save_path: str | Path) -> None:
        gui = self.server.gui
        gui.add_markdown("**OCL workbench**: set, plan, execute, compare", order=0)
        scenes = shipped_scenes()
        with gui.add_folder("run", order=1):
            self.scene_choice = gui.add_dropdown(
                "scene", scenes if self.source in scenes else [*scenes, self.source],
                initial_value=self.source, hint="a shipped scene, or a file opened below")
            self.scene_file = gui.add_text("scene file", "", hint="a scene file (YAML or "
                                           "JSON) to open")
            self.open_button = gui.add_button("open scene file")
            self.method = gui.add_dropdown("method", METHODS, initial_value=method)
            engines = available_backends()
            self.plan_engine = gui.add_dropdown("plan engine", engines,
                                                initial_value=plan_backend)
            self.exec_engine = gui.add_dropdown("execute engine", engines,
                                                initial_value=exec_backend)
            self.seed = gui.add_number("seed", config.seed, min=0, step=1)
            self.preset = gui.add_dropdown("preset", tuple(PRESETS), initial_value=config.preset,
                                           hint="the base of every parameter; choosing one "
                                                "resets them, the scene's planner: section "
                                                "on top")
        self.plan_button = gui.add_button("plan", icon="route", order=2)
        self.execute_button = gui.add_button("execute", icon="player-play", order=3)
        self.stop_button = gui.add_button("stop", icon="player-stop", disabled=True, order=4)
        self.keep_button = gui.add_button("keep as A", icon="pin", disabled=True, order=5)
        self.check = gui.add_markdown("", order=6)
        self.status = gui.add_markdown("no run yet: press plan or execute", order=7)
        self.results = gui.add_markdown("", order=8)
        with gui.add_folder("show", order=9):
            self.show_latest = gui.add_checkbox("latest run (B)", True)
            self.show_kept = gui.add_checkbox("kept run (A)", True)
            self.show_samples = gui.add_checkbox("sampled positions", True)
        with gui.add_folder("save", order=11, expand_by_default=False):
            self.save_path = gui.add_text("config file", str(save_path))
            self.save_button = gui.add_button("save config")
        self.scene_choice.on_update(lambda _: self._change_scene(self.scene_choice.value))
        self.open_button.on_click(lambda _: self.open_scene(self.scene_file.value))
        self.plan_engine.on_update(lambda _: self._plan_engine_changed())
        self.preset.on_update(lambda _: self.reset_parameters())
        for h in (self.method, self.exec_engine, self.seed):
            h.on_update(lambda _: self.validate())
        self.plan_button.on_click(lambda _: self.start("plan"))
        self.execute_button.on_click(lambda _: self.start("execute"))
        self.stop_button.on_click(lambda _: self._cancel.set())
        self.keep_button.on_click(lambda _: self.keep())
        self.save_button.on_click(lambda _: self.save())
        for h in (self.show_latest, self.show_kept, self.show_samples):
            h.on_update(lambda _: self.stage.show(latest=self.show_latest.value,
                                                  kept=self.show_kept.value,
                                                  samples=self.show_samples.value))

    def _starting_config(self, scene: Scene, preset: str, seed: int) -> PlannerConfig:
        try:
            return self._configure(scene, preset, seed)
        except OCLError as e:  # e.g. --set weights of another task type than this scene's
            self.message = f"the command line's settings do not apply here ({e}); the scene's own"
            return scene_config(scene, preset, seed)

    def _set_parameters(self, config: PlannerConfig) -> None:
        """One folder per group in force, showing ``config``'s values."""
        values = config.to_dict()
        with self._lock:
            for folder in self.folders.values():
                folder.remove()
            self.folders = {}
            for i, group in enumerate(groups(config.task_type, config.search.optimizer)):
                self._add_folder(group, values, i)
        self.validate()

    def _add_folder(self, group: Any, values: dict[str, Any], index: int) -> None:
        self.folders[group.key] = ParameterFolder(
            self.server.gui, group, values, order=20 + index, on_change=self._changed)

    def _values(self, *, optimizer: bool = True) -> dict[str, Any]:
        values: dict[str, Any] = {"preset": self.preset.value, "seed": self.seed.value}
        for key, folder in self.folders.items():
            if optimizer or key != "optimizer":
                values.update(folder.raw())
        return values

    def config(self) -> PlannerConfig:
        """The config of the controls now; the optimiser's folder follows the optimiser
        chosen (rebuilt with its parameters' defaults). A value a rule refuses raises the
        rule's one-line :class:`~ocl.errors.ConfigError`."""
        with self._lock:
            task = self.scene.task.type
            probe = build_config(task, self._values(optimizer=False))
            folder = self.folders["optimizer"]
            if type(probe.optimizer_params) is not folder.group.params:
                folder.remove()
                index = list(self.folders).index("optimizer")
                group = {g.key: g for g in groups(task, probe.search.optimizer)}["optimizer"]
                self._add_folder(group, probe.to_dict(), index)
            return build_config(task, self._values())

    def _changed(self, name: str) -> None:
        self.validate()

    def validate(self) -> PlannerConfig | None:
        """Check the settings: the config, or ``None`` with the error in the panel."""
        try:
            config = self.config()
        except OCLError as e:
            self.check.content = f"**refused:** {_line(e)}"
            return None
        note = f" ({self.message})" if self.message else ""
        self.check.content = f"settings valid{note}"
        return config

    def reset_parameters(self) -> None:
        """Every parameter to the scene's config under the preset chosen."""
        seed = self.seed.value if isinstance(self.seed.value, int) and self.seed.value >= 0 \
            else 0
        self.message = ""
        self._set_parameters(self._starting_config(self.scene, self.preset.value, seed))

    def _plan_engine_changed(self) -> None:
        self.exec_engine.value = default_exec_backend(self.plan_engine.value)
        self.validate()

    # ------------------------------------------------------------------------------ scene

    def open_scene(self, path: str) -> bool:
        """Open a scene file and choose it."""
        path = path.strip()
        try:
            catalog.load(path)
        except OCLError as e:
            self.status.content = f"**not opened:** {_line(e)}"
            return False
        if path not in self.scene_choice.options:
            self.scene_choice.options = (*self.scene_choice.options, path)
        self.scene_choice.value = path
        return True

    def _change_scene(self, source: str) -> None:
        with self._lock:
            if source == self.source:
                return
            if self.busy:
                self.status.content = "finish or stop the run before changing the scene"
                self.scene_choice.value = self.source
                return
            try:
                scene = catalog.load(source)
            except OCLError as e:
                self.status.content = f"**not opened:** {_line(e)}"
                self.scene_choice.value = self.source
                return
            self.scene, self.source = scene, source
            self.latest = self.kept = None
            self.status.content = f"scene {scene.name!r}: press plan or execute"
        self.reset_parameters()
        self._draw_scene()

    def _draw_scene(self) -> None:
        with self._lock:
            self.stage.set_scene(self.scene)
            self._draw()

    def _draw(self) -> None:
        """Draw the runs (:class:`~ocl.workbench.stage.Stage`) and their numbers."""
        self.stage.draw(self.latest, self.kept)
        self.results.content = compare(self.kept, self.latest)
        self.keep_button.disabled = self.latest is None or self.busy

    # ------------------------------------------------------------------------------- runs

    @property
    def busy(self) -> bool:
        return self._job is not None and self._job.is_alive()

    def start(self, kind: str) -> bool:
        """Start a plan (``kind="plan"``) or an execution in the worker thread; False when
        one is running (the click is ignored) or the settings are refused."""
        with self._lock:
            if self.busy:
                self.status.content = "busy: a run is going on (the click was ignored; " \
                                      "press stop to cancel it)"
                return False
            config = self.validate()
            if config is None:
                self.status.content = "not started: a setting is refused (above)"
                return False
            job = Job(self.scene, self.method.value, self.plan_engine.value,
                      self.exec_engine.value, config)
            self._cancel.clear()
            self._set_busy(True)
            self._job = threading.Thread(target=self._work, args=(kind, job),
                                         name=f"ocl-workbench-{kind}")
            self._job.start()
            return True

    def _set_busy(self, busy: bool) -> None:
        for b in (self.plan_button, self.execute_button):
            b.disabled = busy
        self.stop_button.disabled = not busy
        self.keep_button.disabled = busy or self.latest is None

    def _work(self, kind: str, job: Job) -> None:
        self._iterations = self._actions = 0
        verb = "planning" if kind == "plan" else "executing"
        self.status.content = f"{verb} {job.method.upper()}: starting the engines"
        try:
            run = (plan_run if kind == "plan" else execute_run)(
                job, lambda e: self._progress(e, verb, job), yes=self.yes)
        except Cancelled:
            self.status.content = f"stopped: {verb} was cancelled"
        except OCLError as e:
            self.status.content = f"**failed:** {_line(e)}"
        else:
            with self._lock:
                if job.scene is self.scene:
                    self.latest = run
                    self._draw()
            self.status.content = (f"planned {job.method.upper()} in "
                                   f"{run.plan.planning_time:.2f} s" if run.report is None else
                                   f"executed {job.method.upper()}: "
                                   f"{'SUCCESS' if run.report.success else 'FAILURE'}, "
                                   f"{run.report.actions} actions")
        finally:
            with self._lock:
                self._set_busy(False)

    def _progress(self, event: Event, verb: str, job: Job) -> None:
        if self._cancel.is_set() or self._closed.is_set():
            raise Cancelled
        now = time.monotonic()
        if isinstance(event, SegmentsPlanned) and event.plan is not None:
            with self._lock:  # the first plan, drawn while the episode runs
                if job.scene is self.scene:
                    self.latest = Run(job, event.plan, tuple(event.segments))
                    self._draw()
            text = f"{verb}: first plan made, executing its segments"
        elif isinstance(event, PlanIteration):
            self._iterations += 1
            s = event.stats
            what = "MPC re-plan" if event.stage == "mpc" else f"{s.stage} stage"
            text = (f"{verb}: {what}, iteration {s.iteration} ({self._iterations} in all), "
                    f"best cost {s.cost:.4g}, feasible so far: {'yes' if s.feasible else 'no'}")
            if now - self._shown < PROGRESS_EVERY:
                return
        elif isinstance(event, ActionTaken):
            self._actions += 1
            text = (f"{verb}: action {self._actions} "
                    f"({'open-loop' if event.open_loop else 'MPC'})")
        else:
            return
        self._shown = now
        self.status.content = text

    def keep(self) -> None:
        """Keep the latest run as A (drawn faded beside the next one)."""
        with self._lock:
            if self.latest is None or self.busy:
                return
            self.kept, self.latest = self.latest, None
            self.status.content = "kept as A: change a setting, then plan or execute run B"
            self._draw()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the running job (if any) to end; whether none runs now."""
        job = self._job
        if job is not None:
            job.join(timeout)
        return not self.busy

    def save(self, path: str | None = None) -> Path | None:
        """Save the settings to ``path`` (default: the panel's) as a config file."""
        config = self.validate()
        if config is None:
            self.status.content = "not saved: a setting is refused (above)"
            return None
        target = Path(path or self.save_path.value.strip() or "workbench.yaml")
        command = (f"ocl --scene {self.source} --method {self.method.value} --plan-backend "
                   f"{self.plan_engine.value} --exec-backend {self.exec_engine.value} "
                   f"--config {target}")
        try:
            save_config(config, target, f"OCL planner settings, saved by ocl workbench; the "
                                        f"same episode:\n  {command}")
        except OSError as e:
            self.status.content = f"**not saved:** {target}: {e.strerror or e}"
            return None
        self.status.content = f"wrote {target}; the same episode: `{command}`"
        return target

    # --------------------------------------------------------------------------- serving

    @property
    def url(self) -> str:
        return server_url(self.server, self.host)

    def serve_forever(self) -> None:
        """Block until Ctrl-C (KeyboardInterrupt, re-raised) or :meth:`close`."""
        serve_until(self._closed, self.close)

    def close(self) -> None:
        """Cancel a running job, stop every thread and the server."""
        if self._closed.is_set():
            return
        self._closed.set()
        self._cancel.set()
        self.wait()
        self.stage.close()
        stop_server(self.server)


def _line(e: Exception) -> str:
    return " ".join(str(e).splitlines())
