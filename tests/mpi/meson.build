# libifpm_mpi against libifpm on the union, under mpirun with 1 to 4 ranks (suite 'mpi'), and
# its Fortran module and Python package against their serial counterparts with 1 to 3.
# --oversubscribe: more ranks than cores is fine for correctness; OpenMPI refuses root
# without the two OMPI_ALLOW_RUN_AS_ROOT variables (containers run tests as root).
mpirun = find_program('mpirun', 'mpiexec', required : false)
if mpirun.found()
  test_mpi_exe = executable('test_mpi', 'test_mpi.c', dependencies : [ifpm_mpi_dep, m_dep])
  foreach ranks : [1, 2, 3, 4]
    test('mpi_np' + ranks.to_string(), mpirun,
      args : ['-np', ranks.to_string(), '--oversubscribe', test_mpi_exe],
      env : ['OMPI_ALLOW_RUN_AS_ROOT=1', 'OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1', 'OMP_NUM_THREADS=1'],
      suite : ['mpi'], is_parallel : false, timeout : 120)
  endforeach

  mpi_test_env = ['OMPI_ALLOW_RUN_AS_ROOT=1', 'OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1', 'OMP_NUM_THREADS=1']

  # Scenes over MPI against one process (ifpm_mpi_scene_distribute), on the example scenes.
  test_mpi_scene_exe = executable('test_mpi_scene', 'test_mpi_scene.c', dependencies : [ifpm_mpi_dep, m_dep])
  foreach ranks : [1, 2, 3]
    test('mpi_scene_np' + ranks.to_string(), mpirun,
      args : ['-np', ranks.to_string(), '--oversubscribe', test_mpi_scene_exe,
              meson.project_source_root() / 'examples' / 'scenes', meson.current_build_dir() / 'scene_output'],
      env : mpi_test_env, suite : ['mpi', 'scene'], is_parallel : false, timeout : 120)
  endforeach
  # The command: ifpm-scene under mpirun against ifpm-scene alone.
  if python_ok
    test('mpi_scene_cli', ifpm_python,
      args : [files('test_scene_cli_mpi.py'), mpirun.full_path(), ifpm_scene_exe.full_path(),
              meson.project_source_root() / 'examples' / 'scenes', meson.current_build_dir() / 'scene_cli_output'],
      env : mpi_test_env, depends : [ifpm_scene_exe], suite : ['mpi', 'scene'], is_parallel : false, timeout : 180)
  endif

  # The module ifpm_mpi; the test program itself uses MPI's Fortran module (`use mpi`).
  mpi_fortran_dep = dependency('', required : false)
  if fortran_ok
    mpi_fortran_dep = dependency('mpi', language : 'fortran', required : false)
    # Debian's ompi-fort.pc leaves out the directory of mpi.mod, which mpifort --showme gives.
    use_mpi = 'program uses_mpi\n  use mpi\nend program uses_mpi\n'
    if mpi_fortran_dep.found() and not meson.get_compiler('fortran').compiles(use_mpi,
        dependencies : mpi_fortran_dep, name : 'use mpi with pkg-config\'s flags')
      mpi_fortran_dep = dependency('mpi', language : 'fortran', method : 'config-tool', required : false)
    endif
  endif
  if mpi_fortran_dep.found()
    test_mpi_fortran_exe = executable('test_mpi_fortran', 'test_mpi_fortran.f90',
      dependencies : [ifpm_mpi_fortran_dep, mpi_fortran_dep, test_checks_dep])
    foreach ranks : [1, 2, 3]
      test('mpi_fortran_np' + ranks.to_string(), mpirun,
        args : ['-np', ranks.to_string(), '--oversubscribe', test_mpi_fortran_exe],
        env : mpi_test_env, suite : ['mpi'], is_parallel : false, timeout : 120)
    endforeach
  endif

  # The package's ifpm.mpi, when the interpreter has mpi4py (Debian: python3-mpi4py).
  if python_ok
    mpi4py_probe = run_command(ifpm_python, '-c', 'import mpi4py', check : false)
    if mpi4py_probe.returncode() == 0
      mpi_python_env = mpi_test_env + [
        'IFPM_LIBRARY=' + libifpm.full_path(),
        'IFPM_MPI_LIBRARY=' + libifpm_mpi.full_path(),
        'PYTHONPATH=' + meson.project_source_root() / 'bindings' / 'python',
        'PYTHONDONTWRITEBYTECODE=1',
      ]
      foreach ranks : [1, 2, 3]
        test('mpi_python_np' + ranks.to_string(), mpirun,
          args : ['-np', ranks.to_string(), '--oversubscribe', ifpm_python.full_path(), files('test_mpi.py')],
          env : mpi_python_env, depends : [libifpm, libifpm_mpi],
          suite : ['mpi'], is_parallel : false, timeout : 120)
      endforeach
    else
      message('ifpm.mpi tests: ' + get_option('python_interpreter') + ' has no mpi4py (python3-mpi4py), skipped')
    endif
  endif
endif
