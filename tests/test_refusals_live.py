"""``safesync live`` and ``safesync stream`` refuse bad input in one line, exit 2, nothing
written (docs/reliability.md, "safesync live and safesync stream")."""

from __future__ import annotations

import importlib
import socket

import pytest


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("tcp://127.0.0.1:9870", "--human must be udp://HOST:PORT"),
        ("udp://127.0.0.1", "--human must be udp://HOST:PORT"),
        ("udp://127.0.0.1:99999", "the port must be an integer in 0..65535, got '99999'"),
        ("udp://192.0.2.1:9870", "cannot receive on udp://192.0.2.1:9870"),  # not this host's
    ],
)
def test_live_refuses_a_bad_human_address(tmp_path, capsys, url, message):
    out = tmp_path / "run"
    assert cli(["live", "paper_planar2dof_tuned", "--human", url, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_live_refuses_a_port_in_use_before_writing_anything(tmp_path, capsys):
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    out = tmp_path / "run"
    try:
        argv = ["live", "paper_planar2dof_tuned", "--human", f"udp://127.0.0.1:{port}"]
        assert cli([*argv, "--out", str(out)]) == 2
    finally:
        holder.close()
    assert f"cannot receive on udp://127.0.0.1:{port}" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("wait", ["-1", "nan", "inf"])
def test_live_refuses_a_bad_wait(tmp_path, capsys, wait):
    argv = ["live", "paper_planar2dof_tuned", "--human", "udp://127.0.0.1:0", "--wait", wait]
    assert cli([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert f"--wait must be a finite number of seconds >= 0, got {float(wait)!r}" in err
    assert "Traceback" not in err and not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("live.senders=[localhost]", "live.senders[0]: must be a numeric IPv4 address"),
        ("live.queue_size=0", "live.queue_size"),
        ("live.max_human_speed=-1", "live.max_human_speed"),
    ],
)
def test_live_refuses_bad_live_settings(tmp_path, capsys, setting, message):
    argv = ["live", "paper_planar2dof_tuned", "--human", "udp://127.0.0.1:0"]
    assert cli([*argv, "--set", setting, "--out", str(tmp_path / "run")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--to", "127.0.0.1"], "--to must be HOST:PORT"),
        (["--to", "127.0.0.1:x"], "--to: the port must be an integer in 0..65535, got 'x'"),
        (["--to", "127.0.0.1:9", "--loss", "1.5"], "--loss must be a fraction in [0, 1], got 1.5"),
        (["--to", "127.0.0.1:9", "--jitter", "-0.1"], "--jitter must be a finite number"),
        (["--to", "127.0.0.1:9", "--rate", "0"], "--rate must be a finite number of Hz > 0"),
        (["--to", "127.0.0.1:9", "--lead-in", "nan"], "--lead-in must be a finite number"),
    ],
)
def test_stream_refuses_bad_flags(capsys, flags, message):
    assert cli(["stream", "paper_planar2dof_tuned", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
