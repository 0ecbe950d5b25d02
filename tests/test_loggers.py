"""Loggers: wandb never needs a network (offline unless logged in); every logger option trains; TensorBoard, an
optional extra, is one clear error when it is not installed."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from ncsdf.loggers import resolve_wandb_mode, wandb_is_logged_in
from ncsdf.train import run


@pytest.fixture
def no_wandb_login(monkeypatch, tmp_path):
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))


def test_auto_mode_is_offline_without_login(no_wandb_login):
    assert not wandb_is_logged_in()
    assert resolve_wandb_mode("auto") == "offline"


def test_auto_mode_is_online_with_a_key_or_netrc(no_wandb_login, monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_API_KEY", "x" * 40)
    assert resolve_wandb_mode("auto") == "online"
    monkeypatch.delenv("WANDB_API_KEY")
    netrc = tmp_path / "netrc"
    netrc.write_text("machine api.wandb.ai\n  login user\n  password " + "y" * 40 + "\n")
    netrc.chmod(0o600)
    monkeypatch.setenv("NETRC", str(netrc))
    assert resolve_wandb_mode("auto") == "online"


def test_wandb_mode_environment_variable_wins(no_wandb_login, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "disabled")
    assert resolve_wandb_mode("online") == "disabled"


@pytest.mark.parametrize("logger", ["csv", "tensorboard", "wandb"])
def test_each_logger_option_trains_offline(logger, tiny_cfg, no_wandb_login):
    cfg = tiny_cfg([f"logger={logger}", "schedule.max_steps=3", "schedule.val_every=3", "~eval",
                    "callbacks.mesh_export=null"])
    run(cfg)
    run_dir = Path(cfg.run_dir)
    expected = {"csv": "csv/version_0/metrics.csv", "tensorboard": "tensorboard/version_0", "wandb": "wandb"}[logger]
    assert (run_dir / expected).exists()
    if logger == "wandb":
        assert list((run_dir / "wandb").glob("offline-run-*")), "wandb must have written an offline run"


def test_tensorboard_without_its_extra_is_one_clear_error(tiny_cfg, monkeypatch, capsys):
    """TensorBoard is the `tensorboard` extra: selecting it without the package ends the command with one line
    that names the extra, before any training."""
    for module in ("tensorboard", "tensorboardX"):
        monkeypatch.setitem(sys.modules, module, None)  # find_spec and import then see no such package
    cfg = tiny_cfg(["logger=tensorboard", "~eval", "callbacks.mesh_export=null"])
    with pytest.raises(SystemExit) as exit_:
        run(cfg)
    err = capsys.readouterr().err
    assert exit_.value.code == 1 and "Traceback" not in err
    (line,) = [line for line in err.splitlines() if line.startswith("error:")]
    assert "logger=tensorboard" in line and "pip install 'ncsdf[tensorboard]'" in line
    assert not (Path(cfg.run_dir) / "checkpoints").exists()
