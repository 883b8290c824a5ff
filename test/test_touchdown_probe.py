"""benchmarks/touchdown_jump.py measures each stance's sliding tick by tick from the world; metrics.json measures it
from the recorded ground truth (fcp_bringup.analysis.feet). The two must agree on every stance of the same walk."""
from fixtures.benchmark_module import import_benchmark


class _Series:
    def __init__(self):
        from fcp_bringup.analysis.series import SeriesBuilder
        self.builder = SeriesBuilder()

    def publish(self, topic, msg):
        from fcp_bringup.analysis.topics import is_metric_topic
        if is_metric_topic(topic):
            self.builder.add(topic, msg)


def test_the_probe_slip_is_the_metrics_slip():
    touchdown_jump = import_benchmark("touchdown_jump")
    from fcp_bringup.analysis.feet import foot_events
    from fcp_common.names import CONTROL_DT
    sink = _Series()
    out = touchdown_jump.probe("flat_curve", 3, 30.0, sink=sink)
    closed = {(r["segment"], r["side"], r["tick"]): r for r in out["rows"] if r["closed"]}
    assert len(closed) >= 4, out["stances"]
    ev = {(e["segment"], e["side"], e["tick"]): e["slip_m"]
          for e in foot_events(sink.builder.build(), CONTROL_DT).stances if e["tick"] > 0}
    for key, r in closed.items():
        assert key in ev
        assert abs(r["slip_m"] - ev[key]) < 1e-9, (key, r["slip_m"], ev[key])
        assert 0.0 <= r["first_tick_mm"] <= r["first_3_ticks_mm"] <= r["slip_mm"] + 1e-9
    assert 0.0 < out["share_of_slip_in_first_tick"] <= out["share_of_slip_in_first_3_ticks"] <= 1.0
