"""Running a sweep's trials on Ray: a local Ray on this machine (one trial per core), or an existing cluster.

Sweep folder layout (``--out DIR``)::

    DIR/sweep.json        the spec (config, its hash, --set, --grid, every seed run so far) and each trial's state
    DIR/<trial>/          a normal run folder (``biped eval``, ``biped curve``, ``biped train --resume`` work on it)
    DIR/<trial>/trial.log what the trial printed

The state of a trial is read from its run folder, so rerunning the command after a crash, a Ctrl-C or a killed
worker skips finished trials and resumes the others from their newest checkpoint (a trial killed before its first
checkpoint starts again). Ctrl-C or SIGTERM to the sweep command asks every running trial to checkpoint first
(a sweep started in the background with ``nohup ... &`` ignores SIGINT, as the shell starts it so: stop it with
``kill PID``). Ray also retries a trial whose worker process died (``retries``), which resumes it the
same way. On a cluster, DIR must be on a file system every node sees.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from biped.errors import BipedError, ConfigError
from biped.io import write_json
from biped.rl.callbacks import list_checkpoints
from biped.rl.config import ON_POLICY, TrainConfig
from biped.sweep.spec import SweepSpec, Trial

SWEEP_FILE = "sweep.json"
TRIAL_LOG = "trial.log"
#: Seconds between progress reports of a trial, and between the driver's looks at them.
REPORT_EVERY_S = 2.0
#: How long a Ctrl-C waits for the running trials to save their checkpoint, s.
STOP_GRACE_S = 60.0


class SweepError(BipedError):
    """The sweep folder holds another sweep, or cannot be used."""


def trial_state(run_dir: Path) -> str:
    """``new`` (no run yet), ``finished`` (reached its step budget or time limit) or ``unfinished``."""
    if not (run_dir / "config.yaml").is_file():
        return "new"
    run = run_dir / "run.json"
    if run.is_file() and json.loads(run.read_text()).get("status") == "finished":
        return "finished"
    return "unfinished"


def _read_run(run_dir: Path) -> dict[str, Any]:
    p = run_dir / "run.json"
    return json.loads(p.read_text()) if p.is_file() else {}


class _Report(BaseCallback):
    """Sends the trial's progress (0..1: steps of its budget) to the driver."""

    def __init__(self, send: Any, name: str, cfg: TrainConfig, t0: float, wall_before: float) -> None:
        super().__init__()
        self.send, self.name, self.cfg = send, name, cfg
        self.t0, self.wall_before, self.last = t0, wall_before, 0.0

    def _on_step(self) -> bool:
        now = time.time()
        if now - self.last >= REPORT_EVERY_S:
            self.last = now
            self.send(self.name, min(self.num_timesteps / self.cfg.timesteps, 1.0))
        return True


def run_trial(
    name: str, cfg_data: dict[str, Any], run_dir: str, board: Any = None, argv: list[str] | None = None
) -> dict[str, Any]:
    """Train (or resume, or skip) one trial into ``run_dir``; what a Ray worker runs. Returns its summary.
    ``argv``: the sweep command, which the run's ``run.json`` records as the command that trained it."""
    from biped.configio import validate
    from biped.rl.train import resume, train

    t0 = time.time()
    if argv is not None:
        sys.argv = [*argv, f"(trial {name})"]
    cfg = validate(TrainConfig, cfg_data, name)
    out = Path(run_dir)
    state = trial_state(out)
    if state != "finished":
        out.mkdir(parents=True, exist_ok=True)
        send = (lambda n, f: board.report.remote(n, f)) if board is not None else (lambda n, f: None)
        with (out / TRIAL_LOG).open("a") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            print(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()}: {state} trial {name}", flush=True)
            on_policy = cfg.algo in ON_POLICY
            if state == "unfinished" and not list_checkpoints(out / "checkpoints", with_buffer=not on_policy):
                print("no checkpoint yet: starting the trial again", flush=True)
                _wipe(out)
                state = "new"
            if state == "new":
                train(cfg, out, progress=False, started=t0, callbacks=[_Report(send, name, cfg, t0, 0.0)])
            else:
                wall_before = float(_read_run(out).get("wall_s_total", 0.0))
                resume(out, progress=False, started=t0, callbacks=[_Report(send, name, cfg, t0, wall_before)])
    run = _read_run(out)
    return {
        "name": name,
        "status": run.get("status", "unknown"),
        "timesteps": run.get("timesteps", 0),
        "wall_s": run.get("wall_s_total", 0.0),
    }


