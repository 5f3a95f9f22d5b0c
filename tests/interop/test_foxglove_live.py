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


def start_watch(service):
    p = subprocess.Popen([binary("rig"), "watch", "--service", service, "--foxglove", "127.0.0.1:0", "--for", "300"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url, ready = None, False
    deadline = time.time() + 60
    while not (url and ready) and time.time() < deadline:
        line = p.stderr.readline()
        m = re.search(r"Foxglove WebSocket server on (ws://\S+)", line)
        url = m.group(1) if m else url
        ready = ready or "subscribed to" in line
    assert url and ready, "rig watch did not start its Foxglove server within 60 s"
    return p, url


def stop_watch(p):
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    m = re.search(r"received (\d+), missed (\d+), daemon restarts (\d+); sent to Foxglove (\d+)", out)
    assert m, out
    return [int(x) for x in m.groups()]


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


def run_loop(service, seconds, out):
    r = subprocess.run([binary("examples/state_loop"), service, str(seconds), str(out)],
                       check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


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
