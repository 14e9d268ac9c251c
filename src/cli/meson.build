# The ifpm-scene command (owned by the scene engine): runs a scene file through the public API.
ifpm_scene_exe = executable('ifpm-scene', 'ifpm_scene.c',
  dependencies : [ifpm_dep],
  # Not in a Python wheel: there libifpm sits where only the ifpm package looks for it.
  install : not get_option('wheel'))
