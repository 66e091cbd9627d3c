#version 450
// Object insertion: visibilities of the digital view *with* the object, from the scene's cached
// shadow maps (layer j = light j: 0 the sun, 1..N the hemisphere lights) combined with maps of
// the object alone, V = V_scene * V_object, so moving the object re-renders only its own maps.
// Outputs, per pixel of the after-view G-buffer:
//   vis0 = (s_before, s_after, c_before, c_after)   model visibilities (cosine-weighted c)
//   vis1 = (c'_before, c'_after, 0, 0)               thesis-style sky term: (1/N) sum V_i, no cosine
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"

layout(set = 0, binding = 0) uniform texture2D albedo_img;
layout(set = 0, binding = 1) uniform texture2D normal_img;
layout(set = 0, binding = 2) uniform texture2D position_img;
layout(set = 0, binding = 3) uniform texture2DArray scene_maps;
layout(set = 0, binding = 4) uniform texture2DArray object_maps;
layout(std430, set = 0, binding = 5) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 6) uniform sampler nearest;
layout(set = 0, binding = 7) uniform samplerShadow compare;

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene (and object) bounding sphere centre, shadow half extent
    vec4 shadow;        // x: uv scale, y: normal offset (world), z: depth bias
    uvec4 batch;        // x: hemisphere lights N (layers 1..N)
    vec4 weight;        // x: 2/N
} pc;

layout(location = 0) out vec4 out_vis0;
layout(location = 1) out vec4 out_vis1;

vec2 visibility(uint layer, vec3 p, vec3 n) {
    vec3 s = light_project(lights[layer].right.xyz, lights[layer].up.xyz, lights[layer].dir.xyz,
                           pc.centre_extent.xyz, pc.centre_extent.w, p + n * pc.shadow.y);
    vec4 c = vec4((s.xy * 0.5 + 0.5) * pc.shadow.x, float(layer), s.z - pc.shadow.z);
    float vs = texture(sampler2DArrayShadow(scene_maps, compare), c);
    float vo = texture(sampler2DArrayShadow(object_maps, compare), c);
    return vec2(vs, vs * vo);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = texelFetch(sampler2D(normal_img, nearest), px, 0);
    if (nrm.w < 0.5) { out_vis0 = vec4(0.0); out_vis1 = vec4(0.0); return; }
    vec3 n = nrm.xyz;
    vec3 p = texelFetch(sampler2D(position_img, nearest), px, 0).xyz;
    vec2 sun = visibility(0u, p, n);
    vec2 c = vec2(0.0);
    vec2 c_flat = vec2(0.0);
    for (uint i = 1u; i <= pc.batch.x; ++i) {
        float ndl = dot(n, lights[i].dir.xyz);
        if (ndl <= 0.0) continue;
        vec2 v = visibility(i, p, n);
        c += v * ndl;
        c_flat += v;
    }
    float k = pc.weight.x;
    out_vis0 = vec4(sun.x, sun.y, c.x * k, c.y * k);
    out_vis1 = vec4(c_flat / float(pc.batch.x), 0.0, 0.0);
}
