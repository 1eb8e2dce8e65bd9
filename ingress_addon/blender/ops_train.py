"""Train the motion map: INGRESS_OT_train_map (background thread, progress, Esc cancels).

Interactive: ``invoke`` gathers the library's features into numpy on the main thread, a worker
thread runs ``core.map.motion_map.train_map`` on those arrays only (it never touches bpy) and reports
``(iteration, -log posterior)`` through a ``queue.Queue``; the modal handler (``TrainSession``),
woken by an event timer, shows the progress in the status bar of the workspace that started it
and in the Train panel.  The panel's Cancel button, or Esc with the mouse over a 3D View's sidebar
(where that button is; Esc anywhere else is left to playback, modal tools, ...), sets a
``threading.Event`` that the training callback checks after every optimiser iteration: the fit
raises ``Cancelled`` and the stored map is left as it was.  A failure is reported and also leaves
the stored map untouched.  Only a finished fit is written into the scene, on the main thread, as
one undo step (pushed by the job: the operator has no REGISTER / UNDO, so the Adjust Last Operation
panel and Repeat Last cannot re-run a fit on the main thread and freeze the window).  No progress
cursor: Blender sets it on the active window only, so it stuck when the focus moved.

Every way out (finished, cancelled, file load or window close: ``cancel()``, an exception in
``modal()``, disabling the add-on) goes through ``TrainSession.end``: timer removed, status text
cleared where it was set, the worker stopped, the BLAS thread limit released.

Background mode (``blender -b``) has no event loop: the same operator trains synchronously in
``execute`` (and ``invoke`` falls back to it).  Scripts and tests call ``train_scene(scene)``.

The job (``TrainJob``) is the same object either way: ``run()`` is the worker body, ``poll()``
drains the queue, ``finish()`` applies the outcome; the tests drive it without a thread.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import bpy
from bpy.props import IntProperty

from ..core.map.blas import limit_blas_threads
from ..core.map.motion_map import (
    Cancelled,
    MapInputError,
    MotionMap,
    TrainingSet,
    build_training_set,
    train_map,
)
from . import map_model

_state: dict[str, Any] = {"job": None, "session": None}
TIMER_STEP = 0.1
JOIN_WAIT = 2.0
"""Seconds to wait for a cancelled worker (it stops after the optimiser iteration it is in)."""


class TrainJob:
    """One training run of a scene's library (see the module docstring)."""

    def __init__(self, scene: Any, seed: int | None = None, max_iters: int | None = None,
                 restarts: int | None = None) -> None:
        group = map_model.props.settings(scene).map
        self.scene_name = scene.name
        self.seed = int(group.seed if seed is None else seed)
        self.max_iters = int(group.max_iters if max_iters is None else max_iters)
        self.restarts = int(group.restarts if restarts is None else restarts)
        self.training_set: TrainingSet = build_training_set(map_model.gather_entries(scene))
        self.queue: queue.Queue = queue.Queue()
        self.cancel_event = threading.Event()
        self.thread: threading.Thread | None = None
        self.iteration = 0
        self.nll: float | None = None
        self.started = time.perf_counter()
        self.seconds = 0.0
        self.outcome: str | None = None  # "done", "cancelled", "error"
        self.result: MotionMap | None = None
        self.error: str = ""
        self.exception: BaseException | None = None
        self._restore_blas = None
        self._lock = threading.Lock()
        self._worker_done = False
        self._abandoned = False

    # worker side: numpy only ---------------------------------------------------------------
    def callback(self, iteration: int, nll: float) -> bool:
        self.queue.put(("progress", iteration, nll))
        return not self.cancel_event.is_set()

    def run(self) -> None:
        """The worker body: fit, then put ("done", map) / ("cancelled",) / ("error", text)."""
        # start() limits the BLAS threads on the main thread before the worker runs; a
        # synchronous run() limits them itself (see core/map/blas.py)
        threads = None if self._restore_blas is not None else 1
        try:
            mmap = train_map(self.training_set, seed=self.seed, max_iters=self.max_iters,
                             callback=self.callback, blas_threads=threads, restarts=self.restarts)
        except Cancelled:
            self.queue.put(("cancelled",))
        except Exception as exc:  # reported on the main thread
            self.exception = exc
            self.queue.put(("error", str(exc) or type(exc).__name__))
        else:
            self.queue.put(("done", mmap))
        finally:
            with self._lock:
                self._worker_done = True
                if self._abandoned:  # stop() gave up waiting: the limit is released here
                    self._take_restore()

    def start(self) -> None:
        """Run in a worker thread (call on the main thread; poll() until it is done)."""
        self._restore_blas = limit_blas_threads(1)
        self.thread = threading.Thread(target=self.run, name="ingress-train-map", daemon=True)
        self.thread.start()

    def _take_restore(self) -> None:
        restore, self._restore_blas = self._restore_blas, None
        if restore is not None:
            restore()

    def _release_blas(self) -> None:
        with self._lock:
            if self.thread is None or self._worker_done or not self.thread.is_alive():
                self._take_restore()

    @property
    def blas_limited(self) -> bool:
        """True while this job holds the one-thread BLAS limit."""
        return self._restore_blas is not None

    def cancel(self) -> None:
        self.cancel_event.set()

    def stop(self, wait: float = JOIN_WAIT) -> None:
        """Cancel, wait a little for the worker, release the BLAS limit (now, or by the worker as it
        ends if it is still inside an iteration): what every early end of the operator calls."""
        self.cancel()
        if self.thread is not None and self.thread.is_alive():
            self.thread.join(wait)
        with self._lock:
            self._abandoned = True
        self._release_blas()

    # main-thread side ------------------------------------------------------------------------
    def poll(self) -> bool:
        """Drain the queue; True once the worker has finished."""
        while True:
            try:
                item = self.queue.get_nowait()
            except queue.Empty:
                break
            if item[0] == "progress":
                self.iteration, self.nll = int(item[1]), float(item[2])
            else:
                self.outcome = item[0]
                self.seconds = time.perf_counter() - self.started
                if item[0] == "done":
                    self.result = item[1]
                elif item[0] == "error":
                    self.error = item[1]
        if self.outcome is not None:
            if self.thread is not None:
                self.thread.join(5.0)  # it has put its last item: ends at once
            self._release_blas()
        return self.outcome is not None

    @property
    def iteration_cap(self) -> int:
        """Iterations over all restarts at most (the progress bar's end)."""
        return max(self.max_iters, 1) * max(self.restarts, 1)

    @property
    def fraction(self) -> float:
        return min(self.iteration / self.iteration_cap, 1.0)

    def status_text(self) -> str:
        nll = f", -log p {self.nll:.1f}" if self.nll is not None else ""
        what = "Cancelling" if self.cancel_event.is_set() else "Training map"
        return (f"{what}: {self.training_set.n} motions, iteration {self.iteration}/{self.iteration_cap}"
                f"{nll} (Cancel in the Train panel, or Esc over the sidebar)")

    def finish(self) -> tuple[str, str]:
        """Apply the outcome to the scene: (report level, message).  The map is stored only when
        the fit finished; otherwise the scene's previous map stays."""
        scene = bpy.data.scenes.get(self.scene_name)
        if self.outcome == "done" and self.result is not None:
            if scene is None:
                return "ERROR", f"scene '{self.scene_name}' is gone: the trained map was dropped"
            map_model.store_map(scene, self.result)
            mmap = self.result
            acc = mmap.loo_strategy_accuracy()
            acc_text = f", leave-one-out strategy accuracy {acc * 100:.0f}%" if acc is not None else ""
            left = f", {len(mmap.excluded)} left out" if mmap.excluded else ""
            starts = mmap.info.get("restarts", 1)
            best = f", best of {starts} starts" if starts > 1 else ""
            msg = (f"Map trained on {mmap.n} motions in {self.seconds:.2f} s "
                   f"({mmap.info.get('iterations')} iterations{best}{left}{acc_text})")
            fit = list(mmap.info.get("warnings", ()))
            if fit:
                msg += ". Warning: " + "; ".join(fit)
            _set_message(scene, msg)
            _undo_push("Train Map")
            return ("WARNING" if mmap.warnings else "INFO"), msg
        if self.outcome == "cancelled":
            msg = "Training cancelled: the previous map is unchanged"
            _set_message(scene, msg)
            return "WARNING", msg
        msg = f"Training failed: {self.error or 'unknown error'} (the previous map is unchanged)"
        _set_message(scene, msg)
        return "ERROR", msg


