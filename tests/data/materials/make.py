#!/usr/bin/env python3
"""Writes materials.gltf: ten 0.8 x 0.8 quads in a row at x = -4.5 .. 4.5
facing +Z, one material case each, and below them, at y = -0.85, two
normal-mapped quads with TANGENTs (one morphed), seen by an orthographic
camera (tests/materials.rs reads each quad's centre pixel). Run from this
folder."""
import base64, json, math, struct, zlib

def png(w, h, rgba):
    raw = b"".join(b"\0" + bytes(rgba[y * w * 4:(y + 1) * w * 4]) for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
    data += chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    return "data:image/png;base64," + base64.b64encode(data).decode()

h = 0.4
pos = [(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)]
nrm = [(0, 0, 1)] * 4
uv = [(0, 1), (1, 1), (1, 0), (0, 0)]
idx = [0, 1, 2, 0, 2, 3]
blob = b"".join(struct.pack("<3f", *p) for p in pos)
blob += b"".join(struct.pack("<3f", *n) for n in nrm)
blob += b"".join(struct.pack("<2f", *t) for t in uv)
blob += struct.pack("<6H", *idx)
# 4: TANGENT (0, 1, 0, 1): +Y, not the coordinates' +u = +X. 5: TANGENT
# (1, 0, 0, 1) and 6: a morph target's deltas, position 0 and tangent
# (-1, 1, 0): at weight 0.5 the tangent is (0.5, 0.5, 0).
quad_bytes = len(blob)
blob += b"".join(struct.pack("<4f", 0, 1, 0, 1) for _ in range(4))
blob += b"".join(struct.pack("<4f", 1, 0, 0, 1) for _ in range(4))
blob += b"".join(struct.pack("<3f", 0, 0, 0) for _ in range(4))
blob += b"".join(struct.pack("<3f", -1, 1, 0) for _ in range(4))

tilt = 0.5
images = [
    # 0: emissive texel (sRGB)
    png(1, 1, [128, 255, 64, 255]),
    # 1: mask: left texel alpha 0.2, right 0.9
    png(2, 1, [255, 255, 255, 51, 255, 255, 255, 230]),
    # 2: normal map: tangent-space (sin t, 0, cos t)
    png(1, 1, [round((0.5 + 0.5 * math.sin(tilt)) * 255), 128, round((0.5 + 0.5 * math.cos(tilt)) * 255), 255]),
    # 3: occlusion 0 in R
    png(1, 1, [0, 255, 255, 255]),
]
nearest = {"magFilter": 9728, "minFilter": 9728}
gltf = {
    "asset": {"version": "2.0", "generator": "orrery tests/data/materials/make.py"},
    "extensionsUsed": ["KHR_materials_unlit", "KHR_materials_emissive_strength"],
    "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
    "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": 48},
        {"buffer": 0, "byteOffset": 48, "byteLength": 48},
        {"buffer": 0, "byteOffset": 96, "byteLength": 32},
        {"buffer": 0, "byteOffset": 128, "byteLength": 12},
        {"buffer": 0, "byteOffset": 140, "byteLength": 64},
        {"buffer": 0, "byteOffset": 204, "byteLength": 64},
        {"buffer": 0, "byteOffset": 268, "byteLength": 48},
        {"buffer": 0, "byteOffset": 316, "byteLength": 48},
    ],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-h, -h, 0], "max": [h, h, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"},
        {"bufferView": 4, "componentType": 5126, "count": 4, "type": "VEC4"},
        {"bufferView": 5, "componentType": 5126, "count": 4, "type": "VEC4"},
        {"bufferView": 6, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 0]},
        {"bufferView": 7, "componentType": 5126, "count": 4, "type": "VEC3"},
    ],
    "images": [{"uri": u} for u in images],
    "samplers": [nearest],
    "textures": [{"source": i, "sampler": 0} for i in range(len(images))],
    "materials": [
        {"name": "dielectric", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.2, 0.2, 1], "metallicFactor": 0, "roughnessFactor": 0.5}},
        {"name": "metal", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.5, 1], "metallicFactor": 1, "roughnessFactor": 0.3}},
        {"name": "emissive", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0},
         "emissiveFactor": [1, 0.5, 0.25], "emissiveTexture": {"index": 0},
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 0.8}}},
        {"name": "unlit", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 0.9, 1]}, "extensions": {"KHR_materials_unlit": {}}},
        {"name": "mask", "alphaMode": "MASK", "alphaCutoff": 0.5, "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 0.9, 1], "baseColorTexture": {"index": 1}}, "extensions": {"KHR_materials_unlit": {}}},
        {"name": "blend red", "alphaMode": "BLEND", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 0.5]}, "extensions": {"KHR_materials_unlit": {}}},
        {"name": "opaque green", "pbrMetallicRoughness": {"baseColorFactor": [0, 1, 0, 1]}, "extensions": {"KHR_materials_unlit": {}}},
        {"name": "blend blue", "alphaMode": "BLEND", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 1, 0.5]}, "extensions": {"KHR_materials_unlit": {}}},
        {"name": "normal map", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0, "roughnessFactor": 1}, "normalTexture": {"index": 2}},
        {"name": "occlusion", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0, "roughnessFactor": 1}, "occlusionTexture": {"index": 3, "strength": 0.5}},
        {"name": "double sided", "doubleSided": True, "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.2, 0.2, 1], "metallicFactor": 0, "roughnessFactor": 0.5}},
        {"name": "glossy", "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.1, 0.1, 1], "metallicFactor": 0, "roughnessFactor": 0.4}},
    ],
    "cameras": [{"name": "front", "type": "orthographic", "orthographic": {"xmag": 5, "ymag": 1.25, "znear": 0.1, "zfar": 100}}],
}
attrs = {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}
gltf["meshes"] = [{"name": m["name"], "primitives": [{"attributes": attrs, "indices": 3, "material": i}]} for i, m in enumerate(gltf["materials"])]
gltf["meshes"][11]["name"] = "glossy"
gltf["meshes"].append({"name": "tangent", "primitives": [{"attributes": dict(attrs, TANGENT=4), "indices": 3, "material": 8}]})
gltf["meshes"].append({"name": "morphed tangent", "weights": [0.5], "primitives": [{
    "attributes": dict(attrs, TANGENT=5), "indices": 3, "material": 8,
    "targets": [{"POSITION": 6, "TANGENT": 7}]}]})
