#!/usr/bin/env python3
"""Writes the tiny .llm seeds in fuzz/corpus/llm/ ("Linden Binary Mesh 1.0",
../shared/docs/lad_format.md section 2). Run from anywhere; deterministic."""
import pathlib
import struct

OUT = pathlib.Path(__file__).resolve().parent / "corpus" / "llm"


def name64(text):
    return text.encode().ljust(64, b"\0")


def llm(positions, faces, weights=None, detail=False, joints=(), morphs=(),
        remaps=None, end_marker=True):
    n = len(positions)
    out = bytearray(b"Linden Binary Mesh 1.0".ljust(24, b"\0"))
    out += struct.pack("<BB", weights is not None, detail)
    out += struct.pack("<3f", 0, 9, 0)        # header position (ignored)
    out += struct.pack("<3f", 0, 0, 0)        # rotation
    out += struct.pack("<B", 0)               # rotation order
    out += struct.pack("<3f", 1, 1, 1)        # scale
    out += struct.pack("<H", n)
    for p in positions:
        out += struct.pack("<3f", *p)
    for _ in positions:
        out += struct.pack("<3f", 0, 0, 1)    # normals
    for _ in positions:
        out += struct.pack("<3f", 1, 0, 0)    # binormals
    for i, _ in enumerate(positions):
        out += struct.pack("<2f", i / max(n, 1), 0.5)
    if detail:
        for _ in positions:
            out += struct.pack("<2f", 0, 0)
    if weights is not None:
        out += struct.pack(f"<{n}f", *weights)
    out += struct.pack("<H", len(faces))
    for f in faces:
        out += struct.pack("<3h", *f)
    if weights is not None:
        out += struct.pack("<H", len(joints))
        for j in joints:
            out += name64(j)
    for name, records in morphs:
        out += name64(name) + struct.pack("<i", len(records))
        for index, delta in records:
            out += struct.pack("<I3f", index, *delta)
            out += struct.pack("<3f3f2f", 0, 0, 0, 0, 0, 0, 0, 0)
    if end_marker:
        out += name64("End Morphs")
    if remaps is not None:
        out += struct.pack("<i", len(remaps))
        for src, dst in remaps:
            out += struct.pack("<ii", src, dst)
    return bytes(out)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    tri = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    quad = tri + [(1, 1, 0), (1, 0, 0)]  # vertex 4 duplicates vertex 1 (a seam)
    seeds = {
        # The eye file's shape: no weights, no morphs, a remap count of 0.
        "triangle.llm": llm(tri, [(0, 1, 2)], remaps=[]),
        # Everything: weights, detail UVs, joints, two morphs, a remap.
        "full.llm": llm(quad, [(0, 1, 2), (2, 4, 3)], weights=[2.0, 1.5, 2.0, 1.0, 1.5],
                        detail=True, joints=["mHead", "mNeck"],
                        morphs=[("Big_Nose", [(1, (0.01, 0, 0)), (4, (0.01, 0, 0))]),
                                ("Pop_Eye", [(3, (0, 0, -0.002))])],
                        remaps=[(4, 1)]),
        # The morph loop ends at end of file (no marker, no remap count).
        "no_end_marker.llm": llm(tri, [(0, 2, 1)], morphs=[("Wide", [(0, (0.1, 0, 0))])],
                                 end_marker=False),
    }
    for name, data in seeds.items():
        (OUT / name).write_bytes(data)


if __name__ == "__main__":
    main()
