"""The device link against replays and floods, in this process: real UDP sockets on loopback, the real
adapters, the body link of the emulators and the nonce store; every loop here stops by itself.

(The same against emulator processes and a live HIL trial: tests/test_hil.py.)
"""
from __future__ import annotations

import gc
import os
import socket
import threading
import time
from pathlib import Path

import pytest
from conftest import log_case

from hardware import protocol as P
from hardware.body_link import BodyReceiver, BodySender
from hardware.person import EmulatedPerson
from hardware.udp import LISA_STATUS, LisaUdp
from orchestrator.core.component import ComponentError

KEY_HEX = os.urandom(32).hex()
KEY = bytes.fromhex(KEY_HEX)
OTHER_KEY = os.urandom(32)


@pytest.fixture(autouse=True)
def link_key(monkeypatch, tmp_path):
    monkeypatch.setenv(P.KEY_ENV, KEY_HEX)
    monkeypatch.setenv(P.STATE_DIR_ENV, str(tmp_path / "state"))


def until(condition, timeout: float = 3.0, poll=None) -> bool:
    """Poll (calling ``poll`` first each time) until ``condition()`` or ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if poll is not None:
            poll()
        if condition():
            return True
        time.sleep(0.001)
    return False


def udp(host: str = "127.0.0.1") -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    s.setblocking(False)
    return s


# --- bounded work per pass ---------------------------------------------------------------------------
def test_one_pass_stops_at_the_budget():
    rx, tx = udp(), udp("127.0.0.2")
    for _ in range(150):
        tx.sendto(b"not a packet at all, junk " * 2, rx.getsockname())
    time.sleep(0.05)
    rejected = P.Rejections()
    assert list(P.datagrams(rx, rejected)) == []
    assert rejected.malformed == P.DRAIN_BUDGET            # this pass: the budget, no more
    list(P.datagrams(rx, rejected))
    list(P.datagrams(rx, rejected))
    assert rejected.malformed == 150                       # the next passes: the rest, each once
    rx.close(), tx.close()


def test_the_person_watches_at_most_the_budget_of_a_flooded_feed():
    eyes, tx = udp(), udp("127.0.0.2")
    person = EmulatedPerson(1e-3, eyes=eyes)
    for _ in range(100):
        tx.sendto(b"forged frame", eyes.getsockname())
    time.sleep(0.05)
    person.watch(16)
    assert person.bad_frames == 16
    person.watch(1000)
    assert person.bad_frames == 100
    eyes.close(), tx.close()


# --- the nonce store -------------------------------------------------------------------------------------
def test_the_nonce_store_outlives_its_process_and_forgets_only_what_is_out_of_the_window(tmp_path):
    path = tmp_path / "nonces.txt"
    now = time.time_ns()
    first = P.NonceStore(path)
    first.add("a" * 32, now)
    first.add("b" * 32, now - int(100e9))             # stamped 100 s ago: out of the 30 s window
    other = P.NonceStore(path)                        # another process, or the next one after a restart
    assert other.seen_before("a" * 32) and not other.seen_before("c" * 32)
    assert not other.seen_before("b" * 32)
    other.add("c" * 32, now)
    assert first.seen_before("c" * 32)                # what the other took, this one refuses too
    assert "b" * 32 not in path.read_text()           # dropped from the file when the next one started
    assert (path.stat().st_mode & 0o777) == 0o600


def test_a_nonce_store_that_cannot_be_written_is_an_error_naming_it(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(P.NonceStoreError, match=str(blocker)):
        P.NonceStore(blocker / "nonces.txt")


def test_an_open_out_of_the_clock_window_is_refused_with_the_reason():
    config = {"nonce": P.new_nonce()}
    store = P.NonceStore(P.state_dir() / "x.txt")
    for offset_s, word in ((-40, "old"), (40, "ahead")):
        stamp = time.time_ns() + int(offset_s * 1e9)
        pkt = P.decode(P.encode_json(P.OPEN, P.LISA, 0, 1, 1, config, KEY, stamp_ns=stamp))
        category, reason = P.open_refusal(pkt, config, store)
        assert category == "stale" and word in reason and "NTP" in reason
    pkt = P.decode(P.encode_json(P.OPEN, P.LISA, 0, 1, 1, config, KEY))
    assert P.open_refusal(pkt, config, store) is None
    store.add(config["nonce"], pkt.stamp_ns)
    assert "replay" in P.open_refusal(pkt, config, store)[1]


# --- the person's feet: a session of their own ----------------------------------------------------------
class BodyLink:
    """The two ends of the body link in this process, polled by hand."""

    def __init__(self, store: Path) -> None:
        self.events: list[dict] = []
        self.plate_sock = udp()
        self.store = store
        self.plate = BodyReceiver(self.plate_sock, KEY, P.NonceStore(store), self.log)
        self.lisa = BodySender(KEY, self.plate_sock.getsockname(), self.log)

    def log(self, event: str, **fields) -> None:
        self.events.append({"event": event, **fields})

    def poll(self) -> None:
        now = time.perf_counter_ns()
        self.plate.poll(now)
        self.lisa.poll(now)

    def open(self) -> None:
        self.lisa.open(time.perf_counter_ns())
        assert until(lambda: self.lisa.state == "open", poll=self.poll), self.events

    def body(self, cop: float, n: int = 1) -> list[bytes]:
        """n BODY packets as the LISA emulator sends them; their bytes (what an eavesdropper captures)."""
        sent = []
        for _ in range(n):
            before = self.lisa.seq
            assert self.lisa.send((1.0, cop, 0.0, 0.0, -700.0))
            sent.append(P.encode_floats(P.BODY, P.PERSON, 0, self.lisa.session, before + 1,
                                        (1.0, cop, 0.0, 0.0, -700.0), self.lisa.session_key))
        until(lambda: False, 0.02, poll=self.poll)
        return sent

    def close(self) -> None:
        for s in (self.plate_sock, self.lisa.sock):
            s.close()


@pytest.fixture
def body_link(tmp_path):
    link = BodyLink(tmp_path / "person.txt")
    yield link
    link.close()


def test_body_packets_are_taken_in_their_session_only_and_once(body_link):
    link = body_link
    link.open()
    captured = link.body(0.05, 20)
    assert link.plate.taken == 20 and link.plate.contact[0] == 0.05
    attacker = udp()
    for data in captured:                                   # the same session, the same bytes again
        attacker.sendto(data, link.plate_sock.getsockname())
    old_style = P.encode_floats(P.BODY, P.PERSON, 0, 0, 1, (1.0, 0.25, 0.0, 0.0, -700.0), KEY)
    attacker.sendto(old_style, link.plate_sock.getsockname())    # protocol 2's BODY, tagged with the link key
    until(lambda: False, 0.05, poll=link.poll)
    log_case("20 captured BODY packets and one of protocol 2 replayed from another address", "BodyReceiver",
             "none taken (21 foreign)", f"{link.plate.taken - 20} taken ({link.plate.rejected.foreign} foreign)", "")
    assert link.plate.taken == 20 and link.plate.rejected.foreign == 21        # not from the session's sender
    # The sender itself replaying (as a sender spoofing its address would): stale, by number.
    for data in captured:
        link.lisa.sock.sendto(data, link.plate_sock.getsockname())
    link.lisa.sock.sendto(old_style, link.plate_sock.getsockname())
    until(lambda: False, 0.05, poll=link.poll)
    log_case("the same 20 BODY packets replayed from the sender's own address", "BodyReceiver",
             "none taken (20 stale)", f"{link.plate.taken - 20} taken ({link.plate.rejected.stale} stale)", "")
    assert link.plate.taken == 20 and link.plate.rejected.stale == 20
    assert link.plate.rejected.reasons.get("session") == 1
    # A new session (the LISA emulator restarted, a new trial): the old session's packets are worth nothing.
    link.lisa.close()
    link.open()
    link.body(0.01, 3)
    for data in captured:
        link.lisa.sock.sendto(data, link.plate_sock.getsockname())
    until(lambda: False, 0.05, poll=link.poll)
    log_case("the old session's BODY packets replayed into a new session", "BodyReceiver",
             "none taken; CoP stays the new session's 0.01", f"{link.plate.taken - 23} taken; CoP "
             f"{link.plate.contact[0]}", "")
    assert link.plate.taken == 23 and link.plate.contact[0] == 0.01
    attacker.close()


def test_a_body_open_does_not_replace_a_body_session_in_use_and_a_replayed_one_is_refused(body_link, tmp_path):
    link = body_link
    link.open()
    link.body(0.05, 5)
    other = BodySender(KEY, link.plate_sock.getsockname(), link.log)       # a second sender, with the key
    other.open(time.perf_counter_ns())
    assert until(lambda: any(e["event"] == "body_refused" for e in link.events),
                 poll=lambda: (link.poll(), other.poll(time.perf_counter_ns())))
    assert "busy" in [e for e in link.events if e["event"] == "body_refused"][0]["reason"]
    assert other.state == "opening" and link.plate.peer == link.lisa.sock.getsockname()
    link.body(0.04, 1)
    assert link.plate.taken == 6
    # The first sender ends its session: the second one's next OPEN (sent every 100 ms) is taken.
    link.lisa.close()
    assert until(lambda: other.state == "open", poll=lambda: (link.poll(), other.poll(time.perf_counter_ns())))
    other.close()
    # The OPEN replayed, to this plate and to the next one that starts with the same store.
    taken = set(P.NonceStore(link.store).seen)
    assert len(taken) == 2                                  # two body sessions, two nonces kept
    nonce = sorted(taken)[0]
    replay = P.encode_json(P.OPEN, P.PERSON, 0, 77, 1, {"protocol": P.VERSION, "device": "person", "nonce": nonce}, KEY)
    restarted = BodyReceiver(link.plate_sock, KEY, P.NonceStore(link.store), link.log)
    attacker = udp()
    attacker.sendto(replay, link.plate_sock.getsockname())
    until(lambda: False, 0.05, poll=lambda: restarted.poll(time.perf_counter_ns()))
    answer = P.decode(attacker.recv(P.MAX_PACKET))
    log_case("a body OPEN replayed to a receiver restarted on the same nonce store", "BodyReceiver",
             "refused (replay), no session", f"{P.KIND_NAMES.get(answer.kind, answer.kind)}, peer {restarted.peer}",
             answer.json().get("reason", ""))
    assert restarted.peer is None and restarted.rejected.stale == 1
    assert answer.kind == P.REFUSED and P.authentic(answer, KEY) and "replay" in answer.json()["reason"]
    attacker.close()
    other.sock.close()


# --- the host's adapter against a device that the test plays --------------------------------------------
class ScriptedDevice:
    """A device on loopback, in a thread for a bounded time: answers each OPEN as ``answer`` says
    (``opened``, ``silent``, ``other-key``); the test then sends what it likes from the device's address."""

    def __init__(self, answer: str = "opened") -> None:
        self.sock = udp()
        self.address = self.sock.getsockname()
        self.answer = answer
        self.host = None
        self.session = 0
        self.session_key = b""
        self.seq = 1
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        deadline = time.monotonic() + 10
        while not self._stop.is_set() and time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(P.MAX_PACKET)
            except BlockingIOError:
                time.sleep(0.001)
                continue
            pkt = P.decode(data)
            if pkt.kind != P.OPEN or self.answer == "silent":
                continue
            key = KEY if self.answer == "opened" else OTHER_KEY
            nonce = P.new_nonce()
            self.session_key = P.session_key(key, pkt.json()["nonce"], nonce, pkt.session)
            self.host, self.session = addr, pkt.session
            self.sock.sendto(P.encode_json(P.OPENED, P.LISA, 0, pkt.session, 1,
                                           {"nonce": nonce, "status": [0.0] * 6}, self.session_key), addr)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def send(self, kind: int, seq: int, values=None, json_value=None) -> bytes:
        if json_value is not None:
            data = P.encode_json(kind, P.LISA, 0, self.session, seq, json_value, self.session_key)
        else:
            data = P.encode_floats(kind, P.LISA, 0, self.session, seq, values, self.session_key)
        self.sock.sendto(data, self.host)
        return data


