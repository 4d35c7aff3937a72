"""Mitsuba 3 XML -> LuxCore scene properties, for the subset the equal-time scenes use.

Supported: `<default>`/`$name` parameters; top-level and nested `<bsdf>` with `<ref>`; `twosided`
(unwrapped: LuxCore surfaces are two-sided); diffuse -> matte; dielectric -> glass;
roughdielectric -> roughglass; conductor -> mirror (reflectance 1 for the default "none"
material, else the normal-incidence Fresnel of eta/k); roughconductor (ggx/beckmann) -> metal2
with n/k and u/vroughness = alpha (LuxCore's metal2 microfacet is GGX with alpha = roughness);
plastic/roughplastic -> glossy2 (approximate); shapes obj, ply, rectangle, sphere, cube (written as
binary PLY, spheres tessellated with smooth normals; emissive spheres coarsely, see below) with `to_world` (translate, scale, rotate,
matrix, lookat); area emitters (radiance, one-sided, gain 1: LuxCore then emits the given radiance);
perspective sensor (fov, fov_axis -> LuxCore's fov, which spans the longer image side;
lookat/matrix);
film size and box/tent filter (tent has no LuxCore equivalent; a 1-pixel box is used instead).
Everything else raises `Unsupported` naming the element, so a converted scene is never silently
different.

Conventions: Mitsuba's look-at camera has image right = dir x up, as LuxCore's, so no mirroring is
needed. Depth (set by peer_luxcore.py): LuxCore path depth d matched Mitsuba max_depth d in a
measurement (mean ratio 0.999 on the Cornell box; d - 1 was 3 % dark).
"""
import math
import os
import re
import struct
import xml.etree.ElementTree as ET


class Unsupported(Exception):
    pass


# ---------------------------------------------------------------- small linear algebra (4x4 lists)


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def ident():
    return [[float(i == j) for j in range(4)] for i in range(4)]


def xform_point(m, p):
    v = [sum(m[i][k] * p[k] for k in range(3)) + m[i][3] for i in range(4)]
    return [v[0] / v[3], v[1] / v[3], v[2] / v[3]] if v[3] not in (0.0, 1.0) else v[:3]


def xform_dir(m, d):
    return [sum(m[i][k] * d[k] for k in range(3)) for i in range(3)]


def inv3(m):
    a = [[m[i][j] for j in range(3)] for i in range(3)]
    det = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
           - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
           + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    if det == 0:
        raise Unsupported("singular transform")
    c = [[0.0] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(3):
            r = [k for k in range(3) if k != j]
            s = [k for k in range(3) if k != i]
            minor = a[r[0]][s[0]] * a[r[1]][s[1]] - a[r[0]][s[1]] * a[r[1]][s[0]]
            c[i][j] = (-1) ** (i + j) * minor / det
    return c


def normalize(v):
    n = math.sqrt(sum(x * x for x in v)) or 1.0
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def vec(s):
    parts = [float(x) for x in re.split(r"[,\s]+", s.strip()) if x]
    return parts


def parse_transform(el):
    m = ident()
    for t in el:
        if t.tag == "translate":
            v = [float(t.get(k, "0")) for k in "xyz"]
            if t.get("value"):
                v = vec(t.get("value"))
            op = ident()
            for i in range(3):
                op[i][3] = v[i]
        elif t.tag == "scale":
            if t.get("value"):
                v = vec(t.get("value"))
                v = v * 3 if len(v) == 1 else v
            else:
                v = [float(t.get(k, "1")) for k in "xyz"]
            op = ident()
            for i in range(3):
                op[i][i] = v[i]
        elif t.tag == "rotate":
            ax = normalize(vec(t.get("value")) if t.get("value") else
                           [float(t.get(k, "0")) for k in "xyz"])
            a = math.radians(float(t.get("angle", "0")))
            c, s = math.cos(a), math.sin(a)
            x, y, z = ax
            op = [[c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s, 0],
                  [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s, 0],
                  [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c), 0],
                  [0, 0, 0, 1]]
        elif t.tag == "matrix":
            v = vec(t.get("value"))
            if len(v) != 16:
                raise Unsupported("matrix with %d values" % len(v))
            op = [v[4 * i:4 * i + 4] for i in range(4)]
        elif t.tag == "lookat":
            o, tg, up = vec(t.get("origin")), vec(t.get("target")), vec(t.get("up", "0,1,0"))
            d = normalize([tg[i] - o[i] for i in range(3)])
            left = normalize(cross(up, d))
            nup = cross(d, left)
            op = [[left[i], nup[i], d[i], o[i]] for i in range(3)] + [[0, 0, 0, 1]]
        else:
            raise Unsupported("transform element <%s>" % t.tag)
        m = mat_mul(op, m)
    return m


