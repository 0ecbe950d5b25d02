"""`ncsdf-check-data`: detects each format, runs the readers' checks, prints a summary or one error."""

from __future__ import annotations

import numpy as np
import pytest
from test_readers_fixtures import room_scene

from ncsdf.data.check import detect_format, main
from ncsdf.data.readers.icl import write_icl
from ncsdf.data.readers.monosdf import write_monosdf
from ncsdf.data.readers.sdfstudio import write_sdfstudio

WRITERS = {"monosdf": write_monosdf, "sdfstudio": write_sdfstudio, "icl": write_icl}


@pytest.fixture(scope="module")
def scene():
    return room_scene(3, 16, 12)


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_detects_format_and_prints_summary(fmt, scene, tmp_path, capsys):
    root = WRITERS[fmt](scene, tmp_path / fmt)
    assert detect_format(root) == fmt
    assert main([str(root)]) == 0
    out = capsys.readouterr().out
    assert f"format:        {fmt}" in out
    assert "frames:        3" in out and "16 x 12" in out
    assert "|n| mean 1.0000" in out
    assert out.strip().endswith("ok")


def test_bad_scene_prints_one_error_naming_the_file(scene, tmp_path, capsys):
    root = write_monosdf(scene, tmp_path / "m")
    np.save(root / "000001_normal.npy", np.full((3, 12, 16), 2.0, np.float32))
    assert main([str(root)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "000001_normal.npy" in err[0]


def test_unknown_format(tmp_path, capsys):
    assert main([str(tmp_path)]) == 1
    assert "unknown format" in capsys.readouterr().err
