#!/usr/bin/env python3
"""Make the geometries shipped in meshes/ (see meshes/README.md).

What it makes:
  1. phantom-cylinder.obj  the paper phantom's skin (radius 55 mm, length 200 mm) as a closed
                           OBJ surface in mm: 512 facets round, capped ends.
  2. calf-leg.stl          a tapered leg with a calf bulge, binary STL in mm: ankle 35 mm,
                           calf 50 mm at 200 mm, knee 45 mm at 300 mm (half-widths), an
                           elliptical section (depth 0.9 x width) with two gastrocnemius lobes at
                           the back; the leg stands along +z.
  3. three-layer-limb.msh  the phantom (radius 55 mm, 15 mm bone, 200 mm, six 33.3 mm bands)
                           with skin (0-5 mm deep), fat (5-15 mm) and muscle (15-40 mm) as
                           three volumes, meshed by Gmsh with 10-node tetrahedra, MSH 4.1 ASCII,
                           in metres. Physical groups: volumes "skin", "fat", "muscle"; surfaces
                           "bone", "bladder_1".."bladder_6", "bottom_end", "top_end".

How to run (1 and 2 need only Python; 3 needs the gmsh module):
    python3 -m venv /tmp/gmsh && /tmp/gmsh/bin/pip install gmsh
    /tmp/gmsh/bin/python meshes/make_meshes.py

The outputs are deterministic for a given Gmsh version (4.15.2 made the shipped file).
"""

import math
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def cylinder_obj(path, radius=55.0, length=200.0, facets=512):
    # 1. Side wall: one quad (two triangles) per facet; caps: fans to a centre vertex.
    lines = ["# phantom-cylinder: radius %g mm, length %g mm, %d facets (made by make_meshes.py)"
             % (radius, length, facets)]
    for z in (0.0, length):
        for k in range(facets):
            t = 2 * math.pi * k / facets
            lines.append("v %.9f %.9f %.9f" % (radius * math.cos(t), radius * math.sin(t), z))
    lines.append("v 0 0 0")
    lines.append("v 0 0 %.9f" % length)
    bottom_centre, top_centre = 2 * facets + 1, 2 * facets + 2
    for k in range(facets):
        a, b = k + 1, (k + 1) % facets + 1          # bottom ring (1-based)
        c, d = a + facets, b + facets               # top ring
        lines.append("f %d %d %d" % (a, b, d))      # outward: counter-clockwise seen from outside
        lines.append("f %d %d %d" % (a, d, c))
        lines.append("f %d %d %d" % (bottom_centre, b, a))
        lines.append("f %d %d %d" % (top_centre, c, d))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def calf_radius(theta, z):
    # 2. Half-width profile r(z) (linear between knots) times rho(theta): the shape of
    # cuffsim's two_lobe section with aspect 0.9, lobes 0.15 high at -90 +- 25 deg, 25 deg wide.
    knots = [(0.0, 35.0), (200.0, 50.0), (300.0, 45.0)]
    r = knots[-1][1]
    for (z0, r0), (z1, r1) in zip(knots, knots[1:]):
        if z <= z1:
            r = r0 + (r1 - r0) * (z - z0) / (z1 - z0)
            break
    aspect = 0.9
    c, s = math.cos(theta), math.sin(theta)
    ellipse = aspect / math.sqrt(aspect * aspect * c * c + s * s)

    def g(centre):
        d = math.remainder(theta - centre, 2 * math.pi) / math.radians(25)
        return math.exp(-d * d)

    lobes = g(math.radians(-90 - 25)) + g(math.radians(-90 + 25))
    return r * ellipse * (1 + 0.15 * lobes)


