"""The scene schema's vocabulary: every key and value name, in one place."""
from __future__ import annotations

LATLONG_CONVENTIONS = ("iblkit", "blender", "mitsuba", "openexr")
PROBE_FORMATS = ("latlong", "mirrorball", "angular", "cross", "cube", "octahedral")
#: ``environment.mapping`` values: a lat-long convention by name, ``pbrt`` (pbrt-v4's
#: equal-area octahedral map) or a probe format (then ``convention`` picks its frame).
MAPPINGS = LATLONG_CONVENTIONS + ("pbrt",) + PROBE_FORMATS

#: Mitsuba 3's tabulated conductors (its ``conductor.material`` values, each checked to load).
MITSUBA_CONDUCTORS = ("a-C", "Ag", "Al", "AlAs", "AlAs_palik", "AlSb", "AlSb_palik", "Au", "Be", "Be_palik", "Cr",
                      "CsI", "CsI_palik", "Cu", "Cu_palik", "Cu2O", "Cu2O_palik", "CuO", "CuO_palik", "d-C",
                      "d-C_palik", "Hg", "Hg_palik", "HgTe", "HgTe_palik", "Ir", "Ir_palik", "K", "K_palik", "Li",
                      "Li_palik", "MgO", "MgO_palik", "Mo", "Mo_palik", "Na_palik", "Nb", "Nb_palik", "Ni_palik",
                      "Rh", "Rh_palik", "Se", "Se_palik", "SiC", "SiC_palik", "SnTe", "SnTe_palik", "Ta",
                      "Ta_palik", "Te", "Te_palik", "ThF4", "ThF4_palik", "TiC", "TiC_palik", "TiN", "TiN_palik",
                      "TiO2", "TiO2_palik", "VC", "VC_palik", "V_palik", "VN", "VN_palik", "W")
#: ``conductor.metal``: plain names → Mitsuba's symbols, and every symbol as itself. (Mitsuba has
#: no iron, titanium or platinum data: those names are not offered rather than failing late.)
METALS = {"gold": "Au", "silver": "Ag", "copper": "Cu", "aluminium": "Al", "aluminum": "Al",
          "chrome": "Cr", "chromium": "Cr", "nickel": "Ni_palik", "tungsten": "W", "mercury": "Hg",
          "iridium": "Ir", "molybdenum": "Mo", "rhodium": "Rh", "tantalum": "Ta", "beryllium": "Be",
          "vanadium": "V_palik", "niobium": "Nb", "lithium": "Li", "potassium": "K", "sodium": "Na_palik",
          **{m: m for m in MITSUBA_CONDUCTORS}}

_TEXTURE_KEYS = {"texture", "texture_encoding", "texture_filter", "texture_wrap"}
MATERIAL_KEYS = {
    "diffuse": {"reflectance"} | _TEXTURE_KEYS,
    "mirror": {"reflectivity"},
    "glass": {"ior", "ext_ior"},
    "plastic": {"reflectance", "ior", "ext_ior", "roughness", "specular"} | _TEXTURE_KEYS,
    "conductor": {"reflectivity", "metal", "roughness"},
    "dielectric": {"ior", "ext_ior", "roughness"},
    "stone": {"ior", "ext_ior", "roughness", "absorption", "color", "distance"},
    "emissive": {"radiance", "strength", "sample_as_light"} | _TEXTURE_KEYS,
}
#: what ``iblkit render`` reads
RENDER_SCENE_KEYS = {"version", "camera", "environment", "sun", "lights", "area_lights", "ground_plane", "objects",
                     "render"}
#: the composite's own keys (plate, camera from the plate, local scene, compositing options)
COMPOSITE_KEYS = {"plate", "camera_points", "camera_vanishing", "local_scene", "composite"}
SCENE_KEYS = RENDER_SCENE_KEYS | COMPOSITE_KEYS
CAMERA_KEYS = {"position", "look_at", "up", "vfov_deg", "width", "height", "pixel_filter", "projection",
               "ortho_height", "intrinsics", "world_to_camera", "camera_to_world"}
ENV_KEYS = {"file", "mapping", "convention", "strength", "rotation_deg", "constant", "resolution"}
#: ``environment`` kinds: a distant map (or a constant), an incident light field, probes on a proxy
ENV_KIND_KEYS = {
    "map": ENV_KEYS,
    "ilf": {"ilf", "outside", "file", "mapping", "convention", "rotation_deg", "strength", "dome_radius", "proxy"},
    "probes": {"probes", "proxy", "blend", "strength"},
}
ILF_OUTSIDE = ("clamp", "black", "environment")
PROBE_KEYS = {"file", "mapping", "convention", "position", "rotation_deg", "ball_radius_m", "mirror_reflectivity",
              "scale", "name"}
PROBE_BLENDS = ("nearest", "weighted")
SUN_KEYS = {"direction", "diameter_deg", "radiance", "irradiance", "illum", "file", "frame"}
AREA_KEYS = {"name", "shape", "center", "normal", "size", "radius", "radiance", "strength", "illum",
             "up", "two_sided", "transform", "mesh", "vertices"}
GROUND_KEYS = {"point", "normal", "size", "material", "name", "visible_to_camera", "casts_shadows",
               "radius", "center", "mode"}
LOCAL_KEYS = {"type", "mode", "name", "point", "normal", "radius", "center", "vertices", "faces", "mesh"}
LOCAL_TYPES = ("plane", "polygon", "mesh")
#: albedo: recovered from the plate; radiance: the plate as an emitting billboard; distant: left to the environment
LOCAL_MODES = ("albedo", "radiance", "distant")
COMPOSITE_OPTION_KEYS = {"mode", "spp", "albedo_iterations", "albedo_spp"}
COMPOSITE_MODES = ("differential", "full")
OBJECT_KEYS = {"name", "mesh", "sphere", "rectangle", "polygon", "transform", "material",
               "visible_to_camera", "casts_shadows", "flip_normals", "captured"}
RENDER_KEYS = {"spp", "max_depth", "seed", "time_budget", "rr_depth", "pass_spp", "env_sampling", "caustics",
               "caustic_photons"}
#: "photon": the distant disk lights' caustics (diffuse → specular⁺ → sun) come from a photon pass
#: (render.caustics module); "path": plain path tracing finds them by chance; "off": specular after
#: diffuse absorbs (Cycles' filter); "auto" (the default): "photon" when the scene has a disk light
#: and a specular object, else "path"
CAUSTICS = ("auto", "photon", "path", "off")
TRANSFORM_KEYS = {"matrix", "translate", "rotate_deg", "scale"}
PIXEL_FILTERS = ("box", "gaussian", "tent")


