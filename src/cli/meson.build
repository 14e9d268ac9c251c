# The command ifpm-scene (owned by the scene engine): runs a scene file through the public API.
# With MPI found it links libifpm_mpi and runs distributed under mpirun (doc/distributed.md);
# libifpm itself never depends on MPI, and without MPI the command is the serial one.
ifpm_scene_deps = [ifpm_dep]
ifpm_scene_args = []
if mpi_dep.found()
  ifpm_scene_deps = [ifpm_mpi_dep]
  ifpm_scene_args = ['-DIFPM_SCENE_MPI=1', '-DOMPI_SKIP_MPICXX=1', '-DMPICH_SKIP_MPICXX=1']
endif
ifpm_scene_exe = executable('ifpm-scene', 'ifpm_scene.c',
  dependencies : ifpm_scene_deps,
  c_args : ifpm_scene_args,
  # Not in a Python wheel: there libifpm sits where only the ifpm package looks for it.
  install : not get_option('wheel'))
