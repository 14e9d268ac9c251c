# The ctypes package ifpm: nothing to compile. It is installed into
# PREFIX/lib/python3/dist-packages/ifpm (Debian's layout) when the chosen interpreter imports
# numpy; tests/python/meson.build runs its tests when python_ok is true.
python_ok = false
if not get_option('python').disabled()
  ifpm_python = find_program(get_option('python_interpreter'), required : get_option('python'))
  if ifpm_python.found()
    numpy_probe = run_command(ifpm_python, '-c', 'import numpy', check : false)
    python_ok = numpy_probe.returncode() == 0
    if not python_ok
      if get_option('python').enabled()
        error(get_option('python_interpreter') + ' cannot import numpy (install python3-numpy)')
      endif
      message('Python package: ' + get_option('python_interpreter') + ' has no numpy, skipped')
    endif
  endif
endif

python_sources = files('ifpm/__init__.py', 'ifpm/_handle.py', 'ifpm/_library.py', 'ifpm/approx.py',
                       'ifpm/constants.py', 'ifpm/errors.py', 'ifpm/kernel.py', 'ifpm/particles.py',
                       'ifpm/scene.py', 'ifpm/mpi.py')
if get_option('wheel')
  # pip install . (pyproject.toml): the package goes into the wheel's site-packages and
  # meson-python puts libifpm.so into .ifpm.mesonpy.libs beside it, where _library.py looks.
  wheel_python = import('python').find_installation(get_option('python_interpreter'))
  wheel_python.install_sources(python_sources, subdir : 'ifpm')
  wheel_python.install_sources(configure_file(input : '_installed.py.in', output : '_installed.py',
                                              configuration : {'LIBDIR' : ''}),
                               subdir : 'ifpm')
elif python_ok
  python_package_dir = get_option('prefix') / 'lib' / 'python3' / 'dist-packages' / 'ifpm'
  install_data(python_sources, install_dir : python_package_dir, install_tag : 'python-runtime')
  # Tells the installed package where the library itself went (ifpm/_library.py reads it).
  configure_file(input : '_installed.py.in', output : '_installed.py',
                 configuration : {'LIBDIR' : get_option('prefix') / get_option('libdir')},
                 install_dir : python_package_dir, install_tag : 'python-runtime')
endif
