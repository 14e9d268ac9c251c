# libifpm_mpi: the distributed-memory layer, on libifpm's public API and MPI (doc/distributed.md).
# Built when MPI is found (meson -Dmpi=auto); libifpm itself never depends on MPI.
mpi_version_script = meson.current_source_dir() / 'libifpm_mpi.map'
mpi_link_args = ['-Wl,--version-script=' + mpi_version_script]
if get_option('b_sanitize') == 'none'
  mpi_link_args += ['-Wl,--no-undefined']
endif
# The halo tests use libifpm's neighbour search, whose symbols libifpm does not export: its two
# sources that make_neighbour_search() needs (kd-tree, sorted line) are compiled in here too,
# hidden, rather than a second search kept beside them.
libifpm_mpi = library('ifpm_mpi', files('apply.cpp', 'approx.cpp', 'decomposition.cpp', 'exchange.cpp', 'halos.cpp',
                                        'init.cpp', 'scene.cpp', 'status.cpp',
                                        '../neighbours/kdtree.cpp', '../neighbours/sorted_line.cpp'),
  # ../approx/ifpm_reach.hpp and support_repair.hpp (how far rows read), ../neighbours/search.hpp
  include_directories : [public_include, include_directories('..')],
  # The C interface only: OpenMPI's and MPICH's mpi.h would pull in their C++ bindings.
  cpp_args : ['-DIFPM_BUILDING_MPI_LIBRARY', '-DOMPI_SKIP_MPICXX=1', '-DMPICH_SKIP_MPICXX=1'],
  dependencies : [mpi_dep, nanoflann],
  link_with : libifpm,
  gnu_symbol_visibility : 'hidden',
  link_args : mpi_link_args,
  link_depends : mpi_version_script,
  version : meson.project_version(),
  soversion : soversion,
  install : true)
ifpm_mpi_dep = declare_dependency(link_with : [libifpm_mpi, libifpm], include_directories : public_include,
                                  dependencies : mpi_dep)
install_headers(files('../../include/ifpm/ifpm_mpi.h'), subdir : 'ifpm')
