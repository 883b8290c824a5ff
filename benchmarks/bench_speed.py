#!/usr/bin/env python3
"""How fast a walk runs, from one run of the machine (issue 13): prints a table and writes DIR/bench.json.

For S = 10 (`flat_curve`) and S = 40 (`straight`), each over --seconds10 / --seconds40 of sim time:
  physics     the bridge's World alone (the plan's initial configuration, no controllers): step_control_tick;
  inprocess   fcp-walk's in-process twin (fcp_bringup.inprocess.TwinWalk): bridge logic, S controllers and every
              message encoded and decoded, no DDS, no recording;
  distributed fcp-walk (one process per segment, lockstep), with and without recording (default transport,
              shared memory), and for S <= 10 once more with recording over --transport udp (UDPv4 only).
Real-time factors (RTF = sim time / wall time) for all; the CPU time of this process for the first two (RTF by
CPU: what one free core would give); for the distributed runs the CPU time of every process over the walk (psutil,
sampled every 0.1 s from the launcher's "running" line until the bridge exits at the walk's end: the launcher's
outputs afterwards, metrics and plots, are not counted), given as % of a core at real time (CPU s per sim s), the
RSS of each segment process (with, sampled once a second, its resident shared-library pages, PSS and USS: RSS
counts the shared libraries, one copy in memory for all processes, in every process), and from the recording the
lockstep tick latency: /seg1/imu of tick k published by the bridge (the first message of a tick) -> the last
/segN/joint_commands of tick k at its log time (a segment writes it into its tap file right after publishing it:
fcp_common.tap_file) — p50 / p99 over the ticks measured.
The machine may be shared: wall-time figures move with the load; CPU figures and ratios much less.
Nothing here is asserted.
"""
import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import threading
import time

import psutil

CONTROL_DT = 5.0 / 240.0        # [s] fcp_common.names.CONTROL_DT
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)


def _twin(S, scenario):
    from fcp_bringup.inprocess import TwinWalk
    from fcp_planner.node import load_plan
    tw = TwinWalk(load_plan(scenario, S))
    tw.start()
    return tw


def physics_only(S, scenario, ticks):
    tw = _twin(S, scenario)
    w = tw.world
    c0, w0 = time.process_time(), time.monotonic()
    for _ in range(ticks):
        w.step_control_tick()
    cpu, wall = time.process_time() - c0, time.monotonic() - w0
    sim = ticks * tw.control_dt
    tw.close()
    return {"ticks": ticks, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "rtf": sim / wall, "rtf_cpu": sim / cpu,
            "ms_per_tick_cpu": 1e3 * cpu / ticks}


def inprocess(S, scenario, ticks):
    tw = _twin(S, scenario)
    for _ in range(5):
        tw.tick()
    c0, w0 = time.process_time(), time.monotonic()
    for _ in range(ticks):
        tw.tick()
    cpu, wall = time.process_time() - c0, time.monotonic() - w0
    sim = ticks * tw.control_dt
    tw.close()
    return {"ticks": ticks, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "rtf": sim / wall, "rtf_cpu": sim / cpu,
            "ms_per_tick_cpu": 1e3 * cpu / ticks}


def _role(p):
    try:
        cmd = " ".join(p.cmdline())
    except psutil.Error:
        return None
    m = re.search(r"segment_indices:=\[([\d, ]+)\]", cmd)
    if "fcp-segment" in cmd:
        if m:
            return "seg" + m.group(1).replace(", ", "-")
        m = re.search(r"segment_index:=(\d+)", cmd)
        return f"seg{m.group(1)}" if m else "segment"
    for key, name in (("fcp-sim-bridge", "bridge"), ("fcp-planner", "planner"), ("discovery", "discovery")):
        if key in cmd:
            return name
    return p.name()


def _mib(v):
    return "-" if v is None else f"{v:.0f}"


