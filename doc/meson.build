# make doc: Doxygen HTML (and man pages) of the public headers and the pages in doc/.
doxygen = find_program('doxygen', required : false)
if doxygen.found()
  extra_pages = []
  foreach page : ['accuracy_cost.md', 'architecture.md', 'benchmarks.md', 'distributed.md', 'scenes.md']
    if import('fs').exists(page)
      extra_pages += [meson.current_source_dir() / page]
    endif
  endforeach
  doxy_conf = configuration_data()
  doxy_conf.set('VERSION', meson.project_version())
  doxy_conf.set('SOURCE', meson.project_source_root())
  doxy_conf.set('OUTPUT', meson.current_build_dir())
  doxy_conf.set('EXTRA_PAGES', ' '.join(extra_pages))
  doxyfile = configure_file(input : 'Doxyfile.in', output : 'Doxyfile', configuration : doxy_conf)
  run_target('doc', command : [doxygen, doxyfile])
  # The reference builds without a warning (the Doxyfile fails on warnings: an undocumented
  # parameter or a broken reference fails make check, not only make doc).
  test('doxygen', doxygen, args : [doxyfile], suite : 'harness', workdir : meson.current_build_dir())
endif
