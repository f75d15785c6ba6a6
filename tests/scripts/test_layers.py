"""The layer check (scripts/check-layers.sh; board/development.md, "Code
layout") catches a wrong include in every layer (scripts/run-tests.sh runs this).

Each case copies the tree's src/, include/ and scripts/ to a scratch
directory, injects one include (or one file) that the layer's rule forbids,
and expects the check to fail naming that file and line; the tree as it is
passes, and so does an include that a layer's rule allows.
"""
import os
import shutil
import subprocess
import tempfile
import unittest

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
SCRIPT = os.path.join("scripts", "check-layers.sh")
# Files the cases create in the scratch copy only (joined, as they exist nowhere in the tree).
STRAY_HEADER = os.path.join("include", "wtp", "stray.hpp")
NEW_MODULE = os.path.join("src", "newmod")


def run_check(root):
    p = subprocess.run(["bash", os.path.join(root, SCRIPT), root], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


class Layers(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="wtp-layers-")
        for d in ("src", "include", "scripts"):
            shutil.copytree(os.path.join(ROOT, d), os.path.join(self.tmp, d))

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def inject(self, rel, line):
        """Appends `line` to the file rel (created when absent); returns its line number."""
        path = os.path.join(self.tmp, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        text = open(path).read() if os.path.exists(path) else ""
        if text and not text.endswith("\n"):
            text += "\n"
        text += line + "\n"
        open(path, "w").write(text)
        return text.count("\n")

    def expect_caught(self, rel, line, why):
        n = self.inject(rel, line)
        rc, out = run_check(self.tmp)
        self.assertEqual(rc, 1, out)
        self.assertIn("%s:%d: " % (rel, n), out, out)
        self.assertIn(why, out, out)

    def test_the_tree_passes(self):
        rc, out = run_check(self.tmp)
        self.assertEqual(rc, 0, out)
        self.assertIn(": ok", out)

    # layer 0: the executive knows no robot
    def test_exec_including_the_core(self):
        self.expect_caught("src/exec/exec.cpp", '#include "wtp/kin/kin.hpp"', "exec (layer 0) may not include wtp/kin/")

    def test_exec_header_including_the_box(self):
        self.expect_caught("include/wtp/exec/ring.hpp", '#include "wtp/box/core.hpp"', "may not include wtp/box/")

    # layer 1: the core, in its order, pure
    def test_core_including_a_later_core_module(self):
        self.expect_caught("include/wtp/kin/kin.hpp", '#include "wtp/control/control.hpp"',
                           "kin (layer 1) may not include wtp/control/")

    def test_core_including_a_port(self):
        self.expect_caught("src/sense/wrench.cpp", '#include "wtp/ports/ports.hpp"', "may not include wtp/ports/")

    def test_core_including_the_simulated_cell(self):
        self.expect_caught("src/safety/safety.cpp", '#include "wtp/sim/cell.hpp"', "may not include wtp/sim/")

    def test_core_including_a_system_io_header(self):
        self.expect_caught("src/control/walls.cpp", "#include <sys/socket.h>", "a system I/O header")

    def test_core_printing(self):
        self.expect_caught("src/kin/kin.cpp", 'void wtp_debug() { std::printf("x"); }', "stdio / iostream output")

    # layer 2: ports, files, the simulated cell
    def test_port_including_the_box(self):
        self.expect_caught("src/ports/c4g_udp.cpp", '#include "wtp/box/box.hpp"', "ports (layer 2) may not include wtp/box/")

    def test_sim_including_the_box(self):
        self.expect_caught("src/sim/cell.cpp", '#include "wtp/box/core.hpp"', "sim (layer 2) may not include wtp/box/")

    def test_files_including_a_command(self):
        self.expect_caught("src/files/output.cpp", '#include "wtp/app/app.hpp"', "files (layer 2) may not include wtp/app/")

    # layer 3: the box; its stages call no port
    def test_box_including_a_command(self):
        self.expect_caught("include/wtp/box/core.hpp", '#include "wtp/app/boot.hpp"', "box (layer 3) may not include wtp/app/")

    def test_box_including_the_simulated_cell(self):
        self.expect_caught("src/box/box.cpp", '#include "wtp/sim/cell.hpp"', "box (layer 3) may not include wtp/sim/")

    def test_a_stage_including_a_port(self):
        self.expect_caught("src/box/stage_sense.cpp", '#include "wtp/ports/ports.hpp"', "a stage of the box includes wtp/ports/")

    # every layer: headers in their module's folder, private headers beside their code
    def test_a_private_header_of_another_module(self):
        self.expect_caught("src/sim/cell.cpp", '#include "../box/stages.hpp"', "which is not beside it")

    def test_a_header_directly_under_include_wtp(self):
        self.inject(STRAY_HEADER, "#pragma once")
        rc, out = run_check(self.tmp)
        self.assertEqual(rc, 1, out)
        self.assertIn(STRAY_HEADER + ": a header directly under include/wtp/", out)

    def test_a_folder_without_a_layer(self):
        self.inject(os.path.join(NEW_MODULE, "x.cpp"), '#include "wtp/math/math.hpp"')
        rc, out = run_check(self.tmp)
        self.assertEqual(rc, 1, out)
        self.assertIn(NEW_MODULE + "/: a folder with no layer", out)

    # what the rules allow
    def test_allowed_includes_pass(self):
        self.inject("src/app/app.cpp", '#include "wtp/sim/cell.hpp"')        # layer 4 includes anything
        self.inject("src/box/box.cpp", '#include "wtp/ports/ports.hpp"')     # the I/O shell calls ports
        self.inject("src/control/walls.cpp", '#include "wtp/kin/kin.hpp"')   # an earlier core module
        self.inject("src/link/c4g_link.cpp", '#include "wtp/exec/latency.hpp"')  # the foundation
        rc, out = run_check(self.tmp)
        self.assertEqual(rc, 0, out)


if __name__ == "__main__":
    unittest.main()
