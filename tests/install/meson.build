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
# The Debian packages (debian/) built from `meson dist`'s tarball offline, checked by lintian,
# installed system-wide, used from C, Fortran, ifpm-scene and Python, and purged (as root).
# is_parallel false: while they are installed no other test runs, so none of them can pick up
# the system's /usr/lib/python3/dist-packages/ifpm, libifpm.so.0, ifpm.pc or CMake files instead
# of its own. Suite install keeps it out of the package's own build-time tests (debian/rules).
test('test_debian', find_program('sh'),
     args : [files('test_debian.sh'), meson.project_source_root(), meson.project_build_root()],
     suite : ['install', 'slow', 'debian'], is_parallel : false, timeout : 1800)
