"""Recording a walk: the MCAP bag, fcp-record, fcp-replay, the plan markers and the live metric-topic collector."""
