#!/usr/bin/env python3
"""Unit tests of the harness pieces that need no renderer: the Mitsuba -> LuxCore converter
(transforms, camera, materials, emitters) and the report's aggregation and plots.
Run: python3 tools/eqtime/test_eqtime.py  (stdlib only)."""
import math
import os
import struct
import sys
import tempfile
import unittest
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import mi2lux  # noqa: E402
import report  # noqa: E402


def props(text):
    out = {}
    for line in text.splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            out[k.strip()] = v.strip()
    return out


def read_ply_vertices(path):
    with open(path, "rb") as f:
        data = f.read()
    head, body = data.split(b"end_header\n", 1)
    n = int(head.split(b"element vertex ")[1].split(b"\n")[0])
    stride = 24 if b"property float nx" in head else 12
    return [struct.unpack_from("<3f", body, i * stride) for i in range(n)]


class Converter(unittest.TestCase):
    def test_transform_order_is_mitsubas(self):
        # scale then translate: the unit point (1,0,0) -> 2 -> 2 + 3 = 5
        el = ET.fromstring('<transform name="to_world"><scale value="2"/>'
                           '<translate x="3" y="0" z="0"/></transform>')
        m = mi2lux.parse_transform(el)
        self.assertEqual(mi2lux.xform_point(m, [1, 0, 0]), [5.0, 0.0, 0.0])
        el = ET.fromstring('<transform name="to_world"><rotate y="1" angle="90"/></transform>')
        p = mi2lux.xform_point(mi2lux.parse_transform(el), [1, 0, 0])
        # right-handed rotation about +y takes +x to -z
        for a, b in zip(p, [0, 0, -1]):
            self.assertAlmostEqual(a, b, places=12)

    def test_cbox_conversion(self):
        with tempfile.TemporaryDirectory() as d:
            scn, info = mi2lux.convert(
                os.path.join(ROOT, "scenes/mitsuba3-tutorials-cbox-caustic/cbox.xml"),
                {"res": "64"}, d)
            p = props(scn)
            self.assertEqual((info["width"], info["height"]), (64, 64))
            self.assertEqual(p["scene.camera.lookat.orig"].split(), ["0.0", "0.0", "4.0"])
            self.assertAlmostEqual(float(p["scene.camera.fieldofview"]), 39.3077, places=6)
            types = sorted(v for k, v in p.items() if k.endswith(".type") and "materials" in k)
            self.assertIn("glass", types)
            self.assertIn("mirror", types)
            em = [k for k in p if k.endswith(".emission")]
            self.assertEqual(len(em), 1)
            self.assertEqual([float(x) for x in p[em[0]].split()], [18.387, 13.9873, 6.75357])
            # the glass sphere: scale 0.25 about (0.5, -0.75, -0.2), tessellated on the surface
            objs = [k for k in p if k.startswith("scene.objects.") and k.endswith(".material")]
            self.assertEqual(len(objs), 8)
            sphere = os.path.join(d, "shape7.ply")
            vs = read_ply_vertices(sphere)
            for v in vs[::97]:
                r = math.dist(v, (0.5, -0.75, -0.2))
                self.assertAlmostEqual(r, 0.25, places=5)

    def test_emissive_sphere_keeps_its_area(self):
        # sdg's light: r = 2 cm at (0.8, 3.5, 1.2), coarsely tessellated with the true area
        with tempfile.TemporaryDirectory() as d:
            scn, info = mi2lux.convert(
                os.path.join(ROOT, "scenes/sdg-mirror-caustic/scene.xml"), {}, d)
            p = props(scn)
            mat = p["scene.objects.obj3.material"]
            self.assertEqual(p["scene.materials.%s.emission" % mat].split(),
                             ["10000.0", "10000.0", "10000.0"])
            vs = read_ply_vertices(os.path.join(d, "shape3.ply"))
            with open(os.path.join(d, "shape3.ply"), "rb") as f:
                data = f.read()
            head, body = data.split(b"end_header\n", 1)
            nf = int(head.split(b"element face ")[1].split(b"\n")[0])
            faces = [struct.unpack_from("<B3i", body, len(vs) * 24 + 13 * i)[1:]
                     for i in range(nf)]
            area = mi2lux.mesh_area(vs, faces)
            self.assertAlmostEqual(area / (4 * math.pi * 0.02 ** 2), 1.0, places=4)
            self.assertLessEqual(nf, 256)

    def test_fov_axis_conversion(self):
        xml = """<scene version="3.0.0"><sensor type="perspective">
            <float name="fov" value="90"/><string name="fov_axis" value="y"/>
            <film type="hdrfilm"><integer name="width" value="200"/>
            <integer name="height" value="100"/></film></sensor></scene>"""
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "s.xml")
            with open(path, "w") as f:
                f.write(xml)
            scn, _ = mi2lux.convert(path, {}, d)
            fov = float(props(scn)["scene.camera.fieldofview"])
            # LuxCore's fov spans the longer side: tan(45 deg) * 200/100
            self.assertAlmostEqual(fov, math.degrees(2 * math.atan(2.0)), places=9)

    def test_unsupported_is_reported(self):
        xml = '<scene version="3.0.0"><bsdf type="hair" id="x"/></scene>'
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "s.xml")
            with open(path, "w") as f:
                f.write(xml)
            with self.assertRaises(mi2lux.Unsupported) as e:
                mi2lux.convert(path, {}, d)
            self.assertIn("hair", str(e.exception))


class Report(unittest.TestCase):
    def scene(self):
        runs = []
        for b, rel in ((1, 0.4), (2, 0.2), (4, 0.1)):
            for seed, f in ((0, 0.9), (1, 1.1)):
                runs.append({"budget": b, "seed": seed, "wall": b * f, "setup": 0.1,
                             "render_time": b * f - 0.1, "rel_mse": rel * f,
                             "rel_mse_robust": rel * f * 0.5, "spp": 10 * b,
                             "region": {"rel_mse": rel}, "mean_ratio": [1.0, 1.0, 1.0]})
        return {"methods": [{"id": "m", "label": "m", "runs": runs}], "crop": [0, 0, 1, 1]}

    def test_seed_average(self):
        rows = report.by_budget(self.scene()["methods"][0])
        self.assertEqual([r["budget"] for r in rows], [1, 2, 4])
        self.assertAlmostEqual(rows[1]["rel_mse"], 0.2, places=12)
        self.assertAlmostEqual(rows[2]["wall"], 4.0, places=12)
        self.assertEqual(rows[0]["seeds"], 2)

    def test_plot_has_one_point_per_budget(self):
        svg = report.svg_plot(self.scene(), "rel_mse", "t")
        self.assertEqual(svg.count("<circle"), 3)
        self.assertEqual(svg.count('class="series"'), 1)


if __name__ == "__main__":
    unittest.main()
