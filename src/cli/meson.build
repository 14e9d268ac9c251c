# The command ifpm-scene (owned by the scene engine): runs a scene file through the public API.
# With MPI found it links libifpm_mpi and runs distributed under mpirun (doc/distributed.md);
# libifpm itself never depends on MPI, and without MPI the command is the serial one.
ifpm_scene_deps = [ifpm_dep]
ifpm_scene_args = []
if mpi_dep.found()
  ifpm_scene_deps = [ifpm_mpi_dep]
  ifpm_scene_args = ['-DIFPM_SCENE_MPI=1', '-DOMPI_SKIP_MPICXX=1', '-DMPICH_SKIP_MPICXX=1']
endif

# The installed command finds libifpm (and libifpm_mpi) beside itself, wherever the prefix is
# and wherever it is moved to: a run path relative to the executable, $ORIGIN/<bindir to libdir>
# ($ORIGIN/../lib/x86_64-linux-gnu for Debian's default libdir). The path is computed from the
# bindir and libdir options, each of which may be absolute. No run path for prefix /usr with a
# libdir of the loader's own (lib, lib64, lib/<multiarch>): the loader looks there anyway, and
# Debian's packages (debian/rules, prefix /usr) must not set one.
cli_prefix = get_option('prefix')
cli_libdir = get_option('libdir')
cli_system_libdir = (cli_prefix == '/usr' and (cli_libdir in ['lib', 'lib64', '/usr/lib', '/usr/lib64']
  or (not cli_libdir.startswith('/') and cli_libdir.split('/').length() == 2 and cli_libdir.split('/')[0] == 'lib'
      and cli_libdir.split('/')[1].contains('-'))))  # a multiarch tuple, x86_64-linux-gnu
ifpm_scene_rpath = ''
if not cli_system_libdir
  # Components of the absolute bindir and libdir ('/' joins an absolute option as itself).
  cli_from = []
  foreach part : (cli_prefix / get_option('bindir')).split('/')
    if part not in ['', '.']
      cli_from += part
    endif
  endforeach
  cli_to = []
  foreach part : (cli_prefix / cli_libdir).split('/')
    if part not in ['', '.']
      cli_to += part
    endif
  endforeach
  cli_common = 0
  cli_differs = false
  foreach i : range([cli_from.length(), cli_to.length()].get(cli_from.length() < cli_to.length() ? 0 : 1))
    if not cli_differs and cli_from[i] == cli_to[i]
      cli_common = i + 1
    else
      cli_differs = true
    endif
  endforeach
  ifpm_scene_rpath = '$ORIGIN'
  foreach i : range(cli_common, cli_from.length())
    ifpm_scene_rpath += '/..'
  endforeach
  foreach i : range(cli_common, cli_to.length())
    ifpm_scene_rpath += '/' + cli_to[i]
  endforeach
endif

ifpm_scene_exe = executable('ifpm-scene', 'ifpm_scene.c',
  dependencies : ifpm_scene_deps,
  c_args : ifpm_scene_args,
  install_rpath : ifpm_scene_rpath,
  # Not in a Python wheel: there libifpm sits where only the ifpm package looks for it.
  install : not get_option('wheel'))
