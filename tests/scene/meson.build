# tests of the scene area