# ---------------------------------------------------------------- geometry


def load_obj(path):
    vs, ns, tris = [], [], []
    with open(path) as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                vs.append([float(x) for x in p[1:4]])
            elif p[0] == "vn":
                ns.append([float(x) for x in p[1:4]])
            elif p[0] == "f":
                idx = []
                for c in p[1:]:
                    q = c.split("/")
                    vi = int(q[0])
                    vi = vi - 1 if vi > 0 else len(vs) + vi
                    ni = None
                    if len(q) > 2 and q[2]:
                        ni = int(q[2])
                        ni = ni - 1 if ni > 0 else len(ns) + ni
                    idx.append((vi, ni))
                for k in range(1, len(idx) - 1):
                    tris.append((idx[0], idx[k], idx[k + 1]))
    pos, nor = [], []
    use_n = bool(ns) and all(c[1] is not None for t in tris for c in t)
    for t in tris:
        for vi, ni in t:
            pos.append(vs[vi])
            if use_n:
                nor.append(ns[ni])
    faces = [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(len(tris))]
    return pos, (nor if use_n else None), faces


def uv_sphere(nu=128, nv=64):
    pos, faces = [], []
    for j in range(nv + 1):
        th = math.pi * j / nv
        for i in range(nu + 1):
            ph = 2 * math.pi * i / nu
            pos.append([math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)])
    row = nu + 1
    for j in range(nv):
        for i in range(nu):
            a, b, c, d = j * row + i, j * row + i + 1, (j + 1) * row + i, (j + 1) * row + i + 1
            # outward-facing (counter-clockwise seen from outside)
            if j > 0:
                faces.append((a, b, c))
            if j < nv - 1:
                faces.append((b, d, c))
    return pos, [p[:] for p in pos], faces


def mesh_area(pos, faces):
    total = 0.0
    for a, b, c in faces:
        e1 = [pos[b][k] - pos[a][k] for k in range(3)]
        e2 = [pos[c][k] - pos[a][k] for k in range(3)]
        total += 0.5 * math.sqrt(sum(x * x for x in cross(e1, e2)))
    return total


def rectangle():
    pos = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    return pos, [[0, 0, 1]] * 4, [(0, 1, 2), (0, 2, 3)]


def cube():
    pos, nor, faces = [], [], []
    for axis in range(3):
        for sgn in (-1, 1):
            n = [0, 0, 0]
            n[axis] = sgn
            u = [0, 0, 0]
            v = [0, 0, 0]
            u[(axis + 1) % 3] = 1
            v[(axis + 2) % 3] = 1
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append([n[k] + a * u[k] + b * v[k] for k in range(3)])
                nor.append(n)
            f = [(base, base + 1, base + 2), (base, base + 2, base + 3)]
            if sgn < 0:
                f = [(x, z, y) for x, y, z in f]
            faces += f
    return pos, nor, faces


def write_ply(path, pos, nor, faces):
    with open(path, "wb") as f:
        hdr = "ply\nformat binary_little_endian 1.0\nelement vertex %d\n" % len(pos)
        hdr += "property float x\nproperty float y\nproperty float z\n"
        if nor:
            hdr += "property float nx\nproperty float ny\nproperty float nz\n"
        hdr += "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(faces)
        f.write(hdr.encode())
        for i, p in enumerate(pos):
            f.write(struct.pack("<3f", *p))
            if nor:
                f.write(struct.pack("<3f", *nor[i]))
        for t in faces:
            f.write(struct.pack("<B3i", 3, *t))


