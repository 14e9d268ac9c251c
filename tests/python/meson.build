# The Python package's tests (suite 'python'): test_ifpm.py against the library of this build,
# with reference results from a small C program, examples/quickstart.py, and
# examples/fpm_peer.py --check (an independent numpy/scipy FPM agrees with the library's). They
# run only when bindings/python/meson.build found an interpreter with numpy (python_ok).
if python_ok
  python_reference = executable('ifpm_reference', 'reference.c', dependencies : [ifpm_dep])

  python_test_env = {
    'IFPM_LIBRARY' : libifpm.full_path(),
    'PYTHONPATH' : meson.project_source_root() / 'bindings' / 'python',
    # Keep __pycache__ out of the source tree.
    'PYTHONDONTWRITEBYTECODE' : '1',
    'IFPM_REFERENCE' : python_reference.full_path(),
    'IFPM_EXPECTED_VERSION' : meson.project_version(),
  }
  test('python', ifpm_python, args : [files('test_ifpm.py')], env : python_test_env,
       depends : [libifpm, python_reference], suite : 'python', timeout : 60)
  test('quickstart.py', ifpm_python, args : [files('../../examples/quickstart.py')],
       env : python_test_env, depends : libifpm, suite : ['python', 'examples'], timeout : 60)
  # The numpy/scipy FPM of examples/fpm_peer.py against the library (skips without scipy).
  test('fpm_peer.py', ifpm_python, args : [files('../../examples/fpm_peer.py'), '--check'],
       env : python_test_env, depends : libifpm, suite : ['python', 'examples'], timeout : 120)
endif
