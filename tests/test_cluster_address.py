"""`prefvec train|compare --address` run on an existing Ray cluster: a real head node started (and stopped) here."""

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def accepts_connections(port: int) -> bool:
    """Whether something listens on ``port`` of this host (the connection is closed again)."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1):
            return True
    except OSError:
        return False


def driver_connects(address: str, env: dict[str, str]) -> bool:
    """Whether a Ray driver can join the cluster at ``address`` (tried in a fresh process)."""
    probe = "import sys, ray; ray.init(address=sys.argv[1]); ray.shutdown()"
    try:
        return subprocess.run([sys.executable, "-c", probe, address], capture_output=True, timeout=60,
                              env=env).returncode == 0
    except subprocess.TimeoutExpired:
        return False


def with_token_file(path: Path) -> dict[str, str]:
    """This process's environment, with Ray reading its auth token from ``path`` (a new random one)."""
    path.write_text(secrets.token_hex(32))
    return {**os.environ, "RAY_AUTH_TOKEN_PATH": str(path)}


@pytest.fixture(scope="module")
def head_node():
    """`ray start --head --block` as our own child process; terminating it stops what it started.

    Ray 2.61 turns token authentication on, and `ray start` needs a token it does not make: the
    head gets one of its own in a temporary file, never the user's ~/.ray/auth_token. Yields the
    address, the head process and the environment that holds the token.
    """
    port = free_port()
    temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay < 108 bytes
    env = with_token_file(Path(temp_dir) / "auth_token")
    ray_cli = Path(sys.executable).parent / "ray"
    head = subprocess.Popen(
        [str(ray_cli), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp_dir}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True, env=env,
    )
    address = f"127.0.0.1:{port}"
    # The GCS port opens before the head's node has registered; on a loaded machine a driver that
    # connects in between fails ("No node info found"), so wait until a driver can connect.
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and head.poll() is None:
        if accepts_connections(port) and driver_connects(address, env):
            break
        time.sleep(1.0)
    else:
        head.kill()
        pytest.fail(f"the Ray head node did not come up: {head.stdout.read()[-2000:]}")
    yield address, head, env
    # SIGTERM to `ray start` alone: it drains its node and stops its processes in ~2 s. Sent to the
    # whole group, the GCS dies first and `ray start` waits 30 s for it to drain the node.
    head.terminate()
    try:
        head.wait(timeout=60)
    finally:
        try:
            os.killpg(head.pid, signal.SIGKILL)  # whatever of the group is still there
        except ProcessLookupError:
            pass
    shutil.rmtree(temp_dir, ignore_errors=True)


def test_a_comparison_runs_on_an_existing_cluster_and_leaves_it_running(head_node, tmp_path):
    # `prefvec train --address` goes through the same init_ray(address) as compare; the token
    # test below runs it against this head node.
    address, head, env = head_node
    prefvec = Path(sys.executable).parent / "prefvec"
    # 2 env runners per trial on the cluster's 2 CPUs.
    completed = subprocess.run(
        [str(prefvec), "compare", "--env", "gridworld", "--algos", "dqn", "--seeds", "1", "--episodes", "40",
         "--num-env-runners", "2", "--address", address, "--storage", str(tmp_path / "compare"),
         "--eval-episodes", "5"],
        capture_output=True, text=True, timeout=400, env=env,
    )
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    assert {p.parent.name for p in (tmp_path / "compare").glob("*/*/progress.csv")} == {"dqn_seed0"}
    # It connected to the cluster and did not shut it down.
    assert head.poll() is None and accepts_connections(int(address.split(":")[1]))


def test_a_missing_or_wrong_token_is_a_one_line_error_and_the_cluster_keeps_running(head_node, tmp_path):
    # The same head node as the test above (module scope): starting one costs ~20 s.
    address, head, env = head_node
    prefvec = str(Path(sys.executable).parent / "prefvec")
    no_token = {key: value for key, value in env.items() if key != "RAY_AUTH_TOKEN_PATH"}
    no_token["HOME"] = str(tmp_path / "home")  # no ~/.ray/auth_token there
    other_token = with_token_file(tmp_path / "other_token")
    for command, case_env, says in [("train", no_token, "has none"), ("compare", other_token, "refused")]:
        algo_flag = ["--algo", "dqn"] if command == "train" else ["--algos", "dqn", "--seeds", "1"]
        completed = subprocess.run(
            [prefvec, command, "--env", "gridworld", *algo_flag, "--episodes", "40", "--address", address,
             "--storage", str(tmp_path / command)],
            capture_output=True, text=True, timeout=180, env=case_env,
        )
        assert completed.returncode == 2, completed.stdout[-2000:] + completed.stderr[-2000:]
        error_lines = [line for line in completed.stderr.splitlines() if line.startswith(f"prefvec {command}: error")]
        assert len(error_lines) == 1 and says in error_lines[0] and "ray get-auth-token" in error_lines[0], \
            completed.stderr[-2000:]
        assert "Traceback" not in completed.stderr
    assert head.poll() is None and driver_connects(address, env)
