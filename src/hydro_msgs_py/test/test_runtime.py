"""hydro_msgs_py.runtime.guard_teardown: a process whose teardown hangs still exits, with its
code, and says why; one that ends first is not touched."""

from __future__ import annotations

import subprocess
import sys

HANGS = """
import threading
from hydro_msgs_py.runtime import guard_teardown
guard_teardown(3, 0.2)
threading.Event().wait()  # a teardown that never returns
"""

ENDS = """
import sys
from hydro_msgs_py.runtime import guard_teardown
guard_teardown(3, 30.0)
sys.exit(0)
"""


def run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)


def test_a_hung_teardown_exits_with_the_nodes_code_and_says_so():
    out = run(HANGS)
    assert out.returncode == 3
    assert 'teardown did not finish in 0.2 s (the middleware hung): exiting with code 3' in \
        out.stderr


def test_a_process_that_ends_first_keeps_its_own_code():
    out = run(ENDS)
    assert out.returncode == 0 and out.stderr == ''
