"""`sim.wire.signing.Signing` in this process with real pymavlink packers and parsers: the signature
is checked before a timestamp is stored, refusals are counted by reason, and the replay state survives a
restart (clean, or a crash after the last periodic save, with the margin); a corrupt state file is reported.
"""

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from sim.wire.datagram import parse_datagram
from sim.wire.signing import SAVE_PERIOD_S, TICKS_PER_S, Signing, now_timestamp

KEY = bytes(range(32))


def sender(key: bytes, timestamp: int, link_id: int = 3) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, 255, 190)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.link_id, mav.signing.timestamp = link_id, timestamp
    return mav


def receiver(signing: Signing) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, 1, 1)
    mav.robust_parsing = True
    signing.attach(mav, link_id=1)
    return mav


def accepted(parser: mavlink.MAVLink, data: bytes) -> bool:
    return bool(parse_datagram(parser, data))  # as the links parse: bad data and unknown ids dropped


def ping(mav: mavlink.MAVLink) -> bytes:
    return mavlink.MAVLink_ping_message(0, 0, 0, 0).pack(mav)


def test_a_bad_signature_never_moves_the_replay_state_and_refusals_are_counted_by_reason():
    signing = Signing(KEY)
    parser = receiver(signing)
    good = sender(KEY, now_timestamp())
    assert accepted(parser, ping(good))
    streams = dict(signing.streams)
    assert not accepted(parser, ping(sender(bytes(32), 2**48 - 1)))  # wrong key, maximal timestamp
    assert signing.streams == streams
    assert accepted(parser, ping(good))  # the real sender goes on
    packet = ping(good)
    assert accepted(parser, packet) and not accepted(parser, packet)  # the same bytes twice
    assert not accepted(parser, mavlink.MAVLink_ping_message(0, 0, 0, 0).pack(mavlink.MAVLink(None, 9, 9)))
    assert signing.refused == {"bad signature": 1, "replay": 1, "unsigned": 1}


def test_the_replay_state_survives_a_clean_restart_and_a_crash_with_a_margin(tmp_path):
    before = Signing(KEY, tmp_path)
    gcs = sender(KEY, now_timestamp())
    assert accepted(receiver(before), ping(gcs))
    captured = ping(gcs)  # sent after the last save, seen by the vehicle before it crashed
    before.save(clean=False)  # the last periodic save
    assert accepted(receiver(before), captured)

    crashed = Signing(None, tmp_path)
    assert crashed.load() is None and crashed.key == KEY  # the key comes back with the state
    assert not accepted(receiver(crashed), captured)
    assert (crashed.floor - max(before.streams.values())) <= SAVE_PERIOD_S * TICKS_PER_S
    gcs.signing.timestamp += int(SAVE_PERIOD_S * TICKS_PER_S)  # the ground station's clock went on
    assert accepted(receiver(crashed), ping(gcs))

    before.save(clean=True)
    clean = Signing(KEY, tmp_path)
    clean.load()
    assert clean.streams == before.streams  # a clean stop saved everything: no margin needed
    assert not accepted(receiver(clean), captured)
    newcomer = sender(KEY, min(before.streams.values()), link_id=9)  # a "new" stream from before the restart
    assert not accepted(receiver(clean), ping(newcomer))


def test_a_corrupt_state_file_is_reported_with_its_path_and_ignored(tmp_path):
    for content in (b"\x00\xff binary", b'{"key": "00", "timesta', b'{"key": 5}'):
        (tmp_path / "signing.json").write_bytes(content)
        signing = Signing(None, tmp_path)
        warning = signing.load()
        assert str(tmp_path / "signing.json") in warning and signing.key is None
    (tmp_path / "signing.json").unlink()
    (tmp_path / "signing.json").mkdir()
    assert "unreadable" in Signing(None, tmp_path).load()


@settings(max_examples=300, deadline=None)
@given(
    key=st.sampled_from([KEY, bytes(32), bytes(range(1, 33))]),
    link_id=st.integers(0, 255),
    offset_s=st.integers(-120, 10**6),
    flip=st.one_of(st.none(), st.integers(0, 40)),
)
def test_any_packet_moves_the_replay_state_only_when_it_verifies_and_is_newer(key, link_id, offset_s, flip):
    signing = Signing(KEY)
    parser = receiver(signing)
    assert accepted(parser, ping(sender(KEY, now_timestamp(), link_id=5)))
    before = (dict(signing.streams), signing.timestamp)
    data = bytearray(ping(sender(key, now_timestamp() + offset_s * TICKS_PER_S, link_id)))
    if flip is not None:
        data[flip % len(data)] ^= 0x40
    ok = accepted(parser, bytes(data))
    genuine = key == KEY and flip is None and offset_s > -60
    if ok:
        assert genuine and signing.streams[(link_id, 255, 190)] > before[0].get((link_id, 255, 190), 0)
    else:
        assert (dict(signing.streams), signing.timestamp) == before
        assert not genuine or offset_s <= -59  # a genuine one is refused only when older than the window
