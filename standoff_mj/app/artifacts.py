"""Plots and video of a run, written into the output's staging folder.

A requested artifact that cannot be written (a module missing, a renderer failing) never
costs the run's own outputs: the problem is collected, reported as a warning and, for a run
that itself exited 0, turns the exit code into ``EXIT_ARTIFACT_FAILED`` (4, sim/status.py).
"""

from __future__ import annotations

from pathlib import Path

from standoff_mj.app.entry import interruptible
from standoff_mj.app.exitcodes import with_artifact_problems
from standoff_mj.app.text import exc_line
from standoff_mj.config.scenario import Scenario
from standoff_mj.sim.result import Result
from standoff_mj.sim.status import interrupt_signal, signal_name

__all__ = ["VIDEO_FILE", "Artifacts"]

VIDEO_FILE = "video.mp4"


class Artifacts:
    """The plots and video ``scenario.output`` asks for.

    paper: the preset whose paper figure numbers the plot titles carry (None: no numbers).
    progress: let the renderer draw its progress bar.
    """

    def __init__(self, scenario: Scenario, paper: str | None = None, progress: bool = False):
        self.output = scenario.output
        self.name = scenario.name
        self.paper = paper
        self.progress = progress
        self.problems: list[str] = []
        self.interrupted: int | None = None  # the signal that stopped plots/video

    @property
    def requested(self) -> bool:
        """True if plots or a video were asked for."""
        return bool(self.output.plots or self.output.video)

    def exit_code(self, run_exit_code: int) -> int:
        """:func:`with_artifact_problems` of this writer's problems."""
        return with_artifact_problems(run_exit_code, self.problems)

    def write(self, result: Result, d: Path) -> dict[str, Path]:
        """Write into folder ``d``; return ``{"plot:<file>" | "video": path}``."""
        out: dict[str, Path] = {}
        if not self.requested:
            return out
        log = result.log
        if len(log) < 2:
            self.problems.append("video/plots skipped: the log has fewer than 2 samples")
            return out
        try:
            with interruptible():  # minutes of optional work: a signal stops it, not the files
                if self.output.plots:
                    out.update(self._plots(log, d))
                if self.output.video:
                    out.update(self._video(log, d))
        except KeyboardInterrupt as exc:
            self.interrupted = interrupt_signal(exc)
            self.problems.append(
                f"plots/video stopped: interrupted by {signal_name(self.interrupted)}"
            )
        return out

    def _plots(self, log, d: Path) -> dict[str, Path]:
        out: dict[str, Path] = {}
        before = set(d.rglob("*"))
        try:
            from standoff_mj.viz.plots import plot_run

            plot_run(log, d, self.name, paper=self.paper)
        except ModuleNotFoundError as exc:
            self.problems.append(f"plots skipped: module {exc.name} is not available")
        except Exception as exc:  # the run's own outputs still count
            self.problems.append(f"plots failed: {exc_line(exc)}")
        for p in sorted(set(d.rglob("*")) - before):
            if p.is_file():
                out[f"plot:{p.relative_to(d)}"] = p
        return out

    def _video(self, log, d: Path) -> dict[str, Path]:
        o, path = self.output, d / VIDEO_FILE
        try:
            from standoff_mj.viz.render import render_video

            render_video(
                log,
                path,
                fps=o.video_fps,
                time_lapse=o.time_lapse,
                width=o.video_width,
                height=o.video_height,
                progress=self.progress,
                vehicle=o.video_vehicle,
            )
        except ModuleNotFoundError as exc:
            self.problems.append(f"video skipped: module {exc.name} is not available")
        except Exception as exc:
            self.problems.append(f"video failed: {exc_line(exc)}")
        return {"video": path} if path.is_file() else {}
