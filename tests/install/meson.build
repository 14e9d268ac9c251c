# The installed library: exported symbols, and programs built against an installed copy.
test('check_symbols', find_program('sh'), args : [files('check_symbols.sh'), libifpm.full_path()],
     depends : libifpm, suite : ['install'])
test('test_install', find_program('sh'),
     args : [files('test_install.sh'), meson.project_build_root(), meson.project_source_root(),
             get_option('python_interpreter')],
     depends : [libifpm], suite : ['install', 'slow'], is_parallel : false, timeout : 300)
