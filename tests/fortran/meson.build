# Tests of the Fortran module (suite 'fortran').

# The module against the C headers: needs only Python, so it runs without a Fortran compiler.
interface_checker_python = find_program(get_option('python_interpreter'), 'python3')
test('fortran_interface', interface_checker_python,
  args : [files('../../tools/check_fortran_interface.py'),
          meson.project_source_root() / 'include' / 'ifpm',
          files('../../bindings/fortran/ifpm.f90'), files('../../bindings/fortran/ifpm_mpi.f90')],
  suite : 'fortran')

if fortran_ok
  # Module test_checks: the case verdicts test_fortran and tests/mpi's test_mpi_fortran share.
  test_checks_lib = static_library('test_checks', 'test_checks.f90',
    override_options : ['fortran_std=f2008'])
  test_checks_dep = declare_dependency(link_with : test_checks_lib,
    include_directories : test_checks_lib.private_dir_include())
  test_fortran = executable('test_fortran', 'test_fortran.f90',
    dependencies : [ifpm_fortran_dep, test_checks_dep],
    override_options : ['fortran_std=f2008'])
  # The argument is the version the library must report.
  test('test_fortran', test_fortran, args : [meson.project_version()], suite : 'fortran')

  quickstart_fortran = executable('quickstart_fortran', '../../examples/quickstart.f90',
    dependencies : ifpm_fortran_dep,
    override_options : ['fortran_std=f2008'])
  test('quickstart_fortran', quickstart_fortran, suite : 'fortran')

  # The wrappers' last error is per thread: two OpenMP threads provoke different errors at
  # once. The module itself is built without OpenMP; this program needs it for Fortran, as the
  # openmp option says (left out where it is disabled, or auto and not found).
  openmp_fortran = dependency('openmp', language : 'fortran', required : get_option('openmp'))
  if openmp_fortran.found()
    test_fortran_threads = executable('test_fortran_threads', 'test_fortran_threads.f90',
      dependencies : [ifpm_fortran_dep, test_checks_dep, openmp_fortran],
      override_options : ['fortran_std=f2008'])
    test('test_fortran_threads', test_fortran_threads, suite : 'fortran', timeout : 120)
  endif
endif
