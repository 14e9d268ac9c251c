# Tests of make check's own tools (suite 'harness'): tools/test_summary.py counts synthetic
# meson logs, tools/run-checks.sh runs against a stand-in meson.
harness_python = find_program(get_option('python_interpreter'))
test('test_summary', harness_python,
  args : [files('test_summary_test.py'), files('../../tools/test_summary.py')],
  suite : ['harness'], timeout : 60)
test('test_run_checks', harness_python,
  args : [files('run_checks_test.py'), files('../../tools/run-checks.sh')],
  suite : ['harness'], timeout : 180)
