"""Drop-in layers for code written against other ray casters, over hitscan's own queries (no
second implementation): hitscan.integrations.trimesh.RayMeshIntersector (trimesh.ray's
interface, usable as `mesh.ray = ...`) and hitscan.integrations.open3d.RaycastingScene
(Open3D's open3d.t.geometry.RaycastingScene, with numpy arrays in and out)."""