def _lisa(port: int, **options) -> LisaUdp:
    a = LisaUdp("lisa", host="127.0.0.1", port=port, silence_ms=5000, deadline_ms=5000, **options)
    a.setup(0.0, 1e-3)
    return a


def test_the_host_takes_status_close_and_refused_only_numbered_above_the_last():
    device = ScriptedDevice()
    a = _lisa(device.address[1])
    try:
        a.enter_initialization()
        device.stop()
        a.bind(["force_cmd"], list(LISA_STATUS))
        status = device.send(P.STATUS, 2, [1.0, 5.0, 5.0, 0.0, 5.0, 0.5])
        time.sleep(0.02)
        a.advance(0.0, 1e-3)
        assert a.values["force"] == 5.0 and a.statuses == 1
        device.sock.sendto(status, device.host)                   # replayed from the device's own address
        device.send(P.CLOSE, 2, json_value={"reason": "replayed end"})
        device.send(P.REFUSED, 1, json_value={"reason": "replayed refusal"})
        time.sleep(0.02)
        a.advance(1e-3, 1e-3)                                     # none of them ends or changes anything
        log_case("a replayed STATUS, CLOSE and REFUSED from the device's address", "LisaUdp (the host)",
                 "none taken (3 stale)", f"{a.statuses - 1} taken ({a.rejected.stale} stale)", "")
        assert a.statuses == 1 and a.rejected.stale == 3
        device.send(P.CLOSE, 3, json_value={"reason": "the device ended it"})
        time.sleep(0.02)
        with pytest.raises(ComponentError, match="the device ended it"):
            a.advance(2e-3, 1e-3)
    finally:
        a.close()
        device.sock.close()


