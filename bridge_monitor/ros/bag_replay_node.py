"""``bag_replay``: republish a bag's recorded CDR bytes with the original timing (like ``ros2 bag play``).

Reads MCAP and sqlite3 bags (``bridge_monitor.rosbag_io``), publishes every message's bytes
unchanged on its recorded topic (relative topics resolve in the node's namespace; ``remap_prefix``
puts a namespace in front of every topic but ``/clock``), paced by bag time / ``rate``. Exits 0
when done unless ``loop``; a damaged bag is replayed as far as it is readable, then the node
says where it stopped and exits 2. Services ``~/pause``, ``~/resume``, ``~/toggle_paused``
(std_srvs/Trigger).
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from bridge_monitor.msgs import sensors as messages
from bridge_monitor.ros import follow
from bridge_monitor.ros import qos as graph_qos
from bridge_monitor.ros.message_types import message_class
from bridge_monitor.ros.pacing import Pacer
from bridge_monitor.ros.params import Spec, StartupError, declare, guard, usage
from bridge_monitor.ros.runtime import Runner, run_main
from bridge_monitor.rosbag_io import UnknownMessageTypeError, open_bag

EXE = "bag_replay"
#: Bags with at most this many messages are read into memory before playing (about 0.3 kB each).
PRELOAD_MAX = 1_000_000
#: A vehicle sensor topic (any namespace): what ``wait_for_subscribers:=-1`` waits for.
_SENSOR_TOPIC = follow.SENSOR_TOPIC


def _nonempty(v):
    return None if str(v).strip() else "bag must name a bag directory or a .mcap/.db3 file"


SPECS = [
    Spec("bag", "", "bag directory or .mcap/.db3 file to replay", read_only=True, check=_nonempty),
    Spec("rate", 1.0, "playback speed factor (2.0 = twice real time); may be changed while playing", 0.01, 1000.0),
    Spec("loop", False, "replay again from the start when the bag ends (never exits)", read_only=True),
    Spec("start_offset", 0.0, "skip this much bag time [s] from the bag's first message", 0.0, 1e9, read_only=True),
    Spec("delay", 0.0, "wall time [s] to wait before playing (lets subscribers discover the publishers)",
         0.0, 3600.0, read_only=True),
    Spec("topics", "", "comma-separated recorded topics to replay; empty = all", read_only=True),
    Spec("remap_prefix", "", "namespace put in front of every topic except /clock (e.g. convoy_a)", read_only=True),
    Spec("clock", False, "publish /clock from bag time (the recorded /clock is then not replayed)", read_only=True),
    Spec("clock_frequency", 0.0, "generated /clock rate [Hz of bag time]; 0 = at every new bag stamp",
         0.0, 1e6, read_only=True),
    Spec("start_paused", False, "start paused; call ~/resume or ~/toggle_paused to play", read_only=True),
    Spec("vehicle_count", 0, "expected convoy size in the bag; 0 = do not check", 0, 1000, read_only=True),
    Spec("wait_for_subscribers", -1, "before playing, wait until every replayed topic has this many subscribers; "
         "-1 = one on every vehicle sensor topic (the sync node's inputs; not /clock); 0 = play at once",
         -1, 1000, read_only=True),
    Spec("wait_timeout", 30.0, "longest wait [s] for wait_for_subscribers", 0.0, 3600.0, read_only=True),
    Spec("wait_acked_timeout", 30.0, "at the end, wait at most this long [s] until every reliable subscriber has "
         "acknowledged every message", 0.0, 3600.0, read_only=True),
    Spec("linger", 1.0, "wall time [s] the node stays up after the last message (reliable delivery)",
         0.0, 600.0, read_only=True),
    Spec("qos", "recorded", "publisher QoS: the bag's recorded offered profiles, reliable or sensor_data",
         choices=("recorded", "reliable", "sensor_data"), read_only=True),
    *follow.specs("playing", " behind remap_prefix"),
    Spec("progress_period", 2.0, "wall time [s] between progress log lines", 0.1, 3600.0, read_only=True),
]  # fmt: skip

TOPICS = """  every recorded topic (resolved in the node namespace, behind remap_prefix); /clock with clock:=true
  sub /diagnostics (the followed sync node's received_<kind> counts; follow:=none: none)
services: ~/pause, ~/resume, ~/toggle_paused (std_srvs/Trigger)"""
HELP = usage(EXE, "Republish a rosbag2 bag (MCAP or sqlite3) with its original timing; exits 0 when done.", SPECS,
             TOPICS)


def _profile(q) -> QoSProfile:
    """rosbags Qos -> rclpy QoSProfile (reliability, durability, history, depth)."""
    rel = {1: ReliabilityPolicy.RELIABLE, 2: ReliabilityPolicy.BEST_EFFORT}.get(q.reliability.value)
    dur = {1: DurabilityPolicy.TRANSIENT_LOCAL, 2: DurabilityPolicy.VOLATILE}.get(q.durability.value)
    keep_all = q.history.value == 2
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=max(int(q.depth), graph_qos.SENSOR_DEPTH),  # a deep history: a slow reader loses nothing
        reliability=rel or ReliabilityPolicy.RELIABLE,
        durability=dur or DurabilityPolicy.VOLATILE,
    )


def _replay_clock_qos() -> QoSProfile:
    """``/clock`` as the replay publishes it: reliable with a sensor topic's deep history, not the graph's 10.

    The writer counts a subscriber as matched before that reader has matched the writer (discovery runs both
    ways); what it sends meanwhile the reader discards and repairs later from the writer's history. With 10
    kept, a replay at 1 kHz lost a recorder's first 363 /clock messages in a loaded CI run (the sensor topics'
    deep histories lost none)."""
    return graph_qos.clock_qos(graph_qos.SENSOR_DEPTH)


def output_topic(topic: str, prefix: str) -> str:
    """Recorded topic -> published name: /clock stays; others get ``prefix/`` in front."""
    if topic == messages.CLOCK_TOPIC or not prefix.strip("/"):
        return topic
    head = "/" if prefix.startswith("/") else ""
    return f"{head}{prefix.strip('/')}/{topic.lstrip('/')}"


class BagReplay:
    runner: Runner  # set by _play before playback: the loop hands it the time between messages
    """The node and its playback loop (``play`` runs in the main thread; services in the executor)."""

    def __init__(self):
        from rclpy.node import Node

        self.node = node = Node("bag_replay")
        p = declare(node, SPECS)
        self.p = p
        self.pacer = Pacer(p["rate"])
        self.bag = open_bag(p["bag"])
        bag = self.bag
        if p["vehicle_count"]:
            bag.convoy(p["vehicle_count"])
        wanted = [t.strip() for t in p["topics"].split(",") if t.strip()]
        unknown = [t for t in wanted if t not in bag.topics]
        if unknown:
            raise StartupError(f"topics: the bag has no topic {', '.join(unknown)}")
        selected = wanted or list(bag.topics)
        if p["clock"]:
            selected = [t for t in selected if t != messages.CLOCK_TOPIC]
        if not selected:
            raise StartupError(f"{bag.path}: nothing to replay")
        self.pubs = {}
        for topic in selected:
            try:
                cls = message_class(bag.topics[topic])
            except UnknownMessageTypeError as exc:
                raise UnknownMessageTypeError(f"{bag.path}: topic {topic}: {exc}") from None
            if p["qos"] == "recorded" and bag.qos.get(topic):
                profile = _profile(bag.qos[topic][0])
            elif topic == messages.CLOCK_TOPIC:
                profile = _replay_clock_qos()
            else:
                profile = graph_qos.sensor_qos("reliable" if p["qos"] != "sensor_data" else "sensor_data")
            self.pubs[topic] = node.create_publisher(cls, output_topic(topic, p["remap_prefix"]), profile)
        self.selected = selected
        self.slot_of = follow.slots(selected)
        self.follower = follow.Follower.of(node, p, self.slot_of, p["remap_prefix"])
        self.clock_pub = None
        if p["clock"]:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = node.create_publisher(Clock, messages.CLOCK_TOPIC, _replay_clock_qos())
        self.paused = threading.Event()
        if p["start_paused"]:
            self.paused.set()
        self._cache = None  # preloaded messages (see _messages)
        self.started = None  # wall time of the round's first message
        for name, fn in (("pause", self._pause), ("resume", self._resume), ("toggle_paused", self._toggle)):
            node.create_service(Trigger, f"~/{name}", fn)
        guard(node, SPECS, self._apply)
        self.published = 0
        node.get_logger().info(
            f"bag {bag.path}: {len(selected)} topics, {bag.message_count} messages, "
            f"{(bag.end_ns - bag.start_ns) / 1e9:.3f} s, rate {self.pacer.rate:g}"
            + (", paused" if self.paused.is_set() else "")
        )

    # --- services and parameters ------------------------------------------------------------
    def _set_paused(self, paused: bool) -> str:
        was = self.paused.is_set()
        if paused:
            self.paused.set()
        else:
            self.pacer.rebase()  # re-anchor timing at the next message
            self.paused.clear()
        state = "paused" if paused else "playing"
        if was != paused:
            self.node.get_logger().info(state)
        return state

    def _pause(self, _req, res):
        res.success, res.message = True, self._set_paused(True)
        return res

    def _resume(self, _req, res):
        res.success, res.message = True, self._set_paused(False)
        return res

    def _toggle(self, _req, res):
        res.success, res.message = True, self._set_paused(not self.paused.is_set())
        return res

    def _apply(self, changes):
        if "rate" in changes:
            self.pacer.set_rate(changes["rate"])
        return None

    # --- playback -----------------------------------------------------------------------------
    def _wait(self, seconds: float) -> None:
        """Serve service and parameter requests for up to ``seconds`` (returns early on one)."""
        self.runner.spin_for(max(0.0, seconds))

    def _awaited(self) -> tuple[int, list]:
        """(subscribers wanted, [(topic, publisher)]) for ``wait_for_subscribers``.

        A VOLATILE topic delivers nothing to a subscription that has not matched yet, so a replay that
        starts before the sync node's subscriptions lost the stream's first seconds and the crossing
        began inside its window (the estimator refused it: 'record starts at 20.610 m'). The default
        (-1) therefore waits for one subscriber on each vehicle sensor topic; /clock and other recorded
        topics need none. With RELIABLE topics the writer's side of the match suffices: the writer keeps
        every later sample for that reader until it is acknowledged."""
        n = self.p["wait_for_subscribers"]
        pubs = [*self.pubs.items(), *([(messages.CLOCK_TOPIC, self.clock_pub)] if self.clock_pub else [])]
        if n >= 0:
            return n, pubs
        return 1, [(t, pub) for t, pub in pubs if _SENSOR_TOPIC.search(t)]

    def _wait_for_subscribers(self) -> None:
        n, pubs = self._awaited()
        log = self.node.get_logger()
        if not n or not pubs:
            return
        deadline = time.monotonic() + self.p["wait_timeout"]
        while not self.runner.stopped:
            short = [t for t, pub in pubs if pub.get_subscription_count() < n]
            if not short:
                return
            if time.monotonic() > deadline:
                log.warning(f"playing although {', '.join(short[:3])} has fewer than {n} subscribers")
                return
            self._wait(0.05)

    def play(self) -> int:
        log = self.node.get_logger()
        self._wait_for_subscribers()
        end = time.monotonic() + self.p["delay"]
        while time.monotonic() < end and not self.runner.stopped:
            self._wait(end - time.monotonic())
        rounds = 0
        while not self.runner.stopped:
            rounds += 1
            count, first, last = self._play_once()
            wall = time.monotonic() - (self.started or time.monotonic())
            span = 0.0 if first is None or last is None else (last - first) / 1e9  # None: stopped while paused
            waited = f", {self.follower.summary()}" if self.follower else ""
            log.info(
                f"round {rounds} done: {count} messages, {span:.3f} s of bag time in {wall:.3f} s "
                f"({span / wall if wall > 0 else 0:.2f}x real time{waited})"
            )
            if self.bag.stopped:
                msg = f"bag damaged, replayed what was readable: {self.bag.stopped}"
                log.error(msg)
                print(f"{EXE}: error: {msg}", file=sys.stderr)
                self._linger()
                return 2
            if not self.p["loop"]:
                break
        self._linger()
        return 0

    def _linger(self) -> None:
        """Wait until every reliable subscriber has acknowledged everything, then ``linger`` s more."""
        from rclpy.duration import Duration

        end = time.monotonic() + self.p["wait_acked_timeout"]
        for pub in [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])]:
            while not self.runner.stopped and time.monotonic() < end:
                if pub.wait_for_all_acked(Duration(seconds=0.1)):
                    break
                self._wait(0.0)
        end = time.monotonic() + self.p["linger"]
        while time.monotonic() < end and not self.runner.stopped:
            self._wait(end - time.monotonic())

    def _messages(self, start):
        """(stamp, publish, bytes, ``Backlog`` slot of a vehicle sensor topic or 0) in bag order; bags up to
        PRELOAD_MAX messages are read once into memory, so the publishing loop does nothing but pace and publish."""
        pubs = {t: p.publish for t, p in self.pubs.items()}
        slot = self.slot_of
        stream = ((t, pubs[topic], d if type(d) is bytes else bytes(d), slot.get(topic, 0))
                  for t, topic, _, d in self.bag.messages(topics=self.selected, start_ns=start))  # fmt: skip
        if self.bag.message_count > PRELOAD_MAX:
            return stream
        if self._cache is None:
            self._cache = list(stream)
        return self._cache

    def _play_once(self):
        offset_ns = round(self.p["start_offset"] * 1e9)
        start = self.bag.start_ns + offset_ns if offset_ns and self.bag.start_ns else None
        clock_pub = self.clock_pub.publish if self.clock_pub else None
        clock_step = max(1, round(1e9 / self.p["clock_frequency"])) if self.p["clock_frequency"] else 1
        last_clock = None
        count, first, last = 0, None, None
        skip_until = None
        period = self.p["progress_period"]
        next_log = time.monotonic() + period
        total = sum(self.bag.counts.get(t, 0) for t in self.selected)
        self.started = None
        self.pacer.rebase()
        if self.follower is not None:
            self.follower.new_round()
        log = self.node.get_logger()
        monotonic = time.monotonic
        stamps = 0
        follower = self.follower
        sent = follower.sent if follower else [0] * (max(self.slot_of.values(), default=0) + 1)  # else: scratch
        for t, publish, data, slot in self._messages(start):
            if t != last:  # pacing, /clock, progress and services once per bag stamp
                if skip_until is None:
                    skip_until = t + offset_ns if start is None else t
                if t < skip_until:
                    continue
                if first is None:
                    first, self.started = t, monotonic()
                while True:  # wait for this stamp's wall time; pause, resume and rate changes re-anchor
                    if self.paused.is_set():
                        self._wait(0.1)
                        if self.runner.stopped:
                            return count, first, last
                        continue
                    delay = self.pacer.delay(t)
                    if delay <= 0.0:
                        break
                    self._wait(delay)
                if clock_pub is not None and (last_clock is None or t - last_clock >= clock_step):
                    clock_pub(messages.encode_clock(t))
                    last_clock = t
                last = t
                stamps += 1
                if stamps & 127 == 0:
                    now = monotonic()
                    if now >= next_log:
                        next_log = now + period
                        done = f" of {total} ({100 * count / total:.0f} %)" if total else ""
                        log.info(f"bag time {(t - first) / 1e9:.3f} s, {count} messages{done}")
                    if self.runner.stopped:
                        break
                    self._wait(0.0)  # serve pause/resume (and the followed node's reports) while publishing
                    if follower and follower.keep_up(self._wait, lambda: self.runner.stopped):
                        self.pacer.rebase()
            publish(data)
            sent[slot] += 1
            count += 1
        self.published += count
        return count, first, last


def _play(replay: BagReplay, runner: Runner) -> int:
    replay.runner = runner
    return replay.play()


def main(argv: list[str] | None = None) -> int:
    return run_main(EXE, BagReplay, HELP, argv, spin=_play)


if __name__ == "__main__":
    sys.exit(main())
