# The scene engine (owned by the scene engine): a static library of its own over libifpm's public
# headers only (include/, no src/: the compiler refuses an include of libifpm's internals, which
# tools/check_layers.py checks too), linked whole into libifpm. INI parsing by Debian's libinih,
# expressions by libmuparser, the Neumann condition's nearest particles by nanoflann.
inih = dependency('inih')
muparser = dependency('muparser')

scene_sources = files(
  'ini_source.cpp', 'config.cpp', 'expression.cpp', 'layout.cpp', 'boundary.cpp',
  'operators.cpp', 'distribution.cpp', 'engine.cpp', 'output.cpp', 'capi.cpp',
  'config_keys.cpp', 'flow_config.cpp', 'flow_operators.cpp', 'flow_engine.cpp', 'flow_diagnostics.cpp', 'vtk_frame.cpp',
)
scene_objects = static_library('ifpm_scene', scene_sources,
  include_directories : public_include,
  cpp_args : library_cpp_args,
  dependencies : [inih, muparser, nanoflann, openmp, m_dep],
  gnu_symbol_visibility : 'hidden',
  pic : true)
scene_deps = [inih, muparser]
