"""Interrupt-safe training: a run stopped by a real signal and resumed with ckpt_path=auto ends where the
uninterrupted run ends, bit for bit (parameters, mesh, metrics), before and after the stage switch; an unfinished
run directory says how to resume; a truncated or mismatched checkpoint is one clear error."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ncsdf import run_dir as rd
from ncsdf.checkpoints import AtomicCheckpointIO
from ncsdf.train import run
from tests.conftest import TINY_OVERRIDES, compose_config

ROOT = Path(__file__).resolve().parents[1]
STEPS, SWITCH = 8, 4
SCORES = ("acc", "comp", "prec", "recall", "fscore", "chamfer", "normal_consistency")
# f_n, IPS and the cached up-sampling (refreshed every 3 steps: a resume between refreshes must read the saved grid)
OVERRIDES = TINY_OVERRIDES + [
    "nc=on", "sampler=ips", "system.compensation.hidden_dim=16", "upsampling=cached", "upsampling.refresh_every=3",
    "upsampling.resolution=12", f"schedule.max_steps={STEPS}", f"schedule.stage2_start={SWITCH}",
    f"schedule.val_every={STEPS}", f"schedule.checkpoint_every={STEPS}", "schedule.mesh_resolution=32",
    "eval.settings.num_surface_points=4000", "eval.write_pictures=false", "logger=csv",
]


def config(run_dir: Path, *extra: str):
    return compose_config(OVERRIDES + [f"run_dir={run_dir}", *extra])


def interrupt(run_dir: Path, step: int, signum: int = signal.SIGTERM, *extra: str) -> SystemExit:
    """Run until `signum` arrives at the end of `step`; returns the SystemExit the launcher ends with."""
    cfg = config(run_dir, "+callbacks.signal._target_=tests.signals.SignalAtStep", f"+callbacks.signal.step={step}",
                 f"+callbacks.signal.signum={int(signum)}", *extra)
    with pytest.raises(SystemExit) as stopped:
        run(cfg)
    return stopped.value


def final_state(run_dir: Path) -> dict[str, torch.Tensor]:
    return torch.load(rd.checkpoint_path(run_dir), map_location="cpu", weights_only=False)["state_dict"]


def assert_same_run(whole: Path, resumed: Path) -> None:
    """The same final parameters and buffers, bit for bit, and the same mesh file."""
    a, b = final_state(whole), final_state(resumed)
    assert a.keys() == b.keys()
    for name in a:
        if isinstance(a[name], torch.Tensor):
            assert torch.equal(a[name], b[name]), name
    assert (resumed / rd.MESH).read_bytes() == (whole / rd.MESH).read_bytes()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("resume") / "whole"
    run(config(out))
    return out


@pytest.mark.parametrize("step, signum", [(2, signal.SIGTERM), (SWITCH + 2, signal.SIGINT)],
                         ids=["stage1-SIGTERM", "stage2-SIGINT"])
def test_an_interrupted_and_resumed_run_ends_where_the_uninterrupted_one_does(uninterrupted, tmp_path, step, signum):
    out = tmp_path / "run"
    stopped = interrupt(out, step, signum)
    assert stopped.code == 128 + int(signum)
    assert rd.checkpoint_path(out).is_file() and not (out / rd.MESH).exists()
    assert torch.load(rd.checkpoint_path(out), map_location="cpu", weights_only=False)["global_step"] == step
    assert rd.unfinished(out) == f"stopped by {signal.Signals(signum).name} at step {step}"
    run(config(out, "ckpt_path=auto"))
    assert rd.unfinished(out) is None and not (out / rd.INTERRUPTED).exists()
    assert_same_run(uninterrupted, out)
    scores = [json.loads((d / rd.METRICS).read_text()) for d in (uninterrupted, out)]
    assert [{k: s[k] for k in SCORES} for s in scores] == [{k: scores[0][k] for k in SCORES}] * 2


def test_an_unfinished_run_directory_says_how_to_resume_and_auto_finishes_once(tmp_path, capsys):
    out = tmp_path / "run"
    interrupt(out, 3)
    with pytest.raises(SystemExit) as refused:
        run(config(out))  # a fresh start into the unfinished run's directory
    assert refused.value.code == 1
    err = capsys.readouterr().err
    assert "holds an unfinished run (stopped by SIGTERM at step 3)" in err and "ckpt_path=auto" in err
    assert run(config(out, "ckpt_path=auto")) is not None
    mesh = (out / rd.MESH).read_bytes()
    assert run(config(out, "ckpt_path=auto")) is not None  # a requeued finished job: nothing to do, nothing rewritten
    assert (out / rd.MESH).read_bytes() == mesh


def test_ckpt_path_auto_without_a_checkpoint_starts_afresh(tmp_path):
    out = tmp_path / "run"
    assert run(config(out, "ckpt_path=auto", "schedule.max_steps=2", "schedule.val_every=2")) is not None
    assert (out / rd.MESH).is_file()


def test_a_truncated_checkpoint_is_one_clear_error(tmp_path, capsys):
    out = tmp_path / "run"
    interrupt(out, 2)
    path = rd.checkpoint_path(out)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(SystemExit) as failed:
        run(config(out, "ckpt_path=auto"))
    assert failed.value.code == 1
    (line,) = [l for l in capsys.readouterr().err.splitlines() if l.startswith("error:")]
    assert str(path) in line and "not a readable checkpoint" in line


@pytest.mark.parametrize("other, says", [(["system.color.hidden_dim=32"], "another model"),
                                         (["system.lambda_n=0.5"], "another config (lambda_n")])
def test_a_checkpoint_of_another_model_or_config_is_one_clear_error(tmp_path, capsys, other, says):
    out = tmp_path / "run"
    interrupt(out, 2)
    with pytest.raises(SystemExit) as failed:
        run(config(out, "ckpt_path=auto", *other))
    assert failed.value.code == 1
    (line,) = [l for l in capsys.readouterr().err.splitlines() if l.startswith("error:")]
    assert str(rd.checkpoint_path(out)) in line and says in line


def test_a_checkpoint_write_that_fails_leaves_the_previous_file_whole(tmp_path):
    path = tmp_path / "last.ckpt"
    io = AtomicCheckpointIO()
    io.save_checkpoint({"state_dict": {"w": torch.ones(3)}}, path)
    before = path.read_bytes()

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("killed while writing")

    with pytest.raises(RuntimeError, match="killed while writing"):
        io.save_checkpoint({"state_dict": {"w": torch.zeros(3)}, "extra": Unpicklable()}, path)
    assert path.read_bytes() == before
    assert torch.equal(io.load_checkpoint(path)["state_dict"]["w"], torch.ones(3))


def test_a_requeue_signal_checkpoints_before_the_schedulers_own_handler_runs(tmp_path):
    """SIGUSR1 / SIGUSR2 (Lightning's SLURM requeue, submitit's): the checkpoint is on disk when the handler that
    was installed before training (the scheduler's requeue) is called."""
    out, calls = tmp_path / "run", []

    def requeue(signum, frame):
        calls.append((signum, rd.checkpoint_path(out).is_file()))

    previous = signal.signal(signal.SIGUSR1, requeue)
    try:
        stopped = interrupt(out, 3, signal.SIGUSR1)
        assert signal.getsignal(signal.SIGUSR1) is requeue  # training gave the handler back
    finally:
        signal.signal(signal.SIGUSR1, previous)
    assert calls == [(int(signal.SIGUSR1), True)]
    assert stopped.code == 128 + int(signal.SIGUSR1) and rd.unfinished(out) == "stopped by SIGUSR1 at step 3"


def test_two_ddp_processes_interrupted_on_one_rank_resume_to_the_uninterrupted_run(tmp_path):
    """trainer=ddp on 2 CPU processes: SIGTERM to rank 0 alone stops both ranks with one checkpoint holding each
    rank's pixel stream and random generators; the resumed pair ends with the uninterrupted pair's parameters."""
    ddp = OVERRIDES + ["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu", "schedule.rays_per_batch=128"]

    def launch(run_dir: Path, *extra: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "launch.py", *ddp, f"hydra.run.dir={run_dir}", *extra], cwd=ROOT,
                              capture_output=True, text=True, timeout=600)

    whole, part = tmp_path / "whole", tmp_path / "part"
    assert launch(whole).returncode == 0
    stopped = launch(part, "+callbacks.signal._target_=tests.signals.SignalAtStep", "+callbacks.signal.step=5",
                     "+callbacks.signal.rank=0")
    assert stopped.returncode == 128 + int(signal.SIGTERM), stopped.stderr[-2000:]
    assert rd.unfinished(part) == "stopped by SIGTERM at step 5"
    resumed = launch(part, "ckpt_path=auto")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same_run(whole, part)


def test_the_count_of_non_finite_losses_in_a_row_is_in_the_checkpoint(tmp_path):
    from hydra.utils import instantiate

    system = instantiate(config(tmp_path / "run").system)
    system._nonfinite_in_row = 7
    checkpoint: dict = {}
    system.on_save_checkpoint(checkpoint)
    fresh = instantiate(config(tmp_path / "run").system)
    fresh.on_load_checkpoint(checkpoint)
    assert fresh._nonfinite_in_row == 7


def test_the_signal_handlers_are_given_back_when_training_ends(tmp_path):
    """After the last step (mesh export and evaluation still to come) a signal acts as it did before the run."""
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    run(config(tmp_path / "run", "schedule.max_steps=2", "schedule.val_every=2", "callbacks.mesh_export=null"))
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
