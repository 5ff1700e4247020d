"""Results published while a reader is busy: the readers that take every result (dashboard, recorder, watch)
keep them all (``result_qos(reader=True)``), where a reader with the writer's depth 1 keeps only the last."""

import time

import pytest
from std_msgs.msg import Float64

from bridge_monitor.msgs import qos_table
from bridge_monitor.ros.qos import result_qos

pytestmark = pytest.mark.ros


def test_reader_profile_is_the_writers_but_deeper():
    w, r = result_qos(), result_qos(reader=True)
    assert (r.reliability, r.durability, r.history) == (w.reliability, w.durability, w.history)
    assert (w.depth, r.depth) == (1, qos_table.RESULT_READER_DEPTH)


def test_five_results_published_while_the_reader_does_not_spin_all_arrive(probe):
    pub = probe.create_publisher(Float64, "/rr_test/mac", result_qos())
    got = {"deep": [], "shallow": []}
    subs = [probe.create_subscription(Float64, "/rr_test/mac", lambda m: got["deep"].append(m.data),
                                      result_qos(reader=True)),
            probe.create_subscription(Float64, "/rr_test/mac", lambda m: got["shallow"].append(m.data),
                                      result_qos())]
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() == 2, 10)
        for k in range(5):  # back to back, nobody spins: the readers' queues hold what arrives
            pub.publish(Float64(data=float(k)))
        time.sleep(1.0)  # a busy reader process: DDS delivers into the queues, nothing is taken
        probe.spin_until(lambda: len(got["deep"]) >= 5, 10)
        probe.spin_until(lambda: False, 0.5)
        assert got["deep"] == [0.0, 1.0, 2.0, 3.0, 4.0]
        assert got["shallow"] == [4.0]  # the writer's depth alone: the last one (why the readers need the depth)
    finally:
        for s in subs:
            probe.destroy_subscription(s)
        probe.destroy_publisher(pub)
