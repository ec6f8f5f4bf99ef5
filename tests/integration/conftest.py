"""A real OpenAI-compatible server (llama-cpp-python's) on a tiny random model, for the session.

The `llama_server` fixture skips its tests when ``llama_cpp`` (the ``llama-cpp-python[server]``
package) or ``gguf`` is not installed, so the default suite passes without them. Set
``REQUIRE_LLAMA_SERVER=1`` (CI does, once it installs them) to turn that skip into a
failure, so a broken install cannot hide behind a skipped test.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:  # pytest's default import mode has put it there already
    sys.path.insert(0, _HERE)

from tiny_model import write_tiny_gguf  # noqa: E402

MODEL_ALIAS = "maconav-tiny-llama"
STARTUP_DEADLINE_S = 60.0
STOP_TIMEOUT_S = 10.0
REQUIRE_ENV = "REQUIRE_LLAMA_SERVER"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "integration: runs against a real local llama-cpp-python server on a tiny random model "
        "(skipped when llama-cpp-python[server] and gguf are not installed)",
    )


@dataclass(frozen=True)
class LlamaServer:
    base_url: str  # e.g. "http://127.0.0.1:PORT/v1"
    model: str
    pid: int
    log_path: Path
    model_path: Path


def _missing_packages() -> list[str]:
    return [m for m in ("llama_cpp", "gguf", "uvicorn", "fastapi", "sse_starlette")
            if importlib.util.find_spec(m) is None]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _log_tail(path: Path, n: int = 40) -> str:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as e:
        return f"<no log: {e}>"
    return "\n".join(lines[-n:])


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM the server by its pid, SIGKILL it after a timeout, and reap it."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=STOP_TIMEOUT_S)


@contextmanager
def running_llama_server(model_path: Path, workdir: Path,
                         command: Callable[[int], list[str]] | None = None,
                         alias: str = MODEL_ALIAS) -> Iterator[LlamaServer]:
    """Start ``python -m llama_cpp.server`` on `model_path` (or ``command(port)``, serving
    model ``alias``), wait for it, stop it at exit.

    Fails the test (with the tail of the server's log) if the server exits during startup
    or does not answer ``GET /v1/models`` within the deadline.
    """
    log_path = workdir / "server.log"
    port = _free_port()
    cmd = command(port) if command is not None else [
        sys.executable, "-m", "llama_cpp.server",
        "--model", str(model_path),
        "--model_alias", alias,
        "--host", "127.0.0.1",
        "--port", str(port),
        "--n_ctx", "2048",
        "--n_threads", "1",
        "--n_threads_batch", "1",
        "--n_gpu_layers", "0",
    ]
    base_url = f"http://127.0.0.1:{port}/v1"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=workdir
        )
    try:
        deadline = time.monotonic() + STARTUP_DEADLINE_S
        while True:
            if proc.poll() is not None:
                pytest.fail(
                    f"llama_cpp.server exited with code {proc.returncode} during startup\n"
                    f"command: {' '.join(cmd)}\nlog tail ({log_path}):\n{_log_tail(log_path)}",
                    pytrace=False,
                )
            try:
                r = httpx.get(f"{base_url}/models", timeout=2.0)
                if r.status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(
                    f"llama_cpp.server did not answer GET /v1/models within "
                    f"{STARTUP_DEADLINE_S:.0f}s\nlog tail ({log_path}):\n{_log_tail(log_path)}",
                    pytrace=False,
                )
            time.sleep(0.1)
        yield LlamaServer(
            base_url=base_url, model=alias, pid=proc.pid,
            log_path=log_path, model_path=model_path,
        )
    finally:
        _stop(proc)
    assert proc.returncode is not None, f"llama_cpp.server (pid {proc.pid}) is still running"
    assert not _pid_alive(proc.pid), f"llama_cpp.server (pid {proc.pid}) is still alive"


def _require_packages() -> None:
    missing = _missing_packages()
    if missing:
        reason = (
            f"llama-cpp-python[server]/gguf not installed (missing modules: {', '.join(missing)}); "
            "pip install 'llama-cpp-python[server]' gguf to run the integration tests"
        )
        if os.environ.get(REQUIRE_ENV) == "1":
            pytest.fail(f"{REQUIRE_ENV}=1 but {reason}", pytrace=False)
        pytest.skip(reason)


@pytest.fixture(scope="session")
def llama_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LlamaServer]:
    """The session's server on the seed-0 tiny model; skips if llama-cpp-python is absent."""
    _require_packages()
    tmp = tmp_path_factory.mktemp("llama_server")
    model_path = write_tiny_gguf(tmp / "tiny-llama.gguf", seed=0)
    with running_llama_server(model_path, tmp) as server:
        yield server


@pytest.fixture(scope="module")
def random_llama_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LlamaServer]:
    """A server on a fully random model (no bias towards short JSON): it runs strings on
    past ``max_tokens`` and writes raw control characters, so replies often fail."""
    _require_packages()
    tmp = tmp_path_factory.mktemp("random_llama_server")
    model_path = write_tiny_gguf(tmp / "random-llama.gguf", seed=1, json_bias=False)
    with running_llama_server(model_path, tmp) as server:
        yield server
