# tests of the python area
