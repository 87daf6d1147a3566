#!/usr/bin/env python3
"""Generates the shipped tracks (tracks/*.toml) from control points.

Each design is a list of control points (meters) in driving order. They are joined by a
periodic C2 cubic spline (chord-length parameter), scaled to the target length, and
resampled at equal arc-length steps of about SPACING_M. The script refuses a design whose
centerline radius of curvature drops below MIN_RADIUS_M, or whose distant parts come closer
than the track width plus a wall gap. Pure Python, no dependencies:

    python3 tracks/generate.py            # rewrite tracks/*.toml
    python3 tracks/generate.py --preview DIR  # also draw DIR/<name>.png
"""

import math
import os
import struct
import sys
import zlib

SPACING_M = 0.15
MIN_RADIUS_M = 2.0
# Distant parts of the circuit must keep this much space between their walls.
WALL_GAP_M = 0.5
SAMPLES_PER_SPAN = 400

def turtle(steps, spacing=1.5):
    """Control points along a path of straights ("S", length_m) and arcs ("L"/"R", radius_m,
    degrees), starting at the origin heading +x, one point about every `spacing` meters."""
    x, y, h = 0.0, 0.0, 0.0
    pts = []
    for step in steps:
        if step[0] == "S":
            n = max(1, round(step[1] / spacing))
            for k in range(n):
                pts.append((x, y))
                x += step[1] / n * math.cos(h)
                y += step[1] / n * math.sin(h)
        else:
            turn, r, deg = step
            sign = 1.0 if turn == "L" else -1.0
            cx, cy = x - sign * r * math.sin(h), y + sign * r * math.cos(h)
            n = max(2, round(r * math.radians(deg) / spacing))
            a0 = math.atan2(y - cy, x - cx)
            for k in range(n):
                pts.append((x, y))
                a = a0 + sign * math.radians(deg) * (k + 1) / n
                x, y = cx + r * math.cos(a), cy + r * math.sin(a)
            h += sign * math.radians(deg)
    gap = math.hypot(x - pts[0][0], y - pts[0][1])
    if gap > 1e-6:
        sys.exit(f"turtle path does not close: ends {gap:.3f} m from its start")
    return pts


def polar(r0, terms, count):
    """Control points on r(theta) = r0 * (1 + sum(a * sin(k * theta + phase))), counter-clockwise."""
    pts = []
    for j in range(count):
        t = 2 * math.pi * j / count
        r = r0 * (1 + sum(a * math.sin(k * t + ph) for a, k, ph in terms))
        pts.append((r * math.cos(t), r * math.sin(t)))
    return pts


# Each chicane is L40-R80-L40 on a 4 m radius: out by 1.9 m and back, no net offset.
CHICANE = [("L", 4.0, 40), ("R", 4.0, 80), ("L", 4.0, 40)]

DESIGNS = {
    "training": dict(
        description="Training circuit: fast sweeper, slow hairpin, a right-right-left complex and an increasing-radius turn.",
        w_right=1.0,
        w_left=1.0,
        points=turtle([
            ("S", 14), ("L", 10, 90),  # main straight, fast sweeper
            ("S", 4), ("L", 3, 180),  # slow hairpin
            ("S", 3), ("R", 3, 90), ("S", 8), ("R", 3, 90), ("S", 3), ("L", 3, 90),  # complex
            ("S", 8), ("L", 5, 90), ("L", 12, 90),  # increasing-radius turn onto the straight
        ]),
    ),
    "head_to_head": dict(
        description="Head-to-head circuit: 3.6 m wide rounded rectangle, two 19 m straights to overtake on.",
        w_right=1.8,
        w_left=1.8,
        points=turtle([
            ("S", 19), ("L", 5.5, 90), ("S", 2), ("L", 5.5, 90),
            ("S", 19), ("L", 5.5, 90), ("S", 2), ("L", 5.5, 90),
        ]),
    ),
    "oval_chicane": dict(
        description="Fast oval with a chicane on each straight, for zero-shot evaluation.",
        w_right=1.0,
        w_left=1.0,
        points=turtle(
            [("S", 6)] + CHICANE + [("S", 6), ("L", 6, 180), ("S", 6)] + CHICANE + [("S", 6), ("L", 6, 180)]
        ),
    ),
    "technical": dict(
        description="Tight, twisty technical circuit: esses and lobes all the way round, for zero-shot evaluation.",
        w_right=1.0,
        w_left=1.0,
        points=polar(12.0, [(0.08, 7, 0.0), (0.1, 2, 1.0)], 70),
    ),
}


