"""Replay timing (issue 12, part 4: timing belongs in a benchmark, not in a test): record the synthetic walk of
test/fixtures/synthetic.py with fcp-record, replay it with fcp-replay --rate 1 into a probe, and report how late
each message arrived relative to its recorded offset from the first message (figures printed and written to
JSON, nothing asserted).

    .venv/bin/python benchmarks/bench_replay.py --out runs/bench [--ticks 300] [--runs 3]

Writes OUT/bench_replay.json: per run the messages delivered / recorded and the lateness (ms) mean, p50, p99 and
max over every message (lateness = (recv - recv_first) - (log_time - log_time_first)).
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
SYNTHETIC = os.path.join(ROOT, "test", "fixtures", "synthetic.py")
BIN = os.path.dirname(sys.executable)


def _env(dom: int) -> dict:
    from fcp_bringup.launch.domains import isolated_env
    env = dict(isolated_env(dom), PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    return env


def record(out_dir: str, env: dict, ticks: int) -> None:
    rec = subprocess.Popen([os.path.join(BIN, "fcp-record"), "--out", out_dir, "--no-derived"], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        pub = subprocess.run([sys.executable, SYNTHETIC, "publish", "--report", out_dir + ".pub.json", "--ticks",
                              str(ticks), "--rate", "100", "--subscribers", "1", "--recorders", "1"], env=env,
                             capture_output=True, text=True, timeout=300)
        if pub.returncode != 0:
            raise RuntimeError(f"synthetic publisher failed: {pub.stderr[-2000:]}")
        time.sleep(0.5)      # a benchmark, not a test: let the recorder take the last messages
    finally:
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(60)


def replay_once(bag: str, env: dict, probe_out: str) -> dict:
    from fcp_bringup.recording.bag import BagReader
    probe = subprocess.Popen([sys.executable, SYNTHETIC, "probe", "--bag", bag, "--out", probe_out, "--timeout",
                              "120"], env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                             start_new_session=True)
    try:
        if probe.stdout.readline().strip() != "probe ready":
            raise RuntimeError("the probe did not start")
        play = subprocess.run([os.path.join(BIN, "fcp-replay"), bag, "--rate", "1", "--wait-for-subscribers", "15",
                               "--no-progress"], env=env, capture_output=True, text=True, timeout=300)
        if play.returncode != 0:
            raise RuntimeError(f"fcp-replay failed: {play.stderr[-2000:]}")
        probe.wait(180)
    finally:
        if probe.poll() is None:
            os.killpg(probe.pid, signal.SIGKILL)
            probe.wait()
    import hashlib

    import numpy as np
    rec = [(m.log_time, m.topic, hashlib.sha1(m.data).hexdigest()) for m in BagReader(bag).messages()]
    got = {}
    with open(probe_out, encoding="utf-8") as f:
        for line in f:
            g = json.loads(line)
            got.setdefault((g["topic"], g["sha1"]), []).append(g["recv"])
    t0_rec = rec[0][0]
    recv_first = min(v[0] for v in got.values()) if got else 0
    late = []
    for log_time, topic, h in rec:
        r = got.get((topic, h))
        if r:
            late.append(((r.pop(0) - recv_first) - (log_time - t0_rec)) * 1e-6)
    a = np.array(late) if late else np.zeros(1)
    return {"recorded": len(rec), "delivered": len(late), "lateness_ms": {
        "mean": round(float(a.mean()), 3), "p50": round(float(np.percentile(a, 50)), 3),
        "p99": round(float(np.percentile(a, 99)), 3), "max": round(float(a.max()), 3)}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench_replay.py")
    p.add_argument("--out", default="runs/bench")
    p.add_argument("--ticks", type=int, default=300)
    p.add_argument("--runs", type=int, default=3)
    a = p.parse_args(argv)
    from fcp_bringup.launch.domains import release_domain, reserve_domain
    os.makedirs(a.out, exist_ok=True)
    dom, lock = reserve_domain()
    try:
        env = _env(dom)
        bag = os.path.join(os.path.abspath(a.out), "replay_bag")
        if os.path.exists(bag):
            import shutil
            shutil.rmtree(bag)
        record(bag, env, a.ticks)
        runs = []
        for i in range(a.runs):
            r = replay_once(bag, env, os.path.join(a.out, f"replay_probe_{i}.jsonl"))
            runs.append(r)
            lm = r["lateness_ms"]
            print(f"replay run {i + 1}: {r['delivered']}/{r['recorded']} messages; lateness mean {lm['mean']} ms, "
                  f"p50 {lm['p50']}, p99 {lm['p99']}, max {lm['max']} ms", flush=True)
    finally:
        release_domain(lock)
    result = {"ticks": a.ticks, "rate": 1.0, "runs": runs, "cpus": os.cpu_count(),
              "load_avg_1min": round(os.getloadavg()[0], 2)}
    path = os.path.join(a.out, "bench_replay.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
