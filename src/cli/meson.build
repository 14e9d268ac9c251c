# The ifpm-scene command (owned by the scene engine)
