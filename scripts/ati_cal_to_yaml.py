#!/usr/bin/python3
"""Convert an ATI F/T calibration file (.cal, XML) into the `sensor.calibration`
block of config/cell.yaml.

    scripts/ati_cal_to_yaml.py FT8578-SI-130-10.cal [-o out.yaml] [--under-sensor] [--from-axis]

What is read (ATI .cal layout: FTSensor > Calibration > Axis / BasicTransform / UserAxis):

* The matrix rows are the `UserAxis` elements Fx, Fy, Fz, Tx, Ty, Tz (ATI's
  note in its .cal files: parse "UserAxis" to build the matrix; the "Axis"
  rows are a scaled and transformed version for ATI's internal use). Row i
  times the 6 gauge volts gives axis i. A row with a `scale` attribute is
  divided by it (ATI's convention: the stored values are the matrix row times
  scale; checked on FT8578, whose Axis rows divided by their scale give its
  UserAxis force rows). Rows without `scale` (the usual UserAxis) are used as is.
* Units: Calibration@ForceUnits (N, kN, lbf, klbf, kgf, gf) and
  @TorqueUnits (N-m, N-mm, kN-m, lbf-in, lbf-ft, klbf-in, kgf-cm, kgf-m, gf-cm)
  are converted to N and N m (1 lbf = 4.4482216152605 N, 1 in = 0.0254 m).
* BasicTransform (Dx, Dy, Dz in DistUnits, Rx, Ry, Rz in AngleUnits) moves
  ATI's gauge origin to the sensor's reference point. It is ALREADY contained
  in the UserAxis rows (FT8578: UserAxis Tx = Axis Tx/scale + Dz * Fy), so it
  is only reported as a comment. With --from-axis the matrix is built from the
  Axis rows / scale instead and the BasicTransform translation is applied
  (T' = T - D x F); a non-zero BasicTransform rotation is refused there.

The output is YAML (indent 2):

    calibration:
      serial: FT8578
      matrix:
        - [6 floats]   # Fx ... Tz rows, volts -> N, N m in S

A singular matrix is an error. Exit status: 0 ok, 2 bad input (message on stderr).
Only the Python standard library is used.
"""

import argparse
import sys
import xml.etree.ElementTree as ET

AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")

LBF_N = 4.4482216152605          # international pound-force, N
KGF_N = 9.80665                  # kilogram-force, N
IN_M = 0.0254
FT_M = 0.3048

FORCE_UNITS = {
    "N": 1.0, "kN": 1e3, "lbf": LBF_N, "klbf": 1e3 * LBF_N, "kgf": KGF_N, "gf": 1e-3 * KGF_N, "g": 1e-3 * KGF_N,
}
TORQUE_UNITS = {
    "N-m": 1.0, "Nm": 1.0, "N-mm": 1e-3, "kN-m": 1e3,
    "lbf-in": LBF_N * IN_M, "lbf-ft": LBF_N * FT_M, "klbf-in": 1e3 * LBF_N * IN_M,
    "kgf-cm": KGF_N * 1e-2, "kgf-m": KGF_N, "gf-cm": 1e-3 * KGF_N * 1e-2, "g-cm": 1e-3 * KGF_N * 1e-2,
}
DIST_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": IN_M, "ft": FT_M}


class CalError(Exception):
    """A problem with the input file (reported as one line, exit 2)."""


def _floats(text, what):
    try:
        vals = [float(x) for x in (text or "").split()]
    except ValueError:
        raise CalError("%s: values are not numbers (got %r)" % (what, text))
    if len(vals) != 6:
        raise CalError("%s: expected 6 values, got %d" % (what, len(vals)))
    return vals


def _rows(cal, tag):
    """Rows of the elements `tag` in Fx..Tz order, each divided by its scale."""
    found = {}
    for el in cal.findall(tag):
        name = el.get("Name")
        if name not in AXES:
            continue
        if name in found:
            raise CalError("%s %s appears twice" % (tag, name))
        vals = _floats(el.get("values"), "%s %s" % (tag, name))
        scale = el.get("scale")
        if scale is not None:
            try:
                s = float(scale)
            except ValueError:
                raise CalError("%s %s: scale is not a number (got %r)" % (tag, name, scale))
            if s == 0.0:
                raise CalError("%s %s: scale is zero" % (tag, name))
            vals = [v / s for v in vals]
        found[name] = vals
    missing = [a for a in AXES if a not in found]
    if missing:
        raise CalError("no %s rows for %s" % (tag, ", ".join(missing)))
    return [found[a] for a in AXES]


def _basic_transform(cal):
    bt = cal.find("BasicTransform")
    if bt is None:
        return None
    out = {}
    for k in ("Dx", "Dy", "Dz", "Rx", "Ry", "Rz"):
        try:
            out[k] = float(bt.get(k, "0"))
        except ValueError:
            raise CalError("BasicTransform %s is not a number (got %r)" % (k, bt.get(k)))
    return out


def _det(m):
    """Determinant by Gaussian elimination with partial pivoting."""
    a = [row[:] for row in m]
    n = len(a)
    det = 1.0
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        if a[p][c] == 0.0:
            return 0.0
        if p != c:
            a[c], a[p] = a[p], a[c]
            det = -det
        det *= a[c][c]
        for r in range(c + 1, n):
            f = a[r][c] / a[c][c]
            for k in range(c, n):
                a[r][k] -= f * a[c][k]
    return det