light = [0.45, 0.8, 0.35]
l = [x / math.sqrt(sum(y * y for y in light)) for x in light]
half = [l[0], l[1], l[2] + 1]
half = [x / math.sqrt(sum(y * y for y in half)) for x in half]
# The rotation taking +Z to `half`: about Z x half, by acos(half.z).
axis = [-half[1], half[0], 0]
axis = [x / math.sqrt(sum(y * y for y in axis)) for x in axis]
angle = math.acos(half[2])
glossy_turn = tuple([x * math.sin(angle / 2) for x in axis] + [math.cos(angle / 2)])
# (mesh, translation, rotation): the near blended quads come before the
# far ones, so only sorting draws them in the right order.
placed = [
    (0, (-4.5, 0, 0), None), (1, (-3.5, 0, 0), None), (2, (-2.5, 0, 0), None),
    (3, (-1.5, 0, 0), None), (4, (-0.5, 0, 0), None),
    (5, (0.5, 0, 0), None), (6, (0.5, 0, -0.5), None),
    (5, (1.5, 0, 0), None), (7, (1.5, 0, -0.3), None),
    (8, (2.5, 0, 0), None), (9, (3.5, 0, 0), None),
    (10, (4.5, 0, 0), (0, 1, 0, 0)),
    (12, (-4.5, -0.85, 0), None), (13, (-3.5, -0.85, 0), None),
    # Facing the half vector of the light and +Z (the orthographic view
    # direction): its highlight's peak, seen only along the camera's axis.
    (11, (-2.5, -0.85, 0), glossy_turn),
]
gltf["nodes"] = []
for mesh, t, r in placed:
    n = {"name": gltf["meshes"][mesh]["name"], "mesh": mesh, "translation": list(t)}
    if r:
        n["rotation"] = list(r)
    gltf["nodes"].append(n)
gltf["nodes"].append({"name": "camera", "camera": 0, "translation": [0, 0, 10]})
gltf["scenes"] = [{"nodes": list(range(len(gltf["nodes"])))}]
gltf["scene"] = 0
open("materials.gltf", "w").write(json.dumps(gltf, indent=1) + "\n")

# animated.gltf: four unlit or emissive quads at x = -1.5 .. 1.5 whose
# materials KHR_animation_pointer animates over 2 s (tests/materials.rs):
# 0 baseColorFactor LINEAR red -> blue; 1 emissiveFactor STEP black ->
# green at t = 1; 2 alphaCutoff LINEAR 0.2 -> 0.8 over a texel of alpha
# 0.5; 3 the base texture's KHR_texture_transform offset LINEAR (0, 0) ->
# (0.5, 0) over a static offset of (0.3, 0), the texture red | green.
times = [0.0, 1.0, 2.0]
def floats(v):
    return b"".join(struct.pack("<f", x) for x in v)
