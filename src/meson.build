library_sources = files(
  'core/error.cpp', 'core/large_memory.cpp', 'core/version.cpp',
  'capi/particles.cpp', 'capi/kernel.cpp', 'capi/approx.cpp',
  'kernels/cubic_spline.cpp', 'kernels/quintic_spline.cpp', 'kernels/wendland_c2.cpp',
  'kernels/gaussian.cpp',
  'neighbours/kdtree.cpp', 'neighbours/sorted_line.cpp', 'neighbours/cell_grid.cpp', 'neighbours/grid_nearest.cpp', 'neighbours/spatial_order.cpp',
  'linalg/local_solver.cpp',
  'approx/plan.cpp', 'approx/plan_memory.cpp', 'approx/apply.cpp', 'approx/sph.cpp', 'approx/fpm.cpp', 'approx/ifpm.cpp',
  'approx/apply_baseline.cpp', 'approx/apply_avx2.cpp', 'approx/apply_avx512.cpp',
  'approx/ifpm_order_one.cpp', 'approx/ifpm_order_two.cpp', 'approx/ifpm_repairs.cpp',
  'approx/supports.cpp', 'approx/number_density.cpp', 'approx/periodic_images.cpp',
  'operators/laplacian.cpp', 'operators/brookshaw.cpp', 'operators/positive_stencil.cpp',
)

# '../include' is both the source include/ (<ifpm/...>) and its build twin, which holds the
# generated ifpm_version.h.
public_include = include_directories('../include')
private_include = include_directories('.')

version_script = meson.current_source_dir() / 'libifpm.map'
library_link_args = ['-Wl,--version-script=' + version_script]
library_cpp_args = ['-DIFPM_BUILDING_LIBRARY']
if not openmp.found()
  library_cpp_args += ['-Wno-unknown-pragmas']  # the omp pragmas then simply run serially
endif
subdir('scene')
if get_option('b_sanitize') == 'none'
  # Sanitizer runtimes are resolved by the executable, so only plain builds can insist.
  library_link_args += ['-Wl,--no-undefined']
endif
libifpm = library('ifpm', library_sources,
  include_directories : [public_include, private_include],
  cpp_args : library_cpp_args,
  dependencies : [gsl, nanoflann, openmp, m_dep] + scene_deps,
  link_whole : scene_objects,
  gnu_symbol_visibility : 'hidden',
  link_args : library_link_args,
  link_depends : version_script,
  version : meson.project_version(),
  soversion : soversion,
  install : true)

ifpm_dep = declare_dependency(link_with : libifpm, include_directories : public_include)

if mpi_dep.found()
  subdir('mpi')
endif

subdir('cli')  # after mpi: ifpm-scene links libifpm_mpi when MPI is found
