"""Reading a walk: its recording decoded into a WalkSeries, the errors against f, metrics.json, the figures,
the video, and fcp-metrics."""
