# Scene engine sources compiled into libifpm (owned by the scene engine).
scene_sources = []
scene_deps = []
