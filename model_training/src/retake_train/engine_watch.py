"""Training stops when the engine that started it is gone.

`retake train` starts this trainer as a child (directly, or through torchrun) and names
itself in ``RETAKE_ENGINE_PID``. If the engine is killed (``kill -9``, a crash, the editor
closed hard), nothing would stop the child: it would train on for minutes, holding the CPU
or GPU, and write a run nobody installs. A daemon thread checks every half second whether
that process still exists and ends this one when it does not.
"""

from __future__ import annotations

import os
import sys
import threading
import time

ENV = "RETAKE_ENGINE_PID"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def exit_with_engine(poll_s: float = 0.5) -> bool:
    """Start the watch when ``RETAKE_ENGINE_PID`` names a process; whether it started."""
    raw = os.environ.get(ENV, "")
    if not raw.isdigit() or int(raw) <= 1:
        return False
    pid = int(raw)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if not _alive(pid):
                print(f"retake_train: the engine (pid {pid}) is gone, stopping",
                      file=sys.stderr, flush=True)
                os._exit(1)

    threading.Thread(target=watch, name="retake-engine-watch", daemon=True).start()
    return True
