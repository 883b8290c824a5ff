"""Which segment process is hung (fcp-walk's restart protocol, docs/DESIGN.md): pure, no ROS, no clock of its own.

In lockstep a segment answers tick k from the bridge's sensors of k and its neighbours' frames and gait of k - 1,
and writes its checkpoint of k after publishing that answer. So when one segment stops, its neighbours stop too,
one tick later: a neighbour that owes the bridge's tick and whose checkpoint is ahead of the stopped one's waits
for frames that never come, and is as silent as the stopped one (a few milliseconds less). Judging by silence
alone killed both whenever the launcher looked late (a loaded machine: 2.37 s instead of every 0.1 s), and the
two restarted from checkpoints a tick apart, each waiting for a frame the other's dead process had published
(test_restart, once, under load). A segment is therefore judged only when neither neighbour's checkpoint is
behind its own, that is, when it has every input its neighbours can give; the stopped segment is always such a
one (lowest checkpoint of the silent run of segments), and one is restarted at a time.

While a restarted segment recovers, its neighbours wait for it and are not judged (judged_view). But a recovering
process can itself wait for something: a neighbour that is stopped (SIGSTOP, or a process frozen otherwise) cannot
be discovered by a new process, which then never gets its frames. That happens when, on a loaded machine, a
neighbour of the stopped segment stalls first and is taken for hung and restarted. So once a recovery has taken
longer than the recovery timeout, the other segments are judged again, the recovering ones left out: the stopped
one is found, and restore_ticks restarts it with its recovering neighbours from one tick.
"""
from typing import Callable, Dict, Iterable, Optional, Tuple


def hung_segment(ck_seen: Dict[int, Tuple[Optional[int], float]], watched: Iterable[int], bridge_tick: int,
                 now: float, timeout: float) -> Optional[Tuple[int, float]]:
    """(s, silent seconds) of the first segment that is hung, or None.

    ck_seen: s -> (its latest checkpoint tick or None, the time it last changed); watched: the segments that
    write checkpoints (the others are not judged); a segment is hung when it owes `bridge_tick` (checkpoint
    None or below it), its checkpoint has not changed for `timeout` s, and no neighbour's checkpoint (s - 1,
    s + 1, where ck_seen has them) is behind its own (a neighbour without a checkpoint yet counts as behind:
    it has not answered tick 0)."""
    def tick(s: int) -> int:
        ck = ck_seen.get(s, (None, now))[0]
        return -1 if ck is None else ck
    watched = set(watched)
    for s in sorted(watched):
        ck, since = ck_seen.get(s, (None, now))
        owes = ck is None or ck < bridge_tick
        if not owes or now - since < timeout:
            continue
        if any(tick(n) < tick(s) for n in (s - 1, s + 1) if n in ck_seen):
            continue          # waiting for a neighbour that has not answered the tick this one needs
        return s, now - since
    return None


def judged_view(ck_seen: Dict[int, Tuple[Optional[int], float]], watched: Iterable[int],
                recovering_since: Dict[int, float], now: float, recovery_timeout: float):
    """(ck_seen, watched) for hung_segment while segments recover (module docstring), or None when nobody is to be
    judged: some are recovering, and none for recovery_timeout s yet. recovering_since: s -> when its restart was
    detected. Once one has recovered for longer, the recovering segments are neither judged nor counted as a
    neighbour behind."""
    if not recovering_since:
        return ck_seen, set(watched)
    if all(now - t < recovery_timeout for t in recovering_since.values()):
        return None
    return ({n: v for n, v in ck_seen.items() if n not in recovering_since},
            set(watched) - set(recovering_since))


def restore_ticks(s: int, available: Dict[int, Iterable[int]], recovering: Dict[int, int],
                  neighbours: Callable[[int], Iterable[int]]) -> Optional[Dict[int, int]]:
    """The checkpoint ticks to (re)start from when segment s's process has died: {s: tick, and every recovering
    segment that must start again: tick}, or None when no common tick is at hand (then s restarts from its newest
    checkpoint, as before).

    A segment restored at tick c answers c + 1 from its neighbours' frames of c. A live neighbour's come from its
    writers' history; a neighbour whose process was restarted too (recovering: not yet answered a tick beyond the
    one it restored, recovering[n]) publishes only from its own restore tick on, so two such segments that read each
    other's frames must start from the same tick: two adjacent processes that died a tick apart each waited for a
    frame only the other's dead process had published. available: n -> the ticks of n's checkpoint file (its two
    slots); neighbours(n): the segments whose frames n reads (fcp_common.names.frame_neighbours). The common tick
    is the lowest of s's newest and the recovering neighbours' (their dead processes' checkpoints are at most a tick
    apart, and each file keeps the tick before its newest)."""
    ticks = {n: set(v) for n, v in available.items()}
    if not ticks.get(s):
        return None
    linked = [n for n in recovering if n != s and (n in neighbours(s) or s in neighbours(n))]
    target = min([max(ticks[s])] + [recovering[n] for n in linked])
    if target not in ticks[s]:
        return None
    out = {s: target}
    for n in linked:
        if recovering[n] != target:
            if target not in ticks.get(n, ()):
                return None
            out[n] = target
    return out
