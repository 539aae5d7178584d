"""The trainer ends when the engine that started it is gone (engine_watch)."""

import os
import subprocess
import sys
import time

from retake_train.engine_watch import exit_with_engine


def test_no_watch_without_an_engine(monkeypatch):
    monkeypatch.delenv("RETAKE_ENGINE_PID", raising=False)
    assert not exit_with_engine()
    monkeypatch.setenv("RETAKE_ENGINE_PID", "not-a-pid")
    assert not exit_with_engine()


def test_a_child_stops_when_its_engine_is_killed():
    # engine: a sleeping process; child: waits with the watch on, would sleep 60 s.
    engine = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    code = ("import time; from retake_train.engine_watch import exit_with_engine; "
            "assert exit_with_engine(0.1); time.sleep(60)")
    src = os.path.join(os.path.dirname(__file__), "..", "src")
    path = os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, RETAKE_ENGINE_PID=str(engine.pid), PYTHONPATH=path)
    child = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE)
    time.sleep(1.0)
    assert child.poll() is None, "the child runs while its engine does"
    engine.kill()
    engine.wait()
    t = time.monotonic()
    rc = child.wait(timeout=10)
    assert rc == 1 and time.monotonic() - t < 5
    assert b"is gone" in child.stderr.read()
