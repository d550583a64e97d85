"""The demo's gateway config: the shipped one with this run's endpoints, valid TOML."""

from __future__ import annotations

import tomllib
from pathlib import Path

from seaskin_gateway.config_files import demo_config_path
from seaskin_host.topside import toml_out
from seaskin_host.topside.demo import gateway_config
from support import ROOT


def test_toml_writer_round_trips() -> None:
    data = {"a": 1, "b": "x \"q\" \\ é", "c": [1.5, 2.0], "t": {"k": True, "u": {"z": -3}},
            "arr": [{"name": "f0", "node": 0, "sub": {"p": "y"}}, {"name": "f1", "node": 1}],
            "odd key": 0.1}
    assert tomllib.loads(toml_out.dumps(data)) == data


def test_demo_config_points_at_this_runs_endpoints(tmp_path: Path) -> None:
    data, vehicle = gateway_config(demo_config_path(), can_channel="ws://127.0.0.1:1234/",
                                   router="tcp/127.0.0.1:5678", mavlink="udpout:127.0.0.1:9",
                                   model=None, workdir=tmp_path)
    back = tomllib.loads(toml_out.dumps(data))
    assert back["bus"] == {**back["bus"], "interface": "remote",
                           "channel": "ws://127.0.0.1:1234/"}
    assert back["zenoh"]["connect"] == ["tcp/127.0.0.1:5678"]
    assert back["zenoh"]["mode"] == "client"
    assert back["mavlink"]["url"] == "udpout:127.0.0.1:9"
    assert Path(back["model"]["folder"]) == (ROOT / "models").resolve()  # a model per skin
    assert "path" not in back["model"]
    assert vehicle == back["gateway"]["vehicle"]
    assert [f["node"] for f in back["finger"]] == [0, 1, 2]


def test_demo_model_option_is_one_model_for_every_finger(tmp_path: Path) -> None:
    model = ROOT / "models" / "seed7-cnn"
    data, _ = gateway_config(demo_config_path(), can_channel="ws://127.0.0.1:1234/",
                             router="tcp/127.0.0.1:5678", mavlink="udpout:127.0.0.1:9",
                             model=model, workdir=tmp_path)
    assert data["model"]["path"] == str(model.resolve()) and "folder" not in data["model"]


def test_router_config_is_a_loopback_router_without_scouting() -> None:
    import zenoh

    path = ROOT / "deploy" / "zenoh-router.json5"
    conf = zenoh.Config.from_file(str(path))
    assert conf.get_json("mode") == '"router"'
    assert conf.get_json("listen/endpoints") == '["tcp/127.0.0.1:7447"]'
    assert conf.get_json("scouting/multicast/enabled") == "false"


def test_router_config_relays_between_two_clients() -> None:
    import subprocess
    import threading

    from seaskin_gateway.zenoh_conf import client_settings
    from support import free_port, script, stop_process, wait_port

    p = free_port()
    proc = subprocess.Popen([script("seaskin-gateway"), "router", "--zenoh",
                             str(ROOT / "deploy" / "zenoh-router.json5"),
                             "--listen", f"tcp/127.0.0.1:{p}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(p, proc)
        a = client_settings([f"tcp/127.0.0.1:{p}"]).open()
        b = client_settings([f"tcp/127.0.0.1:{p}"]).open()
        got = threading.Event()
        sub = b.declare_subscriber("seaskin/test/**", lambda s: got.set())
        pub = a.declare_publisher("seaskin/test/x")
        for _ in range(50):  # until the subscription has propagated through the router
            pub.put(b"{}")
            if got.wait(0.1):
                break
        assert got.is_set()
        sub.undeclare()
        a.close()
        b.close()
    finally:
        stop_process(proc)


def test_a_taken_default_port_falls_back_to_a_free_one(capsys) -> None:
    import socket

    from seaskin_host.topside.demo import choose_port

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        port = choose_port(None, taken, "dashboard")
        assert port != taken and port > 0
        assert f"port {taken} is taken: dashboard on {port}" in capsys.readouterr().out
        assert choose_port(4321, taken, "dashboard") == 4321  # asked for: as asked


def _time_wait_on(port: int) -> bool:
    """Is a TCP socket of 127.0.0.1:port in TIME-WAIT (state 06 in /proc/net/tcp)?"""
    with open("/proc/net/tcp", encoding="ascii") as f:
        rows = [line.split() for line in f.readlines()[1:]]
    return any(r[1] == f"0100007F:{port:04X}" and r[3] == "06" for r in rows)


def test_a_port_left_in_time_wait_is_still_free_for_the_router() -> None:
    """Back-to-back demos: the last run's connections to 7447 are in TIME-WAIT for a
    minute; the next demo's router must still get the port."""
    import socket
    import subprocess

    from seaskin_host.topside.demo import free_port
    from support import script, stop_process, wait_port

    with socket.socket() as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        client = socket.create_connection(("127.0.0.1", port))
        conn, _ = server.accept()
        conn.close()  # the server side closes first: its end waits in TIME-WAIT
        client.recv(1)
        client.close()
    assert _time_wait_on(port)
    assert free_port(port) == port
    proc = subprocess.Popen([script("seaskin-gateway"), "router", "--listen",
                             f"tcp/127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(port, proc)  # the router binds it, TIME-WAIT or not
    finally:
        stop_process(proc)


def test_the_demo_says_what_its_plain_router_allows(tmp_path: Path) -> None:
    import signal

    from support import script

    from .procs import Proc

    with Proc([script("seaskin-host"), "demo", "--port", "0", "--router-port", "0",
               "--workdir", str(tmp_path)]) as demo:
        router = demo.wait_for(r"demo: zenoh router on (\S+)", 60).group(1)
        line = demo.wait_for(r"demo: the router on .* without access control", 10).string
        assert router in line
        assert all(w in line for w in ("wrench", "overload", "fake vehicle"))
        secured = demo.wait_for(r"demo: .*secured setup", 10).string
        assert "mutual TLS" in secured and "docs/reliability.md" in secured
        demo.popen.send_signal(signal.SIGINT)
        assert demo.popen.wait(30) == 0