@pytest.mark.parametrize("answer,words", [
    ("silent", ["though something listens on that port", "link key most likely differs"]),
    ("other-key", ["answered, but not with this host's link key", "different keys"]),
    ("closed", ["nothing listens on that port", "teleop emulate lisa"]),
])
def test_an_open_without_an_answer_says_why_as_far_as_the_host_can_tell(answer, words):
    if answer == "closed":
        s = udp()
        port = s.getsockname()[1]
        s.close()
        device = None
    else:
        device = ScriptedDevice(answer)
        port = device.address[1]
    a = _lisa(port, open_timeout_s=0.4)
    try:
        with pytest.raises(ComponentError) as e:
            a.enter_initialization()
    finally:
        a.close()
        if device is not None:
            device.stop()
            device.sock.close()
    log_case(f"an OPEN to a device that is {answer}", "LisaUdp.enter_initialization",
             "ComponentError: " + "; ".join(words), "ComponentError", str(e.value).splitlines()[0])
    for w in words:
        assert w in str(e.value), str(e.value)
    assert "docs/HIL.md" in str(e.value) or answer == "closed"


# --- an emulator in this process -----------------------------------------------------------------------
def test_a_session_opened_and_never_commanded_is_closed_safe_and_the_device_is_free_again(monkeypatch):
    from hardware.emulate import ForceplateEmulator

    monkeypatch.setenv("TELEOP_RT_PRIORITY", "0")            # this test's thread keeps its scheduling
    events: list[dict] = []
    emulator = ForceplateEmulator(port=0, body=("127.0.0.1", 0), armed_timeout_s=0.3,
                                  log=lambda event, **f: events.append({"event": event, **f}))
    serving = threading.Thread(target=emulator.serve, daemon=True)
    serving.start()
    host, other = udp(), udp()
    try:
        for s in (host, other):
            s.settimeout(3.0)

        def open_from(sock: socket.socket, session: int) -> P.Packet:
            config = {"protocol": P.VERSION, "device": "forceplate", "step": 0.001, "nonce": P.new_nonce(),
                      "parameters": {}}
            sock.sendto(P.encode_json(P.OPEN, P.FORCEPLATE, 0, session, 1, config, KEY), emulator.address)
            return P.decode(sock.recvfrom(P.MAX_PACKET)[0])

        assert open_from(host, 1).kind == P.OPENED
        refused = open_from(other, 2)
        log_case("an OPEN from another host into a session opened, not yet commanded", "ForceplateEmulator",
                 "REFUSED; the open session goes on", P.KIND_NAMES.get(refused.kind, str(refused.kind)),
                 refused.json().get("reason", ""))
        assert refused.kind == P.REFUSED and "opened, not yet started" in refused.json()["reason"]
        assert until(lambda: any(e["event"] == "closed" for e in events), 5.0)
        closed = [e for e in events if e["event"] == "closed"][0]
        assert closed["reason"] == "the host opened the session and never commanded it" and closed["safe"]
        assert open_from(other, 3).kind == P.OPENED                  # free again
    finally:
        emulator.stopping = True
        serving.join(5)
        gc.enable()                                              # serve() turned it off, as in its process
        host.close(), other.close()
        emulator.sock.close(), emulator.feet.close()


