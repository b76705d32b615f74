"""Independent reader of MoTeC .ld files (standard library only), the second reader that
tests/logger.rs checks `lapmcap convert` against. Written for lapmcap from the public
descriptions of the format (no MoTeC document exists); it shares no code with the Rust
`motec-i2` crate. No MoTeC .ld parser is published on PyPI, so none could be pinned.

Layout read: header at byte 0 (u32 marker 0x40; u32 channel-metadata pointer at 8; date
at 0x5e, time at 0x7e, driver 0x9e, vehicle 0xde, venue 0x15e, session 0x5e4, comment
0x624; u32 event pointer at 0x24). Channel metadata blocks form a linked list: u32 prev,
next, data pointer, sample count; u16 ?, type, size, rate; i16 offset, mul, scale,
decimals; name[32], short name[8], unit[12]. Value = raw*mul/(scale*10^dec) + offset*mul,
the quotient computed with exact rationals and rounded once, so it is the f64 nearest
the logged decimal. Sample k of a channel at f Hz is at k/f seconds.

Usage: ref_ld.py FILE.ld  -> JSON on stdout: {"header": {...}, "channels": [{"name",
"unit", "rate_hz", "values": [...]}, ...]}
"""

import json
import struct
import sys
from fractions import Fraction


def text(b, off, n):
    return b[off:off + n].split(b"\0")[0].decode("latin-1").strip()


def read(path):
    b = open(path, "rb").read()
    if struct.unpack_from("<I", b, 0)[0] != 0x40:
        raise ValueError("not an .ld file")
    meta_ptr = struct.unpack_from("<I", b, 8)[0]
    header = {
        "date": text(b, 0x5E, 16),
        "time": text(b, 0x7E, 16),
        "driver": text(b, 0x9E, 64),
        "vehicle": text(b, 0xDE, 64),
        "venue": text(b, 0x15E, 64),
        "session": text(b, 0x5E4, 64),
        "comment": text(b, 0x624, 64),
        "device_type": text(b, 0x4A, 8),
    }
    ev = struct.unpack_from("<I", b, 0x24)[0]
    if ev:
        header["event"] = text(b, ev, 64)
        header["event_comment"] = text(b, ev + 128, 1024)
    chans = []
    seen = set()
    p = meta_ptr
    while p:
        if p in seen:
            raise ValueError("channel list loops")
        seen.add(p)
        _prev, nxt, dptr, n = struct.unpack_from("<IIII", b, p)
        typ, size, rate = struct.unpack_from("<HHH", b, p + 18)
        off, mul, scale, dec = struct.unpack_from("<hhhh", b, p + 24)
        name, unit = text(b, p + 32, 32), text(b, p + 72, 12)
        if typ == 7:
            fmt = {2: "e", 4: "f"}[size]
        else:
            fmt = {2: "h", 4: "i"}[size]
        raw = struct.unpack_from("<%d%s" % (n, fmt), b, dptr)
        if fmt in "hi":
            den = Fraction(scale) * Fraction(10) ** dec
            vals = [float(Fraction(r * mul) / den) + off * mul for r in raw]
        else:
            vals = [float(Fraction(r) * mul / (Fraction(scale) * Fraction(10) ** dec)) + off * mul for r in raw]
        chans.append({"name": name, "unit": unit, "rate_hz": rate, "values": vals})
        p = nxt
    return {"header": header, "channels": chans}


if __name__ == "__main__":
    json.dump(read(sys.argv[1]), sys.stdout)
