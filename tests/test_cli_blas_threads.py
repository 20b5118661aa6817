"""The commands that solve run with BLAS limited to one thread (the statics are bit-identical
only at a fixed thread count), and give the caller's setting back when they return.

Each test sets two BLAS threads first (OpenBLAS caps that at the core count), then records the
BLAS threads at the solver's entry point during a tiny run of the command.
"""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from xxbot.cli.main import COMMANDS, main


def _threads() -> dict[str, int]:
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_climb_solves_on_one_blas_thread(monkeypatch, tmp_path, capsys):
    import xxbot.statics.climb as statics_climb

    seen: list[dict[str, int]] = []
    real = statics_climb.climb

    def recording(*args, **kwargs):
        seen.append(_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(statics_climb, "climb", recording)
    with threadpool_limits(limits=2, user_api="blas"):
        before = _threads()
        code = main(["climb", "--stairs", "140", "250", "1", "--step-mm", "100", "--no-figures",
                     "--no-progress", "--out", str(tmp_path / "c")])
        after = _threads()
    assert code == 0, capsys.readouterr().err
    assert len(seen) == 1 and len(seen[0]) >= 2 and set(seen[0].values()) == {1}
    assert after == before
    assert "Verdict:" in capsys.readouterr().out


def test_envelope_climbs_on_one_blas_thread(monkeypatch, tmp_path, capsys):
    """The serial path (--jobs 1) runs the climbs in the command's own process."""
    import xxbot.design.envelope as envelope

    def recording(robot, rise, run, settings):
        return {"climbs": True, "outcome": "ok", "reason": "",
                "blas_threads": max(_threads().values())}

    monkeypatch.setattr(envelope, "climb_row", recording)
    with threadpool_limits(limits=2, user_api="blas"):
        before = _threads()
        code = main(["envelope", "--rise-mm", "140", "--run-mm", "250,300", "--jobs", "1",
                     "--no-figures", "--no-progress", "--out", str(tmp_path / "e")])
        after = _threads()
    assert code == 0, capsys.readouterr().err
    text = (tmp_path / "e" / "envelope.csv").read_text().splitlines()
    col = text[0].split(",").index("blas_threads")
    assert [line.split(",")[col] for line in text[1:]] == ["1", "1"]
    assert after == before


@pytest.mark.parametrize("name", ["climb", "envelope", "study", "optimize", "simulate"])
def test_every_solving_command_limits_blas(name):
    """study, optimize and simulate (MuJoCo; its quasi-static comparison solves the statics)
    carry the same wrapper as the two commands run above."""
    import importlib

    module, attr = COMMANDS[name].split(":")
    try:
        cmd = getattr(importlib.import_module(module), attr)
    except ImportError as exc:  # simulate without MuJoCo
        pytest.skip(f"{name}: {exc}")
    from xxbot.cli.common import one_blas_thread

    assert cmd.callback.__code__ is one_blas_thread(lambda: None).__code__
