# Fortran module ifpm (ISO_C_BINDING) over libifpm.
#
# Installed: the source ifpm.f90 in <includedir>/ifpm/fortran, for any compiler; and, for the
# configured compiler, the compiled ifpm.mod in <includedir>/ifpm/fortran/<compiler>-<major>
# (.mod files are specific to one compiler and version: gfortran 12 cannot read another
# compiler's, nor always another gfortran's) with libifpm_fortran.a (the _f wrappers' code)
# and pkg-config ifpm-fortran, whose flags point at both.
#
# Sets fortran_ok for tests/fortran/meson.build and, when true, ifpm_fortran_dep.
fortran_ok = add_languages('fortran', required : get_option('fortran'), native : false)

if fortran_ok
  ifpm_fortran_source = files('ifpm.f90')
  # -std=f2008 (meson's fortran_std) keeps the module portable Fortran 2008.
  ifpm_fortran_lib = static_library('ifpm_fortran', ifpm_fortran_source,
    override_options : ['fortran_std=f2008'],
    # position-independent, so that shared objects may link it too
    pic : true,
    install : true)
  # Meson writes ifpm.mod into the library's private directory; the include directory
  # points a program of any other directory at it.
  ifpm_fortran_dep = declare_dependency(link_with : [ifpm_fortran_lib, libifpm],
    include_directories : ifpm_fortran_lib.private_dir_include())

  install_data(ifpm_fortran_source, install_dir : get_option('includedir') / 'ifpm' / 'fortran')

  fortran_compiler = meson.get_compiler('fortran')
  compiler_name = fortran_compiler.get_id() == 'gcc' ? 'gfortran' : fortran_compiler.get_id()
  module_dir = get_option('includedir') / 'ifpm' / 'fortran' / (compiler_name + '-' +
    fortran_compiler.version().split('.')[0])
  # where meson writes the module of ifpm_fortran_lib
  meson.add_install_script('install_module.sh', meson.current_build_dir() / 'libifpm_fortran.a.p', module_dir,
                           'ifpm')
  import('pkgconfig').generate(name : 'ifpm-fortran',
    filebase : 'ifpm-fortran',
    description : 'Fortran module ifpm (ISO_C_BINDING) of libifpm, for ' + compiler_name + ' ' +
      fortran_compiler.version(),
    libraries : ['-L${libdir}', '-lifpm_fortran', '-lifpm'],
    extra_cflags : ['-I${prefix}' / module_dir],
    requires : [],
    version : meson.project_version())
endif

# Module ifpm_mpi over libifpm_mpi, when MPI is found too: libifpm_mpi_fortran.a, its source, its
# ifpm_mpi.mod beside ifpm's and pkg-config ifpm-mpi-fortran. The module uses ifpm and no MPI module (the communicator is an
# integer handle), so it builds with the plain compiler; programs using it link MPI themselves.
# Sets ifpm_mpi_fortran_dep when built.
if fortran_ok and mpi_dep.found()
  ifpm_mpi_fortran_source = files('ifpm_mpi.f90')
  ifpm_mpi_fortran_lib = static_library('ifpm_mpi_fortran', ifpm_mpi_fortran_source,
    override_options : ['fortran_std=f2008'],
    include_directories : ifpm_fortran_lib.private_dir_include(),
    link_with : ifpm_fortran_lib,
    pic : true,
    install : true)
  ifpm_mpi_fortran_dep = declare_dependency(link_with : [ifpm_mpi_fortran_lib, ifpm_fortran_lib, libifpm_mpi, libifpm],
    include_directories : [ifpm_mpi_fortran_lib.private_dir_include(), ifpm_fortran_lib.private_dir_include()])

  install_data(ifpm_mpi_fortran_source, install_dir : get_option('includedir') / 'ifpm' / 'fortran')
  meson.add_install_script('install_module.sh', meson.current_build_dir() / 'libifpm_mpi_fortran.a.p', module_dir,
                           'ifpm_mpi')
  # MPI's own flags are left to the compiler wrapper: mpifort app.f90 $(pkg-config ... ifpm-mpi-fortran).
  import('pkgconfig').generate(name : 'ifpm-mpi-fortran',
    filebase : 'ifpm-mpi-fortran',
    description : 'Fortran module ifpm_mpi (ISO_C_BINDING) of libifpm_mpi, for ' + compiler_name + ' ' +
      fortran_compiler.version(),
    libraries : ['-L${libdir}', '-lifpm_mpi_fortran', '-lifpm_fortran', '-lifpm_mpi', '-lifpm'],
    extra_cflags : ['-I${prefix}' / module_dir],
    requires : [],
    version : meson.project_version())
endif
