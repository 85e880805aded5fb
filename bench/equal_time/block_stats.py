#!/usr/bin/env python3
"""Mean +- standard error of a pixel rectangle's mean luminance over independent renders.

Usage: block_stats.py --rect X Y W H [--norm X Y W H] LABEL=GLOB [LABEL=GLOB ...]

Each GLOB names PFM images (`speculum convert x.exr x.pfm`), one per independent render (its
own --seed). Rectangles are in whole-film pixels (x right, y down from the top-left); an image
smaller than the film is taken to be a crop window whose offset is given per group as
LABEL@OX,OY=GLOB. --norm adds the per-render ratio rect / norm-rect, a self-normalised figure
that cancels a render's global scale error (for instance erpt's mean luminance).
The standard error is the spread of the per-render means / sqrt(n): it needs n >= 2 and is
optimistic for heavy-tailed estimators when n is small.

Pure Python (no numpy): PFM is little- or big-endian float32, rows bottom to top.
"""
import argparse
import glob
import math
import struct
import sys


def read_luminance(path):
    """Rows top to bottom of Rec. 709 luminance; (rows, width, height)."""
    with open(path, 'rb') as f:
        kind = f.readline().strip()
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        c = 3 if kind == b'PF' else 1
        data = struct.unpack(('<' if scale < 0 else '>') + '%df' % (w * h * c), f.read(w * h * c * 4))
    rows = []
    for y in range(h - 1, -1, -1):
        row = data[y * w * c:(y + 1) * w * c]
        rows.append([0.2126 * row[i] + 0.7152 * row[i + 1] + 0.0722 * row[i + 2] if c == 3 else row[i]
                     for i in range(0, w * c, c)])
    return rows, w, h


def rect_mean(rows, rect, off):
    x, y, w, h = rect
    x -= off[0]
    y -= off[1]
    if x < 0 or y < 0 or y + h > len(rows) or x + w > len(rows[0]):
        sys.exit('block_stats: rectangle %s lies outside the image (crop offset %s)' % (rect, off))
    return sum(sum(r[x:x + w]) for r in rows[y:y + h]) / (w * h)


def mean_se(v):
    n = len(v)
    m = sum(v) / n
    se = math.sqrt(sum((a - m) ** 2 for a in v) / (n - 1) / n) if n > 1 else float('nan')
    return m, se


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--rect', type=int, nargs=4, required=True, metavar=('X', 'Y', 'W', 'H'))
    ap.add_argument('--norm', type=int, nargs=4, metavar=('X', 'Y', 'W', 'H'))
    ap.add_argument('groups', nargs='+', metavar='LABEL[@OX,OY]=GLOB')
    a = ap.parse_args()
    print('%-20s %4s  %-20s %-20s' % ('group', 'n', 'rect mean +- se', 'rect / norm +- se' if a.norm else ''))
    for g in a.groups:
        label, _, pattern = g.partition('=')
        label, _, o = label.partition('@')
        off = tuple(int(v) for v in o.split(',')) if o else (0, 0)
        files = sorted(glob.glob(pattern))
        if not files:
            sys.exit('block_stats: no file matches %s' % pattern)
        vals, ratios = [], []
        for f in files:
            rows, _, _ = read_luminance(f)
            vals.append(rect_mean(rows, a.rect, off))
            if a.norm:
                ratios.append(vals[-1] / rect_mean(rows, a.norm, off))
        m, se = mean_se(vals)
        line = '%-20s %4d  %.5f +- %.5f' % (label, len(files), m, se)
        if a.norm:
            line += '   %.4f +- %.4f' % mean_se(ratios)
        print(line)


if __name__ == '__main__':
    main()