def convert(path, from_axis=False):
    """Reads a .cal file; returns a dict with serial, matrix (6x6, V -> N, N m) and notes."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise CalError("cannot read %s: %s" % (path, e))
    if root.tag != "FTSensor":
        raise CalError("root element is %r, expected FTSensor" % root.tag)
    cal = root.find("Calibration")
    if cal is None:
        raise CalError("no Calibration element")
    fu = cal.get("ForceUnits", "N")
    tu = cal.get("TorqueUnits", "N-m")
    du = cal.get("DistUnits", "m")
    if fu not in FORCE_UNITS:
        raise CalError("unknown ForceUnits %r (known: %s)" % (fu, ", ".join(sorted(FORCE_UNITS))))
    if tu not in TORQUE_UNITS:
        raise CalError("unknown TorqueUnits %r (known: %s)" % (tu, ", ".join(sorted(TORQUE_UNITS))))
    kf, kt = FORCE_UNITS[fu], TORQUE_UNITS[tu]
    bt = _basic_transform(cal)

    rows = _rows(cal, "Axis" if from_axis else "UserAxis")
    m = [[v * kf for v in r] for r in rows[:3]] + [[v * kt for v in r] for r in rows[3:]]
    notes = []
    if bt is not None:
        desc = "BasicTransform Dx=%g Dy=%g Dz=%g %s, Rx=%g Ry=%g Rz=%g %s" % (
            bt["Dx"], bt["Dy"], bt["Dz"], du, bt["Rx"], bt["Ry"], bt["Rz"], cal.get("AngleUnits", "degrees"))
        if from_axis:
            if any(bt[k] != 0.0 for k in ("Rx", "Ry", "Rz")):
                raise CalError("--from-axis: a BasicTransform rotation is not supported (use the UserAxis rows)")
            if du not in DIST_UNITS:
                raise CalError("unknown DistUnits %r" % du)
            d = [bt[k] * DIST_UNITS[du] for k in ("Dx", "Dy", "Dz")]
            fx, fy, fz = m[0], m[1], m[2]
            # T' = T - D x F, D x F = (Dy Fz - Dz Fy, Dz Fx - Dx Fz, Dx Fy - Dy Fx)
            m[3] = [m[3][j] - (d[1] * fz[j] - d[2] * fy[j]) for j in range(6)]
            m[4] = [m[4][j] - (d[2] * fx[j] - d[0] * fz[j]) for j in range(6)]
            m[5] = [m[5][j] - (d[0] * fy[j] - d[1] * fx[j]) for j in range(6)]
            notes.append(desc + ": applied to the Axis rows")
        else:
            notes.append(desc + ": already contained in the UserAxis rows (not applied again)")
    if abs(_det(m)) < 1e-12:
        raise CalError("calibration matrix is singular")
    return {
        "serial": root.get("Serial", ""),
        "part": cal.get("PartNumber", ""),
        "date": cal.get("CalDate", ""),
        "units": (fu, tu, kf, kt),
        "source": "Axis / scale" if from_axis else "UserAxis",
        "matrix": m,
        "notes": notes,
        "max": [el.get("max") for el in cal.findall("UserAxis")],
    }


def _num(x):
    s = "%.10g" % x
    return "0" if s in ("-0", "0") else s


def to_yaml(res, source_name, under_sensor=False):
    ind = "  " if under_sensor else ""
    fu, tu, kf, kt = res["units"]
    out = ["# sensor.calibration from %s (scripts/ati_cal_to_yaml.py)" % source_name,
           "# %s %s, calibrated %s; rows Fx Fy Fz Tx Ty Tz from %s" % (
               res["serial"] or "?", res["part"] or "?", res["date"] or "?", res["source"]),
           "# volts -> N, N m in S; file units %s (x %.10g), %s (x %.10g)" % (fu, kf, tu, kt)]
    out += ["# " + n for n in res["notes"]]
    if under_sensor:
        out.append("sensor:")
    out.append(ind + "calibration:")
    if res["serial"]:
        out.append(ind + "  serial: " + res["serial"])
    out.append(ind + "  matrix:")
    for row in res["matrix"]:
        out.append(ind + "    - [" + ", ".join(_num(v) for v in row) + "]")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description="ATI .cal -> sensor.calibration YAML block")
    ap.add_argument("cal", help="ATI calibration file (.cal)")
    ap.add_argument("-o", "--output", help="write here instead of stdout")
    ap.add_argument("--under-sensor", action="store_true", help="nest the block under `sensor:`")
    ap.add_argument("--from-axis", action="store_true",
                    help="build from the Axis rows / scale + BasicTransform instead of UserAxis")
    a = ap.parse_args(argv)
    try:
        res = convert(a.cal, from_axis=a.from_axis)
    except CalError as e:
        sys.stderr.write("%s: %s\n" % (a.cal, e))
        return 2
    text = to_yaml(res, a.cal.rsplit("/", 1)[-1], a.under_sensor)
    if a.output:
        with open(a.output, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
