// A graded node set for the cloud tests (tests/test_clouds.c): the unit square plate
// [0,1]^2 with a circular hole of radius 0.1 at (0.5, 0.5), meshed with triangles whose size
// grows linearly with the distance from the hole, from 0.0016 on it to 0.041 from 0.3 away
// on (the outer edges are 0.4 to 0.6 away): a spacing ratio of about 25 over about 5300 nodes.
// tools/make_graded_cloud.sh meshes it and writes tests/data/plate_with_hole.nodes.
// Built-in kernel only (no OpenCASCADE), so any gmsh 4 meshes it the same way.
hole_radius = 0.1;
size_at_hole = 0.0016;
size_far = 0.041;
far_distance = 0.3;

Point(1) = {0, 0, 0};
Point(2) = {1, 0, 0};
Point(3) = {1, 1, 0};
Point(4) = {0, 1, 0};
Point(5) = {0.5, 0.5, 0};  // the hole's centre: no mesh node (make_graded_cloud.sh keeps triangle nodes only)
Point(6) = {0.5 + hole_radius, 0.5, 0};
Point(7) = {0.5, 0.5 + hole_radius, 0};
Point(8) = {0.5 - hole_radius, 0.5, 0};
Point(9) = {0.5, 0.5 - hole_radius, 0};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Circle(5) = {6, 5, 7};
Circle(6) = {7, 5, 8};
Circle(7) = {8, 5, 9};
Circle(8) = {9, 5, 6};
Curve Loop(1) = {1, 2, 3, 4};
Curve Loop(2) = {5, 6, 7, 8};
Plane Surface(1) = {1, 2};

// Element size: size_at_hole on the hole, growing linearly to size_far at far_distance.
Field[1] = Distance;
Field[1].CurvesList = {5, 6, 7, 8};
Field[1].NumPointsPerCurve = 400;
Field[2] = Threshold;
Field[2].InField = 1;
Field[2].SizeMin = size_at_hole;
Field[2].SizeMax = size_far;
Field[2].DistMin = 0;
Field[2].DistMax = far_distance;
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeFromCurvature = 0;
Mesh.Algorithm = 6;  // Frontal-Delaunay: nearly equilateral triangles