def _set_message(scene: Any, text: str) -> None:
    if scene is not None:
        map_model.props.settings(scene).map.last_message = text


def _undo_push(message: str) -> None:
    """One undo step for the stored map (the operator has no UNDO flag: see the module docstring)."""
    if bpy.ops.ed.undo_push.poll():
        bpy.ops.ed.undo_push(message=message)


def current_job() -> TrainJob | None:
    """The running interactive training, if any (the panel shows its progress)."""
    job = _state["job"]
    return job if job is not None and job.outcome is None else None


def train_scene(scene: Any, seed: int | None = None, max_iters: int | None = None,
                restarts: int | None = None) -> MotionMap:
    """Train synchronously and store the map in the scene; MapInputError / Cancelled / other errors
    propagate and leave the stored map untouched.  Returns the new map."""
    job = TrainJob(scene, seed, max_iters, restarts)
    job.run()
    job.poll()
    if job.outcome == "cancelled":
        raise Cancelled("training cancelled")
    if job.outcome != "done":
        raise job.exception or RuntimeError(job.error)
    job.finish()
    return job.result


class TrainSession:
    """The interactive training's modal state (the operator forwards to it; the tests drive it with a
    recording window manager and stand-in events)."""

    def __init__(self, context: Any, job: TrainJob,
                 workspaces: Callable[[], Any] = lambda: bpy.data.workspaces) -> None:
        self.job = job
        self.wm = context.window_manager
        self.workspace_ptr = context.workspace.as_pointer() if context.workspace is not None else 0
        self.workspaces = workspaces
        self.timer = None
        self.ended = False

    def begin(self, context: Any) -> None:
        self.timer = self.wm.event_timer_add(TIMER_STEP, window=context.window)
        _state["job"], _state["session"] = self.job, self
        self.job.start()
        self.status(self.job.status_text())

    def status(self, text: str | None) -> None:
        """Status text on the workspace that started the training (not whichever is current)."""
        workspace = next((w for w in self.workspaces() if w.as_pointer() == self.workspace_ptr), None)
        if workspace is not None:
            workspace.status_text_set(text)

    def modal(self, context: Any, event: Any) -> tuple[set, tuple[str, str] | None]:
        """(operator result, (report level, message) once finished)."""
        try:
            return self._modal(context, event)
        except Exception as exc:  # Blender frees the operator without cancel(): end it here
            self.end(context)
            return {"CANCELLED"}, ("ERROR", f"Training stopped: {exc} (the previous map is unchanged)")

    def _modal(self, context: Any, event: Any) -> tuple[set, tuple[str, str] | None]:
        job = self.job
        if event.type == "ESC" and event.value == "PRESS" and esc_cancels(context, event):
            job.cancel()
            self.status(job.status_text())
            return {"RUNNING_MODAL"}, None
        if event.type != "TIMER":
            return {"PASS_THROUGH"}, None
        done = job.poll()
        self.status(job.status_text())
        _redraw_panels(context)
        if not done:
            return {"PASS_THROUGH"}, None
        self.end(context)
        report = job.finish()
        return ({"FINISHED"} if job.outcome == "done" else {"CANCELLED"}), report

    def end(self, context: Any = None) -> None:
        """Timer, status text, worker, BLAS limit, the panel's job: all released (idempotent)."""
        if self.ended:
            return
        self.ended = True
        if self.timer is not None:
            self.wm.event_timer_remove(self.timer)
            self.timer = None
        self.status(None)
        if self.job.outcome is None:
            self.job.stop()
        else:
            self.job._release_blas()
        if _state["job"] is self.job:
            _state["job"] = None
        if _state["session"] is self:
            _state["session"] = None
        if context is not None:
            _redraw_panels(context)


