# Files that let other build systems find the installed library: CMake's package
# configuration (lib/cmake/ifpm, with the component mpi when libifpm_mpi is built), and for
# Fortran the compiled module of the configured compiler with its pkg-config file (ifpm-fortran).
cmake = import('cmake')
cmake_dir = get_option('libdir') / 'cmake' / 'ifpm'
cmake_config = configuration_data()
cmake_config.set('IFPM_LIBDIR', get_option('libdir'))  # relative to the prefix
cmake_config.set('IFPM_INCLUDEDIR', get_option('includedir'))
cmake_config.set('IFPM_VERSION', meson.project_version())
cmake_config.set('IFPM_SOVERSION', soversion)
# Whether libifpm_mpi is installed beside libifpm: the CMake component mpi (ifpm::ifpm_mpi).
cmake_config.set('IFPM_HAS_MPI', mpi_dep.found() ? 'TRUE' : 'FALSE')
cmake.configure_package_config_file(name : 'ifpm', input : 'cmake/ifpmConfig.cmake.in',
  configuration : cmake_config, install_dir : cmake_dir)
# 0.x releases only add to the API, so any 0.y >= the requested version will do.
cmake.write_basic_package_version_file(name : 'ifpm', version : meson.project_version(),
  compatibility : 'SameMajorVersion', install_dir : cmake_dir)
