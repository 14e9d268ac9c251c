project('libifpm', ['c', 'cpp'],
  version : '0.2.0',
  license : 'MIT',
  meson_version : '>= 0.63',
  default_options : ['cpp_std=c++17', 'c_std=c11', 'warning_level=2', 'buildtype=release',
                     'b_ndebug=if-release'])

version_parts = meson.project_version().split('.')

if get_option('fuzz')
  # Coverage instrumentation for the library too, so that libFuzzer sees inside it.
  add_project_arguments('-fsanitize=fuzzer-no-link', language : ['c', 'cpp'])
endif
# The release (project version above: MAJOR.MINOR.PATCH, as NEWS lists them) and the shared
# library's ABI number are separate: soversion changes only when a program linked against an
# earlier libifpm.so.0 would stop working (a removed or changed symbol). 0.2 only added to 0.1,
# so it is still libifpm.so.0. tools/check_versions.py checks every place that states
# the release.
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
# The .pc files name only what a program built against the installed library needs. The
# library object is not passed to generate(), since meson would then list every dependency
# of the build in Requires.private: nanoflann is header-only and used inside the library
# alone, and pkg-config fails for a user without nanoflann.pc, inih.pc or muparser.pc even
# though the shared library already carries them. A static link needs the libraries
# themselves: Libs.private (C++ inside: libstdc++).
ifpm_libs_private = ['-lgsl', '-lgslcblas', '-linih', '-lmuparser', '-lstdc++', '-lm']
if openmp.found()
  ifpm_libs_private += ['-fopenmp']
endif
pkg.generate(
  name : 'ifpm',
  filebase : 'ifpm',
  description : 'Meshfree particle approximation by SPH, FPM and IFPM',
  version : meson.project_version(),
  libraries : ['-L${libdir}', '-lifpm'],
  libraries_private : ifpm_libs_private,
  subdirs : [])

if mpi_dep.found()
  pkg.generate(
    name : 'ifpm-mpi',
    filebase : 'ifpm-mpi',
    description : 'Distributed-memory (MPI) approximators of libifpm',
    version : meson.project_version(),
    libraries : ['-L${libdir}', '-lifpm_mpi'],
    libraries_private : ['-lstdc++', '-lm'],
    # mpi.h comes with the MPI dependency's flags (mpicc needs none of them).
    requires : ['ifpm', mpi_dep],
    subdirs : [])
endif
