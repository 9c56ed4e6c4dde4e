"""Logs as strict as every other input (issue 26): a row limit counted before the numbers are
read, FIFOs and devices refused before anything opens them (CSV logs, MCAP files, rosbag2
folders), topics named twice refused, and the MCAP profile a fit reads named."""

from __future__ import annotations

import contextlib
import os
import signal
import struct
import time

import pytest

from wmrsim.errors import InputError


@contextlib.contextmanager
def no_hang(seconds: int = 20):
    """Fail (instead of hanging the suite) when the block takes longer than ``seconds``."""
    def boom(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_the_log_row_limit_is_the_input_table_limit():
    from wmrsim.inputs.logs import MAX_LOG_ROWS
    from wmrsim.inputs.signals import MAX_TABLE_ROWS

    assert MAX_LOG_ROWS == MAX_TABLE_ROWS == 100_000


def test_a_300000_row_log_is_refused_quickly_naming_the_limit(tmp_path):
    from wmrsim.inputs.logs import MAX_LOG_ROWS, read_log

    f = tmp_path / "big.csv"
    f.write_text("t,x\n" + "".join(f"{k},{k}\n" for k in range(300_000)))
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=rf"more than {MAX_LOG_ROWS} data rows .*at most "
                                         rf"{MAX_LOG_ROWS} rows"):
        read_log(f)
    assert time.perf_counter() - t0 < 5.0
    # exactly at a limit: read, every row (comments and blank lines are not rows)
    f.write_text("# a comment\nt,x\n" + "".join(f"{k},{k}\n\n" for k in range(50)))
    assert read_log(f, max_rows=50).n == 50
    with pytest.raises(InputError, match="more than 49 data rows"):
        read_log(f, max_rows=49)


def test_a_300000_row_fit_log_exits_2_quickly(tmp_path, capsys):
    from pathlib import Path

    from wmrsim.cli import main

    scn = Path(__file__).resolve().parents[2] / "scenarios" / "fit" / "trailers_reverse.toml"
    f = tmp_path / "big.csv"
    f.write_text("t [s], omega_0 [rad/s], v_0 [m/s], x_2 [m], y_2 [m], theta_2 [rad], "
                 "theta_0 [rad]\n" + "".join(f"{0.01 * k},0,-0.2,0,0,0,0\n"
                                              for k in range(300_000)))
    t0 = time.perf_counter()
    with no_hang(60):
        code = main(["fit", str(scn), "--data", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "more than 100000 data rows" in err and str(f) in err, err
    assert time.perf_counter() - t0 < 30.0
    assert not (tmp_path / "out").exists()


@pytest.fixture
def fifo(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")

    def make(name):
        p = tmp_path / name
        os.mkfifo(p)
        return p

    return make


def test_fifos_and_devices_are_refused_before_opening(tmp_path, fifo):
    from wmrsim.inputs.logs import read_log

    with no_hang():
        with pytest.raises(InputError, match="not a regular file"):
            read_log(fifo("log.csv"))
        if os.path.exists("/dev/zero"):
            with pytest.raises(InputError, match="not a regular file"):
                read_log("/dev/zero")
        with pytest.raises(InputError, match="is a folder"):
            read_log(tmp_path)
        with pytest.raises(InputError, match="file not found"):
            read_log(tmp_path / "nope.csv")


def test_fifo_recordings_are_refused_before_opening(tmp_path, fifo):
    pytest.importorskip("rosbags")
    from wmrsim.inputs.bags import check_recording, read_bag

    with no_hang():
        with pytest.raises(InputError, match=r"fifo\.mcap: is not a regular file"):
            read_bag(fifo("fifo.mcap"), ["/odom"])
        bag = tmp_path / "bag"
        bag.mkdir()
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
        os.mkfifo(bag / "bag_0.mcap")
        with pytest.raises(InputError, match=r"bag_0\.mcap: is not a regular file"):
            read_bag(bag, ["/odom"])
        with pytest.raises(InputError, match=r"bag_0\.mcap: is not a regular file"):
            check_recording(bag)


def test_a_fifo_fit_log_exits_2(tmp_path, fifo, capsys):
    from pathlib import Path

    from wmrsim.cli import main

    scn = Path(__file__).resolve().parents[2] / "scenarios" / "fit" / "trailers_reverse.toml"
    for name in ("log.mcap", "log.csv"):
        f = fifo(name)
        with no_hang():
            code = main(["fit", str(scn), "--data", str(f), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == 2 and str(f) in err and "not a regular file" in err, err


def test_a_topic_named_twice_is_an_error(tmp_path):
    pytest.importorskip("rosbags")
    from wmrsim.inputs.bags import read_bag

    with pytest.raises(InputError, match="'/joint_states' is named twice"):
        read_bag(tmp_path / "x.mcap", ["/odom", "/joint_states", "/joint_states"])


def _mcap_header(profile: str) -> bytes:
    def s(x: str) -> bytes:
        b = x.encode()
        return struct.pack("<I", len(b)) + b

    body = s(profile) + s("test")
    return b"\x89MCAP0\r\n" + bytes([1]) + struct.pack("<Q", len(body)) + body


def test_an_mcap_of_another_profile_says_which_profile_fit_reads(tmp_path):
    pytest.importorskip("rosbags")
    from wmrsim.inputs.bags import mcap_profile, read_bag

    f = tmp_path / "foxglove.mcap"
    f.write_bytes(_mcap_header("") + b"\x00" * 64)
    assert mcap_profile(f) == ""
    with pytest.raises(InputError, match=r"no profile \(JSON channels.*profile 'ros2'.*"
                                         r"export --to rosbag2"):
        read_bag(f, ["/odom"])
    f.write_bytes(_mcap_header("ros1") + b"\x00" * 64)
    assert mcap_profile(f) == "ros1"
    with pytest.raises(InputError, match=r"profile 'ros1'; fit reads ROS 2"):
        read_bag(f, ["/odom"])
    f.write_bytes(b"not an mcap at all")
    assert mcap_profile(f) is None
    with pytest.raises(InputError, match="cannot read the recording"):
        read_bag(f, ["/odom"])


def test_a_reader_error_is_cut_to_its_first_line(tmp_path):
    """A broken metadata.yaml: rosbags' YAML error quotes the file from its second line on."""
    pytest.importorskip("rosbags")
    from wmrsim.inputs.bags import read_bag

    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  secret: hunter2\n"
                                       "  [[[ hunter2\n")
    with pytest.raises(InputError, match="cannot read the recording") as e:
        read_bag(bag, ["/odom"])
    assert "hunter2" not in str(e.value) and "\n" not in str(e.value)
