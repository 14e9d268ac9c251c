# The installed library: exported symbols, and programs built against an installed copy.
test('check_symbols', find_program('sh'), args : [files('check_symbols.sh'), libifpm.full_path()],
     depends : libifpm, suite : ['install'])
# test_install runs a Fortran, a Python and an MPI program exactly when this configuration
# builds and tests them (fortran_ok, python_ok, libifpm_mpi): then none may be skipped.
install_fortran_compiler = fortran_ok ? ' '.join(meson.get_compiler('fortran').cmd_array()) : ''
test('test_install', find_program('sh'),
     args : [files('test_install.sh'), meson.project_build_root(), meson.project_source_root(),
             get_option('python_interpreter'), install_fortran_compiler, python_ok ? 'python' : '',
             mpi_dep.found() ? 'mpi' : ''],
     depends : mpi_dep.found() ? [libifpm, libifpm_mpi] : [libifpm],
     suite : ['install', 'slow'], is_parallel : false, timeout : 300)
# pip install . into a virtual environment (pyproject.toml): needs the Python package's tests.
if python_ok
  test('test_wheel', find_program('sh'),
       args : [files('test_wheel.sh'), meson.project_source_root(), get_option('python_interpreter')],
       suite : ['install', 'slow'], is_parallel : false, timeout : 600)
endif
