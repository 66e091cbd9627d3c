// Shared by the fullscreen passes: the G-buffer, the shadow maps and the push constants.
// Separate images and samplers (not combined sampler2D): naga's SPIR-V reader needs them apart.
layout(set = 0, binding = 0) uniform texture2D albedo_img;
layout(set = 0, binding = 1) uniform texture2D normal_img;
layout(set = 0, binding = 2) uniform texture2D position_img;
layout(set = 0, binding = 3) uniform texture2D sun_map;
layout(set = 0, binding = 4) uniform texture2DArray hemisphere_maps;
layout(std430, set = 0, binding = 5) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 6) uniform texture2D sun_shadow_img;
layout(set = 0, binding = 7) uniform texture2D sky_visibility_img;
layout(set = 0, binding = 8) uniform sampler nearest;        // G-buffer fetches
layout(set = 0, binding = 9) uniform samplerShadow compare;  // depth compare, 2x2 PCF

#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, shadow half extent
    vec4 shadow;        // x: uv scale (rendered res / map res), y: normal offset (world), z: depth bias
    uvec4 batch;        // x: first light index, y: lights in this batch
    vec4 weight;        // x: sky weight per light, 2/N
    vec4 la;            // sky irradiance La (rgb)
    vec4 ld;            // sun irradiance Ld (rgb)
    vec4 sun_dir;       // unit vector to the sun
} pc;

vec3 shadow_coords(uint i, vec3 p, vec3 n) {
    vec3 s = light_project(lights[i].right.xyz, lights[i].up.xyz, lights[i].dir.xyz, pc.centre_extent.xyz, pc.centre_extent.w, p + n * pc.shadow.y);
    return vec3((s.xy * 0.5 + 0.5) * pc.shadow.x, s.z - pc.shadow.z);
}
