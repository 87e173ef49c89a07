"""Compositing synthetic objects into a background plate with shadows (§6.2.2; Debevec 1998).

Public API::

    res = composite_shoot("shoot/", out_dir="out/", spp=256, mode="differential")
    res = composite_scene_file("scene.toml", out_dir="out/")
    res.composite, res.albedo, res.irradiance, res.object_mask, res.stats, res.summary()

and the steps: :func:`camera_from_dict`, :func:`solve_camera_pnp`,
:func:`camera_from_vanishing_points`, :func:`build_local_meshes`,
:func:`planar_surface_mesh`, :func:`recover_albedo`,
:func:`irradiance_from_stand_in`, :func:`albedo_from_irradiance`,
:func:`albedo_out_of_range`, :func:`differential_composite`,
:func:`full_composite`, :func:`composite_scene`, :func:`write_composite_outputs`.
"""
from iblkit.composite.camera import (Camera, CameraSolve, camera_from_dict, camera_from_opencv, camera_from_spec,
                                     read_points_csv, solve_camera_pnp)
from iblkit.composite.vanishing import camera_from_vanishing_points
from iblkit.composite.differential import (AlbedoRange, albedo_from_irradiance, albedo_out_of_range,
                                           check_albedo_range, check_plate_size, differential_composite,
                                           full_composite, irradiance_from_stand_in, render_difference)
from iblkit.composite.lighting import (Lighting, check_sun_not_in_environment, lighting_from_shoot,
                                       lighting_from_spec, sun_in_environment)
from iblkit.composite.local_scene import (LocalSurface, SurfaceMesh, default_ground_extent, drop_hidden_cells,
                                          local_surface_from_spec, parse_local_surface, planar_surface_mesh,
                                          subdivided_mesh)
from iblkit.composite.metrics import relative_rmse, shadow_region, truth_metrics
from iblkit.composite.objects import ObjectGeometry, check_objects, load_object_geometry, read_obj
from iblkit.composite.outputs import composite_figure, write_composite_outputs
from iblkit.composite.pipeline import CompositeResult, composite_scene, composite_scene_file, composite_shoot
from iblkit.composite.renders import (HalfRenders, RenderSettings, build_local_meshes, export_render_scene,
                                      firefly_free, local_scene_objects, recover_albedo, render_local_scene,
                                      render_scene_dict)
from iblkit.composite.scene import (CompositeScene, camera_from_vanishing_file, downsample_scene,
                                    load_composite_scene, read_shoot, scene_from_dict, solve_camera_from_points,
                                    truth_files)

__all__ = [
    "Camera", "CameraSolve", "camera_from_dict", "camera_from_opencv", "camera_from_spec",
    "camera_from_vanishing_points", "read_points_csv", "solve_camera_pnp",
    "AlbedoRange", "albedo_from_irradiance", "albedo_out_of_range", "check_albedo_range", "check_plate_size",
    "differential_composite", "full_composite", "irradiance_from_stand_in", "render_difference",
    "Lighting", "check_sun_not_in_environment", "lighting_from_shoot", "lighting_from_spec", "sun_in_environment",
    "LocalSurface", "SurfaceMesh", "default_ground_extent", "drop_hidden_cells", "local_surface_from_spec",
    "parse_local_surface", "planar_surface_mesh", "subdivided_mesh",
    "relative_rmse", "shadow_region", "truth_metrics",
    "ObjectGeometry", "check_objects", "load_object_geometry", "read_obj",
    "composite_figure", "write_composite_outputs",
    "CompositeResult", "composite_scene", "composite_scene_file", "composite_shoot",
    "HalfRenders", "RenderSettings", "build_local_meshes", "export_render_scene", "firefly_free",
    "local_scene_objects", "recover_albedo",
    "render_local_scene", "render_scene_dict",
    "CompositeScene", "camera_from_vanishing_file", "downsample_scene", "load_composite_scene", "read_shoot",
    "scene_from_dict", "solve_camera_from_points", "truth_files",
]
