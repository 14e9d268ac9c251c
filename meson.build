project('libifpm', ['c', 'cpp'],
  version : '0.1.0',
  license : 'MIT',
  meson_version : '>= 0.63',
  default_options : ['cpp_std=c++17', 'c_std=c11', 'warning_level=2', 'buildtype=release',
                     'b_ndebug=if-release'])

version_parts = meson.project_version().split('.')

if get_option('fuzz')
  # Coverage instrumentation for the library too, so that libFuzzer sees inside it.
  add_project_arguments('-fsanitize=fuzzer-no-link', language : ['c', 'cpp'])
endif
soversion = '0'

gsl = dependency('gsl')
nanoflann = dependency('nanoflann', required : false)
if not nanoflann.found()
  # Debian's libnanoflann-dev ships the header without a pkg-config file on some releases.
  if not meson.get_compiler('cpp').has_header('nanoflann.hpp')
    error('nanoflann.hpp not found: install libnanoflann-dev')
  endif
  nanoflann = declare_dependency()
endif
openmp = dependency('openmp', required : get_option('openmp'))
m_dep = meson.get_compiler('c').find_library('m', required : false)
# MPI's C interface, for libifpm_mpi alone (src/mpi/). Debian's OpenMPI is found through its
# pkg-config file ompi-c; the C++ code of libifpm_mpi uses only the C interface.
mpi_dep = dependency('mpi', language : 'c', required : get_option('mpi'))

subdir('include/ifpm')
subdir('src')
subdir('examples')
subdir('bindings')
if get_option('tests')
  subdir('tests')
endif
if get_option('fuzz')
  subdir('tests/fuzz')
endif
subdir('doc')
subdir('packaging')

pkg = import('pkgconfig')
pkg.generate(libifpm,
  name : 'ifpm',
  description : 'Meshfree particle approximation by SPH, FPM and IFPM',
  subdirs : [],
  libraries_private : [gsl])

if mpi_dep.found()
  pkg.generate(libifpm_mpi,
    name : 'ifpm-mpi',
    description : 'Distributed-memory (MPI) approximators of libifpm',
    # mpi.h comes with the MPI dependency's flags (mpicc needs none of them).
    requires : ['ifpm', mpi_dep],
    subdirs : [])
endif
