# libifpm_mpi against libifpm on the union, under mpirun with 1 to 4 ranks (suite 'mpi').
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
endif