def orient_faces(pos, nor, faces):
    """Makes each triangle's winding agree with its vertex normals (LuxCore takes the geometric
    normal from the winding, and area lights emit on that side)."""
    if not nor:
        return faces
    out = []
    for a, b, c in faces:
        e1 = [pos[b][k] - pos[a][k] for k in range(3)]
        e2 = [pos[c][k] - pos[a][k] for k in range(3)]
        ng = cross(e1, e2)
        ns = [nor[a][k] + nor[b][k] + nor[c][k] for k in range(3)]
        out.append((a, b, c) if sum(ng[k] * ns[k] for k in range(3)) >= 0 else (a, c, b))
    return out


# ---------------------------------------------------------------- scene


def subst(text, params):
    return re.sub(r"\$(\w+)", lambda m: params.get(m.group(1), m.group(0)), text)


def props_of(el, params):
    out = {}
    for c in el:
        name = c.get("name")
        if name is None:
            continue
        val = c.get("value")
        if val is not None:
            val = subst(val, params)
        if c.tag in ("float", "integer"):
            out[name] = float(val)
        elif c.tag in ("rgb", "color"):
            v = vec(val)
            out[name] = v * 3 if len(v) == 1 else v
        elif c.tag in ("string", "boolean"):
            out[name] = val
        elif c.tag == "spectrum":
            v = vec(val) if val and "," not in val.split()[0] and ":" not in val else None
            if v and len(v) == 1:
                out[name] = v * 3
            else:
                raise Unsupported("<spectrum name='%s'> (only constant spectra)" % name)
        elif c.tag == "point":
            out[name] = vec(val) if val else [float(c.get(k, "0")) for k in "xyz"]
        elif c.tag == "transform":
            out[name] = parse_transform(c)
        elif c.tag == "texture":
            raise Unsupported("textures ('%s')" % name)
    return out


IORS = {"vacuum": 1.0, "air": 1.000277, "bk7": 1.5046, "water": 1.3330, "acrylic glass": 1.49,
        "polypropylene": 1.49, "diamond": 2.419}


def ior(v, default):
    if v is None:
        return default
    if isinstance(v, float):
        return v
    if v in IORS:
        return IORS[v]
    try:
        return float(v)
    except ValueError:
        raise Unsupported("IOR '%s'" % v)