def solve(a, b):
    """Solves the dense linear system a x = b by Gaussian elimination with partial pivoting."""
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        m[c], m[p] = m[p], m[c]
        for r in range(c + 1, n):
            f = m[r][c] / m[c][c]
            for k in range(c, n + 1):
                m[r][k] -= f * m[c][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return x


def periodic_spline(ys, hs):
    """Second derivatives of the periodic cubic spline through ys with knot steps hs."""
    n = len(ys)
    a = [[0.0] * n for _ in range(n)]
    b = [0.0] * n
    for i in range(n):
        hp, hn = hs[i - 1], hs[i]
        a[i][(i - 1) % n] += hp
        a[i][i] += 2 * (hp + hn)
        a[i][(i + 1) % n] += hn
        b[i] = 6 * ((ys[(i + 1) % n] - ys[i]) / hn - (ys[i] - ys[i - 1]) / hp)
    return solve(a, b)


def spline_eval(ys, ms, hs, i, t):
    """Value, first and second derivative of the spline on interval i at offset t."""
    n = len(ys)
    h = hs[i]
    y0, y1, m0, m1 = ys[i], ys[(i + 1) % n], ms[i], ms[(i + 1) % n]
    u = h - t
    v = m0 * u**3 / (6 * h) + m1 * t**3 / (6 * h) + (y0 / h - m0 * h / 6) * u + (y1 / h - m1 * h / 6) * t
    d1 = -m0 * u**2 / (2 * h) + m1 * t**2 / (2 * h) - (y0 / h - m0 * h / 6) + (y1 / h - m1 * h / 6)
    d2 = m0 * u / h + m1 * t / h
    return v, d1, d2


def build(design):
    """Dense samples (x, y, curvature) of the design's spline, scaled to its target length."""
    pts = design["points"]
    n = len(pts)
    xs = [float(p[0]) for p in pts]
    ys = [float(p[1]) for p in pts]
    hs = [math.hypot(xs[(i + 1) % n] - xs[i], ys[(i + 1) % n] - ys[i]) for i in range(n)]
    mx, my = periodic_spline(xs, hs), periodic_spline(ys, hs)
    dense = []
    per = SAMPLES_PER_SPAN
    for i in range(n):
        for k in range(per):
            t = hs[i] * k / per
            x, dx, ddx = spline_eval(xs, mx, hs, i, t)
            y, dy, ddy = spline_eval(ys, my, hs, i, t)
            kappa = (dx * ddy - dy * ddx) / (dx * dx + dy * dy) ** 1.5
            dense.append((x, y, kappa))
    length = sum(
        math.hypot(dense[(k + 1) % len(dense)][0] - dense[k][0], dense[(k + 1) % len(dense)][1] - dense[k][1])
        for k in range(len(dense))
    )
    scale = design["length_m"] / length if "length_m" in design else 1.0
    return [(x * scale, y * scale, kappa / scale) for x, y, kappa in dense]


def resample(dense, spacing):
    """Equal arc-length resampling of the closed dense polyline."""
    n = len(dense)
    cum = [0.0]
    for k in range(n):
        a, b = dense[k], dense[(k + 1) % n]
        cum.append(cum[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
    total = cum[-1]
    count = round(total / spacing)
    out, k = [], 0
    for j in range(count):
        s = total * j / count
        while cum[k + 1] < s:
            k += 1
        a, b = dense[k], dense[(k + 1) % n]
        t = (s - cum[k]) / (cum[k + 1] - cum[k])
        out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
    return out, total


def check(name, design, dense, pts):
    """Refuses a design with too tight a corner or distant parts too close together."""
    worst = max(range(len(dense)), key=lambda k: abs(dense[k][2]))
    min_r = 1.0 / abs(dense[worst][2])
    problems = []
    if min_r < MIN_RADIUS_M:
        problems.append(
            f"{name}: min radius of curvature {min_r:.2f} m < {MIN_RADIUS_M} m "
            f"after control point {worst // SAMPLES_PER_SPAN}"
        )
    width = design["w_right"] + design["w_left"]
    n = len(pts)
    sep = int(3 * width / SPACING_M) + 1
    closest = float("inf")
    for i in range(n):
        for j in range(i + sep, n):
            if (i + n - j) < sep:
                continue
            d = math.hypot(pts[i][0] - pts[j][0], pts[i][1] - pts[j][1])
            closest = min(closest, d)
    if closest < width + WALL_GAP_M:
        problems.append(f"{name}: distant parts only {closest:.2f} m apart (< {width + WALL_GAP_M} m)")
    return min_r, closest, problems


def write_toml(path, name, design, pts, total, min_r):
    with open(path, "w") as f:
        f.write(f"# Generated by tracks/generate.py; edit the design there, not this file.\n")
        f.write(f"# length {total:.2f} m, min centerline radius {min_r:.2f} m, {len(pts)} points\n")
        f.write(f'name = "{name}"\n')
        f.write(f'description = "{design["description"]}"\n')
        f.write('walls = "offset"\n')
        f.write("# [x_m, y_m, w_right_m, w_left_m]\n")
        f.write("centerline = [\n")
        for x, y in pts:
            f.write(f"    [{x:.4f}, {y:.4f}, {design['w_right']:.2f}, {design['w_left']:.2f}],\n")
        f.write("]\n")


def write_png(path, w, h, pixels):
    """Minimal 8-bit RGB PNG writer (for previews)."""

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + bytes(pixels[r * w * 3:(r + 1) * w * 3]) for r in range(h))
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def preview(path, design, pts):
    n = len(pts)
    walls = []
    for i in range(n):
        a, b = pts[i - 1], pts[(i + 1) % n]
        tx, ty = b[0] - a[0], b[1] - a[1]
        ln = math.hypot(tx, ty)
        nx, ny = -ty / ln, tx / ln
        walls.append((pts[i][0] - nx * design["w_right"], pts[i][1] - ny * design["w_right"]))
        walls.append((pts[i][0] + nx * design["w_left"], pts[i][1] + ny * design["w_left"]))
    xs = [p[0] for p in walls]
    ys = [p[1] for p in walls]
    ppm = 20
    w = int((max(xs) - min(xs)) * ppm) + 20
    h = int((max(ys) - min(ys)) * ppm) + 20
    px = [255] * (w * h * 3)

    def dot(p, col):
        c = int((p[0] - min(xs)) * ppm) + 10
        r = h - 1 - (int((p[1] - min(ys)) * ppm) + 10)
        px[(r * w + c) * 3:(r * w + c) * 3 + 3] = col

    for p in walls:
        dot(p, [0, 0, 0])
    for i, p in enumerate(pts):
        dot(p, [255, 0, 0] if i < 20 else [0, 120, 255])
    write_png(path, w, h, px)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    failed = []
    for name, design in DESIGNS.items():
        dense = build(design)
        pts, total = resample(dense, SPACING_M)
        min_r, closest, problems = check(name, design, dense, pts)
        failed += problems
        write_toml(os.path.join(here, f"{name}.toml"), name, design, pts, total, min_r)
        print(f"{name}: length {total:.2f} m, {len(pts)} points, min radius {min_r:.2f} m, closest distant parts {closest:.2f} m")
        if "--preview" in sys.argv[:-1]:
            out = sys.argv[sys.argv.index("--preview") + 1]
            os.makedirs(out, exist_ok=True)
            preview(os.path.join(out, f"{name}.png"), design, pts)
    if failed:
        sys.exit("refused designs (files written for inspection only):\n" + "\n".join(failed))


if __name__ == "__main__":
    main()
