"""The station's terminal view (rich): the square, the drone and its path, the mailbox, the bars, the texts.

`ConsoleView` only keeps state and renders it; the station feeds it messages and explanations.
The mailbox is "known" when found (the drone's position at the find) and, between finds,
estimated from the range readings by least squares once three non-collinear readings exist
(the range is the only information the drone has about it).
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from introspection.explainer import Explanation
from introspection.questions import Questions
from protocol.actions import ACTIONS
from protocol.mavlink import VEHICLE_COMPID, mavutil
from protocol.statustext import Reassembler

BAR_WIDTH = 16
GRID_COLS = 40
GRID_ROWS = 20


def bar(p: float, width: int = BAR_WIDTH) -> str:
    """A horizontal bar for a probability."""
    filled = int(round(max(0.0, min(1.0, p)) * width))
    return "█" * filled + "░" * (width - filled)


class ConsoleView:
    """State of the console and its rendering."""

    def __init__(self, size: float = 40.0, max_texts: int = 8) -> None:
        self.size = float(size)
        self.position: tuple[float, float] | None = None
        self.path: deque[tuple[float, float]] = deque(maxlen=5000)
        self.found_at: list[tuple[float, float]] = []
        self.found = 0
        self.range_m: float | None = None
        self._finds_id: int | None = None
        self.mode = "?"
        self.armed: bool | None = None
        self.vehicle_seen = 0.0
        self.last: Explanation | None = None
        self.texts: deque[str] = deque(maxlen=max_texts)
        self._statustexts = Reassembler()
        self.questions = Questions()
        self.waiting_on = ""
        """The connections listened on, named while no vehicle heartbeat has come."""
        self.typing: str | None = None
        """The question being typed (None: no keyboard, the footer then says how to ask)."""
        """The newest decision per step number, for "why" questions."""
        self.decisions = 0
        self.flagged = 0
        """Decisions another move beat clearly on success or expected steps (by the estimate itself)."""
        self.with_claims = 0
        """Decisions whose text states at least one checkable order."""

    # -- inputs ------------------------------------------------------------------------------
    def observe(self, msg: Any) -> None:
        """Take what the view shows from a received message."""
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            if msg.type != mavutil.mavlink.MAV_TYPE_GCS:  # the vehicle, not a pilot or another station
                self.mode = mavutil.mode_string_v10(msg)
                self.armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                self.vehicle_seen = time.monotonic()
        elif mtype == "LOCAL_POSITION_NED":
            self.position = (float(msg.x), float(msg.y))
        elif mtype == "DISTANCE_SENSOR" and msg.get_srcComponent() == VEHICLE_COMPID:
            # The vehicle counts finds in the id (docs/interfaces.md): the last find of an episode
            # comes after the last decision, so only the vehicle can tell it.
            self.range_m = msg.current_distance / 100.0
            self._vehicle_finds(int(msg.id))
        elif mtype == "STATUSTEXT":
            whole = self._statustexts.add(msg)
            if whole is not None:
                self.texts.append(f"[{whole.sysid}] {whole.text}")

    def _vehicle_finds(self, finds_id: int) -> None:
        if self._finds_id is not None and finds_id != self._finds_id and self.position is not None:
            self.found += (finds_id - self._finds_id) % 256
            self.found_at.append(self.position)
        self._finds_id = finds_id

    def add_explanation(self, explanation: Explanation) -> None:
        """Show a new decision: bars, path, mailbox, text."""
        d = explanation.decision
        self.last = explanation
        self.position = (d.north, d.east)
        self.path.append(self.position)
        if d.found > self.found:
            self.found_at.append(self.position)
        self.found = max(self.found, d.found)
        self.texts.append(explanation.long)
        self.decisions += 1
        self.flagged += int(explanation.flagged)
        self.with_claims += int(bool(explanation.claims))
        self.questions.add(explanation)

    def answer(self, question: str) -> str:
        """Answer a typed counterfactual question: "why [STEP] ACTION" (STEP defaults to the last decision)."""
        return self.questions.answer_typed(question)

    # -- rendering ---------------------------------------------------------------------------
    def _cell(self, north: float, east: float) -> tuple[int, int] | None:
        col = int(east / self.size * GRID_COLS)
        row = GRID_ROWS - 1 - int(north / self.size * GRID_ROWS)  # north up
        if 0 <= col < GRID_COLS and 0 <= row < GRID_ROWS:
            return row, col
        return None

    def render_square(self) -> Panel:
        """The square seen from above, north up: path, found mailboxes, the estimate, the drone."""
        grid = [[(" ", "")] * GRID_COLS for _ in range(GRID_ROWS)]

        def put(point: tuple[float, float] | None, char: str, style: str) -> None:
            cell = self._cell(*point) if point is not None else None
            if cell is not None:
                grid[cell[0]][cell[1]] = (char, style)

        for p in self.path:
            put(p, "·", "blue")
        belief = self.last.belief if self.last is not None else None
        for p in (belief.region if belief is not None else ()):
            put(p, "?", "yellow")
        for p in self.found_at:
            put(p, "M", "bold green")
        put(self.position, "@", "bold cyan")
        text = Text()
        for r, row in enumerate(grid):
            for char, style in row:
                text.append(char, style=style)
            if r < GRID_ROWS - 1:
                text.append("\n")
        return Panel(text, title=f"{self.size:g} m square (north up)", subtitle="@ drone ·path M found ? belief",
                     expand=False)

    def render_bars(self) -> Panel:
        """A bar per action with its success probability and expected steps, the paper's figure beside; the chosen one highlighted."""
        table = Table.grid(padding=(0, 1))
        e = self.last
        d = e.decision if e else None
        for i, name in enumerate(ACTIONS):
            p = e.probabilities[i] if e else 0.0
            style = "bold green" if d is not None and d.action == i else ""
            steps = e.steps[i] if e else float("nan")
            extra = f" {steps:3.0f}st" if steps == steps else "      "
            if e is not None and e.method != "paper" and e.paper is not None:
                extra += f" {e.paper[i] * 100:4.0f}%"
            table.add_row(Text(name, style=style), Text(bar(p), style=style or "dim"),
                          Text(f"{p * 100:5.1f} %{extra}", style=style))
        if self.armed is None:
            info = Text(f"waiting for a heartbeat on {self.waiting_on}\n" if self.waiting_on
                        else "vehicle: no heartbeat yet\n")
        else:
            info = Text(f"mode {self.mode}  {'ARMED' if self.armed else 'disarmed'}\n")
        if d is not None:
            info.append(f"{d.task_name}  episode {d.episode}  step {d.step}\n")
            rng = self.range_m if self.range_m is not None else d.range_m
            info.append(f"range {rng:.1f} m  found {self.found}\n")
            info.append(f"sigma {d.sigma:.2f} ({d.moves_failed} of {d.moves} moves off target)\n")
            if e is not None and e.belief is not None:
                info.append(f"mailbox {e.belief.words()}\n")
            if e is not None and e.method != "paper" and e.paper is not None:
                info.append("last column: the paper's normalised Q-value\n")
            info.append(f"flagged (another move clearly better): {self.flagged} of {self.decisions}")
        title = f"success ({e.method})" if e else "success probabilities"
        return Panel(Group(table, info), title=title, expand=False)

    def render(self, width: int = 80, height: int | None = None) -> Group:
        """The whole view; with a terminal height, only the newest explanations that fit are shown."""
        top = Table.grid(padding=(0, 1))
        top.add_row(self.render_square(), self.render_bars())
        texts = list(self.texts)
        if height is not None:
            room = max(1, height - (GRID_ROWS + 2) - 3)  # the square's panel, the log's borders, a spare line
            shown: list[str] = []
            for text in reversed(texts):
                lines = len(text) // max(20, width - 4) + 1
                if shown and lines > room:
                    break
                shown.insert(0, text)
                room -= lines
            texts = shown
        log = Text("\n".join(texts) if texts else "waiting for decisions ...")
        prompt = "ask: why [STEP] ACTION + Enter" if not self.typing else f"ask> {self.typing}_"
        return Group(top, Panel(log, title="explanations", subtitle=prompt, subtitle_align="left"))
