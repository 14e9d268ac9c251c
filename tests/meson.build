cmocka = dependency('cmocka')
test_include = include_directories('.')

# One cmocka program per module; suite 'slow' is left out of the sanitizer run.
unit_tests = {
  'test_paper' : ['paper'],
  'test_approx' : ['unit'],
  'test_kernel' : ['unit'],
  'test_particles' : ['unit'],
  'test_errors' : ['unit'],
  'test_threads' : ['unit'],
  'test_apply_many' : ['unit'],
  'test_targets' : ['unit'],
  'test_stability' : ['stability'],
  'test_stability_large' : ['stability', 'slow'],
}
foreach name, suites : unit_tests
  exe = executable(name, name + '.c', dependencies : [ifpm_dep, cmocka, m_dep, dependency('threads')],
                   include_directories : test_include)
  test(name, exe, suite : suites, timeout : 300)
endforeach

subdir('install')
subdir('python')
subdir('fortran')
subdir('scene')
