"""The console script's end (``hsmc_mj.cli.entry.exit_now``): what Python's exit does that a
user sees (the exit status, the threads joined, the ``atexit`` handlers, every byte written
to stdout and stderr), without the interpreter's teardown. Each case is a fresh Python process
whose stdout and stderr are pipes (block-buffered: unflushed text would be lost)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest


def _python(body: str) -> subprocess.CompletedProcess:
    code = "import sys, atexit, threading\nfrom hsmc_mj.cli.entry import exit_now\n" + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("code, status", [(0, 0), (None, 0), (1, 1), (2, 2), (130, 130)])
def test_the_status_and_the_buffered_output_are_those_of_pythons_exit(code, status):
    done = _python(f"""
        atexit.register(lambda: print("atexit ran"))
        sys.stdout.write("x" * 100_000)   # more than a pipe's buffer, no newline
        sys.stderr.write("to stderr")
        exit_now({code!r})
    """)
    assert done.returncode == status
    assert done.stdout == "x" * 100_000 + "atexit ran\n"
    assert done.stderr == "to stderr"


def test_a_message_as_the_code_is_printed_and_is_status_1():
    done = _python('exit_now("error: the file is missing")')
    assert (done.returncode, done.stderr) == (1, "error: the file is missing\n")


def test_a_running_thread_is_waited_for_before_the_handlers():
    # the thread can end only once the exit has begun (Python's exit marks the main thread
    # stopped before it joins the others): an exit that did not wait would lose its line
    done = _python("""
        def work():
            threading.main_thread().join(30)   # returns once the exit has begun
            print("thread done", flush=True)

        atexit.register(lambda: print("atexit ran"))
        threading.Thread(target=work).start()
        exit_now(0)
    """)
    assert done.returncode == 0
    assert done.stdout == "thread done\natexit ran\n"


def test_the_installed_script_ends_with_the_commands_status(cli):
    """The real console script: a bad scenario path is exit 2 with its one-paragraph error, --help exit 0."""
    missing = cli("run", "no-such-scenario.yaml")
    assert missing.returncode == 2
    assert "no-such-scenario.yaml" in missing.stderr and "Traceback" not in missing.stderr
    helped = cli("--help")
    assert helped.returncode == 0 and "Usage" in helped.stdout
