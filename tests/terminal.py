"""Running a command with its stderr on a pseudo-terminal, as a user's shell does (the
progress bars draw only on a terminal). POSIX only."""

from __future__ import annotations

import os
import subprocess


def run_on_terminal(args: list[str], timeout: float = 60) -> tuple[int, str]:
    """(exit code, everything written to the terminal) of ``args``, with stderr on a
    100-column pseudo-terminal and stdout discarded."""
    import fcntl
    import pty
    import struct
    import termios

    primary, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=secondary)
    os.close(secondary)
    seen = b""
    while True:
        try:
            chunk = os.read(primary, 4096)
        except OSError:  # the terminal closed: the process is gone
            break
        if not chunk:
            break
        seen += chunk
    proc.wait(timeout=timeout)
    os.close(primary)
    return proc.returncode, seen.decode(errors="replace")
