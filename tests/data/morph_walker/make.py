#!/usr/bin/env python3
"""Writes walker.gltf: a two-footed walker whose gaits also animate a morph
target, for tests/morph.rs (morph weights under locomotion). Run from this
folder.

Nodes: 0 "hips" at y = 1 with children 1 "foot L", 2 "foot R" (leaves on
the ground) and 3 "face", which draws a triangle with one morph target
(its position delta +Y). Clips, each a loop:
- "Walk" (1 s): each foot planted for the first half of its cycle, moving
  -Z at 1 unit/s (z 0.25 -> -0.25 on y = 0), then swung back (up 0.2),
  foot R half a cycle behind; the face's weight 0 -> 1 -> 0 (LINEAR).
- "Run" (0.5 s): the same stride in half the time (2 units/s); the face's
  weight 1 -> 0.25 -> 1.
"""
import base64, json, struct

def floats(v):
    return b"".join(struct.pack("<f", x) for x in v)

blob = bytearray()
views, accessors = [], []

def add(data, kind, count, minmax=None):
    while len(blob) % 4:
        blob.append(0)
    views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
    blob.extend(data)
    a = {"bufferView": len(views) - 1, "componentType": 5126, "count": count, "type": kind}
    if minmax:
        a["min"], a["max"] = minmax
    accessors.append(a)
    return len(accessors) - 1

tri = [(-0.2, 0, 0), (0.2, 0, 0), (0, 0.3, 0)]
positions = add(floats([c for p in tri for c in p]), "VEC3", 3, ([-0.2, 0, 0], [0.2, 0.3, 0]))
normals = add(floats([0, 0, 1] * 3), "VEC3", 3)
delta = add(floats([0, 0.1, 0] * 3), "VEC3", 3, ([0, 0.1, 0], [0, 0.1, 0]))

def stride(duration, phase):
    """A foot's (times, translations): planted for half the cycle, then
    swung; `phase` in cycles delays it."""
    keys = [(0.0, (0.25, 0.0)), (0.5, (-0.25, 0.0)), (0.75, (0.0, 0.2)), (1.0, (0.25, 0.0))]
    def at(u):
        u %= 1.0
        for (a, pa), (b, pb) in zip(keys, keys[1:]):
            if a <= u <= b:
                f = (u - a) / (b - a)
                return tuple(pa[i] + f * (pb[i] - pa[i]) for i in range(2))
    us = sorted(set([0.0, 1.0] + [((k - phase) % 1.0) for k, _ in keys]))
    times = [u * duration for u in us]
    values = []
    for u in us:
        z, y = at(u + phase)
        values.append((0.15 if phase == 0 else -0.15, y - 1.0, z))
    return times, values

animations = []
for name, duration, weights in [("Walk", 1.0, [0.0, 1.0, 0.0]), ("Run", 0.5, [1.0, 0.25, 1.0])]:
    samplers, channels = [], []
    for node, phase in [(1, 0.0), (2, 0.5)]:
        times, values = stride(duration, phase)
        t = add(floats(times), "SCALAR", len(times), ([times[0]], [times[-1]]))
        v = add(floats([c for p in values for c in p]), "VEC3", len(values))
        samplers.append({"input": t, "output": v, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": "translation"}})
    wt = [0.0, duration / 2, duration]
    t = add(floats(wt), "SCALAR", 3, ([0.0], [duration]))
    v = add(floats(weights), "SCALAR", 3)
    samplers.append({"input": t, "output": v, "interpolation": "LINEAR"})
    channels.append({"sampler": len(samplers) - 1, "target": {"node": 3, "path": "weights"}})
    animations.append({"name": name, "samplers": samplers, "channels": channels})

gltf = {
    "asset": {"version": "2.0", "generator": "orrery tests/data/morph_walker/make.py"},
    "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}],
    "bufferViews": views,
    "accessors": accessors,
    "meshes": [{"name": "face", "weights": [0.5], "primitives": [{
        "attributes": {"POSITION": positions, "NORMAL": normals},
        "targets": [{"POSITION": delta}]}]}],
    "nodes": [
        {"name": "hips", "translation": [0, 1, 0], "children": [1, 2, 3]},
        {"name": "foot L", "translation": [0.15, -1, 0.25]},
        {"name": "foot R", "translation": [-0.15, -1, -0.25]},
        {"name": "face", "mesh": 0},
    ],
    "animations": animations,
    "scenes": [{"nodes": [0]}],
    "scene": 0,
}
open("walker.gltf", "w").write(json.dumps(gltf, indent=1) + "\n")
