"""`liquidlab tracker emulate` as a process: prints its device path, answers, stops on SIGTERM."""

import os
import signal
import subprocess
import sys
import time

import serial

from liquidlab.launch.runner import child_setup

RUN = (
    "import argparse, sys; from liquidlab.tools.verbs import tracker_emulate as v; "
    "p = argparse.ArgumentParser(); v.add_arguments(p); sys.exit(v.main(p.parse_args()))"
)


def start(*args):
    return subprocess.Popen(
        [sys.executable, "-c", RUN, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=child_setup(os.getpid()),
    )


def test_prints_the_device_path_answers_and_stops_on_sigterm():
    proc = start("--path", "still", "--reset-busy", "0.1")
    try:
        path = proc.stdout.readline().strip()
        with serial.Serial(path, 115200, timeout=0.5) as port:
            port.write(b"uP")
            assert port.read(47) == b"01*  30.00   0.00  10.00   0.00   0.00   0.00\r\n"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
        assert not os.path.lexists(path)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def test_duration_ends_it():
    proc = start("--path", "sweep", "--duration", "0.3", "--garbage-every", "0.1")
    try:
        t0 = time.monotonic()
        assert proc.wait(timeout=10) == 0 and time.monotonic() - t0 < 5
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def test_bad_arguments_exit_2_naming_the_argument(tmp_path):
    for args, words in (
        (["--path", str(tmp_path / "nope.toml")], "nope.toml"),
        (["--stations", "3"], "--stations"),
        (["--link", str(tmp_path / "no" / "tty")], "--link"),
    ):
        proc = start(*args)
        try:
            _, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 2 and words in err
