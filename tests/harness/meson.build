# Tests of make check's own tools (suite 'harness'): tools/test_summary.py counts synthetic
# meson logs, tools/run-checks.sh runs against a stand-in meson, tools/check_fortran_interface.py
# against edited copies of ifpm_mpi.h and ifpm_mpi.f90, tools/check_layers.py on synthetic
# source trees and on the real src/.
harness_python = find_program(get_option('python_interpreter'))
test('test_summary', harness_python,
  args : [files('test_summary_test.py'), files('../../tools/test_summary.py')],
  suite : ['harness'], timeout : 60)
test('test_run_checks', harness_python,
  args : [files('run_checks_test.py'), files('../../tools/run-checks.sh')],
  suite : ['harness'], timeout : 180)
test('test_check_fortran_interface', harness_python,
  args : [files('check_fortran_interface_test.py'), files('../../tools/check_fortran_interface.py'),
          meson.project_source_root()],
  suite : ['harness'], timeout : 60)
test('test_check_layers', harness_python,
  args : [files('check_layers_test.py'), files('../../tools/check_layers.py'), meson.project_source_root() / 'src'],
  suite : ['harness'], timeout : 60)
# Every place that states the release (meson.build, pyproject.toml, debian/, NEWS, README's
# find_package, the CMake configuration's) against meson.build, and this build directory's
# generated ifpm_version.h, ifpmConfigVersion.cmake, .pc files and Doxyfile; then copies of them
# with one place changed, each of which must fail.
test('check_versions', harness_python,
  args : [files('check_versions_test.py'), files('../../tools/check_versions.py'),
          meson.project_source_root(), meson.project_build_root()],
  suite : ['harness'], timeout : 60)
