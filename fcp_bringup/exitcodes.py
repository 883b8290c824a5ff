"""The exit codes every fcp_walker tool (fcp-walk, fcp-metrics, fcp-replay, fcp-record) agrees on; the table is in
the README ("Exit codes")."""
OK = 0            # done
FAILED = 1        # the walk failed (fcp-walk), the recording failed (fcp-record: disk full, I/O error)
USAGE = 2         # a bad option, input file (scenario, robot, --meta), --out, or environment: nothing was started
DAMAGED = 3       # the bag is truncated (recorder killed) or corrupted: --recover reads what is intact
SIGNAL = {2: 130, 15: 143}    # fcp-walk stopped by SIGINT / SIGTERM (fcp-record and fcp-replay: 0, their normal end)