def test_the_answer_to_close_counts_the_session_only_and_fits_one_datagram():
    from hardware.emulate import ForceplateEmulator, counts_since

    before = P.Rejections()
    before.count("foreign", "address")
    now = P.Rejections()
    for category, reason in (("foreign", "address"), ("foreign", "address"), ("stale", "seq")):
        now.count(category, reason)
    assert counts_since(now.as_dict(), before.as_dict()) == {
        "malformed": 0, "foreign": 1, "unauthenticated": 0, "stale": 1, "total": 2,
        "reasons": {"address": 1, "seq": 1}}
    emulator = ForceplateEmulator(port=0, body=("127.0.0.1", 0), log=lambda *a, **k: None)
    try:
        emulator.body_rejected_at_open = emulator.body.rejected.as_dict()
        for i in range(300):                   # many reasons, each long: the counts stay, the reasons go
            emulator.rejected.count("malformed", f"a reason that is rather long, number {i}")
        report = emulator._closing_report()
        assert report["rejected"]["total"] == 300 and "reasons" not in report["rejected"]
        assert len(P.encode_json(P.CLOSE, P.FORCEPLATE, 0, 1, 2, report, KEY)) <= P.MAX_PACKET
    finally:
        emulator.sock.close(), emulator.feet.close()


def test_docs_hil_states_the_protocol_version_the_code_speaks():
    """docs/HIL.md called the protocol version 1 when the code spoke 3."""
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "HIL.md").read_text(encoding="utf-8")
    stated = sorted(set(re.findall(r"\bVersion (\d+), one packet per datagram", text)) |
                    set(re.findall(r"the UDP packet format, version (\d+)", text)))
    log_case("docs/HIL.md's protocol version", "docs/HIL.md", f"version {P.VERSION}",
             f"version {', '.join(stated) or 'not stated'}", "")
    assert stated == [str(P.VERSION)], stated
