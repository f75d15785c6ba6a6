"""Tests of scripts/ati_cal_to_yaml.py (run: /usr/bin/python3 -m unittest tests/scripts/test_ati_cal.py)."""
import importlib.util
import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPT = os.path.join(ROOT, "scripts", "ati_cal_to_yaml.py")
DATA = os.path.join(ROOT, "tests", "data")
REAL = os.path.join(DATA, "FT8578-SI-130-10.cal")
SYN = os.path.join(DATA, "synthetic_lbf.cal")

spec = importlib.util.spec_from_file_location("ati_cal_to_yaml", SCRIPT)
ati = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ati)

LBF = 4.4482216152605            # N per lbf (exact by definition)
LBF_IN = 4.4482216152605 * 0.0254  # N m per lbf-in = 0.1129848290276167

FT8578_USERAXIS = [
    [-0.11562, -0.06102, 0.15054, -13.80428, -0.09449, 14.03035],
    [0.09238, 16.01054, 0.02446, -8.05074, 0.15012, -8.06005],
    [24.71959, -0.33527, 25.07417, -0.55206, 24.86714, -0.78715],
    [0.00230, 0.19585, -0.72004, -0.07826, 0.72169, -0.12478],
    [0.83393, -0.01320, -0.41312, 0.17997, -0.41133, -0.15503],
    [-0.00314, -0.42802, 0.00102, -0.43048, 0.00629, -0.43589],
]


def run(*args):
    return subprocess.run([sys.executable, SCRIPT] + list(args), capture_output=True, text=True)


def parse_block(text):
    """Minimal reader of the emitted block: serial and matrix rows."""
    serial = re.search(r"^\s*serial: (\S+)$", text, re.M)
    rows = [[float(x) for x in m.group(1).split(",")] for m in re.finditer(r"^\s*- \[(.*)\]$", text, re.M)]
    return (serial.group(1) if serial else None), rows


class RealFile(unittest.TestCase):
    def test_useraxis_rows_verbatim(self):
        p = run(REAL)
        self.assertEqual(p.returncode, 0, p.stderr)
        serial, rows = parse_block(p.stdout)
        self.assertEqual(serial, "FT8578")
        self.assertEqual(rows, FT8578_USERAXIS)
        self.assertIn("calibration:\n  serial: FT8578\n  matrix:\n    - [", p.stdout)
        self.assertIn("Dz=0.0120142 m", p.stdout)  # BasicTransform reported as a comment
        self.assertIn("already contained", p.stdout)

    def test_from_axis_reproduces_useraxis(self):
        # Axis / scale + BasicTransform translation gives the UserAxis rows
        # within the rounding of both files' 5 printed decimals (UserAxis +-5e-6,
        # Axis +-5e-6 / scale): confirms the scale and transform conventions.
        res = ati.convert(REAL, from_axis=True)
        for i in range(6):
            for j in range(6):
                self.assertAlmostEqual(res["matrix"][i][j], FT8578_USERAXIS[i][j], delta=1e-5,
                                       msg="row %d col %d" % (i, j))
        # Force rows: pure scale (e.g. Fx col 3: -32.30108 / 2.33993181642138).
        self.assertAlmostEqual(res["matrix"][0][3], -32.30108 / 2.33993181642138, places=12)

    def test_yaml_loads_when_pyyaml_present(self):
        try:
            import yaml
        except ImportError:
            self.skipTest("python3-yaml not installed")
        d = yaml.safe_load(run(REAL, "--under-sensor").stdout)
        self.assertEqual(d["sensor"]["calibration"]["serial"], "FT8578")
        self.assertEqual(d["sensor"]["calibration"]["matrix"], FT8578_USERAXIS)


class SyntheticFile(unittest.TestCase):
    def test_lbf_units_and_scale(self):
        p = run(SYN)
        self.assertEqual(p.returncode, 0, p.stderr)
        serial, m = parse_block(p.stdout)
        self.assertEqual(serial, "FT0001X")
        expect = [
            [LBF, 0, 0, 0, 0, 0],
            [0, 0.5 * LBF, 0, 0, 0, 0],                 # 2 / scale 4, in lbf
            [0, 0, 3 * LBF, 0, 0, 0.5 * LBF],
            [0, 0, 0, 10 * LBF_IN, 0, 0],
            [0, 0, 0, 0, 20 * LBF_IN, 0],
            [0.25 * LBF_IN, 0, 0, 0, 0, 40 * LBF_IN],
        ]
        for i in range(6):
            for j in range(6):
                self.assertAlmostEqual(m[i][j], expect[i][j], delta=1e-9 * max(1.0, abs(expect[i][j])))
        self.assertAlmostEqual(m[0][0], 4.4482216152605, places=9)
        self.assertAlmostEqual(m[3][3], 1.129848290276167, places=9)

    def test_output_file(self):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "c.yaml")
            p = run(SYN, "-o", out)
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(out) as f:
                self.assertEqual(parse_block(f.read())[0], "FT0001X")


class BadInput(unittest.TestCase):
    def write(self, body):
        f = tempfile.NamedTemporaryFile("w", suffix=".cal", delete=False)
        f.write(body)
        f.close()
        self.addCleanup(os.unlink, f.name)
        return f.name

    def cal(self, units='ForceUnits="N" TorqueUnits="N-m"', rows=None):
        rows = rows if rows is not None else "".join(
            '<UserAxis Name="%s" values="%s"/>' % (a, " ".join("1" if j == i else "0" for j in range(6)))
            for i, a in enumerate(ati.AXES))
        return '<FTSensor Serial="X"><Calibration %s>%s</Calibration></FTSensor>' % (units, rows)

    def test_identity_ok(self):
        self.assertEqual(run(self.write(self.cal())).returncode, 0)

    def test_unknown_units(self):
        p = run(self.write(self.cal(units='ForceUnits="stone" TorqueUnits="N-m"')))
        self.assertEqual(p.returncode, 2)
        self.assertIn("unknown ForceUnits 'stone'", p.stderr)

    def test_missing_row(self):
        p = run(self.write(self.cal(rows='<UserAxis Name="Fx" values="1 0 0 0 0 0"/>')))
        self.assertEqual(p.returncode, 2)
        self.assertIn("no UserAxis rows for Fy", p.stderr)

    def test_wrong_count(self):
        body = self.cal().replace('values="1 0 0 0 0 0"', 'values="1 0 0 0 0"')
        p = run(self.write(body))
        self.assertEqual(p.returncode, 2)
        self.assertIn("expected 6 values, got 5", p.stderr)

    def test_singular(self):
        body = self.cal().replace('Name="Tz" values="0 0 0 0 0 1"', 'Name="Tz" values="0 0 0 0 0 0"')
        p = run(self.write(body))
        self.assertEqual(p.returncode, 2)
        self.assertIn("singular", p.stderr)

    def test_not_xml(self):
        p = run(self.write("not xml at all"))
        self.assertEqual(p.returncode, 2)
        self.assertIn("cannot read", p.stderr)


if __name__ == "__main__":
    unittest.main()