def _biggest_segment(rss_mib):
    """The role of the segment process with the largest RSS ("-" when there is none)."""
    segs = {k: v for k, v in rss_mib.items() if k.startswith("seg")}
    return max(segs, key=segs.get) if segs else "-"


def _rss_file(pid):
    """RssFile of /proc/PID/status [bytes]: the resident pages of mapped files (shared libraries)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("RssFile:"):
                    return int(line.split()[1]) * 1024
    except OSError:          # the process is gone
        pass
    return 0


def _alive(p):
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _cpu(p):
    t = p.cpu_times()
    return t.user + t.system


def distributed(S, scenario, seconds, record, out, extra=()):
    args = [sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", str(S), "--scenario", scenario,
            "--duration", str(seconds), "--out", out, "--overwrite", "--no-video"] \
        + (["--no-record"] if not record else []) \
        + list(extra)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, cwd=ROOT)
    me = psutil.Process(proc.pid)
    running = threading.Event()
    lines = []

    def read():
        for line in proc.stderr:
            lines.append(line)
            if "running: first tick" in line:
                running.set()
    threading.Thread(target=read, daemon=True).start()
    start, last, rss, roles = {}, {}, {}, {}
    pss, uss, rss_file = {}, {}, {}   # memory_full_info reads /proc/PID/smaps: sampled once a second only
    bridge = None
    n_sample = 0
    while proc.poll() is None:
        n_sample += 1
        if bridge is not None and not _alive(bridge):
            break                      # the walk is over: what follows (outputs, shut-down) is not the walk's CPU
        procs = [me] + me.children(recursive=True)
        for p in procs:
            try:
                if roles.get(p.pid) in (None, "python"):      # a child seen before its exec is named again
                    roles[p.pid] = "launcher" if p.pid == proc.pid else _role(p)
                    if roles[p.pid] == "bridge":
                        bridge = p
                c = _cpu(p)
                if running.is_set() and p.pid not in start:
                    start[p.pid] = c
                last[p.pid] = c
                rss[p.pid] = max(rss.get(p.pid, 0), p.memory_info().rss)
                if running.is_set() and n_sample % 10 == 0:
                    full = p.memory_full_info()
                    pss[p.pid], uss[p.pid] = max(pss.get(p.pid, 0), full.pss), max(uss.get(p.pid, 0), full.uss)
                    rss_file[p.pid] = max(rss_file.get(p.pid, 0), _rss_file(p.pid))
            except psutil.Error:
                pass
        time.sleep(0.1)
    proc.wait()
    m = json.load(open(os.path.join(out, "metrics.json")))
    sim = m["sim_time_s"]
    cpu = {roles[pid]: last[pid] - start.get(pid, last[pid]) for pid in last if pid in start}
    seg = {k: v for k, v in cpu.items() if k.startswith("seg")}
    seg_rss = [rss[pid] for pid in rss if (roles.get(pid) or "").startswith("seg")]

    def seg_mean(d):
        v = [d[pid] / 2 ** 20 for pid in d if (roles.get(pid) or "").startswith("seg")]
        return statistics.mean(v) if v else None
    res = {"segments": S, "scenario": scenario, "record": record, "sim_s": sim, "wall_s": m["wall_time_s"],
           "rtf": m["real_time_factor"], "ticks": int(round(sim / CONTROL_DT)), "exit": proc.returncode,
           "cpu_s": cpu, "cpu_total_s": sum(cpu.values()),
           "core_pct_at_real_time": {k: 100.0 * v / sim for k, v in cpu.items()},
           "segment_process_core_pct_mean": 100.0 * statistics.mean(seg.values()) / sim if seg else None,
           "segment_process_core_pct_max": 100.0 * max(seg.values()) / sim if seg else None,
           "segment_rss_mib_max": max(seg_rss) / 2 ** 20 if seg_rss else None,
           "segment_rss_mib_mean": statistics.mean(seg_rss) / 2 ** 20 if seg_rss else None,
           "rss_mib": {roles[pid]: v / 2 ** 20 for pid, v in rss.items() if roles.get(pid)},
           # RSS counts every page mapped, the shared libraries (one copy for all processes) in each process; PSS
           # shares each shared page among the processes that map it, USS is what only this process holds
           "segment_rss_file_mib_mean": seg_mean(rss_file), "segment_pss_mib_mean": seg_mean(pss),
           "segment_uss_mib_mean": seg_mean(uss),
           "per_segment_metrics": m["per_segment"].get("1")}
    if record:
        res["latency"] = tick_latency(out, S)
    return res


def tick_latency(out, S):
    """Per tick: /seg1/imu of tick k published (the bridge's first message of a tick) -> last /segN/joint_commands
    of tick k logged (published, for a tapped topic; ms)."""
    from fcp_bringup.recording.bag import BagReader
    from fcp_bringup.rosutil import deserialize
    from fcp_common import names
    r = BagReader(out)
    dt_ns = int(round(names.CONTROL_DT * 1e9))
    pub, last, period = {}, {}, []
    cmd_topics = {names.joint_commands(s) for s in range(1, S + 1)}
    counts = {}
    first = names.imu(1)
    for m in r.messages(topics=[first] + sorted(cmd_topics)):
        msg = deserialize(m.data, r.topics[m.topic].type)
        if m.topic == first:
            k = int(round((msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec) / dt_ns))
            pub[k] = m.publish_time
        else:
            k = int(round((msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec) / dt_ns))
            last[k] = max(last.get(k, 0), m.log_time)
            counts[k] = counts.get(k, 0) + 1
    lat = sorted((last[k] - pub[k]) * 1e-6 for k in pub if k in last and counts.get(k) == S)
    ks = sorted(pub)
    period = sorted((pub[b] - pub[a]) * 1e-6 for a, b in zip(ks, ks[1:]) if b == a + 1)

    def q(v, f):
        return v[min(len(v) - 1, int(f * len(v)))] if v else None
    return {"ticks": len(lat), "p50_ms": q(lat, 0.5), "p99_ms": q(lat, 0.99), "tick_period_p50_ms": q(period, 0.5),
            "tick_period_p99_ms": q(period, 0.99)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/bench")
    ap.add_argument("--seconds10", type=float, default=15.0, help="sim time of the S = 10 runs [s]")
    ap.add_argument("--seconds40", type=float, default=4.0, help="sim time of the S = 40 runs [s]")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 40])
    ap.add_argument("--no-udp", action="store_true",
                    help="skip the S = 10 walk with --transport udp (UDPv4 only, against the default shared memory)")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    doc = {"benchmark": "bench_speed", "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                                                   "platform": platform.platform()},
           "load_average_start": os.getloadavg(), "results": {}}
    for S in args.sizes:
        scenario, seconds = ("flat_curve", args.seconds10) if S == 10 else ("straight", args.seconds40)
        ticks = int(round(seconds * 48))
        r = {"scenario": scenario}
        print(f"S = {S} {scenario}, {ticks} ticks each", flush=True)
        r["physics"] = physics_only(S, scenario, ticks)
        print(f"  physics only   RTF {r['physics']['rtf']:.2f} (by CPU {r['physics']['rtf_cpu']:.2f}, "
              f"{r['physics']['ms_per_tick_cpu']:.1f} ms CPU a tick)", flush=True)
        r["inprocess"] = inprocess(S, scenario, ticks)
        print(f"  in process     RTF {r['inprocess']['rtf']:.2f} (by CPU {r['inprocess']['rtf_cpu']:.2f}, "
              f"{r['inprocess']['ms_per_tick_cpu']:.1f} ms CPU a tick)", flush=True)
        runs = [("distributed_record", True, "shm"), ("distributed_no_record", False, "shm")]
        if S <= 10 and not args.no_udp:
            runs.append(("distributed_record_udp", True, "udp"))
        for key, record, transport in runs:
            d = distributed(S, scenario, seconds, record, os.path.join(args.out, f"walk_S{S}_{key}"),
                            extra=["--transport", transport])
            d["transport"] = transport
            r[key] = d
            lat = d.get("latency") or {}
            print(f"  distributed {'rec' if record else 'no rec'}, {transport}: RTF {d['rtf']:.2f} ({d['ticks']} "
                  f"ticks, exit {d['exit']}); CPU per segment process {d['segment_process_core_pct_max']:.1f} % "
                  f"of a core at real time (max), RSS {d['segment_rss_mib_mean']:.0f} MiB (mean; max "
                  f"{d['segment_rss_mib_max']:.0f}, {_biggest_segment(d['rss_mib'])}; of the mean "
                  f"{_mib(d['segment_rss_file_mib_mean'])} shared libraries; PSS {_mib(d['segment_pss_mib_mean'])}, "
                  f"USS {_mib(d['segment_uss_mib_mean'])}); bridge "
                  f"{d['core_pct_at_real_time'].get('bridge', float('nan')):.0f} %, launcher+recorder "
                  f"{d['core_pct_at_real_time'].get('launcher', float('nan')):.0f} %"
                  + (f"; tick latency p50 {lat['p50_ms']:.1f} ms, p99 {lat['p99_ms']:.1f} ms over {lat['ticks']}"
                     f" ticks" if lat.get("ticks") else ""), flush=True)
        r["ratios"] = {"distributed_record_over_inprocess": r["distributed_record"]["rtf"] / r["inprocess"]["rtf"],
                       "distributed_no_record_over_inprocess":
                           r["distributed_no_record"]["rtf"] / r["inprocess"]["rtf"],
                       "wall_per_sim_s_distributed_record": 1.0 / r["distributed_record"]["rtf"]}
        # what the CPU work allows: the distributed walk needs cpu_total_s / sim_s core seconds per sim second
        # and has os.cpu_count() cores; the in-process one needs cpu_s / sim_s and runs on one core
        d = r["distributed_record"]
        r["ratios"]["cpu_work_distributed_over_inprocess"] = ((d["cpu_total_s"] / d["sim_s"])
                                                              / (r["inprocess"]["cpu_s"] / r["inprocess"]["sim_s"]))
        r["ratios"]["distributed_over_inprocess_bound_by_cpu"] = (os.cpu_count()
                                                                  / r["ratios"]["cpu_work_distributed_over_inprocess"])
        print(f"  distributed (rec) / in process: RTF {r['ratios']['distributed_record_over_inprocess']:.2f}; CPU "
              f"work {r['ratios']['cpu_work_distributed_over_inprocess']:.1f} x, so at most "
              f"{r['ratios']['distributed_over_inprocess_bound_by_cpu']:.2f} on {os.cpu_count()} cores", flush=True)
        if "distributed_record_udp" in r:
            u, d = r["distributed_record_udp"], r["distributed_record"]
            r["ratios"]["udp_over_shm_rtf"] = u["rtf"] / d["rtf"]
            r["ratios"]["udp_over_shm_cpu"] = (u["cpu_total_s"] / u["sim_s"]) / (d["cpu_total_s"] / d["sim_s"])
        doc["results"][str(S)] = r
        with open(os.path.join(args.out, "bench.json"), "w") as f:
            json.dump(doc, f, indent=1)
    res = doc["results"]
    if "10" in res and "40" in res:
        doc["s40_over_s10_wall_per_sim_s"] = (res["40"]["ratios"]["wall_per_sim_s_distributed_record"]
                                              / res["10"]["ratios"]["wall_per_sim_s_distributed_record"])
        print("S = 40 wall per sim second / S = 10's (distributed, recording): "
              f"{doc['s40_over_s10_wall_per_sim_s']:.1f}")
    doc["load_average_end"] = os.getloadavg()
    with open(os.path.join(args.out, "bench.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(f"wrote {os.path.join(args.out, 'bench.json')} (load average {doc['load_average_start'][0]:.1f} at the "
          f"start, {doc['load_average_end'][0]:.1f} at the end, {os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
