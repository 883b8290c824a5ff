"""Where a walk's messages go and how its outputs are written: :class:`RecorderSink` records the whole graph
(walk.mcap) and computes the metrics from the recording; :class:`CollectorSink` (--no-record) collects the metric
topics live. Both write metrics.json, errors.png and path.png with fcp_bringup.analysis.outputs.

When the recorder fails (disk full, I/O error) the metrics come from the complete chunks of the recording
(BagReader recover); where out_dir cannot take them either, into a new temporary directory (``outputs_dir``)."""
import os
import tempfile

from ..analysis.outputs import write_outputs
from ..analysis.series import WalkSeries
from ..analysis.topics import is_metric_topic
from ..recording.collector import LiveCollector
from ..recording.recorder import Recorder


class RecorderSink:
    """The Recorder into out_dir (every topic of the walk); the metrics from the closed recording
    (the same bytes fcp-metrics reads)."""
    kind = "recorder"

    def __init__(self, out_dir: str, namespace: str = "/", tap=None, tap_files=((), ())):
        self.rec = Recorder(out_dir, overwrite=True, discovery_period=0.1, namespace=namespace, tap=tap)
        self.rec.add_taps(*tap_files)          # (paths, topics): what the bridge and the segments write themselves
        self.tap_paths = list(tap_files[0])
        self.outputs_dir = out_dir
        self._spinning = False

    @property
    def failure(self):
        """The recorder's write error ({error, errno, path, ...}) or None."""
        return self.rec.failure

    def start(self):
        """Start recording (a spinning thread); returns self."""
        self.rec.start(spin=True)
        self._spinning = True
        return self

    def matched(self, topics) -> bool:
        """True when the recorder is subscribed to every topic and matched to a publisher."""
        return self.rec.follower.matched(topics)

    def sync(self) -> None:
        """Once the children are stopped: let the recorder read their tap files to the end, so that the launcher's
        monitor has seen the bridge's final status (a tap is read every 20 ms, and nothing acknowledges it)."""
        if self._spinning:
            self.rec.sync_taps()

    def takes(self, topic: str) -> bool:
        """The recorder subscribes to `topic`: every topic of the walk but those its tap files carry (the
        recording holds those too)."""
        return self.rec.selects(topic)

    def finish(self, meta: dict, out_dir: str, plots: bool = True):
        """Close the recording with the run description `meta`, write the outputs; returns (metrics dict,
        series)."""
        if self._spinning:
            self.rec.drain()           # the children are stopped: take what a lagging recorder still has queued
        stored = self.rec.close(meta)
        if self.rec.failure is None:
            for path in self.tap_paths:       # every record is in the closed recording now
                try:
                    os.unlink(path)
                except OSError:
                    pass
            series = WalkSeries.from_bag(out_dir)
            return write_outputs(series, stored, out_dir, plots=plots), series
        series = WalkSeries.from_bag(out_dir, recover=True)       # what the complete chunks hold
        try:
            return write_outputs(series, stored, out_dir, plots=plots), series
        except OSError:
            try:
                os.unlink(os.path.join(out_dir, "metrics.json.tmp"))
            except OSError:
                pass
            self.outputs_dir = tempfile.mkdtemp(prefix="fcp_walk_outputs_")
            return write_outputs(series, stored, self.outputs_dir, plots=plots), series

    def close(self) -> None:
        """Close the recording if finish() did not."""
        try:
            self.rec.close()
        except Exception:  # noqa: BLE001 - best effort on the error path
            pass


class CollectorSink:
    """The LiveCollector of the metric topics; the metrics from what it received."""
    kind = "collector"

    failure = None

    @staticmethod
    def sync() -> None:
        """Nothing to wait for: the collector's messages come through subscriptions."""

    def __init__(self, out_dir: str, namespace: str = "/"):
        self.col = LiveCollector(discovery_period=0.1, namespace=namespace)
        self.outputs_dir = out_dir

    def start(self):
        """Start collecting (a spinning thread); returns self."""
        self.col.start()
        return self

    def matched(self, topics) -> bool:
        """True when the collector is subscribed to every topic and matched to a publisher."""
        return self.col.follower.matched(topics)

    @staticmethod
    def takes(topic: str) -> bool:
        """The collector receives `topic` (the metric topics only)."""
        return is_metric_topic(topic)

    def finish(self, meta: dict, out_dir: str, plots: bool = True):
        """Stop collecting, write the outputs with the run description `meta`; returns (metrics dict, series)."""
        self.col.stop()
        series = self.col.series()
        return write_outputs(series, meta, out_dir, plots=plots), series

    def close(self) -> None:
        """Destroy the collector's node."""
        self.col.close()


def finish_outputs(sink, meta: dict, out: str, no_record: bool, note):
    """Close the sink and write the walk's outputs (fcp-walk and fcp-walk --inprocess): (metrics or None, series or
    None, [files written]). A failure is a note (`note(text)`), never an exception."""
    m = series = None
    files = []
    try:
        m, series = sink.finish(meta, out)
        outputs_dir = getattr(sink, "outputs_dir", out)
        made = (["walk.mcap", "metadata.yaml"] if not no_record else []) + ["metrics.json", "errors.png", "path.png"]
        files = [f for f in made
                 if os.path.exists(os.path.join(outputs_dir if f.endswith((".json", ".png")) else out, f))]
    except Exception as exc:  # noqa: BLE001 - report, keep going to close everything
        note(f"could not write the metrics: {exc!r}")
    finally:
        try:
            sink.close()
        except Exception:  # noqa: BLE001
            pass
    return m, series, files
