# tests of the scene area. One OpenMP thread: the scenes are small, and on a busy machine idle
# threads waking up would swamp the per-step times that one test compares.
scene_test_env = ['OMP_NUM_THREADS=1']
scenes_dir = meson.project_source_root() / 'examples' / 'scenes'

test_scene_exe = executable('test_scene', 'test_scene.c',
  dependencies : [ifpm_dep, cmocka, m_dep, dependency('threads')],  # threads: the distribution hook's test
  c_args : ['-DIFPM_SCENES_DIR="' + scenes_dir + '"'])
test('scene', test_scene_exe, args : ['--skip', 'shipped_*'],
  suite : ['scene'], env : scene_test_env, timeout : 120)
# The shipped scenes run to t_end: ~1 s here, ~40 s under the sanitizers, so 'slow'.
test('scene_shipped', test_scene_exe, args : ['--only', 'shipped_*'],
  suite : ['scene', 'slow'], env : scene_test_env, timeout : 120)

test_flow_exe = executable('test_flow', 'test_flow.c',
  dependencies : [ifpm_dep, cmocka, m_dep], include_directories : test_include,
  c_args : ['-DIFPM_SCENES_DIR="' + scenes_dir + '"'])
test('flow', test_flow_exe, suite : ['scene'], env : scene_test_env, timeout : 300)

scene_python = find_program(get_option('python_interpreter'))
test('scene_cli', scene_python,
  args : [files('test_cli.py'), ifpm_scene_exe, scenes_dir],
  suite : ['scene'], env : scene_test_env, timeout : 120)

# The VTK frames and .pvd read back by VTK's own reader (python3-vtk9, which make check
# installs) against the state the Python Scene binding reports: needs the Python package.
if python_ok
  test('scene_vtk_reader', scene_python,
    args : [files('test_vtk_reader.py'), scenes_dir],
    env : scene_test_env + ['IFPM_LIBRARY=' + libifpm.full_path(),
                            'PYTHONPATH=' + meson.project_source_root() / 'bindings' / 'python',
                            'PYTHONDONTWRITEBYTECODE=1'],
    depends : libifpm, suite : ['scene', 'python'], timeout : 120)
endif