anim_data = [
    floats(times),                                   # 0 times
    floats([1, 0, 0, 1, 0.5, 0, 0.5, 1, 0, 0, 1, 1]),  # 1 base colour VEC4
    floats([0, 0, 0, 0, 1, 0, 0, 1, 0]),             # 2 emissive VEC3
    floats([0.2, 0.5, 0.8]),                         # 3 cutoff SCALAR
    floats([0, 0, 0.25, 0, 0.5, 0]),                 # 4 offset VEC2
]
# The quad alone (no tangent data).
blob2 = bytearray(blob[:quad_bytes])
while len(blob2) % 4:
    blob2 += b"\0"
views, accessors = list(gltf["bufferViews"][:4]), list(gltf["accessors"][:4])
kinds = ["SCALAR", "VEC4", "VEC3", "SCALAR", "VEC2"]
for d, kind in zip(anim_data, kinds):
    views.append({"buffer": 0, "byteOffset": len(blob2), "byteLength": len(d)})
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
    acc = {"bufferView": len(views) - 1, "componentType": 5126, "count": len(d) // 4 // n, "type": kind}
    if kind == "SCALAR" and d == anim_data[0]:
        acc["min"], acc["max"] = [0.0], [2.0]
    accessors.append(acc)
    blob2 += d
first = 4
unlit = {"KHR_materials_unlit": {}}
animated = {
    "asset": {"version": "2.0", "generator": "orrery tests/data/materials/make.py"},
    "extensionsUsed": ["KHR_materials_unlit", "KHR_animation_pointer", "KHR_texture_transform"],
    "buffers": [{"byteLength": len(blob2), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob2)).decode()}],
    "bufferViews": views,
    "accessors": accessors,
    "images": [{"uri": png(1, 1, [255, 255, 255, 128])}, {"uri": png(2, 1, [255, 0, 0, 255, 0, 255, 0, 255])}],
    "samplers": [nearest],
    "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}],
    "materials": [
        {"name": "colour", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}, "extensions": unlit},
        {"name": "glow", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0}, "emissiveFactor": [0, 0, 0]},
        {"name": "cutoff", "alphaMode": "MASK", "alphaCutoff": 0.2, "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "baseColorTexture": {"index": 0}}, "extensions": unlit},
        {"name": "offset", "pbrMetallicRoughness": {"baseColorTexture": {"index": 1, "extensions": {"KHR_texture_transform": {"offset": [0.3, 0]}}}}, "extensions": unlit},
    ],
    "cameras": [{"name": "front", "type": "orthographic", "orthographic": {"xmag": 2, "ymag": 0.5, "znear": 0.1, "zfar": 100}}],
}
animated["meshes"] = [{"name": m["name"], "primitives": [{"attributes": attrs, "indices": 3, "material": i}]} for i, m in enumerate(animated["materials"])]
animated["nodes"] = [{"name": m["name"], "mesh": i, "translation": [-1.5 + i, 0, 0]} for i, m in enumerate(animated["materials"])]
animated["nodes"].append({"name": "camera", "camera": 0, "translation": [0, 0, 10]})
animated["scenes"] = [{"nodes": list(range(len(animated["nodes"])))}]
animated["scene"] = 0
def pointer(p, sampler):
    return {"sampler": sampler, "target": {"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": p}}}}
animated["animations"] = [{
    "name": "materials",
    "samplers": [
        {"input": first, "output": first + 1, "interpolation": "LINEAR"},
        {"input": first, "output": first + 2, "interpolation": "STEP"},
        {"input": first, "output": first + 3, "interpolation": "LINEAR"},
        {"input": first, "output": first + 4, "interpolation": "LINEAR"},
    ],
    "channels": [
        pointer("/materials/0/pbrMetallicRoughness/baseColorFactor", 0),
        pointer("/materials/1/emissiveFactor", 1),
        pointer("/materials/2/alphaCutoff", 2),
        pointer("/materials/3/pbrMetallicRoughness/baseColorTexture/extensions/KHR_texture_transform/offset", 3),
        # Not the texture whose coordinates are shared: skipped, warned.
        pointer("/materials/3/emissiveTexture/extensions/KHR_texture_transform/offset", 3),
    ],
}]
open("animated.gltf", "w").write(json.dumps(animated, indent=1) + "\n")