def _wipe(out: Path) -> None:
    """Empty a trial folder that holds no checkpoint (its log stays)."""
    for p in out.iterdir():
        if p.name == TRIAL_LOG:
            continue
        shutil.rmtree(p) if p.is_dir() else p.unlink()


def _one_line(err: BaseException) -> str:
    """A trial's error in one line: the exception the trial raised (not Ray's wrapper), type and message."""
    cause = getattr(err, "cause", None)
    inner = cause if isinstance(cause, BaseException) else err
    text = str(inner).strip().splitlines()
    if inner is err and text and "Traceback" in str(err):  # Ray's text of a remote traceback: keep its last line
        text = [line for line in str(err).splitlines() if line.strip()][-1:]
    return f"{type(inner).__name__}: {text[0] if text else ''}".strip()


@dataclass
class SweepResult:
    """What a sweep command did."""

    finished: list[str]  # trials finished (this time or before)
    skipped: list[str]  # trials already finished before this command
    failed: dict[str, str]  # trial -> one-line error
    interrupted: list[str]  # trials stopped by Ctrl-C (resumable)
    wall_s: float


class SweepFolder:
    """``DIR/sweep.json``: the spec, refused if DIR holds a different sweep; the trials' states."""

    def __init__(self, out: Path, spec: SweepSpec) -> None:
        self.out = out
        self.path = out / SWEEP_FILE
        old: dict[str, Any] = {}
        if self.path.is_file():
            old = json.loads(self.path.read_text())
            theirs = {k: old.get(k) for k in spec.identity}
            if json.loads(json.dumps(spec.identity)) != theirs:
                raise SweepError(
                    f"{out} holds another sweep (config {old.get('config')}, --set {old.get('set')}, --grid "
                    f"{old.get('grid')}); rerun it with the same config, --set and --grid, or choose another --out"
                )
        elif out.exists() and any(out.iterdir()):
            raise SweepError(f"{out} exists and is not a sweep folder (no {SWEEP_FILE}); choose another --out")
        seeds = list(dict.fromkeys([*old.get("seeds", []), *spec.seeds]))
        self.data: dict[str, Any] = {**spec.to_json(), "seeds": seeds, "trials": old.get("trials", {})}

    def record(self, trial: Trial, state: str, error: str | None = None) -> None:
        run = _read_run(self.out / trial.name)
        self.data["trials"][trial.name] = {
            "seed": trial.seed,
            "point": trial.point,
            "state": state,
            "timesteps": run.get("timesteps", 0),
            "target_timesteps": trial.config.timesteps,
            "wall_s": run.get("wall_s_total", 0.0),
            **({"error": error} if error else {}),
        }

    def write(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.path, self.data)


def run_sweep(
    spec: SweepSpec,
    trials: list[Trial],
    out: str | Path,
    address: str | None = None,
    cpus_per_trial: float = 1.0,
    retries: int = 2,
    progress: bool = True,
) -> SweepResult:
    """Run every unfinished trial on Ray; see the module's docstring."""
    t_start = time.time()
    out = Path(out).resolve()
    folder = SweepFolder(out, spec)
    states = {t.name: trial_state(out / t.name) for t in trials}
    skipped = [t.name for t in trials if states[t.name] == "finished"]
    todo = [t for t in trials if states[t.name] != "finished"]
    for t in trials:
        folder.record(t, "finished" if t.name in skipped else "queued")
    folder.write()
    result = SweepResult(list(skipped), skipped, {}, [], 0.0)
    if not todo:
        print(f"all {len(trials)} trials finished already; nothing to do ({out})")
        result.wall_s = time.time() - t_start
        return result
    if skipped:
        print(f"{len(skipped)} of {len(trials)} trials finished already (skipped)")

    import ray

    ray.init(
        address=address,
        num_cpus=None if address else os.cpu_count(),
        include_dashboard=False,
        log_to_driver=False,
        logging_level=logging.WARNING,
        configure_logging=True,
    )
    try:
        with _sigterm_as_ctrl_c():
            _drive(ray, folder, todo, len(trials), len(skipped), cpus_per_trial, retries, progress, result)
    finally:
        ray.shutdown()
        folder.write()
    result.wall_s = time.time() - t_start
    return result


