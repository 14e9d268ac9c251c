# Scene engine sources compiled into libifpm (owned by the scene engine): INI parsing by
# Debian's libinih, expressions by libmuparser.
inih = dependency('inih')
muparser = dependency('muparser')

scene_sources = files(
  'ini_source.cpp', 'config.cpp', 'expression.cpp', 'layout.cpp', 'boundary.cpp',
  'operators.cpp', 'distribution.cpp', 'engine.cpp', 'output.cpp', 'capi.cpp',
)
scene_deps = [inih, muparser]