def esc_cancels(context: Any, event: Any) -> bool:
    """Esc cancels the training only over a 3D View's sidebar (where the Train panel and its Cancel
    button are) and not during playback; elsewhere it belongs to whatever else uses Esc."""
    screen = getattr(context, "screen", None)
    if screen is None or getattr(screen, "is_animation_playing", False):
        return False
    x, y = event.mouse_x, event.mouse_y
    for area in screen.areas:
        if area.type != "VIEW_3D":
            continue
        for r in area.regions:
            if r.type == "UI" and r.width > 1 and r.x <= x < r.x + r.width and r.y <= y < r.y + r.height:
                return True
    return False


class INGRESS_OT_train_map(bpy.types.Operator):
    """Train the motion map on the library's motions, in the background (Cancel in the Train panel, or
    Esc over the sidebar, keeps the old map)"""

    bl_idname = "ingress.train_map"
    bl_label = "Train Map"
    bl_options: set = set()  # no REGISTER/UNDO: redo or Repeat Last would fit on the main thread

    seed: IntProperty(name="Seed", description="Seed of the perturbed restarts (-1: the scene's setting)",
                      default=-1, min=-1)
    max_iters: IntProperty(name="Max Iterations", description="Optimiser iteration cap (0: the scene's "
                           "setting)", default=0, min=0)
    restarts: IntProperty(name="Restarts", description="Starts to fit from, the best is kept (0: the "
                          "scene's setting)", default=0, min=0)

    _session: TrainSession | None = None

    @classmethod
    def poll(cls, context: Any) -> bool:
        return (context.scene is not None and hasattr(context.scene, "ingress")
                and current_job() is None)

    def _args(self) -> tuple[int | None, int | None, int | None]:
        return (None if self.seed < 0 else self.seed, None if self.max_iters <= 0 else self.max_iters,
                None if self.restarts <= 0 else self.restarts)

    def _report_warnings(self, job: TrainJob) -> None:
        for w in job.training_set.warnings:
            self.report({"WARNING"}, w)

    def _prepare(self, context: Any) -> TrainJob | None:
        try:
            return TrainJob(context.scene, *self._args())
        except MapInputError as exc:
            msg = f"Cannot train the map: {exc} (the previous map is unchanged)"
            _set_message(context.scene, msg)
            self.report({"ERROR"}, msg)
            return None

    def execute(self, context: Any) -> set:
        job = self._prepare(context)
        if job is None:
            return {"CANCELLED"}
        self._report_warnings(job)
        job.run()
        job.poll()
        level, msg = job.finish()
        self.report({level}, msg)
        return {"FINISHED"} if job.outcome == "done" else {"CANCELLED"}

    def invoke(self, context: Any, event: Any) -> set:
        if bpy.app.background or context.window is None:
            return self.execute(context)
        job = self._prepare(context)
        if job is None:
            return {"CANCELLED"}
        self._report_warnings(job)
        self._session = TrainSession(context, job)
        context.window_manager.modal_handler_add(self)
        self._session.begin(context)
        return {"RUNNING_MODAL"}

    def modal(self, context: Any, event: Any) -> set:
        result, report = self._session.modal(context, event)
        if report is not None:
            self.report({report[0]}, report[1])
        return result

    def cancel(self, context: Any) -> None:
        """Blender ended the operator (file load, window closed): stop the worker, keep the old map."""
        if self._session is not None:
            self._session.end(context)


class INGRESS_OT_cancel_training(bpy.types.Operator):
    """Stop the running map training; the previous map stays"""

    bl_idname = "ingress.cancel_training"
    bl_label = "Cancel Training"
    bl_options = {"INTERNAL"}

    @classmethod
    def poll(cls, context: Any) -> bool:
        return current_job() is not None

    def execute(self, context: Any) -> set:
        job = current_job()
        if job is not None:
            job.cancel()
        return {"FINISHED"}


def _redraw_panels(context: Any) -> None:
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type == "VIEW_3D":
            area.tag_redraw()


CLASSES = (INGRESS_OT_train_map, INGRESS_OT_cancel_training)


def unregister_extra() -> None:
    """Disabling the add-on while training: the timer, status text, worker and BLAS limit go too."""
    session = _state["session"]
    if session is not None:
        session.end(None)
    job = _state["job"]
    if job is not None:
        job.stop()
    _state.update(job=None, session=None)