@contextlib.contextmanager
def _sigterm_as_ctrl_c() -> Iterator[None]:
    """SIGTERM (``kill PID``, a batch scheduler's stop) takes the Ctrl-C path: every running trial checkpoints."""

    def handler(signum: int, frame: FrameType | None) -> None:
        signal.signal(signal.SIGTERM, previous)  # a second SIGTERM while the trials checkpoint ends the driver
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _drive(
    ray: Any,
    folder: SweepFolder,
    todo: list[Trial],
    n_trials: int,
    n_done_before: int,
    cpus_per_trial: float,
    retries: int,
    progress: bool,
    result: SweepResult,
) -> None:
    from tqdm import tqdm

    @ray.remote(num_cpus=0)
    class Board:
        def __init__(self) -> None:
            self.frac: dict[str, float] = {}

        def report(self, name: str, frac: float) -> None:
            self.frac[name] = frac

        def get(self) -> dict[str, float]:
            return self.frac

    board = Board.remote()  # type: ignore[attr-defined]
    task = ray.remote(max_calls=1)(run_trial).options(num_cpus=cpus_per_trial, max_retries=retries)
    refs = {task.remote(t.name, t.config.model_dump(), str(folder.out / t.name), board, sys.argv): t for t in todo}
    tty = sys.stdout.isatty()
    interval, last_draw = (REPORT_EVERY_S if tty else 30.0), 0.0  # into a log file: a line every 30 s
    bar = tqdm(
        total=n_trials, initial=n_done_before, unit="trial", disable=not progress, file=sys.stdout, ascii=not tty
    )
    bar.set_description("sweep")
    pending = list(refs)
    done_frac: dict[str, float] = {}
    first_frac: dict[str, float] = {}
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=REPORT_EVERY_S)
            for ref in ready:
                _collect(ray, ref, refs[ref], folder, result, done_frac)
            try:
                reported = ray.get(board.get.remote())
            except ray.exceptions.RayError as err:  # the board lives as long as the cluster: it went away
                raise SweepError(
                    f"the Ray cluster stopped ({type(err).__name__}); rerun the same command to resume the trials"
                ) from None
            for name, f in reported.items():  # a resumed trial's first report: the share trained before this run
                first_frac.setdefault(name, f)
            bar.initial = n_done_before + sum(first_frac.values())  # so the rate and ETA count this run's work
            frac = reported | done_frac
            running = sum(1 for ref in pending if refs[ref].name in frac)  # started: it has reported
            bar.n = n_done_before + sum(frac.values())
            bar.set_postfix_str(
                f"done {len(result.finished)}, running {running}, failed {len(result.failed)}, "
                f"waiting {len(pending) - running}",
                refresh=False,
            )
            if time.time() - last_draw >= interval:
                bar.refresh()
                last_draw = time.time()
    except KeyboardInterrupt:
        bar.close()
        print(f"stopping {len(pending)} trials (each saves a checkpoint); rerun the same command to resume", flush=True)
        for ref in pending:
            ray.cancel(ref)
        ray.wait(pending, num_returns=len(pending), timeout=STOP_GRACE_S)  # each trial checkpoints, then returns
        for ref in pending:
            t = refs[ref]
            result.interrupted.append(t.name)
            folder.record(t, "interrupted")
        raise
    finally:
        bar.close()


def _collect(
    ray: Any, ref: Any, trial: Trial, folder: SweepFolder, result: SweepResult, done_frac: dict[str, float]
) -> None:
    try:
        summary = ray.get(ref)
    except Exception as err:  # a trial's failure is reported and does not stop the others
        msg = _one_line(err)
        done_frac[trial.name] = 1.0  # nothing more to do for it in this command
        result.failed[trial.name] = msg
        folder.record(trial, "failed", msg)
        print(f"trial {trial.name} failed: {msg}", flush=True)
        with contextlib.suppress(OSError), (folder.out / trial.name / TRIAL_LOG).open("a") as log:
            log.write("".join(traceback.format_exception(err)))
    else:
        state = "finished" if summary["status"] == "finished" else summary["status"]
        if state == "finished":
            done_frac[trial.name] = 1.0
            result.finished.append(trial.name)
        else:  # stopped early (Ctrl-C, a signal): the bar keeps the share it reached
            result.interrupted.append(trial.name)
        folder.record(trial, state)
    folder.write()


def check_address(address: str | None) -> None:
    """``--address``: HOST:PORT, ``auto`` or ``ray://HOST:PORT``."""
    if address is None:
        return
    if address != "auto" and ":" not in address:
        raise ConfigError(f"--address must be HOST:PORT, ray://HOST:PORT or auto (got {address!r})")
