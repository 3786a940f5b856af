"""``die_with_parent``: the kernel stops a child whose parent was killed outright (SIGKILL)."""

from __future__ import annotations

import subprocess
import sys

from harness import wait_until
from leftovers import new_tag, tagged

# A parent that starts a long-lived child bound to its life, says the child's pid, and waits.
PARENT = """
import subprocess, sys, time
from seiko.services.parent_death import die_with_parent
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"], preexec_fn=die_with_parent(),
                         start_new_session=True)
print(child.pid, flush=True)
time.sleep(300)
"""


def test_a_child_dies_with_its_killed_parent():
    env = new_tag()
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True, env=env)
    try:
        child = int(parent.stdout.readline())
        assert child in tagged(env)
        parent.kill()
        parent.wait(10)
        assert wait_until(lambda: child not in tagged(env), timeout=30.0, period=0.05)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for pid in tagged(env):  # only if the test failed: ours, by pid
            subprocess.run(["kill", "-KILL", str(pid)], check=False)
