cmocka = dependency('cmocka')
test_include = include_directories('.')

# One cmocka program per module. Suite 'threads' is what the ThreadSanitizer stage of make
# check runs: the code that runs on several threads (OpenMP, or several callers at once). Its
# programs are compiled with the library's OpenMP too, so that they know (_OPENMP) whether the
# library's thread counts differ at all, and can call it from OpenMP threads of their own.
unit_tests = {
  'test_paper' : ['paper'],
  'test_approx' : ['unit'],
  'test_kernel' : ['unit'],
  'test_particles' : ['unit'],
  'test_errors' : ['unit'],
  'test_threads' : ['unit', 'threads'],
  'test_apply_many' : ['unit', 'threads'],
  'test_simd_paths' : ['unit'],
  'test_targets' : ['unit'],
  'test_order2' : ['unit'],
  'test_ifpm_order2' : ['unit'],
  'test_laplacian' : ['unit'],
  'test_supports' : ['unit'],
  'test_stability' : ['stability'],
  'test_flat_supports' : ['stability'],
  'test_periodic' : ['unit'],
  'test_stability_large' : ['stability', 'slow'],
}
unit_executables = {}
foreach name, suites : unit_tests
  exe = executable(name, name + '.c',
                   dependencies : [ifpm_dep, cmocka, m_dep, dependency('threads')] + ('threads' in suites ? [openmp] : []),
                   include_directories : test_include)
  test(name, exe, suite : suites, timeout : 300)
  unit_executables += {name : exe}
endforeach

# Realistic clouds: the graded nodes of a meshed plate with a hole (committed, made by
# tools/make_graded_cloud.sh: the build needs no gmsh) and clustered random clouds.
test_clouds_exe = executable('test_clouds', 'test_clouds.c',
                             dependencies : [ifpm_dep, cmocka, m_dep], include_directories : test_include)
test('test_clouds', test_clouds_exe, args : [meson.current_source_dir() / 'data' / 'plate_with_hole.nodes'],
     suite : ['unit'], timeout : 300)
unit_executables += {'test_clouds' : test_clouds_exe}

# The Laplacian's lazily built stencil under concurrent first calls, on two OpenMP threads
# (4500 particles: the pair Laplacian is applied in parallel too); the rest of test_laplacian
# runs on one caller and stays out of the ThreadSanitizer stage.
test('laplacian_threads', unit_executables['test_laplacian'], args : ['--only', 'concurrent_*'],
  suite : ['threads'], env : ['OMP_NUM_THREADS=2'], timeout : 120)

subdir('install')
subdir('python')
subdir('fortran')
subdir('scene')
if mpi_dep.found()
  subdir('mpi')
endif

# The scene engine's threaded code, on two OpenMP threads: laplacian_orders' 65 x 65 grids
# (4225 particles) solve the positive stencils in parallel, apply the pair Laplacians in
# parallel (from 4096 particles on) and build a 3-block approximation plan for div_grad.
test('scene_threads', test_scene_exe, args : ['--only', 'laplacian_orders'],
  suite : ['scene', 'threads', 'scene-threads'], env : ['OMP_NUM_THREADS=2'], timeout : 120)

subdir('harness')
