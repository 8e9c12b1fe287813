"""Run a command in its own session; afterwards fail if any process of that session is left
(or listening). Usage: python tests/run_isolated.py -- CMD ARGS..."""

import os
import signal
import subprocess
import sys
import time


def proc_table() -> dict[int, tuple[str, int, int]]:
    """pid -> (state, parent pid, session id) of every process, from /proc."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        table[int(name)] = (fields[0], int(fields[1]), int(fields[3]))
    return table


def session_members(sid: int) -> list[int]:
    return [pid for pid, (state, _, s) in proc_table().items() if state != "Z" and s == sid]


def main() -> int:
    cmd = sys.argv[sys.argv.index("--") + 1 :]
    p = subprocess.Popen(cmd, start_new_session=True)
    rc = p.wait()
    sid = p.pid
    deadline = time.monotonic() + 15
    left = session_members(sid)
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = session_members(sid)
    if left:
        for pid in left:
            try:
                cmdline = open(f"/proc/{pid}/cmdline").read().replace("\0", " ")
            except OSError:
                cmdline = "?"
            print(f"LEAK: process {pid} left by the test run: {cmdline[:200]}", file=sys.stderr)
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return rc or 3
    return rc


if __name__ == "__main__":
    sys.exit(main())
