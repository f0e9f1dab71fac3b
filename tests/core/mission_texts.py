"""Mission texts the mission tests share."""

from __future__ import annotations

#: The smallest mission with all three kinds of area (explicit cells, rows and a generator).
MINIMAL = """
[mission]
name = "t"
[map]
width = 20
height = 10
[[map.areas]]
kind = "open"
x = [0, 8]
[[map.areas]]
kind = "known"
x = [8, 14]
cells = [[9, 2], [10, 2]]
rows = ["..#...", "......"]
[[map.areas]]
kind = "unknown"
x = [14, 20]
generator = { density = 0.3, seed = 5 }
[target]
start = [3, 5]
[pursuers]
count = 1
starts = [[0, 5]]
"""
