"""Robust MAVLink intake for every UDP input (vehicles, mission layer, GCS), and MAVLink 2 signing.

``Intake.parse(datagram)`` returns the valid frames of one datagram and drops, and
counts by kind, everything else:

==============  =====================================================================
kind            what
==============  =====================================================================
oversize        a datagram longer than ``MAX_DATAGRAM_BYTES`` (dropped unparsed: a flood of
                64 KiB datagrams must not cost 64 KiB of byte-by-byte parsing each)
bad_prefix      bytes that are not the start of a frame (garbage between frames)
bad_crc         a frame whose CRC does not match (corruption, or a dialect we do not share)
unknown_id      a frame of a message id the swarmfire dialect does not know
truncated       a frame cut short by the end of the datagram (a datagram carries whole frames)
bad_header      invalid incompat_flags, bad length, payload that does not unpack
mavlink1        a MAVLink 1 frame (0xFE) on an input that takes MAVLink 2 only: a signed
                link (a MAVLink 1 frame cannot be signed), the mission layer and the GCS;
                a vehicle on an unsigned link accepts MAVLink 1 (``accept_mavlink1``), as
                PX4 and ArduPilot do
unsigned        signing required (a key is configured) and the frame carries no signature
bad_signature   signed with another key
replay          a signed frame whose timestamp is not newer than the last one of its stream
                (link id, sysid, compid), or a new stream more than 60 s in the past
exception       anything pymavlink raised beyond its robust parsing (the datagram is dropped)
==============  =====================================================================

Signing (MAVLink 2, ``Signing``): a 32-byte secret key; outgoing frames signed with a link id
and a timestamp in 10 us units since 2015-01-01 00:00 UTC (kept at or above the wall clock by
``Signing.refresh``); incoming frames accepted only when signed with that key and fresh.  The
signature is checked *before* the stream's timestamp is advanced (pymavlink's own check advances
it first, so one forged frame with a far-future timestamp would lock a legitimate sender out).
"""
from __future__ import annotations

import hashlib
import time
from collections import Counter
from pathlib import Path

__all__ = ["Intake", "Signing", "is_mavlink1", "load_signing_key", "signing_timestamp_now",
           "MAX_DATAGRAM_BYTES", "SIGNING_EPOCH_UNIX_S", "LINK_ID_VEHICLE", "LINK_ID_MISSION",
           "LINK_ID_GCS"]

MAX_DATAGRAM_BYTES = 4096            # 14 frames of the largest MAVLink 2 size (280 bytes)
SIGNING_EPOCH_UNIX_S = 1420070400    # 2015-01-01T00:00:00Z
NEW_STREAM_WINDOW = 6000 * 1000      # 60 s in 10 us units (the MAVLink spec's one minute)
LINK_ID_VEHICLE, LINK_ID_MISSION, LINK_ID_GCS = 0, 1, 2
_V1 = bytes([0xFE])                  # the magic byte of a MAVLink 1 frame


def is_mavlink1(msg) -> bool:
    """A decoded message that came in a MAVLink 1 frame (its magic byte)."""
    return msg.get_msgbuf()[:1] == _V1


def signing_timestamp_now() -> int:
    """MAVLink 2 signing timestamp of the wall clock: 10 us units since 2015-01-01."""
    return int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)


def load_signing_key(hex_key: str | None = None, key_file: str | Path | None = None) -> bytes | None:
    """The 32-byte secret key from 64 hex digits, or from a file holding them (whitespace
    ignored).  ``None`` when neither is given.  Raises ValueError naming what is wrong."""
    if hex_key is not None and key_file is not None:
        raise ValueError("give --signing-key or --signing-key-file, not both")
    where = "--signing-key"
    if key_file is not None:
        try:
            hex_key = Path(key_file).read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"cannot read the signing key file {key_file}: {exc}") from None
        where = f"signing key file {key_file}"
    if hex_key is None:
        return None
    text = "".join(hex_key.split())
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{where}: expected 64 hex digits (a 32-byte key), got {len(text)} "
                         "characters that are not all hex") from None
    if len(key) != 32:
        raise ValueError(f"{where}: expected 64 hex digits (a 32-byte key), got {len(text)}")
    return key


