# Short programs a user copies from; built with the library, run by make demo / make check.
quickstart_c = executable('quickstart', 'quickstart.c', dependencies : ifpm_dep)
paper_tables = executable('paper_tables', 'paper_tables.c', dependencies : [ifpm_dep, m_dep])
# stencil_cond: IFPM's accuracy against its cost as IFPM_PARAM_STENCIL_COND varies (doc/stability.md).
stencil_cond = executable('stencil_cond', 'stencil_cond.c', dependencies : [ifpm_dep, m_dep])
# graded_cloud: SPH, FPM and IFPM on a graded node set (doc/stability.md, "Graded clouds").
graded_cloud = executable('graded_cloud', 'graded_cloud.c', dependencies : [ifpm_dep, m_dep])
# scene_effects: a scene's seconds per step as effects are removed (doc/benchmarks.md).
scene_effects = executable('scene_effects', 'scene_effects.c', dependencies : ifpm_dep)
# supports_cost: what automatic supports, the support repair and density volumes buy and cost
# (doc/benchmarks.md, doc/stability.md).
supports_cost = executable('supports_cost', 'supports_cost.c', dependencies : [ifpm_dep, m_dep])
# init_memory: page faults, peak memory and time of FPM's init (doc/benchmarks.md, "Init memory").
# POSIX only (getrusage, clock_gettime).
if meson.get_compiler('c').has_header('sys/resource.h')
  init_memory = executable('init_memory', 'init_memory.c', dependencies : [ifpm_dep, m_dep])
  # init_repeat: repeated inits of one approximator, for callgrind's instruction counts.
  init_repeat = executable('init_repeat', 'init_repeat.c', dependencies : [ifpm_dep, m_dep])
  if get_option('tests')
    test('init_memory_quick', init_memory, args : ['20000', '1'], suite : ['examples'], timeout : 60)
    test('init_repeat_quick', init_repeat, args : ['ifpm', '2000', '2'], suite : ['examples'], timeout : 60)
  endif
endif
# accuracy_cost: the accuracy/cost report (doc/accuracy_cost.md) and the speed targets
# (doc/benchmarks.md, --targets). Public C API only, plus GSL's random numbers.
# The gnuplot script is found through its absolute source path, so `make bench` works from any
# directory; --plot-script overrides it.
accuracy_cost_plot_script = meson.project_source_root() / 'tools' / 'plot_accuracy_cost.gp'
accuracy_cost = executable('accuracy_cost',
  files('accuracy_cost/main.cpp', 'accuracy_cost/common.cpp', 'accuracy_cost/sweep.cpp',
        'accuracy_cost/targets.cpp'),
  dependencies : [ifpm_dep, gsl, dependency('threads')],
  cpp_args : ['-DACCURACY_COST_PLOT_SCRIPT="@0@"'.format(accuracy_cost_plot_script)])
# The short version (about a second): the paper's 1D rows must match its Table 4, order 2 must
# reproduce a quadratic's Hessian and lower the gradient error, the Laplacians must converge (--check).
if get_option('tests')
  test('supports_cost_quick', supports_cost, args : ['2000', '1'], suite : ['examples'], timeout : 60)
  test('stencil_cond_quick', stencil_cond, args : ['2', '2000', '1'], suite : ['examples'], timeout : 60)
  test('graded_cloud', graded_cloud, args : [meson.project_source_root() / 'tests' / 'data' / 'plate_with_hole.nodes'],
    suite : ['examples'], timeout : 60)
  test('accuracy_cost_quick', accuracy_cost,
    args : ['--quick', '--check', '--no-plots', '--out', meson.current_build_dir() / 'accuracy_cost_quick'],
    suite : ['examples'], timeout : 60)
  # Without the paper's 1D series its comparisons are reported as not run and do not fail; the 2D
  # order-2 and Laplacian comparisons still assert.
  test('accuracy_cost_quick_2d', accuracy_cost,
    args : ['--quick', '--check', '--no-plots', '--dim', '2', '--out',
            meson.current_build_dir() / 'accuracy_cost_quick_2d'],
    suite : ['examples'], timeout : 60)
endif
# apply_cost: apply_many's k fields in one pass and order 2's init, against one field and order 1
# (doc/benchmarks.md, "Several fields in one pass" and "Order 2").
apply_cost = executable('apply_cost', 'apply_cost.c', dependencies : [ifpm_dep, m_dep])
# mpi_scaling: weak scaling of libifpm_mpi, init and apply on P ranks with n particles each
# (doc/benchmarks.md, "Distributed weak scaling"). Built when MPI is found; the quick run is
# the mpi suite's.
if mpi_dep.found()
  mpi_scaling = executable('mpi_scaling', 'mpi_scaling.c', dependencies : [ifpm_mpi_dep, m_dep])
  mpirun_for_examples = find_program('mpirun', 'mpiexec', required : false)
  if get_option('tests') and mpirun_for_examples.found()
    test('mpi_scaling_quick', mpirun_for_examples,
      args : ['-np', '2', '--oversubscribe', mpi_scaling, '2000', '1', 'random'],
      env : ['OMPI_ALLOW_RUN_AS_ROOT=1', 'OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1', 'OMP_NUM_THREADS=1'],
      suite : ['mpi'], is_parallel : false, timeout : 60)
  endif
endif
