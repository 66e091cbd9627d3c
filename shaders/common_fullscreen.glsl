// Shared by the fullscreen passes: the G-buffer, the shadow maps and the push constants.
layout(set = 0, binding = 0) uniform sampler2D albedo_tex;
layout(set = 0, binding = 1) uniform sampler2D normal_tex;
layout(set = 0, binding = 2) uniform sampler2D position_tex;
layout(set = 0, binding = 3) uniform sampler2DShadow sun_map;
layout(set = 0, binding = 4) uniform sampler2DArrayShadow hemisphere_maps;
layout(std430, set = 0, binding = 5) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 6) uniform sampler2D sun_shadow_tex;
layout(set = 0, binding = 7) uniform sampler2D sky_visibility_tex;

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, shadow half extent
    vec4 shadow;        // x: uv scale (rendered res / map res), y: normal offset (world), z: depth bias
    uvec4 batch;        // x: first light index, y: lights in this batch
    vec4 weight;        // x: sky weight per light, 2/N
    vec4 la;            // sky irradiance La (rgb)
    vec4 ld;            // sun irradiance Ld (rgb)
    vec4 sun_dir;       // unit vector to the sun
} pc;

vec3 shadow_coords(Light l, vec3 p, vec3 n) {
    vec3 s = light_project(l, pc.centre_extent.xyz, pc.centre_extent.w, p + n * pc.shadow.y);
    return vec3((s.xy * 0.5 + 0.5) * pc.shadow.x, s.z - pc.shadow.z);
}