class Signing:
    """One link's signing configuration: the key and this sender's link id."""

    def __init__(self, key: bytes, link_id: int = 0):
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key has 32 bytes")
        self.key = bytes(key)
        self.link_id = int(link_id) & 0xFF

    def sign_outgoing(self, mav) -> None:
        s = mav.signing
        s.secret_key, s.link_id, s.sign_outgoing = self.key, self.link_id, True
        s.timestamp = max(s.timestamp, signing_timestamp_now())

    @staticmethod
    def refresh(mav) -> None:
        """Keep an encoder's timestamp at or above the wall clock (call about once a second), so
        a receiver that starts later does not take this stream for a replay of the past."""
        if mav.signing.secret_key is not None:
            mav.signing.timestamp = max(mav.signing.timestamp, signing_timestamp_now())


class Intake:
    """One source's parser (robust pymavlink, generated dialect) with drop counts by kind."""

    def __init__(self, dialect, *, signing: Signing | None = None, src_system: int = 0,
                 src_component: int = 0, accept_mavlink1: bool = False,
                 max_datagram_bytes: int = MAX_DATAGRAM_BYTES):
        self.dialect = dialect
        from vehicle_sim.protocol import robust_parser
        self.parser = robust_parser(dialect, srcSystem=src_system, srcComponent=src_component)
        self.accept_mavlink1 = accept_mavlink1
        self.max_datagram_bytes = int(max_datagram_bytes)
        self.counts: Counter = Counter()
        self._sig_fail: str | None = None
        if signing is not None:
            s = self.parser.signing
            s.secret_key, s.timestamp = signing.key, signing_timestamp_now()
            s.allow_unsigned_callback = lambda mav, msg_id: False
            self.parser.check_signature = self._check_signature   # this instance only

    @property
    def bad(self) -> int:
        return sum(self.counts.values())

    def _check_signature(self, msgbuf, src_system: int, src_component: int) -> bool:
        """Signature first, then freshness; only a verified frame advances its stream."""
        s = self.parser.signing
        if hashlib.sha256(s.secret_key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            self._sig_fail = "bad_signature"
            return False
        ts = int.from_bytes(msgbuf[-12:-6], "little")      # 48-bit timestamp
        key = (msgbuf[-13], src_system, src_component)
        last = s.stream_timestamps.get(key)
        if (last is not None and ts <= last) or (last is None and ts + NEW_STREAM_WINDOW < s.timestamp):
            self._sig_fail = "replay"
            return False
        s.stream_timestamps[key] = ts
        s.timestamp = max(s.timestamp, ts)
        return True

    def _reset(self) -> None:
        p = self.parser
        p.buf, p.buf_index, p.expected_length = bytearray(), 0, self.dialect.HEADER_LEN_V1 + 2

    def _classify(self, m) -> str:
        reason = str(getattr(m, "reason", ""))
        data = bytes(getattr(m, "data", b"") or b"")
        if reason == "Bad prefix":
            return "bad_prefix"
        if reason == "Invalid signature":
            kind, self._sig_fail = self._sig_fail, None
            return "mavlink1" if data[:1] == _V1 else kind or "unsigned"
        if "CRC" in reason:
            return "bad_crc"
        if "unknown MAVLink message ID" in reason:
            return "unknown_id"
        return "bad_header"

    def parse(self, data: bytes) -> list:
        """The valid frames of one datagram (decoded messages); everything else counted."""
        if len(data) > self.max_datagram_bytes:
            self.counts["oversize"] += 1
            return []
        self._sig_fail = None
        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:                    # beyond pymavlink's robust parsing: drop it all
            self.counts["exception"] += 1
            self._reset()
            return []
        if self.parser.buf_len() > 0:        # whole frames per datagram: a cut-off rest
            self.counts["truncated"] += 1
            self._reset()
        out = []
        for m in msgs:
            name = m.get_type()
            if name == "BAD_DATA":
                self.counts[self._classify(m)] += 1
                continue
            if name.startswith("UNKNOWN_"):      # pymavlink's MAVLink_unknown: no CRC_EXTRA known
                self.counts["unknown_id"] += 1
                continue
            if not self.accept_mavlink1 and is_mavlink1(m):
                self.counts["mavlink1"] += 1
                continue
            out.append(m)
        return out
