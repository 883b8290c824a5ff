"""fcp_bringup.launch.hang: which segment fcp-walk kills as hung, and from which checkpoints dead segments restart
(pure; no processes, no clock)."""
from fcp_bringup.launch.hang import hung_segment, judged_view, restore_ticks
from fcp_common.names import frame_neighbours

T = 1.8          # the threshold (run.HANG_TIMEOUT's value; the function takes it as a parameter)


def seen(cks, since=0.0, **late):
    """ck_seen for segments 1..len(cks): every checkpoint last changed at `since` unless given in late
    (seg{N}=time)."""
    return {s: (ck, late.get(f"seg{s}", since)) for s, ck in enumerate(cks, start=1)}


def test_the_stopped_segment_not_its_waiting_neighbours():
    # the failure seen under load: segment 2 stopped after publishing its answer of tick 226 but before its
    # checkpoint (225); the bridge stepped to 227; segments 1 and 3 answered 226 and wait for segment 2's
    # frames of 226; segments 4..10 answered 227. The launcher looked 2.4 s late: 1, 2 and 3 all silent > T.
    cks = [226, 225, 226, 227, 227, 227, 227, 227, 227, 227]
    ck = seen(cks, since=0.0, seg1=0.01, seg3=0.02)
    assert hung_segment(ck, range(1, 11), 227, now=2.4, timeout=T) == (2, 2.4)
    # and with segment 2 not yet over the threshold, nobody (1 and 3 are behind it in silence but wait for it)
    ck = seen(cks, since=1.0, seg1=0.5, seg3=0.5)
    assert hung_segment(ck, range(1, 11), 227, now=2.4, timeout=T) is None


def test_a_silent_segment_whose_neighbours_are_not_behind_is_hung():
    # segment 3 of 5 stopped after its checkpoint of 100: the bridge waits at 101 for it alone
    ck = seen([101, 101, 100, 101, 101])
    assert hung_segment(ck, range(1, 6), 101, now=T, timeout=T) == (3, T)
    assert hung_segment(ck, range(1, 6), 101, now=T - 0.01, timeout=T) is None     # not silent long enough
    # the head and the tail are judged like the others (one neighbour each)
    assert hung_segment(seen([100, 101, 101]), range(1, 4), 101, now=5.0, timeout=T)[0] == 1
    assert hung_segment(seen([101, 101, 100]), range(1, 4), 101, now=5.0, timeout=T)[0] == 3


def test_owing_nothing_is_not_hung():
    # every segment answered the bridge's tick: the silence is the bridge's, not a segment's
    assert hung_segment(seen([50, 50, 50]), range(1, 4), 50, now=100.0, timeout=T) is None


def test_one_at_a_time_lowest_first_when_neighbours_are_level():
    # two neighbours stuck at the same tick, both with every input: both hung; the lower one is named first
    # (the caller restarts it and judges nobody until it answered a new tick)
    ck = seen([10, 9, 9, 10])
    assert hung_segment(ck, range(1, 5), 10, now=3.0, timeout=T)[0] == 2
    ck[2] = (10, 3.0)         # segment 2 recovered and answered 10: segment 3 is next (its silence is old)
    assert hung_segment(ck, range(1, 5), 10, now=3.0, timeout=T)[0] == 3


def test_segments_without_checkpoints():
    # not watched (no checkpoint written, e.g. FCP_WALK_SEGMENT_CMD): never judged
    ck = seen([None, None, None])
    assert hung_segment(ck, [], 5, now=100.0, timeout=T) is None
    # at the start nobody has a checkpoint: a watched segment with no checkpoint owes tick 0 and is judged
    assert hung_segment(ck, [1, 2, 3], 0, now=100.0, timeout=T)[0] == 1
    # a neighbour that has not answered tick 0 is behind: segment 2 waits for segment 1
    ck = seen([None, 0, 0])
    assert hung_segment(ck, [2, 3], 1, now=100.0, timeout=T)[0] == 3


def nb10(n):
    return frame_neighbours(n, 10)


def test_two_adjacent_segments_dead_a_tick_apart_restart_from_one_tick():
    # segment 2 stopped after its checkpoint of 300, segment 3 answered 301 and waited; both killed. Segment 2 was
    # restarted first, from 300: segment 3 must start from 300 too (its older slot), not from 301 - restored at 301
    # it would wait for segment 2's frames of 301, and segment 2 for segment 3's of 300, which only the dead
    # process of segment 3 had published
    files = {2: [299, 300], 3: [300, 301]}
    assert restore_ticks(3, files, {2: 300}, nb10) == {3: 300}
    # the other order: segment 3 restarted first, from 301; then segment 2 dies (300): segment 3 starts again
    assert restore_ticks(2, files, {3: 301}, nb10) == {2: 300, 3: 300}


def test_segments_two_apart_read_each_others_frames_too():
    # segment s reads the frames of s - 2, s - 1 and s + 1: 1 and 3 are linked, 1 and 4 are not
    files = {1: [40, 41], 3: [39, 40], 4: [39, 40]}
    assert restore_ticks(1, files, {3: 40}, nb10) == {1: 40}
    assert restore_ticks(1, files, {4: 40}, nb10) == {1: 41}


def test_alone_or_with_neighbours_at_its_tick_a_segment_restarts_from_its_newest():
    files = {5: [99, 100], 6: [99, 100]}
    assert restore_ticks(5, files, {}, nb10) == {5: 100}
    assert restore_ticks(5, files, {6: 100}, nb10) == {5: 100}
    assert restore_ticks(5, files, {9: 20}, nb10) == {5: 100}          # far away: not linked


def test_no_common_tick_at_hand_gives_none():
    # a recovering neighbour two ticks behind (not what lockstep produces) or one restarted from the start
    assert restore_ticks(5, {5: [99, 100], 6: [97, 98]}, {6: 98}, nb10) is None
    assert restore_ticks(5, {5: [99, 100], 6: []}, {6: -1}, nb10) is None
    assert restore_ticks(5, {5: []}, {}, nb10) is None


def test_while_a_restarted_segment_recovers_nobody_is_judged_until_its_recovery_times_out():
    # segment 2 frozen (SIGSTOP) at its checkpoint of 100; its neighbour 3 stalled, was taken for hung and restarted
    # at t = 1 s from its checkpoint of 99; its new process cannot discover the frozen one and never recovers
    ck = seen([101, 100, 99, 101, 101], since=0.0, seg3=1.0)
    recovering = {3: 1.0}
    R = 10.0                                       # run.RECOVERY_TIMEOUT's value
    assert judged_view(ck, range(1, 6), recovering, now=5.0, recovery_timeout=R) is None     # 4 s: it may recover
    # judging every segment as if nobody recovered would kill the recovering one again, not the frozen one
    assert hung_segment(ck, range(1, 6), 101, now=11.5, timeout=T) == (3, 10.5)
    view = judged_view(ck, range(1, 6), recovering, now=11.5, recovery_timeout=R)
    assert 3 not in view[0] and view[1] == {1, 2, 4, 5}
    assert hung_segment(*view, 101, now=11.5, timeout=T) == (2, 11.5)    # the frozen one, not the recovering one
    # and once it is found, the two restart from one tick (the frozen one's 100 is not in 3's file: 3's older slot)
    assert restore_ticks(2, {2: [99, 100], 3: [98, 99]}, {3: 99}, lambda n: frame_neighbours(n, 5)) == {2: 99}


def test_nobody_recovering_judges_everyone():
    ck = seen([101, 100, 101])
    assert judged_view(ck, [1, 2, 3], {}, now=3.0, recovery_timeout=10.0) == (ck, {1, 2, 3})
