"""The link's count of the device's sequence gaps: the 16-bit sequence number wraps (issue 20)."""

from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.clock import SimulatedClock
from mamr_cosim.hil.link import Link


def _telemetry(seq):
    return P.encode(P.message(P.TELEMETRY, seq=seq, timestamp=1000 * seq, x=0.0, y=0.0, theta=0.0,
                              wheel_speed_1=0.0, wheel_speed_2=0.0, status=P.ST_POSE_VALID, last_seq=0))


def _gaps_after(seqs):
    """Feed telemetry with these sequence numbers through a loop:// link; its gap count."""
    clock = SimulatedClock()
    link = Link("loop://", clock=clock)
    try:
        for seq in seqs:
            link.port.write(_telemetry(seq))
            clock.advance(0.001)
        assert link.frames_rx == len(seqs)
        return link.device_seq_gaps
    finally:
        link.close()


def test_no_gap_across_the_wrap_of_the_sequence_number():
    assert _gaps_after([65533, 65534, 65535, 0, 1, 2]) == 0


def test_one_skipped_number_is_one_gap_wrapped_or_not():
    assert _gaps_after([10, 11, 13, 14]) == 1
    assert _gaps_after([65534, 65535, 1, 2]) == 1       # 0 went missing at the wrap
    assert _gaps_after([65535, 65535]) == 1             # a repeat is no successor either
