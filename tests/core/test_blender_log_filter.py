"""The demo's quiet output: Blender's log lines (5.x, written from C to descriptor 1) are kept off stdout
by their format; everything else arrives unchanged and in order."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ingress_addon.cli._progress import BLENDER_LOG_LINE

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("line", [
    '00:00.042  color_management | Using config from OCIO: "/x/config.ocio"',
    '00:01.731  blend            | Read blend: "/tmp/a.blend"',
    "00:00.737  gpu.vulkan       | WARNING Unable to initialize a Vulkan 1.1 instance.",
    "123:04.567  render | Saved: '/tmp/r.png'",
    "1:02:03.004  some_new_area_name_longer_than_the_column | a message nobody has seen yet",
])
def test_blender_log_lines_are_recognised_by_their_format(line):
    assert BLENDER_LOG_LINE.match(line)


@pytest.mark.parametrize("line", [
    "demo: import: 16/16 (100%) 3.1 s",
    "Info: Saved as \"x.blend\"",
    "12:30 meeting | not a log line",  # no milliseconds
    "demo: 00:00.042  color_management | quoted inside a line of ours",
])
def test_other_lines_are_not(line):
    assert not BLENDER_LOG_LINE.match(line)


def test_filter_drops_info_lines_sends_warnings_to_stderr_and_keeps_the_rest_in_order():
    # A child process whose descriptor 1 is a pipe, as under the test command; os.write stands in
    # for Blender's C-level writes, print for the demo's own lines.
    script = textwrap.dedent("""
        import os, sys, time
        from ingress_addon.cli._progress import blender_log_filter
        with blender_log_filter():
            print("demo: one", flush=True)
            os.write(1, b'00:00.025  color_management | Using config from OCIO: "c.ocio"\\n')
            print("demo: two", flush=True)
            os.write(1, b"00:00.737  gpu.vulkan       | WARNING Unable to initialize Vulkan\\n")
            os.write(1, b"\\rdemo: progress 1/2")
            time.sleep(0.5)
            os.write(1, b"\\rdemo: progress 2/2\\n00:01.000  blend | Read blend\\ntail without newline")
        print("demo: after")
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode()
    assert proc.stdout.decode() == ("demo: one\ndemo: two\n\rdemo: progress 1/2\rdemo: progress 2/2\n"
                                    "tail without newlinedemo: after\n")
    assert proc.stderr.decode() == "00:00.737  gpu.vulkan       | WARNING Unable to initialize Vulkan\n"
