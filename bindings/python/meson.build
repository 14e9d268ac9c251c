# Python package: see bindings/python/README (owned by the Python binding)
