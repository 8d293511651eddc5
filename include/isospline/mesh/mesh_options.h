// How marching cubes meshes the spline field: plain data, so that scene descriptions hold it
// (scene_desc.h: MeshDesc) without the mesh stage depending on the scene.
#pragma once

namespace isospline {

// The largest MeshOptions::refine the scene parser and the mesh commands accept: 64^3 refined
// cells per voxel is already far past the spline's own accuracy.
constexpr int kMaxMeshRefine = 64;

struct MeshOptions {
  int refine = 1;      // samples per voxel edge for marching cubes on the spline, 1..kMaxMeshRefine
  bool snap = false;   // vertices on the spline surface by a 1-D root solve
  bool smoothNormals = true;  // "normals": "smooth" | "flat" (the renderer's shading of the mesh)
};

// The scene's name for it (SceneDesc::mesh, the "mesh" key); declared here so that callers of
// marchingCubesField that spell it so need no scene header.
using MeshDesc = MeshOptions;

}  // namespace isospline
