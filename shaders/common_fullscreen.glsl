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
// The light records from pc.batch.z on (a dynamic offset into the same buffer as `lights`):
// the sky passes' inner loop reads these, since lavapipe gathers uniform loads but loads a
// storage buffer a lane at a time. Size: LIGHT_WINDOW in crates/gpu/src/passes/fullscreen.rs.
layout(std140, set = 0, binding = 10) uniform LightWindow { Light window[1024]; };

#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, shadow half extent
    vec4 shadow;        // x: uv scale (rendered res / map res), y: normal offset (world), z: depth bias
    uvec4 batch;        // x: first light index, y: lights in this draw, z: the window's first, w: first layer
    vec4 weight;        // x: sky weight per light, 2/N
    vec4 la;            // sky irradiance La (rgb)
    vec4 ld;            // sun irradiance Ld (rgb)
    vec4 sun_dir;       // unit vector to the sun
} pc;

// Shadow-map coordinates of p (offset along n) for the light of axes right, up, dir.
vec3 shadow_coords_of(vec3 right, vec3 up, vec3 dir, vec3 p, vec3 n) {
    vec3 s = light_project(right, up, dir, pc.centre_extent.xyz, pc.centre_extent.w, p + n * pc.shadow.y);
    return vec3((s.xy * 0.5 + 0.5) * pc.shadow.x, s.z - pc.shadow.z);
}

// ... for light record i of the storage buffer (the sun's).
vec3 shadow_coords(uint i, vec3 p, vec3 n) {
    return shadow_coords_of(lights[i].right.xyz, lights[i].up.xyz, lights[i].dir.xyz, p, n);
}

// ... for window record w (a hemisphere light of the sky passes).
vec3 window_coords(uint w, vec3 p, vec3 n) {
    return shadow_coords_of(window[w].right.xyz, window[w].up.xyz, window[w].dir.xyz, p, n);
}
