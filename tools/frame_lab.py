#!/usr/bin/env python3
"""Mean CIELAB (D65) of a box of an 8-bit sRGB PNG, as a person sees the picture.

Usage: python3 tools/frame_lab.py FRAME.png [x0 y0 x1 y1]
The default box is the statue's torso in copper_statue's default 512x512 frames. Standard
library only (reads non-interlaced 8-bit RGB/RGBA PNGs, the ones Patina writes). The mean is
taken over the box's linear colours, then converted (IEC 61966-2-1, CIE 015:2018).
"""
import struct
import sys
import zlib


def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and colour in (2, 6) and interlace == 0, f"{path}: unsupported PNG"
            bpp = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride, rows, prev = zlib.decompress(idat), w * bpp, [], bytearray(w * bpp)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b, c = prev[i], prev[i - bpp] if i >= bpp else 0
            p = {0: 0, 1: a, 2: b, 3: (a + b) // 2}.get(f)
            if f == 4:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            line[i] = (line[i] + p) & 0xFF
        rows.append(line)
        prev = line
    return w, h, bpp, rows


def decode(v):
    v /= 255.0
    return v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4


def lab(rgb):
    r, g, b = rgb
    x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047
    y = 0.2126 * r + 0.7152 * g + 0.0722 * b
    z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883
    f = lambda t: t ** (1 / 3) if t > 216 / 24389 else (24389 / 27 * t + 16) / 116
    return 116 * f(y) - 16, 500 * (f(x) - f(y)), 200 * (f(y) - f(z))


def main():
    path = sys.argv[1]
    x0, y0, x1, y1 = map(int, sys.argv[2:6]) if len(sys.argv) >= 6 else (215, 200, 295, 300)
    w, h, bpp, rows = read_png(path)
    acc, n = [0.0, 0.0, 0.0], 0
    for y in range(y0, y1):
        for x in range(x0, x1):
            for c in range(3):
                acc[c] += decode(rows[y][x * bpp + c])
            n += 1
    L, a, b = lab([v / n for v in acc])
    print(f"{path}: box ({x0},{y0})-({x1},{y1}) L* {L:.1f} a* {a:.1f} b* {b:.1f}")


if __name__ == "__main__":
    main()
