#!/usr/bin/env python3
# Writes the procedural lat-long sky of scenes/soft-shadows.toml as a float PFM
# (blue zenith, pale horizon, a warm ground, a small bright sun); convert it with
#   oiiotool sky.pfm -d half --compression zip -o scenes/models/sky.exr
import math
import struct
import sys

W, H = 256, 128
SUN = (math.radians(35.0), math.radians(50.0))  # elevation, azimuth from -z toward +x


def radiance(theta, phi):
    y = math.cos(theta)
    if y < 0.0:
        return (0.30, 0.27, 0.24)
    t = y ** 0.5
    zen, hor = (0.35, 0.55, 1.0), (0.95, 0.95, 1.0)
    c = [h + (z - h) * t for z, h in zip(zen, hor)]
    # the sun: a disk of about 2.5 degrees
    se, sa = SUN
    s = (math.cos(se) * math.sin(sa), math.sin(se), -math.cos(se) * math.cos(sa))
    d = (math.sin(theta) * math.sin(phi), y, -math.sin(theta) * math.cos(phi))
    if sum(a * b for a, b in zip(s, d)) > math.cos(math.radians(2.5)):
        c = [1500.0, 1400.0, 1200.0]
    return tuple(c)


out = sys.argv[1] if len(sys.argv) > 1 else "sky.pfm"
with open(out, "wb") as f:
    f.write(b"PF\n%d %d\n-1.0\n" % (W, H))
    for j in reversed(range(H)):  # PFM rows go bottom to top
        theta = (j + 0.5) / H * math.pi
        for i in range(W):
            phi = ((i + 0.5) / W - 0.5) * 2.0 * math.pi
            f.write(struct.pack("<3f", *radiance(theta, phi)))