def convert(xml_path, params, workdir):
    """Returns (scene properties text, info dict). Meshes are written into workdir."""
    os.makedirs(workdir, exist_ok=True)
    root = ET.parse(xml_path).getroot()
    base = os.path.dirname(os.path.abspath(xml_path))
    p = {}
    for d in root.iter("default"):
        p[d.get("name")] = d.get("value")
    p.update({k: str(v) for k, v in params.items()})
    lines = []
    info = {"width": None, "height": None, "filter": None, "notes": []}
    bsdfs = {}
    counter = [0]

    def material(el):
        """LuxCore material name for a <bsdf> element (defines it once)."""
        key = id(el)
        if key in bsdfs:
            return bsdfs[key]
        t = el.get("type")
        while t == "twosided":
            inner = [c for c in el if c.tag == "bsdf"]
            if not inner:
                raise Unsupported("twosided without a nested bsdf")
            el = inner[0]
            t = el.get("type")
        pr = props_of(el, p)
        name = "mat%d" % counter[0]
        counter[0] += 1
        m = "scene.materials.%s" % name
        if t == "diffuse":
            kd = pr.get("reflectance", [0.5] * 3)
            lines.append("%s.type = matte\n%s.kd = %g %g %g" % (m, m, *kd))
        elif t in ("dielectric", "thindielectric", "roughdielectric"):
            if t == "thindielectric":
                raise Unsupported("thindielectric")
            rough = t == "roughdielectric"
            lines.append("%s.type = %s" % (m, "roughglass" if rough else "glass"))
            lines.append("%s.kr = 1 1 1\n%s.kt = 1 1 1" % (m, m))
            lines.append("%s.interiorior = %g\n%s.exteriorior = %g" % (
                m, ior(pr.get("int_ior"), 1.5046), m, ior(pr.get("ext_ior"), 1.000277)))
            if rough:
                a = pr.get("alpha", 0.1)
                lines.append("%s.uroughness = %g\n%s.vroughness = %g" % (m, a, m, a))
        elif t == "conductor":
            if "eta" in pr and "k" in pr:
                n, k = pr["eta"], pr["k"]
                r = [((n[c] - 1) ** 2 + k[c] ** 2) / ((n[c] + 1) ** 2 + k[c] ** 2) for c in range(3)]
                info["notes"].append("conductor %s: mirror with normal-incidence Fresnel" % name)
            elif pr.get("material", "none") == "none":
                r = [1.0] * 3
            else:
                raise Unsupported("conductor material '%s'" % pr.get("material"))
            sr = pr.get("specular_reflectance", [1.0] * 3)
            lines.append("%s.type = mirror\n%s.kr = %g %g %g" % (
                m, m, *[r[c] * sr[c] for c in range(3)]))
        elif t == "roughconductor":
            if pr.get("distribution", "beckmann") not in ("ggx", "beckmann"):
                raise Unsupported("roughconductor distribution")
            if pr.get("distribution", "beckmann") == "beckmann":
                info["notes"].append("roughconductor %s: Beckmann approximated by GGX" % name)
            if "eta" not in pr or "k" not in pr:
                raise Unsupported("roughconductor without eta/k")
            a = max(pr.get("alpha", 0.1), 1e-4)  # Mitsuba clamps alpha to 1e-4 too
            lines.append("%s.type = metal2\n%s.n = %g %g %g\n%s.k = %g %g %g" % (
                m, m, *pr["eta"], m, *pr["k"]))
            lines.append("%s.uroughness = %g\n%s.vroughness = %g" % (m, a, m, a))
        elif t in ("plastic", "roughplastic"):
            kd = pr.get("diffuse_reflectance", [0.5] * 3)
            eta = ior(pr.get("int_ior"), 1.49) / ior(pr.get("ext_ior"), 1.000277)
            f0 = ((eta - 1) / (eta + 1)) ** 2
            a = pr.get("alpha", 0.1) if t == "roughplastic" else 1e-4
            lines.append("%s.type = glossy2\n%s.kd = %g %g %g\n%s.ks = %g %g %g" % (
                m, m, *kd, m, f0, f0, f0))
            lines.append("%s.uroughness = %g\n%s.vroughness = %g" % (m, a, m, a))
            info["notes"].append("%s %s: glossy2 approximation" % (t, name))
        else:
            raise Unsupported("bsdf type '%s'" % t)
        bsdfs[key] = name
        return name

    ids = {}
    for el in root:
        if el.get("id") is not None:
            ids[el.get("id")] = el
    for el in root:
        if el.tag == "bsdf":
            material(el)
        elif el.tag == "sensor":
            if el.get("type") != "perspective":
                raise Unsupported("sensor '%s'" % el.get("type"))
            pr = props_of(el, p)
            film = el.find("film")
            fp = props_of(film, p) if film is not None else {}
            w, h = int(fp.get("width", 768)), int(fp.get("height", 576))
            info["width"], info["height"] = w, h
            rf = film.find("rfilter") if film is not None else None
            info["filter"] = rf.get("type") if rf is not None else "gaussian"
            m = pr.get("to_world", ident())
            o = xform_point(m, [0, 0, 0])
            tg = xform_point(m, [0, 0, 1])
            up = normalize(xform_dir(m, [0, 1, 0]))
            fov = pr.get("fov", 39.3077)
            axis = pr.get("fov_axis", "x")
            # LuxCore's field of view spans the longer image side (measured: with the fov on the
            # shorter side the 4:3 sdg view came out zoomed in against Mitsuba's).
            size = {"x": w, "y": h, "smaller": min(w, h), "larger": max(w, h)}.get(axis)
            if size is None:
                raise Unsupported("fov_axis '%s'" % axis)
            fov_s = math.degrees(2 * math.atan(math.tan(math.radians(fov) / 2) * max(w, h) / size))
            lines.append("scene.camera.type = perspective")
            lines.append("scene.camera.lookat.orig = %r %r %r" % tuple(o))
            lines.append("scene.camera.lookat.target = %r %r %r" % tuple(tg))
            lines.append("scene.camera.up = %r %r %r" % tuple(up))
            lines.append("scene.camera.fieldofview = %r" % fov_s)
    for si, el in enumerate(r for r in root if r.tag == "shape"):
        t = el.get("type")
        pr = props_of(el, p)
        m = pr.get("to_world", ident())
        if t in ("obj", "ply"):
            fn = os.path.join(base, subst(pr["filename"], p))
            if t == "ply":
                raise Unsupported("ply shapes (not needed by the bundled equal-time scenes)")
            pos, nor, faces = load_obj(fn)
        elif t == "rectangle":
            pos, nor, faces = rectangle()
        elif t == "cube":
            pos, nor, faces = cube()
        elif t == "sphere":
            c = pr.get("center", [0, 0, 0])
            r = pr.get("radius", 1.0)
            if el.find("emitter") is not None:
                # Measured with LuxCore 2.11: an emissive sphere mesh of 16x8 segments lights the
                # sdg floor, one of 20x10 or finer loses almost all direct light (NEE returns
                # black). So emitters get 16x8, with the radius scaled so the mesh has the
                # sphere's area (the emitted power of a uniform area light is L * pi * area).
                pos, nor, faces = uv_sphere(16, 8)
                r *= math.sqrt(4 * math.pi / mesh_area(pos, faces))
                info["notes"].append("emissive sphere: 16x8 mesh, area-preserving radius")
            else:
                pos, nor, faces = uv_sphere()
            op = ident()
            for i in range(3):
                op[i][i] = r
                op[i][3] = c[i]
            m = mat_mul(m, op)
        else:
            raise Unsupported("shape type '%s'" % t)
        nm = inv3(m)
        pos = [xform_point(m, q) for q in pos]
        if nor:
            nor = [normalize([sum(nm[k][i] * n[k] for k in range(3)) for i in range(3)])
                   for n in nor]
        faces = orient_faces(pos, nor, faces)
        ply = os.path.join(workdir, "shape%d.ply" % si)
        write_ply(ply, pos, nor, faces)
        bs = [c for c in el if c.tag in ("bsdf", "ref")]
        if bs and bs[0].tag == "ref":
            target = ids.get(bs[0].get("id"))
            if target is None:
                raise Unsupported("unknown ref '%s'" % bs[0].get("id"))
            mat = material(target)
        elif bs:
            mat = material(bs[0])
        else:
            mat = material(ET.fromstring('<bsdf type="diffuse"/>'))
        em = el.find("emitter")
        if em is not None:
            if em.get("type") != "area":
                raise Unsupported("emitter type '%s'" % em.get("type"))
            rad = props_of(em, p).get("radiance", [1.0] * 3)
            # an emissive copy of the material, so shared materials do not all glow
            emat = mat + "_e%d" % si
            src = [ln for ln in "\n".join(lines).split("\n")
                   if ln.startswith("scene.materials.%s." % mat)]
            for ln in src:
                lines.append(ln.replace("scene.materials.%s." % mat, "scene.materials.%s." % emat))
            e = "scene.materials.%s.emission" % emat
            lines.append("%s = %r %r %r\n%s.gain = 1 1 1\n%s.power = 0\n%s.efficency = 0" % (
                e, *rad, e, e, e))
            mat = emat
        lines.append("scene.shapes.shape%d.type = mesh\nscene.shapes.shape%d.ply = %s" % (
            si, si, ply))
        lines.append("scene.objects.obj%d.shape = shape%d\nscene.objects.obj%d.material = %s" % (
            si, si, si, mat))
    for el in root:
        if el.tag == "emitter":
            raise Unsupported("emitter '%s' outside a shape" % el.get("type"))
        if el.tag == "include":
            raise Unsupported("<include>")
    if info["width"] is None:
        raise Unsupported("no sensor")
    return "\n".join(lines) + "\n", info
