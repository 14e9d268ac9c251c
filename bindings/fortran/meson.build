# Fortran module ifpm (ISO_C_BINDING) over libifpm.
#
# Installed: the source ifpm.f90 in <includedir>/ifpm/fortran. The compiled ifpm.mod is not
# installed: .mod files are specific to one compiler and version (gfortran 12 cannot read
# another compiler's, nor always another gfortran's), so a Fortran program compiles ifpm.f90
# itself, with its own compiler, and links -lifpm (see README.md).
#
# Sets fortran_ok for tests/fortran/meson.build and, when true, ifpm_fortran_dep.
fortran_ok = add_languages('fortran', required : get_option('fortran'), native : false)

if fortran_ok
  ifpm_fortran_source = files('ifpm.f90')
  # -std=f2008 (meson's fortran_std) keeps the module portable Fortran 2008.
  ifpm_fortran_lib = static_library('ifpm_fortran', ifpm_fortran_source,
    override_options : ['fortran_std=f2008'],
    install : false)
  # Meson writes ifpm.mod into the library's private directory; the include directory
  # points a program of any other directory at it.
  ifpm_fortran_dep = declare_dependency(link_with : [ifpm_fortran_lib, libifpm],
    include_directories : ifpm_fortran_lib.private_dir_include())

  install_data(ifpm_fortran_source, install_dir : get_option('includedir') / 'ifpm' / 'fortran')
endif
