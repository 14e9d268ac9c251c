"""tools/check_fortran_interface.py on the module ifpm_mpi against ifpm_mpi.h: the real files
match, and each way below of getting the MPI binding wrong is reported.

    check_fortran_interface_test.py PATH/TO/check_fortran_interface.py SOURCE_ROOT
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
ROOT = None


class MpiModule(unittest.TestCase):
    def setUp(self):
        self.directory = pathlib.Path(tempfile.mkdtemp())
        self.include = self.directory / "include"
        shutil.copytree(ROOT / "include" / "ifpm", self.include)
        self.module = self.directory / "ifpm_mpi.f90"
        shutil.copy(ROOT / "bindings" / "fortran" / "ifpm_mpi.f90", self.module)

    def tearDown(self):
        shutil.rmtree(self.directory)

    def check(self):
        run = subprocess.run([sys.executable, str(CHECKER), str(self.include),
                              str(ROOT / "bindings" / "fortran" / "ifpm.f90"), str(self.module)],
                             capture_output=True, text=True, check=False)
        return run.returncode, run.stdout

    def edit(self, path, old, new):
        text = path.read_text(encoding="utf-8")
        self.assertEqual(text.count(old), 1, old)
        path.write_text(text.replace(old, new), encoding="utf-8")

    def test_the_real_module_matches(self):
        code, out = self.check()
        self.assertEqual(code, 0, out)
        self.assertRegex(out, r"\d+ IFPM_MPI_API functions.*ifpm_mpi\.f90 matches")

    def test_communicator_of_the_wrong_kind(self):
        # alloc_fcomm's comm (the one followed by T): other _fcomm twins pass one too
        self.edit(self.module, "integer(c_int), value :: comm\n      type(c_ptr), value :: T",
                  "integer(c_size_t), value :: comm\n      type(c_ptr), value :: T")
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertIn("ifpm_mpi_approx_alloc_fcomm: argument 1 (MPI_Fint comm; Fortran comm): C MPI_Fint "
                      "is integer(c_size_t), expected integer(c_int)", out)

    def test_an_mpi_comm_function_bound_directly(self):
        self.edit(self.module, 'bind(C, name="ifpm_mpi_approx_ghosts")', 'bind(C, name="ifpm_mpi_approx_alloc")')
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertIn("ifpm_mpi_approx_alloc: takes an MPI_Comm, which has no Fortran type", out)
        self.assertIn('ifpm_mpi_approx_ghosts: no Fortran interface with bind(C, name="ifpm_mpi_approx_ghosts")', out)

    def test_no_fortran_handle_twin(self):
        self.edit(self.include / "ifpm_mpi.h", "*ifpm_mpi_approx_alloc_fcomm(", "*ifpm_mpi_approx_make_fcomm(")
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertIn("ifpm_mpi_approx_alloc: takes an MPI_Comm, which Fortran cannot pass: declare "
                      "ifpm_mpi_approx_alloc_fcomm", out)

    def test_twin_with_other_arguments(self):
        self.edit(self.include / "ifpm_mpi.h", "ifpm_mpi_approx_alloc_fcomm(MPI_Fint comm, const ifpm_approx_type *T, size_t dim",
                  "ifpm_mpi_approx_alloc_fcomm(MPI_Fint comm, const ifpm_approx_type *T, int dim")
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertIn("ifpm_mpi_approx_alloc_fcomm: must take the arguments of ifpm_mpi_approx_alloc", out)

    def test_a_new_function_without_interface(self):
        self.edit(self.include / "ifpm_mpi.h", "IFPM_END_DECLS",
                  "IFPM_MPI_API size_t ifpm_mpi_approx_halo_layers(const ifpm_mpi_approx *a);\n\nIFPM_END_DECLS")
        code, out = self.check()
        self.assertEqual(code, 1)
        self.assertIn('ifpm_mpi_approx_halo_layers: no Fortran interface with bind(C, name="ifpm_mpi_approx_halo_layers")',
                      out)


if __name__ == "__main__":
    CHECKER, ROOT = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult)
    unittest.main(argv=sys.argv[:1], testRunner=runner)
