# The ifpm-scene command (owned by the scene engine): runs a scene file through the public API.
ifpm_scene_exe = executable('ifpm-scene', 'ifpm_scene.c',
  dependencies : [ifpm_dep],
  install : true)