def calf_stl(path, length=300.0, around=240, rings=61):
    verts, tris = [], []
    for j in range(rings):
        z = length * j / (rings - 1)
        for k in range(around):
            t = 2 * math.pi * k / around
            r = calf_radius(t, z)
            verts.append((r * math.cos(t), r * math.sin(t), z))
    bottom = len(verts)
    verts.append((0.0, 0.0, 0.0))
    top = len(verts)
    verts.append((0.0, 0.0, length))
    for j in range(rings - 1):
        for k in range(around):
            a = j * around + k
            b = j * around + (k + 1) % around
            tris.append((a, b, b + around))
            tris.append((a, b + around, a + around))
    for k in range(around):
        a, b = k, (k + 1) % around
        tris.append((bottom, b, a))
        a2, b2 = a + (rings - 1) * around, b + (rings - 1) * around
        tris.append((top, a2, b2))
    with open(path, "wb") as f:
        f.write(b"calf-leg: tapered leg with a calf bulge, mm (make_meshes.py)".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            p = [verts[i] for i in t]
            u = [p[1][i] - p[0][i] for i in range(3)]
            v = [p[2][i] - p[0][i] for i in range(3)]
            n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
            ln = math.sqrt(sum(x * x for x in n)) or 1.0
            f.write(struct.pack("<3f", *[x / ln for x in n]))
            for q in p:
                f.write(struct.pack("<3f", *q))
            f.write(struct.pack("<H", 0))


def three_layer_msh(path, size_max=0.008, size_min=0.004):
    import gmsh

    R, RB, L, N = 0.055, 0.015, 0.2, 6
    layers = [("skin", R - 0.005, R), ("fat", R - 0.015, R - 0.005), ("muscle", RB, R - 0.015)]
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("three-layer-limb")
    occ = gmsh.model.occ
    # 3. Stacked annular cylinders, one per band and layer, fused into one conforming model.
    pieces = []
    for k in range(N):
        z0, h = L * k / N, L / N
        for _, r0, r1 in layers:
            outer = occ.addCylinder(0, 0, z0, 0, 0, h, r1)
            inner = occ.addCylinder(0, 0, z0, 0, 0, h, r0)
            cut, _ = occ.cut([(3, outer)], [(3, inner)])
            pieces += cut
    occ.fragment(pieces, [])
    occ.synchronize()
    # 4. Physical groups by position.
    by_layer = {name: [] for name, _, _ in layers}
    # (Bounding boxes from OpenCASCADE may be loose by a little: compare with 0.1 mm tolerance.)
    for _, tag in gmsh.model.getEntities(3):
        r_out = gmsh.model.getBoundingBox(3, tag)[3]
        for name, r0, r1 in layers:
            if abs(r_out - r1) < 1e-4:
                by_layer[name].append(tag)
    for name, tags in by_layer.items():
        gmsh.model.addPhysicalGroup(3, tags, name=name)
    bone, bottom, top, bands = [], [], [], {k: [] for k in range(N)}
    for _, tag in gmsh.model.getEntities(2):
        xmax = gmsh.model.getBoundingBox(2, tag)[3]
        _, _, zc = occ.getCenterOfMass(2, tag)
        normal = gmsh.model.getNormal(tag, [0.5, 0.5])
        if abs(abs(normal[2]) - 1) < 1e-6:  # an end face
            if abs(zc) < 1e-6:
                bottom.append(tag)
            elif abs(zc - L) < 1e-6:
                top.append(tag)
            continue
        if abs(xmax - RB) < 1e-4:
            bone.append(tag)
        elif abs(xmax - R) < 1e-4:
            bands[int(zc / (L / N))].append(tag)
    gmsh.model.addPhysicalGroup(2, bone, name="bone")
    gmsh.model.addPhysicalGroup(2, bottom, name="bottom_end")
    gmsh.model.addPhysicalGroup(2, top, name="top_end")
    for k in range(N):
        gmsh.model.addPhysicalGroup(2, bands[k], name="bladder_%d" % (k + 1))
    # 5. Mesh: 10-node tetrahedra, mid-side nodes on the curved surfaces.
    gmsh.option.setNumber("Mesh.MeshSizeMax", size_max)
    gmsh.option.setNumber("Mesh.MeshSizeMin", size_min)
    gmsh.option.setNumber("Mesh.ElementOrder", 2)
    gmsh.option.setNumber("Mesh.HighOrderOptimize", 0)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 0)
    gmsh.option.setNumber("Mesh.SaveAll", 0)
    gmsh.model.mesh.generate(3)
    gmsh.write(path)
    gmsh.finalize()


if __name__ == "__main__":
    cylinder_obj(os.path.join(HERE, "phantom-cylinder.obj"))
    calf_stl(os.path.join(HERE, "calf-leg.stl"))
    try:
        import gmsh  # noqa: F401
    except ImportError:
        print("gmsh is not installed: three-layer-limb.msh not made (see the docstring)")
    else:
        three_layer_msh(os.path.join(HERE, "three-layer-limb.msh"))
        # The same limb coarse, for tests that need several full-order solves of it.
        three_layer_msh(os.path.join(HERE, "three-layer-limb-coarse.msh"), 0.018, 0.009)
    print("made the meshes in", HERE)
