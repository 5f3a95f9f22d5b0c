"""`rig watch --foxglove` against a client of the Foxglove WebSocket protocol written here from
the published spec (github.com/foxglove/ws-protocol, v1 message set, subprotocol
`foxglove.sdk.v1` as the SDK names it): it connects, reads serverInfo and the advertised
channels, subscribes to /rig/state and decodes the binary messageData frames (opcode 1,
subscription id u32, log time u64, JSON payload). Meanwhile a lockstep loop runs on the
in-process bus and publishes its states over iceoryx2 (rig/examples/state_loop.rs): the client
must receive exactly the states `rig watch` received, in order, each equal to the one the loop
published, with the schema of the MCAP channel. A second client that vanishes mid-run (socket
shut, no close frame) must not change the loop: its command digest equals a run nobody watched."""

import json
import os
import re
import signal
import socket
import struct
import subprocess
import threading
import time

import websocket

from conftest import binary


def start_watch(service, *extra, address="127.0.0.1:0"):
    p = subprocess.Popen([binary("rig"), "watch", "--service", service, "--foxglove", address, "--for", "300", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url, ready, p.early = None, False, []
    deadline = time.time() + 60
    while not (url and ready) and time.time() < deadline:
        line = p.stderr.readline()
        p.early.append(line)
        m = re.search(r"Foxglove WebSocket server on (ws://\S+)", line)
        url = m.group(1) if m else url
        ready = ready or "subscribed to" in line
    assert url and ready, "rig watch did not start its Foxglove server within 60 s"
    return p, url


COUNTS = re.compile(r"received (\d+), missed (\d+), daemon restarts (\d+); sent to Foxglove (\d+) "
                    r"\(dropped for slow clients (\d+), server behind (\d+), connections refused (\d+)\)")


def stop_watch_all(p):
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    m = COUNTS.search(out)
    assert m, out
    return [int(x) for x in m.groups()]


def stop_watch(p):
    received, missed, restarts, sent, *_ = stop_watch_all(p)
    return received, missed, restarts, sent


class Client:
    """The protocol, from the spec: text frames are JSON operations, binary frames start with an
    opcode byte."""

    def __init__(self, url):
        self.ws = websocket.create_connection(url, subprotocols=["foxglove.sdk.v1"], timeout=60)
        assert self.ws.getsubprotocol() == "foxglove.sdk.v1"
        self.server_info, self.channels, self.messages = None, {}, []

    def read_until_advertised(self, topic):
        while topic not in {c["topic"] for c in self.channels.values()}:
            self.handle(self.ws.recv_data())
        return next(c for c in self.channels.values() if c["topic"] == topic)

    def handle(self, frame):
        opcode, data = frame
        if opcode == websocket.ABNF.OPCODE_TEXT:
            msg = json.loads(data)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for c in msg["channels"]:
                    self.channels[c["id"]] = c
        elif opcode == websocket.ABNF.OPCODE_BINARY and data[0] == 0x01:
            sub, log_time = struct.unpack_from("<IQ", data, 1)
            self.messages.append((sub, log_time, json.loads(data[13:])))

    def subscribe(self, channel_id, sub_id=1):
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": channel_id}]}))

    def read_until_closed(self):
        try:
            while True:
                self.handle(self.ws.recv_data())
        except (websocket.WebSocketConnectionClosedException, ConnectionError, OSError):
            pass


def run_loop(service, seconds, out, paced=False):
    r = subprocess.run([binary("examples/state_loop"), service, str(seconds), str(out), *(["--paced"] if paced else [])],
                       check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


def peak_rss_mib(pid):
    """VmHWM: the process's peak resident set so far."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


def test_foxglove_client_receives_every_state_the_watcher_got(tmp_path):
    service = f"railrig/test/foxglove/{os.getpid()}"
    watch, url = start_watch(service)
    client = Client(url)
    channel = client.read_until_advertised("/rig/state")
    assert channel["encoding"] == "json" and channel["schemaName"] == "railrig.RigState", channel
    assert channel["schemaEncoding"] == "jsonschema", channel
    schema = json.loads(channel["schema"])
    client.subscribe(channel["id"])
    # The subscription is in effect once the server has it; give it the round trip.
    time.sleep(0.5)
    reader = threading.Thread(target=client.read_until_closed)
    reader.start()
    published = tmp_path / "published.jsonl"
    loop = run_loop(service, 5, published)
    time.sleep(1.0)
    received, missed, restarts, sent = stop_watch(watch)
    reader.join(timeout=60)
    assert not reader.is_alive()
    ours = [json.loads(line) for line in published.read_text().splitlines()]
    got = [m for _, _, m in client.messages]
    print(f"foxglove live: loop published {loop['published']} ({loop['failed']} failed); rig watch received "
          f"{received}, missed {missed}, sent to Foxglove {sent}; the client got {len(got)}")
    assert loop["failed"] == 0 and len(ours) == loop["published"] == 5001, loop
    assert (missed, restarts) == (0, 0) and received == len(ours), (received, missed, restarts)
    assert sent == received and len(got) == sent, (sent, len(got))
    assert all(sub == 1 for sub, _, _ in client.messages)
    assert got == ours, "the client's states differ from the published ones"
    # Every field of RigState, nothing else: the fields of rig log's /rig/state channel (CDR there,
    # JSON here; test_mcap.py checks the CDR side).
    assert set(schema["properties"]) == set(ours[0]) and schema["required"] and schema["additionalProperties"] is False
    times = [t for _, t, _ in client.messages]
    assert times == sorted(times) and times[0] > 1_600_000_000 * 10**9, "log times: wall clock, in order"


def test_a_client_that_vanishes_does_not_disturb_the_loop(tmp_path):
    alone = run_loop(f"railrig/test/foxglove-alone/{os.getpid()}", 5, tmp_path / "alone.jsonl")
    service = f"railrig/test/foxglove-drop/{os.getpid()}"
    watch, url = start_watch(service)
    client = Client(url)
    client.subscribe(client.read_until_advertised("/rig/state")["id"])
    time.sleep(0.5)

    def vanish():
        # Read a little of the stream, then drop the TCP connection without a close frame.
        while len(client.messages) < 500:
            client.handle(client.ws.recv_data())
        client.ws.sock.shutdown(socket.SHUT_RDWR)
        client.ws.sock.close()

    dropper = threading.Thread(target=vanish)
    dropper.start()
    watched = run_loop(service, 5, tmp_path / "watched.jsonl")
    dropper.join(timeout=60)
    received, missed, _, sent = stop_watch(watch)
    print(f"vanishing client: got {len(client.messages)} states before it went; rig watch received {received}, "
          f"sent {sent}; commands digest {watched['commands_digest']} (alone {alone['commands_digest']})")
    assert len(client.messages) >= 500
    assert watched["commands_digest"] == alone["commands_digest"] and watched["ticks"] == alone["ticks"]
    assert watched["failed"] == 0 and missed == 0 and received == watched["published"]


# The bound for `rig watch` with 50 clients that subscribe and never read (docs/daemon.md): the
# per-client queue holds handles of states encoded once, so the clients cost their sockets'
# buffers and tasks, not 50 copies of a backlog.
FIFTY_CLIENTS_RSS_BOUND_MIB = 64


def test_fifty_clients_that_never_read_cost_watch_nothing(tmp_path):
    """50 clients subscribe and never read (the smallest receive buffer the kernel gives), one
    reads at 200 states/s, one reads all; the loop publishes at 1 kHz for 10 s. rig watch misses
    no state, the reading client gets every one, the slow ones lose their oldest states
    (counted; the one that reads is told by status warnings, and what it gets is in order), and
    rig watch's peak RSS stays under the bound. With the SDK's 16 384-message backlog per client
    this was 810 MB and 418 818 missed states of 620 002."""
    service = f"railrig/test/foxglove-slow/{os.getpid()}"
    watch, url = start_watch(service, "--foxglove-max-clients", "52")
    base_mib = peak_rss_mib(watch.pid)
    silent = []
    for _ in range(50):
        c = websocket.WebSocket(sockopt=((socket.SOL_SOCKET, socket.SO_RCVBUF, 4096),))
        c.connect(url, subprotocols=["foxglove.websocket.v1"], timeout=60)
        silent.append(c)
    reader, dawdler = Client(url), Client(url)
    channel = reader.read_until_advertised("/rig/state")
    dawdler.read_until_advertised("/rig/state")
    reader.subscribe(channel["id"])
    dawdler.subscribe(channel["id"], sub_id=7)
    for c in silent:
        c.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": channel["id"]}]}))
    time.sleep(0.5)
    warnings = []

    def dawdle():
        try:
            while True:
                opcode, data = dawdler.ws.recv_data()
                if opcode == websocket.ABNF.OPCODE_TEXT and json.loads(data).get("op") == "status":
                    warnings.append(json.loads(data))
                else:
                    dawdler.handle((opcode, data))
                time.sleep(0.005)
        except (websocket.WebSocketConnectionClosedException, ConnectionError, OSError):
            pass

    threads = [threading.Thread(target=reader.read_until_closed), threading.Thread(target=dawdle)]
    for t in threads:
        t.start()
    loop = run_loop(service, 10, tmp_path / "published.jsonl", paced=True)
    time.sleep(1.5)
    peak_mib = peak_rss_mib(watch.pid)
    received, missed, restarts, sent, dropped, behind, refused = stop_watch_all(watch)
    for t in threads:
        t.join(timeout=60)
    for c in silent:
        c.close()
    cycles = [m["cycle"] for _, _, m in dawdler.messages]
    print(f"50 silent clients and one at 200/s, 1 kHz for 10 s: published {loop['published']}; rig watch received "
          f"{received}, missed {missed}, sent {sent}, dropped for slow clients {dropped}, behind {behind}; the reading "
          f"client got {len(reader.messages)}, the one at 200/s {len(cycles)} with {len(warnings)} warnings; "
          f"peak RSS {peak_mib:.1f} MiB (at start {base_mib:.1f})")
    assert loop["failed"] == 0 and loop["published"] == 10_001, loop
    assert (missed, restarts, behind, refused) == (0, 0, 0, 0), (missed, restarts, behind, refused)
    assert received == loop["published"] and sent == received
    assert len(reader.messages) == sent, "a client that reads loses nothing to the slow ones"
    assert dropped > 50 * 5_000, f"the silent clients lost their oldest states: {dropped}"
    assert all(sub == 7 for sub, _, _ in dawdler.messages), "its own subscription ID"
    assert cycles == sorted(cycles) and len(set(cycles)) == len(cycles), "what a slow client gets is in order"
    assert 1_000 < len(cycles) < sent, len(cycles)
    assert warnings and all(w["level"] == 1 and "states dropped for this client" in w["message"] for w in warnings)
    assert peak_mib < FIFTY_CLIENTS_RSS_BOUND_MIB, f"peak RSS {peak_mib:.1f} MiB"


def test_connections_beyond_the_limit_are_refused_with_the_reason():
    service = f"railrig/test/foxglove-limit/{os.getpid()}"
    watch, url = start_watch(service, "--foxglove-max-clients", "2")
    kept = [Client(url), Client(url)]
    for k in kept:
        k.read_until_advertised("/rig/state")
    try:
        websocket.create_connection(url, subprotocols=["foxglove.sdk.v1"], timeout=10)
        raise AssertionError("a third client was accepted")
    except websocket.WebSocketBadStatusException as e:
        assert e.status_code == 503, e
        assert b"connection limit reached (2 clients" in (e.resp_body or b""), e.resp_body
    # A slot freed is a slot again.
    kept.pop().ws.close()
    time.sleep(0.5)
    Client(url).read_until_advertised("/rig/state")
    *_, refused = stop_watch_all(watch)
    assert refused == 1


def test_binding_beyond_loopback_needs_allow_remote():
    r = subprocess.run([binary("rig"), "watch", "--foxglove", "0.0.0.0:0", "--for", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--allow-remote" in r.stderr and "no authentication" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    service = f"railrig/test/foxglove-remote/{os.getpid()}"
    watch, url = start_watch(service, "--allow-remote", address="0.0.0.0:0")
    Client(url.replace("0.0.0.0", "127.0.0.1")).read_until_advertised("/rig/state")
    watch.send_signal(signal.SIGINT)
    _, err = watch.communicate(timeout=60)
    err = "".join(watch.early) + err
    assert "warning: serving 0.0.0.0:0 beyond this machine" in err and "no authentication" in err, err
