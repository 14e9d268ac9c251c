"""tools/check_layers.py on small trees written to a temporary directory: a tree whose includes
all point down passes, and each way below of pointing up (or sideways into an engine, or into a
directory the table does not know) is reported on its own line, with the file and line.

    check_layers_test.py PATH/TO/check_layers.py [SRC_DIR]

With SRC_DIR (the repository's src/), the real tree must pass too.
"""
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import unittest

# The project's result class (tests/case_lines.py), from the tests/ directory above this file.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from case_lines import CaseLinesResult  # noqa: E402

CHECKER = None  # set from argv
SRC = None

# A tree in which every include points down (or stays in its layer, or leaves src/).
CLEAN = {
    "core/error.hpp": "#include <string>\n",
    "core/checks.hpp": '#include "core/error.hpp"\n',
    "linalg/small_lu.hpp": '#include "core/error.hpp"\n',
    "kernels/kernel.hpp": '#include "core/checks.hpp"\n',
    "neighbours/search.hpp": '#include "core/error.hpp"\n#include <nanoflann.hpp>\n',
    "approx/method.hpp": '#include "kernels/kernel.hpp"\n#include "linalg/small_lu.hpp"\n'
                         '#include "neighbours/search.hpp"\n',
    "approx/fpm.cpp": '#include "approx/method.hpp"\n',
    "operators/laplacian.cpp": '#include "approx/method.hpp"\n#include "core/error.hpp"\n',
    "capi/approx.cpp": '#include <ifpm/ifpm.h>\n#include "approx/method.hpp"\n'
                       '#include "operators/laplacian.hpp"\n',
    "scene/engine.hpp": '#include <ifpm/ifpm_scene.h>\n',
    "scene/engine.cpp": '#include "scene/engine.hpp"\n',
    "cli/ifpm_scene.c": '#include <stdio.h>\n#include <ifpm/ifpm_scene.h>\n',
    # quoted, beside the including file: mpi/status.hpp, mpi's own layer
    "mpi/status.hpp": "#include <mpi.h>\n",
    "mpi/approx.cpp": '#include <ifpm/ifpm_mpi.h>\n#include "status.hpp"\n',
}


class Layers(unittest.TestCase):
    def setUp(self):
        self.directory = pathlib.Path(tempfile.mkdtemp())
        self.src = self.directory / "src"
        for path, text in CLEAN.items():
            self.write(path, text)

    def tearDown(self):
        shutil.rmtree(self.directory)

    def write(self, path, text):
        (self.src / path).parent.mkdir(parents=True, exist_ok=True)
        (self.src / path).write_text(text, encoding="utf-8")

    def append(self, path, text):
        self.write(path, (self.src / path).read_text(encoding="utf-8") + text)

    def check(self, src=None):
        run = subprocess.run([sys.executable, str(CHECKER), str(src or self.src)],
                             capture_output=True, text=True, check=False)
        return run.returncode, run.stdout

    def test_a_clean_tree_passes(self):
        code, out = self.check()
        self.assertEqual(code, 0, out)
        self.assertEqual(out.count("\n"), 1, out)
        self.assertIn("every include points down", out)

    def test_core_including_approx(self):
        self.append("core/checks.hpp", '#include "approx/method.hpp"\n')
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out, "src/core/checks.hpp:2: layer core includes layer approx (approx/method.hpp)\n")

    def test_each_upward_edge_is_one_line(self):
        self.append("kernels/kernel.hpp", '#include "neighbours/search.hpp"\n')  # sideways
        self.append("approx/method.hpp", '#include "operators/laplacian.hpp"\n')  # the file is missing
        self.append("approx/fpm.cpp", '#include "capi/approx.cpp"\n')
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out.splitlines(), [
            "src/approx/fpm.cpp:2: layer approx includes layer capi (capi/approx.cpp)",
            "src/approx/method.hpp:4: layer approx includes layer operators (operators/laplacian.hpp)",
            "src/kernels/kernel.hpp:2: layer kernels includes layer neighbours (neighbours/search.hpp)",
        ])

    def test_an_engine_reaching_into_libifpm(self):
        self.append("scene/engine.cpp", '#include "core/checks.hpp"\n')
        self.append("mpi/approx.cpp", '#include "../approx/method.hpp"\n')  # relative, up and over
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out.splitlines(), [
            "src/mpi/approx.cpp:3: layer mpi includes layer approx (approx/method.hpp)",
            "src/scene/engine.cpp:2: layer scene includes layer core (core/checks.hpp)",
        ])

    def test_a_header_allowed_alone(self):
        # mpi may read IFPM's reach (approx/ifpm_reach.hpp), not the rest of approx
        self.write("approx/ifpm_reach.hpp", "\n")
        self.append("mpi/approx.cpp", '#include "approx/ifpm_reach.hpp"\n#include "approx/fpm.cpp"\n')
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out, "src/mpi/approx.cpp:4: layer mpi includes layer approx (approx/fpm.cpp)\n")

    def test_an_angle_include_of_an_internal_header(self):
        self.append("cli/ifpm_scene.c", "#  include <scene/engine.hpp>\n")
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out, "src/cli/ifpm_scene.c:3: layer cli includes layer scene (scene/engine.hpp)\n")

    def test_comments_are_no_includes(self):
        self.append("core/error.hpp", '// #include "approx/method.hpp"\n/* before\n#include "approx/method.hpp"\n*/\n'
                    'const char *s = "/*"; // not a comment opening\n#include "capi/approx.cpp"\n')
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertEqual(out, "src/core/error.hpp:7: layer core includes layer capi (capi/approx.cpp)\n")

    def test_a_directory_the_table_does_not_know(self):
        self.write("io/writer.cpp", '#include "core/error.hpp"\n')
        self.append("approx/fpm.cpp", '#include "io/writer.hpp"\n#include "../include/ifpm/ifpm.h"\n')
        self.write("io/writer.hpp", "\n")
        code, out = self.check()
        self.assertEqual(code, 1)
        lines = out.splitlines()
        self.assertEqual(len(lines), 3, out)
        self.assertEqual(lines[0], "src/approx/fpm.cpp:2: layer approx includes a header in no known layer "
                                   "(io/writer.hpp)")
        self.assertTrue(lines[1].startswith("src/io/writer.cpp:1: not in a known layer (io)"), out)
        self.assertTrue(lines[2].startswith("src/io/writer.hpp:1: not in a known layer (io)"), out)

    def test_no_such_directory(self):
        code, out = self.check(self.directory / "nothing")
        self.assertEqual(code, 2)


class RealTree(unittest.TestCase):
    def test_the_real_src_passes(self):
        run = subprocess.run([sys.executable, str(CHECKER), str(SRC)], capture_output=True, text=True,
                             check=False)
        self.assertEqual(run.returncode, 0, run.stdout + run.stderr)


def load_tests(loader, tests, pattern):
    suite = unittest.TestSuite(loader.loadTestsFromTestCase(Layers))
    if SRC is not None:
        suite.addTests(loader.loadTestsFromTestCase(RealTree))
    return suite


if __name__ == "__main__":
    CHECKER = pathlib.Path(sys.argv[1])
    SRC = pathlib.Path(sys.argv[2]) if len(sys.argv) > 2 else None
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult)
    unittest.main(argv=sys.argv[:1], testRunner=runner)
