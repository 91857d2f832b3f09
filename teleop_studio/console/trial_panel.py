"""The console's "Trial" folder and the trial's marks in the 3-D scene.

The folder starts a live pick-and-place trial (countdown, then the clock runs), gives up, starts watch mode
(a simulated operator does the trial) and shows the timer, the outcome with its reason and the session's
scoreboard. In the scene, box A's start and zone B are outlined while a trial runs; B turns solid green on
a success and red on any other outcome.

Threading: button callbacks (viser's thread pool) only call :class:`~teleop_studio.live_trials.LiveTrials`'
thread-safe requests; :meth:`TrialPanel.redraw` runs on the console's redraw thread and only reads
snapshots. Starting, giving up and watching move the robot or end someone's trial, so they need the token.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import get_args

import viser

from teleop_studio.console.panels import guarded, set_value
from teleop_studio.live_trials import LiveTrialError, LiveTrials, LiveTrialStatus, ScoreRow
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.sim.scenes import SceneSpec
from teleop_studio.trials.trial import TrialOutcome

TARGET_RGB = (255, 190, 0)  # amber: where to go
SUCCESS_RGB = (40, 230, 70)
FAILURE_RGB = (230, 40, 40)
_TIME_LIMITS_S = (10.0, 300.0)


@dataclass
class TrialPanelHandles:
    arm: viser.GuiDropdownHandle
    time_limit: viser.GuiNumberHandle
    start: viser.GuiButtonHandle
    give_up: viser.GuiButtonHandle
    watch_operator: viser.GuiDropdownHandle
    watch: viser.GuiButtonHandle
    clock: viser.GuiMarkdownHandle
    note: viser.GuiMarkdownHandle
    scoreboard: viser.GuiMarkdownHandle


def build_trial_panel(server: viser.ViserServer, operators: Sequence[str], order: float) -> TrialPanelHandles:
    gui = server.gui
    with gui.add_folder("Trial", order=order):
        arm = gui.add_dropdown("Trial arm", options=ARM_SIDES, initial_value="right")
        limit = gui.add_number("Time limit (s)", 60.0, min=_TIME_LIMITS_S[0], max=_TIME_LIMITS_S[1], step=5.0)
        start = gui.add_button("Start trial", hint="resets the scene, counts down 3 s, then the clock runs")
        give_up = gui.add_button("Give up", disabled=True)
        operator = gui.add_dropdown("Simulated operator", options=tuple(operators), initial_value=operators[0])
        watch = gui.add_button("Watch a simulated operator", hint="it does one trial through the gate and retargeter")
        clock = gui.add_markdown("no trial yet")
        note = gui.add_markdown("")
        scoreboard = gui.add_markdown(scoreboard_markdown(()))
    return TrialPanelHandles(arm, limit, start, give_up, operator, watch, clock, note, scoreboard)


class TrialMarks:
    """Box A's start and zone B, outlined in the scene while a trial runs; B's colour shows the outcome."""

    def __init__(self, server: viser.ViserServer, scene: SceneSpec, root: str = "/world/trial"):
        assert scene.target_object is not None and scene.target_zone is not None and scene.table_top_z_m is not None
        box = scene.object(scene.target_object)
        zone, self.table_z = scene.target_zone, scene.table_top_z_m
        self.box_half_z = box.size_m[2]
        box_dims = (2 * box.size_m[0] + 0.03, 2 * box.size_m[1] + 0.03, 2 * box.size_m[2] + 0.02)
        zone_dims = (2 * zone.half_size_xy_m[0], 2 * zone.half_size_xy_m[1], 0.03)
        zone_center = (*zone.center_xy_m, self.table_z + zone_dims[2] / 2)
        self.box_a = server.scene.add_box(
            f"{root}/box_a", color=TARGET_RGB, dimensions=box_dims, wireframe=True, visible=False
        )
        self.label_a = server.scene.add_label(f"{root}/box_a/label", "A", position=(0, 0, 0.05), visible=False)
        self.zone_b = server.scene.add_box(
            f"{root}/zone_b",
            color=TARGET_RGB,
            dimensions=zone_dims,
            wireframe=True,
            position=zone_center,
            visible=False,
        )
        self.label_b = server.scene.add_label(f"{root}/zone_b/label", "B", position=(0, 0, 0.05), visible=False)

    def update(self, status: LiveTrialStatus) -> None:
        """viser sends only the properties that changed, so this may run at every redraw."""
        outcome = status.result.outcome if status.result is not None else None
        under_way = status.phase in ("countdown", "running")
        if status.box_start_xy_m is not None:
            self.box_a.position = (*status.box_start_xy_m, self.table_z + self.box_half_z)
        self.box_a.visible = self.label_a.visible = under_way
        self.zone_b.visible = self.label_b.visible = under_way or outcome is not None
        self.zone_b.color = _outcome_rgb(outcome)
        self.zone_b.wireframe = outcome is None  # solid green (or red) once the trial is decided


def _outcome_rgb(outcome: TrialOutcome | None) -> tuple[int, int, int]:
    if outcome is None:
        return TARGET_RGB
    return SUCCESS_RGB if outcome == "success" else FAILURE_RGB


def clock_markdown(status: LiveTrialStatus) -> str:
    """The timer and the outcome, in a line or two."""
    trial, cfg = status.trial, status.config
    who = f" · watching **{status.watching}**" if status.watching else ""
    if status.phase == "idle" or cfg is None:
        return "no trial running" if status.number else "no trial yet"
    if status.phase == "starting" or trial is None:
        return f"trial {status.number}: resetting the scene...{who}"
    if status.phase == "countdown":
        return f"trial {status.number}: **get ready... {trial.countdown_left_s:.0f}**{who}"
    if status.phase == "running":
        held = " · box held" if trial.box_held else ""
        return (
            f"trial {status.number}: **GO** {trial.elapsed_s:5.1f} s · {trial.time_left_s:5.1f} s left{held}{who}\n\n"
            f"pick the box at **A**, place it in **B** (limit {cfg.time_limit_s:g} s)"
        )
    result = status.result
    if result is None:
        return f"trial {status.number}: finished"
    return f"trial {status.number}: **{result.outcome.upper()}** in {result.time_s:.1f} s — {result.reason}"


def scoreboard_markdown(rows: Sequence[ScoreRow]) -> str:
    """This session's trials, newest last: time to the outcome, gripper path length, close commands."""
    if not rows:
        return "**Scoreboard**: no trials yet"
    lines = [
        "| # | model | operator | outcome | s | m | grasps |",  # short: the panel is ~270 px wide
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        r = row.result
        operator = f"{r.operator} ({row.source})" if not row.watched else f"{r.operator} (watch)"
        lines.append(
            f"| {row.number} | {r.retargeter} | {operator} | {r.outcome} | {r.time_s:.1f} | "
            f"{r.metrics.path_length_m:.2f} | {r.metrics.grasp_attempts} |"
        )
    successes = sum(row.result.success for row in rows)
    legend = "model: retargeter · s: time to the outcome · m: gripper path length · grasps: grasp attempts"
    return "**Scoreboard**\n\n" + "\n".join(lines) + f"\n\n{successes}/{len(rows)} successes\n\n{legend}"


class TrialPanel:
    """Wires the Trial folder to a :class:`LiveTrials`; :meth:`redraw` keeps it current."""

    def __init__(
        self,
        server: viser.ViserServer,
        trials: LiveTrials,
        scene: SceneSpec,
        may_control: Callable[[int | None], bool],
        refuse: Callable[[int], None],
        order: float = 1.5,
    ):
        self.trials = trials
        self.handles = h = build_trial_panel(server, list(trials.operators), order)
        self.marks = TrialMarks(server, scene)
        self._refuse = refuse
        self._accepted: dict[str, object] = {"arm": h.arm.value, "time_limit": h.time_limit.value}
        self._note = ""
        h.start.on_click(guarded(may_control, self._refuse_here, self._start))
        h.watch.on_click(guarded(may_control, self._refuse_here, self._watch))
        h.give_up.on_click(guarded(may_control, self._refuse_here, lambda e: self.trials.give_up()))
        h.arm.on_update(guarded(may_control, self._refuse_here, lambda e: self._accept("arm", h.arm.value)))
        h.time_limit.on_update(
            guarded(may_control, self._refuse_here, lambda e: self._accept("time_limit", h.time_limit.value))
        )

    def _accept(self, key: str, value: object) -> None:
        self._accepted[key] = value

    def _refuse_here(self, client_id: int) -> None:
        """Shared inputs show a refused change to everyone: put them back, then the console says why."""
        set_value(self.handles.arm, self._accepted["arm"])
        set_value(self.handles.time_limit, self._accepted["time_limit"])
        self._refuse(client_id)

    def _choice(self) -> tuple[ArmSide, float]:
        arm = str(self.handles.arm.value)
        assert arm in get_args(ArmSide)
        limit = min(max(float(self.handles.time_limit.value), _TIME_LIMITS_S[0]), _TIME_LIMITS_S[1])
        return arm, limit  # type: ignore[return-value]

    def _start(self, event: viser.GuiEvent) -> None:
        arm, limit = self._choice()
        self._try(lambda: self.trials.start(arm=arm, time_limit_s=limit))

    def _watch(self, event: viser.GuiEvent) -> None:
        arm, limit = self._choice()
        operator = str(self.handles.watch_operator.value)
        self._try(lambda: self.trials.watch(operator, arm=arm, time_limit_s=limit))

    def _try(self, request: Callable[[], int]) -> None:
        try:
            number = request()
        except LiveTrialError as exc:
            self._note = f"cannot start: {exc}"
            return
        self._note = f"trial {number} requested"

    def redraw(self) -> None:
        """Console redraw thread: timer, outcome, scoreboard, buttons and the scene marks."""
        status = self.trials.status()
        h = self.handles
        under_way = status.phase in ("starting", "countdown", "running")
        h.give_up.disabled = not under_way
        h.start.disabled = h.watch.disabled = under_way
        h.clock.content = clock_markdown(status)  # viser sends a property only when it changed
        h.note.content = self._note
        h.scoreboard.content = scoreboard_markdown(self.trials.scoreboard())
        self.marks.update(status)
